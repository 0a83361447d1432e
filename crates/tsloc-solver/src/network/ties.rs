//! Tie points: the kinds a crew sets, when an instrument can measure one, where to put two or
//! three for a planned sequence of setups, and the error a planned session predicts before
//! anything is measured.
//!
//! A tie links consecutive setups j and j + 1 only where both see it wherever they stand within
//! [`PLACEMENT_MARGIN`] of their rough places: in range for its kind, within its acceptance
//! angle when it faces one way, through no obstacle; and it must be clear, in direction, of the
//! robot's reach and of other targets from every setup that may see it (so that an ATR search
//! for the robot's prism does not find the tie instead). Among the candidates that qualify, the planner chooses the set that minimises
//! the predicted horizontal 1σ, at the task's target of the robot's next stop, of setup j + 1
//! relative to setup j from the ties alone: every pair of candidates is tried, then a third is
//! added greedily.

extern crate alloc;

use alloc::vec::Vec;

use nalgebra::Vector3;

use super::{
    Network, NetworkConfig, NetworkObservation, NetworkTarget, SetupApproximation, adjust,
};
use crate::frames::{Base, Site, Station};
use crate::noise::NoiseModel;
use crate::plan::{Aabb, Workspace};
use crate::polar::PolarObservation;
use crate::pose::{Pose, horizontal_sigma};

/// What a tie point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum TieKind {
    /// A mini prism (GMP101 class) on a tripod, turned to each setup.
    MiniPrism,
    /// A mini prism in a magnetic holder on a steel column or beam, facing one way.
    MagneticPrism,
    /// A 60 × 60 mm reflective tape target on a wall or column, facing one way.
    Tape,
}

impl TieKind {
    /// Every kind.
    pub const ALL: [TieKind; 3] = [TieKind::MiniPrism, TieKind::MagneticPrism, TieKind::Tape];

    /// 1σ per axis of the target's own error per measurement, metres: ATR's ±1 mm base
    /// positioning accuracy on a prism (Leica TS12P data), 1.5 mm on tape (an assumption: the
    /// tape's centre is less well defined than a prism's).
    pub const fn sigma(self) -> f64 {
        match self {
            TieKind::MiniPrism | TieKind::MagneticPrism => 1.0e-3,
            TieKind::Tape => 1.5e-3,
        }
    }

    /// Longest ATR distance, metres (Leica TS12P: mini prism GMP101 500 m, 60 mm reflector
    /// tape 45 m, LOCK not qualified on tape).
    pub const fn max_range(self) -> f64 {
        match self {
            TieKind::MiniPrism | TieKind::MagneticPrism => 500.0,
            TieKind::Tape => 45.0,
        }
    }

    /// Largest angle between the line of sight and the target's facing direction, radians
    /// (`None`: turned to every setup). 40° for a circular prism and 45° for tape are
    /// assumptions of the model, not data-sheet figures.
    pub fn max_incidence(self) -> Option<f64> {
        match self {
            TieKind::MiniPrism => None,
            TieKind::MagneticPrism => Some(40.0 * core::f64::consts::PI / 180.0),
            TieKind::Tape => Some(core::f64::consts::FRAC_PI_4),
        }
    }

    /// Its name in site files and reports.
    pub const fn name(self) -> &'static str {
        match self {
            TieKind::MiniPrism => "mini-prism",
            TieKind::MagneticPrism => "magnetic-prism",
            TieKind::Tape => "tape",
        }
    }
}

/// A place a tie point can be set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieCandidate {
    /// Its centre, site frame, metres.
    pub position: Vector3<f64>,
    /// What would be set there.
    pub kind: TieKind,
    /// The unit direction it faces (for a kind with an acceptance angle), site frame.
    pub facing: Vector3<f64>,
}

