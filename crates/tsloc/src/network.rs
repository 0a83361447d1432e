//! The network variant of Procedure A: at every setup the instrument measures the tie points
//! and the robot's points, and one least-squares adjustment of everything measured so far
//! (`tsloc_solver::network`) gives every stop's pose with its covariance, instead of chaining
//! one registration onto the next.
//!
//! [`NetworkSession`] keeps the session's measurements and approximate values; a setup's
//! robot points come from [`crate::procedures::localize`] as for the chain, the ties from
//! [`measure_ties`]. A tie that cannot be measured leaves its setup linked by the robot's
//! points alone (the chain's link) and is reported as a warning, never silently.

use serde::{Deserialize, Serialize};
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::network::ties::{PlannedObservation, TieKind, predict};
use tsloc_solver::network::{
    Network, NetworkAdjustment, NetworkConfig, NetworkError, NetworkObservation, NetworkTarget,
    SetupApproximation, adjust,
};
use tsloc_solver::{
    Base, InstrumentModel, NoiseModel, PolarObservation, Pose, PoseWithCovariance, Site, Station,
};
use tsloc_station::TotalStation;

use crate::procedures::{Measured, ProcedureError, Record, Sink, measure_station_point};

/// A tie point as a site file gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieSpec {
    /// Its rough position, site frame (the datum setup's frame), metres.
    pub rough: Vector3<f64>,
    /// What it is (its σ).
    pub kind: TieKind,
}

/// A tie that could not be measured from a setup, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissedTie {
    /// The setup.
    pub setup: usize,
    /// The tie.
    pub tie: usize,
    /// Why (no target, wrong distance, …).
    pub reason: String,
}

/// One setup's stop poses after the adjustment, or why it fell back to the chain.
#[derive(Debug, Clone)]
pub enum SessionEstimate {
    /// The network adjustment of everything so far.
    Network(Box<NetworkAdjustment>),
    /// The adjustment failed (its error); the caller continues on the chain.
    Chain(NetworkError),
}

/// A session's measurements and approximate values, setup by setup.
#[derive(Debug, Clone)]
pub struct NetworkSession {
    /// Setup 0 as it was set up (levelled), with its covariance.
    datum: PoseWithCovariance<Station, Site>,
    network: Network,
    config: NetworkConfig,
    tie_kinds: Vec<TieKind>,
    tie_measured: Vec<bool>,
    /// (stop, commanded point) of every arm configuration so far.
    configuration_keys: Vec<(usize, [f64; 3])>,
    robot_sigma: f64,
    latest: Option<NetworkAdjustment>,
}

/// The configuration for robot points whose stated 1σ per axis, `point_sigma`, is the prism's
/// `prism_sigma` per measurement plus an arm error shared by every setup that sees the same arm
/// configuration: σ_configuration = √(point_sigma² − prism_sigma²).
pub fn robot_points_config(
    instrument: InstrumentModel,
    point_sigma: f64,
    prism_sigma: f64,
) -> NetworkConfig {
    let shared = (point_sigma * point_sigma - prism_sigma * prism_sigma)
        .max(1e-12)
        .sqrt();
    NetworkConfig::new(NoiseModel::new(instrument, 0.0), shared)
}

/// The instrument's dual-axis compensator levels it: only the azimuth of an approximate
/// rotation is kept.
fn levelled(pose: &Pose<Station, Site>) -> Pose<Station, Site> {
    let x = pose.rotation() * Vector3::x();
    let yaw = x.y.atan2(x.x);
    Pose::new(
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
        *pose.translation(),
    )
}

impl NetworkSession {
    /// A session whose datum is setup 0 at `datum` (station → site, levelled; its covariance,
    /// e.g. a free station's, is carried into [`NetworkSession::stop_in_site`]), with `ties`,
    /// robot points measured with `robot_sigma` per axis per measurement (the prism), and
    /// `config` (its configuration σ is the arm's shared error per configuration).
    pub fn new(
        datum: &PoseWithCovariance<Station, Site>,
        ties: &[TieSpec],
        robot_sigma: f64,
        config: NetworkConfig,
    ) -> Self {
        let pose = levelled(&datum.pose);
        Self {
            datum: PoseWithCovariance::new(pose, datum.covariance),
            network: Network {
                setups: vec![SetupApproximation {
                    pose,
                    levelled: true,
                }],
                stops: Vec::new(),
                ties: ties.iter().map(|t| t.rough).collect(),
                configurations: 0,
                observations: Vec::new(),
            },
            config,
            tie_kinds: ties.iter().map(|t| t.kind).collect(),
            tie_measured: vec![false; ties.len()],
            configuration_keys: Vec::new(),
            robot_sigma,
            latest: None,
        }
    }

    /// The network as it stands (what a re-adjustment takes).
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// Setups so far.
    pub fn setups(&self) -> usize {
        self.network.setups.len()
    }