impl TieCandidate {
    /// Whether an instrument at `from` (site frame) can measure it: in range, within the
    /// acceptance angle, no obstacle in the line of sight.
    pub fn measurable_from(&self, from: &Vector3<f64>, obstacles: &[Aabb]) -> bool {
        let line = from - self.position;
        let distance = line.norm();
        if !(distance.is_finite() && distance <= self.kind.max_range() && distance > 0.0) {
            return false;
        }
        if let Some(limit) = self.kind.max_incidence() {
            let cos = self.facing.dot(&line) / (distance * self.facing.norm());
            if !(cos.is_finite() && cos >= libm::cos(limit)) {
                return false;
            }
        }
        !obstacles
            .iter()
            .any(|b| b.intersects_segment(from, &self.position))
    }
}

/// The planned session the ties are chosen for.
#[derive(Debug, Clone, Copy)]
pub struct TiePlanning<'a> {
    /// The setups as planned (rough placements are enough), in order.
    pub setups: &'a [Pose<Station, Site>],
    /// The robot's planned stops: setup j + 1 sees stops j and j + 1.
    pub stops: &'a [Pose<Base, Site>],
    /// The arm's reach (its sphere is kept clear of the ties' directions).
    pub workspace: Workspace,
    /// The task's target in the base frame, where the error is predicted.
    pub target: Vector3<f64>,
    /// Where ties can go.
    pub candidates: &'a [TieCandidate],
    /// The structure, site frame.
    pub obstacles: &'a [Aabb],
    /// Other targets whose directions a tie must keep clear of (control prisms), site frame.
    pub keep_clear: &'a [Vector3<f64>],
    /// Ties per pair of consecutive setups (2 or 3).
    pub per_pair: usize,
    /// Least angle between a tie's direction and the robot's reach sphere or another target
    /// seen from a setup, radians (the ATR search half-width used before the pose is known).
    pub clearance: f64,
    /// The instrument.
    pub noise: NoiseModel,
}

/// The chosen ties.
#[derive(Debug, Clone, PartialEq)]
pub struct TiePlan {
    /// The candidates to set (indices into the candidates), each once.
    pub ties: Vec<usize>,
    /// For each pair of consecutive setups (j, j + 1), the ties (indices into `ties`) both
    /// measure.
    pub pairs: Vec<Vec<usize>>,
    /// For each pair, the predicted horizontal 1σ at the target of stop j + 1 from the ties
    /// alone, metres.
    pub pair_sigma: Vec<f64>,
}

/// Why no ties could be planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TiePlanError {
    /// Fewer candidates than needed are measurable from both setups of a pair.
    TooFewVisible {
        /// The pair (setups `pair` and `pair + 1`).
        pair: usize,
        /// Candidates both see.
        visible: usize,
    },
    /// Fewer than two ties per pair, or fewer than two setups, or more setups than stops + 1.
    BadRequest,
}

impl core::fmt::Display for TiePlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TiePlanError::TooFewVisible { pair, visible } => write!(
                f,
                "setups {pair} and {}: only {visible} tie candidate(s) are measurable from both",
                pair + 1
            ),
            TiePlanError::BadRequest => write!(
                f,
                "ties need at least two setups, at most one more setup than stops, and two or more ties per pair"
            ),
        }
    }
}

impl core::error::Error for TiePlanError {}

/// The exact polar observation of `target` from `setup` at the network's approximate values
/// (configurations without error): what a planned measurement would read without noise.
pub fn predicted_polar(
    network: &Network,
    setup: usize,
    target: &NetworkTarget,
) -> Option<PolarObservation> {
    let station = network.setups.get(setup)?.pose;
    let site = match target {
        NetworkTarget::Robot { stop, point, .. } => {
            network.stops.get(*stop)?.transform_point(point)
        }
        NetworkTarget::Tie(m) => *network.ties.get(*m)?,
        NetworkTarget::Control(x) => *x,
    };
    PolarObservation::from_cartesian(&station.inverse().transform_point(&site))
}

/// A measurement planned in a session: from where, of what, with the target's own 1σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedObservation {
    /// The setup.
    pub setup: usize,
    /// What.
    pub target: NetworkTarget,
    /// 1σ per axis of the target's own error, metres.
    pub target_sigma: f64,
}

/// The adjustment a planned session would give before anything is measured: the planned
/// measurements read without noise at the approximate values, adjusted; its covariances are
/// the predicted ones (exact for a linear model, first order here).
pub fn predict(
    network: &Network,
    planned: &[PlannedObservation],
    config: &NetworkConfig,
) -> Result<super::NetworkAdjustment, super::NetworkError> {
    let mut predicted = network.clone();
    predicted.observations.clear();
    for (i, o) in planned.iter().enumerate() {
        let polar = predicted_polar(network, o.setup, &o.target)
            .ok_or(super::NetworkError::BadInput { observation: i })?;
        predicted.observations.push(NetworkObservation {
            setup: o.setup,
            target: o.target,
            polar,
            target_sigma: o.target_sigma,
        });
    }
    let config = NetworkConfig {
        reject_blunders: false,
        ..*config
    };
    adjust(&predicted, &config)
}

/// Predicted horizontal 1σ at `target_site` of setup `to` relative to setup `from`, from the
/// ties `chosen` alone (`INFINITY` when they do not determine it).
fn pair_sigma(
    p: &TiePlanning<'_>,
    from: usize,
    to: usize,
    chosen: &[usize],
    target_site: &Vector3<f64>,
) -> f64 {
    let setups = [p.setups[from], p.setups[to]];
    let network = Network {
        setups: setups
            .iter()
            .map(|pose| SetupApproximation {
                pose: *pose,
                levelled: true,
            })
            .collect(),
        stops: Vec::new(),
        ties: chosen.iter().map(|&c| p.candidates[c].position).collect(),
        configurations: 0,
        observations: Vec::new(),
    };
    let planned: Vec<PlannedObservation> = (0..2)
        .flat_map(|setup| {
            chosen
                .iter()
                .enumerate()
                .map(move |(m, &c)| PlannedObservation {
                    setup,
                    target: NetworkTarget::Tie(m),
                    target_sigma: p.candidates[c].kind.sigma(),
                })
        })
        .collect();
    let Ok(adjusted) = predict(&network, &planned, &NetworkConfig::new(p.noise, 1e-3)) else {
        return f64::INFINITY;
    };
    let local = setups[1].inverse().transform_point(target_site);
    let (_, c) = adjusted.setups[1].transform_point(&local);
    horizontal_sigma(&c)
}

/// How far a setup may stand from its rough place, per horizontal axis, metres: a candidate
/// is planned with as measurable only when it is from everywhere within it.
pub const PLACEMENT_MARGIN: f64 = 0.5;

/// The rough setup position and the corners of the square [`PLACEMENT_MARGIN`] around it.
fn around(from: &Vector3<f64>) -> [Vector3<f64>; 5] {
    let m = PLACEMENT_MARGIN;
    [(0.0, 0.0), (m, m), (m, -m), (-m, m), (-m, -m)]
        .map(|(dx, dy)| from + Vector3::new(dx, dy, 0.0))
}

/// Whether candidate `c` is measurable from setup `s` wherever it stands near its rough place
/// (`all`), or from somewhere there (`any`).
fn sightable(p: &TiePlanning<'_>, s: usize, c: &TieCandidate) -> (bool, bool) {
    let seen = around(p.setups[s].translation()).map(|at| c.measurable_from(&at, p.obstacles));
    (seen.iter().all(|x| *x), seen.iter().any(|x| *x))
}