    /// Stops so far.
    pub fn stops(&self) -> usize {
        self.network.stops.len()
    }

    /// The best estimate of setup `s` (station → site): adjusted where the last adjustment has
    /// it, otherwise its approximation.
    pub fn setup_pose(&self, s: usize) -> Option<Pose<Station, Site>> {
        self.latest
            .as_ref()
            .and_then(|a| a.setups.get(s))
            .map(|p| p.pose)
            .or_else(|| self.network.setups.get(s).map(|a| a.pose))
    }

    /// The best estimate of stop `k` (base → site).
    pub fn stop_pose(&self, k: usize) -> Option<Pose<Base, Site>> {
        self.latest
            .as_ref()
            .and_then(|a| a.stops.get(k))
            .map(|p| p.pose)
            .or_else(|| self.network.stops.get(k).copied())
    }

    /// Where tie `m` is best known: adjusted once measured, else its rough position.
    pub fn tie_position(&self, m: usize) -> Option<Vector3<f64>> {
        let adjusted = self
            .latest
            .as_ref()
            .filter(|_| self.tie_measured.get(m).copied().unwrap_or(false))
            .and_then(|a| a.ties.get(m))
            .map(|(x, _)| *x);
        adjusted.or_else(|| self.network.ties.get(m).copied())
    }

    /// Adds a setup at its approximate pose (levelled); returns its index.
    pub fn add_setup(&mut self, approximate: &Pose<Station, Site>) -> usize {
        self.network.setups.push(SetupApproximation {
            pose: levelled(approximate),
            levelled: true,
        });
        self.network.setups.len() - 1
    }

    /// Adds a stop at its approximate pose; returns its index.
    pub fn add_stop(&mut self, approximate: &Pose<Base, Site>) -> usize {
        self.network.stops.push(*approximate);
        self.network.stops.len() - 1
    }

    /// Adds the robot points measured from `setup` at `stop`: points commanded to the same
    /// place at the same stop share one arm configuration (and its error) across setups.
    pub fn add_robot_points(&mut self, setup: usize, stop: usize, measured: &[Measured]) {
        for m in measured {
            let key = (stop, m.commanded);
            let configuration = match self.configuration_keys.iter().position(|k| *k == key) {
                Some(c) => c,
                None => {
                    self.configuration_keys.push(key);
                    self.network.configurations += 1;
                    self.configuration_keys.len() - 1
                }
            };
            let [x, y, z] = m.reached;
            let [hz, v, sd] = m.observation;
            self.network.observations.push(NetworkObservation {
                setup,
                target: NetworkTarget::Robot {
                    stop,
                    configuration: Some(configuration),
                    point: Vector3::new(x, y, z),
                },
                polar: PolarObservation::new(hz, v, sd),
                target_sigma: self.robot_sigma,
            });
        }
    }

    /// Adds a measurement of tie `tie` from `setup`.
    pub fn add_tie(&mut self, setup: usize, tie: usize, polar: PolarObservation) {
        let Some(kind) = self.tie_kinds.get(tie).copied() else {
            return;
        };
        if !self.tie_measured[tie] {
            // Its first sighting gives its approximation.
            if let Some(station) = self.setup_pose(setup) {
                self.network.ties[tie] = station.transform_point(&polar.to_cartesian());
            }
            self.tie_measured[tie] = true;
        }
        self.network.observations.push(NetworkObservation {
            setup,
            target: NetworkTarget::Tie(tie),
            polar,
            target_sigma: kind.sigma(),
        });
    }

    /// Adjusts everything measured so far. Ties not measured yet take no part: they are left
    /// out of this adjustment (their unknowns would be undetermined).
    pub fn adjust(&mut self) -> SessionEstimate {
        let measured: Vec<usize> = (0..self.tie_measured.len())
            .filter(|&m| self.tie_measured[m])
            .collect();
        let mut network = self.network.clone();
        network.ties = measured.iter().map(|&m| self.network.ties[m]).collect();
        for o in &mut network.observations {
            if let NetworkTarget::Tie(m) = &mut o.target {
                // Every tie observed is in `measured`.
                *m = measured.iter().position(|x| x == m).unwrap_or(*m);
            }
        }
        match adjust(&network, &self.config) {
            Ok(mut a) => {
                // Back to the session's tie numbering (unmeasured ties at their rough place,
                // without covariance).
                let mut ties: Vec<_> = self
                    .network
                    .ties
                    .iter()
                    .map(|x| (*x, tsloc_solver::nalgebra::Matrix3::zeros()))
                    .collect();
                for (i, &m) in measured.iter().enumerate() {
                    ties[m] = a.ties[i];
                }
                a.ties = ties;
                self.latest = Some(a.clone());
                SessionEstimate::Network(Box::new(a))
            }
            Err(e) => SessionEstimate::Chain(e),
        }
    }