/// Whether, seen from setup `s`, candidate `c` is clear of the robot's reach at the stops the
/// setup measures and of the other targets.
fn clear_from(p: &TiePlanning<'_>, s: usize, c: &TieCandidate) -> bool {
    let from = p.setups[s].translation();
    let to_tie = c.position - from;
    let clear_of_targets = p
        .keep_clear
        .iter()
        .all(|x| to_tie.angle(&(x - from)) > p.clearance);
    clear_of_targets
        && [s.checked_sub(1), Some(s)]
            .into_iter()
            .flatten()
            .filter_map(|k| p.stops.get(k))
            .all(|stop| {
                let centre = stop.transform_point(&Vector3::new(0.0, 0.0, p.workspace.h));
                let to_robot = centre - from;
                let d = to_robot.norm();
                let radius = if d > p.workspace.r {
                    libm::asin(p.workspace.r / d)
                } else {
                    core::f64::consts::PI
                };
                to_tie.angle(&to_robot) > radius + p.clearance
            })
}

/// Whether a tie at `c` would never be in the way: from every setup that might see it, it is
/// clear of the robot and of the other targets (a tie stays on the site for the whole
/// session, and an ATR search for the robot's prism finds whatever is nearest).
fn out_of_the_way(p: &TiePlanning<'_>, c: &TieCandidate) -> bool {
    (0..p.setups.len()).all(|s| !sightable(p, s, c).1 || clear_from(p, s, c))
}

/// Chooses `per_pair` ties for every pair of consecutive setups.
pub fn plan_ties(p: &TiePlanning<'_>) -> Result<TiePlan, TiePlanError> {
    if p.per_pair < 2 || p.setups.len() < 2 || p.setups.len() > p.stops.len() + 1 {
        return Err(TiePlanError::BadRequest);
    }
    let usable: Vec<bool> = p.candidates.iter().map(|c| out_of_the_way(p, c)).collect();
    let mut ties: Vec<usize> = Vec::new();
    let mut pairs = Vec::new();
    let mut sigmas = Vec::new();
    for j in 0..p.setups.len() - 1 {
        let visible: Vec<usize> = (0..p.candidates.len())
            .filter(|&c| usable[c])
            .filter(|&c| {
                sightable(p, j, &p.candidates[c]).0 && sightable(p, j + 1, &p.candidates[c]).0
            })
            .collect();
        if visible.len() < p.per_pair {
            return Err(TiePlanError::TooFewVisible {
                pair: j,
                visible: visible.len(),
            });
        }
        let target_site = p.stops[(j + 1).min(p.stops.len() - 1)].transform_point(&p.target);
        let sigma = |set: &[usize]| pair_sigma(p, j, j + 1, set, &target_site);
        // A tie already set for the previous pair costs the crew nothing: at equal error it wins.
        let cost = |set: &[usize]| {
            let new = set.iter().filter(|c| !ties.contains(c)).count() as f64;
            sigma(set) * (1.0 + 1e-3 * new)
        };
        let mut best: Option<(f64, Vec<usize>)> = None;
        for (a, &first) in visible.iter().enumerate() {
            for &second in &visible[a + 1..] {
                let set = alloc::vec![first, second];
                let c = cost(&set);
                if c.is_finite() && best.as_ref().is_none_or(|(b, _)| c < *b) {
                    best = Some((c, set));
                }
            }
        }
        let Some((_, mut chosen)) = best else {
            return Err(TiePlanError::TooFewVisible {
                pair: j,
                visible: visible.len(),
            });
        };
        while chosen.len() < p.per_pair {
            let next = visible
                .iter()
                .filter(|c| !chosen.contains(c))
                .map(|&c| {
                    let mut set = chosen.clone();
                    set.push(c);
                    (cost(&set), c)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match next {
                Some((_, c)) => chosen.push(c),
                None => break,
            }
        }
        sigmas.push(sigma(&chosen));
        let mut in_pair = Vec::new();
        for c in chosen {
            let index = match ties.iter().position(|&t| t == c) {
                Some(i) => i,
                None => {
                    ties.push(c);
                    ties.len() - 1
                }
            };
            in_pair.push(index);
        }
        pairs.push(in_pair);
    }
    Ok(TiePlan {
        ties,
        pairs,
        pair_sigma: sigmas,
    })
}