    /// The last successful adjustment.
    pub fn latest(&self) -> Option<&NetworkAdjustment> {
        self.latest.as_ref()
    }

    /// Stop `k`'s pose from the last adjustment, with its covariance relative to the datum
    /// (the adjustment's own).
    pub fn stop_estimate(&self, k: usize) -> Option<PoseWithCovariance<Base, Site>> {
        self.latest.as_ref().and_then(|a| a.stops.get(k)).copied()
    }

    /// Stop `k`'s pose from the last adjustment with the datum's own covariance added: the
    /// adjustment holds setup 0 fixed, but where setup 0 is in the site is only as well known
    /// as it was set up.
    pub fn stop_in_site(&self, k: usize) -> Option<PoseWithCovariance<Base, Site>> {
        let stop = self.stop_estimate(k)?;
        let fixed = PoseWithCovariance::new(self.datum.pose, Default::default());
        let relative: PoseWithCovariance<Base, Station> = fixed.inverse().compose(&stop);
        Some(self.datum.compose(&relative))
    }
}

/// How the ties are aimed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieAim {
    /// ATR search half-width around the predicted direction, radians.
    pub window: f64,
    /// Largest slope-distance difference from the predicted one, metres.
    pub distance_gate: f64,
}

/// Measures `ties` from setup `setup` of `session`, aiming from the session's best estimate
/// of the setup and of each tie. Each is recorded (`Record::Tie`) and added to the session; a
/// tie not measured is recorded (`Record::TieMissed`) and returned, the session goes on.
pub fn measure_ties<S: TotalStation>(
    station: &mut S,
    session: &mut NetworkSession,
    setup: usize,
    ties: &[usize],
    aim: &TieAim,
    sink: &mut dyn Sink,
) -> Result<Vec<MissedTie>, ProcedureError> {
    let mut missed = Vec::new();
    let Some(pose) = session.setup_pose(setup) else {
        return Ok(missed);
    };
    let to_station = pose.inverse();
    for &tie in ties {
        let Some(x) = session.tie_position(tie) else {
            continue;
        };
        sink.checkpoint()?;
        let predicted = to_station.transform_point(&x);
        match measure_station_point(station, &predicted, aim.window, aim.distance_gate)? {
            Ok(o) => {
                sink.record(Record::Tie {
                    setup,
                    tie,
                    observation: [o.hz, o.v, o.sd],
                })?;
                session.add_tie(setup, tie, o);
            }
            Err(reason) => {
                sink.record(Record::TieMissed {
                    setup,
                    tie,
                    reason: reason.clone(),
                })?;
                missed.push(MissedTie { setup, tie, reason });
            }
        }
    }
    Ok(missed)
}

/// The adjustment a planned session predicts before anything is measured: setup j sees stop
/// j − 1 (its points measured again) and stop j (`points[j]`, base frame), and the ties of its
/// pairs (`tie_pairs[j]` links setups j and j + 1); setup 0 is the datum. The covariances of
/// the result are the predicted ones.
pub fn predict_session(
    setups: &[Pose<Station, Site>],
    stops: &[Pose<Base, Site>],
    ties: &[(Vector3<f64>, TieKind)],
    tie_pairs: &[Vec<usize>],
    points: &[Vec<Vector3<f64>>],
    robot_sigma: f64,
    config: &NetworkConfig,
) -> Result<NetworkAdjustment, NetworkError> {
    let mut configurations = 0;
    let mut planned = Vec::new();
    for (k, stop_points) in points.iter().enumerate().take(stops.len()) {
        for point in stop_points {
            for setup in [k, k + 1].into_iter().filter(|&s| s < setups.len()) {
                planned.push(PlannedObservation {
                    setup,
                    target: NetworkTarget::Robot {
                        stop: k,
                        configuration: Some(configurations),
                        point: *point,
                    },
                    target_sigma: robot_sigma,
                });
            }
            configurations += 1;
        }
    }
    for (j, pair) in tie_pairs.iter().enumerate() {
        for &m in pair {
            for setup in [j, j + 1].into_iter().filter(|&s| s < setups.len()) {
                let seen_already = planned
                    .iter()
                    .any(|o| o.setup == setup && o.target == NetworkTarget::Tie(m));
                if let (false, Some((_, kind))) = (seen_already, ties.get(m)) {
                    planned.push(PlannedObservation {
                        setup,
                        target: NetworkTarget::Tie(m),
                        target_sigma: kind.sigma(),
                    });
                }
            }
        }
    }
    let network = Network {
        setups: setups
            .iter()
            .map(|pose| SetupApproximation {
                pose: levelled(pose),
                levelled: true,
            })
            .collect(),
        stops: stops.to_vec(),
        ties: ties.iter().map(|(x, _)| *x).collect(),
        configurations,
        observations: Vec::new(),
    };
    predict(&network, &planned, config)
}
