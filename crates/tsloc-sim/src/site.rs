//! The simulated site of the paper's experiment (Ercan et al. 2019, §5, Fig. 7): a robot that
//! steps along a wall, a total station re-placed near it for every setup, fixed control prisms
//! as ground truth, and the errors a real mobile robot adds to its arm's points.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use tsloc_solver::nalgebra::{Rotation3, Unit, Vector3};
use tsloc_solver::network::ties::{TieCandidate, TieKind, TiePlan, TiePlanning, plan_ties};
use tsloc_solver::plan::{Aabb, Workspace};
use tsloc_solver::{Base, InstrumentModel, NoiseModel, Pose, Site};

use crate::SimRng;
use crate::station::{Placement, Reflector, Scene};

/// Everything that shapes the experiment; the defaults are the calibrated ones the README
/// states.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteParams {
    /// Seed of every random draw (placements, drive, compliance, coordinates).
    pub seed: u64,
    /// Repositioning cycles.
    pub cycles: usize,
    /// Robot step along the wall per cycle, metres.
    pub step: f64,
    /// Distance of each station placement from the robot, metres.
    pub station_distance: f64,
    /// RMS per axis of the 360° prism's cyclic error over the directions it is seen from,
    /// metres (the virtual station's `prism_error`, static and tracking measurements alike).
    pub prism_sigma: f64,
    /// Repeatable kinematic distortion of the arm, 1σ per metre of reach.
    pub kinematic_sigma: f64,
    /// Non-repeatable arm error per move, 1σ per axis, metres.
    pub arm_sigma: f64,
    /// Base compliance: 1σ of the sag per metre of horizontal reach (rad/m), drawn per robot
    /// setup (the ground under the base differs at every stop).
    pub compliance_sigma: f64,
    /// Base tilt per robot setup, 1σ about x and y, radians.
    pub tilt_sigma: f64,
    /// Drive error: fraction of the step, and yaw 1σ in radians (initial guess only).
    pub drive_error: (f64, f64),
    /// 1σ of the published control-point coordinates per axis, metres.
    pub control_sigma: f64,
    /// 1σ per axis of a control prism as the instrument sees it per measurement (circular
    /// prisms of the GPR1 class, turned to the work area), metres.
    pub control_prism_sigma: f64,
    /// The operator's placement guess: position 1σ (m) and orientation 1σ (rad).
    pub placement_guess_sigma: (f64, f64),
    /// Tie points the crew sets per pair of consecutive setups, as the planner places them
    /// (0: none; otherwise 2 or 3).
    pub ties_per_pair: usize,
    /// How far from its planned place the crew sets a tie, 1σ per horizontal axis, metres.
    pub tie_placement_sigma: f64,
    /// Ties (indices into the plan's) that are not there: never set, or knocked over (a
    /// scripted fault).
    pub ties_missing: Vec<usize>,
}

impl Default for SiteParams {
    /// Calibrated so that the paper's method lands in the paper's range (README, `tsloc demo`).
    fn default() -> Self {
        Self {
            seed: 13,
            cycles: 5,
            step: 4.0,
            station_distance: 6.0,
            prism_sigma: 5.0e-3,
            kinematic_sigma: 4.0e-4,
            arm_sigma: 4.5e-3,
            compliance_sigma: 1.0e-3,
            tilt_sigma: 1.0e-3,
            drive_error: (0.02, 1f64.to_radians()),
            control_sigma: 1.0e-3,
            control_prism_sigma: 1.0e-3,
            placement_guess_sigma: (0.3, 2f64.to_radians()),
            ties_per_pair: 3,
            tie_placement_sigma: 0.05,
            ties_missing: Vec::new(),
        }
    }
}

/// The generated site: truths and what the crew knows.
#[derive(Debug, Clone)]
pub struct ExperimentSite {
    /// The parameters.
    pub params: SiteParams,
    /// Control prisms, true site coordinates.
    pub control_true: Vec<Vector3<f64>>,
    /// Control prisms as published (with their coordinate error).
    pub control_published: Vec<Vector3<f64>>,
    /// The structure, site frame.
    pub obstacles: Vec<Aabb>,
    /// Where the robot was sent at each stop (0..=cycles): the drive plan.
    pub robot_nominal: Vec<Pose<Base, Site>>,
    /// Where it really stands (drive error, base tilt).
    pub robot_true: Vec<Pose<Base, Site>>,
    /// Base compliance at each stop, rad per metre of horizontal reach.
    pub compliance: Vec<f64>,
    /// True station placement of each setup (0..=cycles).
    pub stations: Vec<Placement>,
    /// The crew's guess of each placement (for aiming only).
    pub station_guesses: Vec<Placement>,
    /// The working point in the robot base frame (the paper's target).
    pub working_point: Vector3<f64>,
    /// The wall.
    pub wall: Aabb,
    /// The tie points the crew set, as the planner chose them for the planned setups and
    /// stops (empty when the site has none, or no plan was possible).
    pub ties: Vec<SiteTie>,
    /// For each pair of consecutive setups (j, j + 1), the ties (indices into `ties`) both are
    /// to measure.
    pub tie_pairs: Vec<Vec<usize>>,
    /// Why the site has no ties although some were asked for.
    pub tie_plan_error: Option<String>,
}

/// A tie point on the site.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteTie {
    /// Where the planner put it (the rough position a site file gives), site frame.
    pub planned: Vector3<f64>,
    /// Where the crew set it, site frame.
    pub position: Vector3<f64>,
    /// What it is.
    pub kind: TieKind,
    /// The unit direction it faces, site frame.
    pub facing: Vector3<f64>,
    /// It is there (see [`SiteParams::ties_missing`]).
    pub present: bool,
}

/// The robot's reach on the simulated site: the paper's In-Situ Fabricator (h = 1 m,
/// r = 2.55 m).
pub const SITE_WORKSPACE: Workspace = Workspace {
    h: 1.0,
    r: 2.55,
    z_min: 0.05,
};

/// Where the crew can set ties on the experiment site: magnetic prisms and tape on the wall's
/// face (every 2 m, at 1.6 m and 2.6 m, alternating), mini prisms on tripods in two rows behind
/// the setups (every 3 m, 1.4 m high).
pub fn tie_candidates(wall: &Aabb) -> Vec<TieCandidate> {
    let mut out = Vec::new();
    let face = wall.min.y - 0.01;
    let mut x = wall.min.x + 5.0;
    let mut i = 0;
    while x <= wall.max.x - 5.0 {
        for z in [1.6, 2.6] {
            let kind = if i % 2 == 0 {
                TieKind::MagneticPrism
            } else {
                TieKind::Tape
            };
            out.push(TieCandidate {
                position: Vector3::new(x, face, z),
                kind,
                facing: -Vector3::y(),
            });
            i += 1;
        }
        x += 2.0;
    }
    for y in [-10.0, -13.0] {
        let mut x = wall.min.x + 5.0;
        while x <= wall.max.x - 5.0 {
            out.push(TieCandidate {
                position: Vector3::new(x, y, 1.4),
                kind: TieKind::MiniPrism,
                facing: Vector3::z(),
            });
            x += 3.0;
        }
    }
    out
}

/// The rough setup a crew writes into a site file: where the instrument is in the robot's
/// base frame and the Hz at which it sees the base's +x, from its guessed placement and the
/// robot's planned stop (never the truth).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoughSetup {
    /// The instrument's trunnion axis in the base frame, metres.
    pub position_in_base: [f64; 3],
    /// The Hz (degrees) of the base's +x direction.
    pub base_x_hz_deg: f64,
}

/// Height of the trunnion axis above the floor, metres.
pub const TRUNNION_HEIGHT: f64 = 1.5;

impl ExperimentSite {
    /// Draws the site from `params`.
    pub fn generate(params: SiteParams) -> Self {
        let mut rng = SimRng::new(params.seed);
        // A wall along site x at y = 3.2 m: the robot faces it (its x axis is site +y).
        let wall = Aabb::new(Vector3::new(-15.0, 3.2, 0.0), Vector3::new(35.0, 3.5, 4.0));
        let control_true = vec![
            Vector3::new(-8.0, 3.19, 2.2),
            Vector3::new(10.0, 3.19, 3.0),
            Vector3::new(28.0, 3.19, 1.8),
            Vector3::new(10.0, -18.0, 1.5),
        ];
        let control_published = control_true
            .iter()
            .map(|p| {
                p + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * params.control_sigma
            })
            .collect();
        let heading = std::f64::consts::FRAC_PI_2;
        let mut robot_nominal = Vec::new();
        let mut robot_true: Vec<Pose<Base, Site>> = Vec::new();
        let mut compliance = Vec::new();
        for k in 0..=params.cycles {
            let nominal = Pose::new(
                Rotation3::from_axis_angle(&Vector3::z_axis(), heading),
                Vector3::new(params.step * k as f64, 0.0, 0.0),
            );
            let (frac, yaw) = params.drive_error;
            let truth = match robot_true.last() {
                None => nominal,
                Some(prev) => {
                    // Drive from the previous true pose by the planned step, with its error.
                    let along = params.step * (1.0 + frac * rng.normal());
                    let sideways = params.step * frac * rng.normal();
                    let t = prev.translation() + Vector3::new(along, sideways, 0.0);
                    let level = Rotation3::from_axis_angle(
                        &Vector3::z_axis(),
                        heading + yaw * rng.normal(),
                    );
                    Pose::new(level, Vector3::new(t.x, t.y, 0.0))
                }
            };
            let tilt = Rotation3::from_euler_angles(
                params.tilt_sigma * rng.normal(),
                params.tilt_sigma * rng.normal(),
                0.0,
            );
            robot_true.push(Pose::new(truth.rotation() * tilt, *truth.translation()));
            robot_nominal.push(nominal);
            compliance.push(params.compliance_sigma * rng.normal());
        }
        let mut stations = Vec::new();
        let mut station_guesses = Vec::new();
        for robot in &robot_nominal {
            // Behind the robot (the wall is in front), 6 m away, any orientation.
            let bearing = (-150.0 + 120.0 * rng.uniform()).to_radians();
            let p = robot.translation()
                + Vector3::new(bearing.cos(), bearing.sin(), 0.0) * params.station_distance;
            let place = Placement {
                position: Vector3::new(p.x, p.y, TRUNNION_HEIGHT),
                yaw: std::f64::consts::TAU * rng.uniform(),
            };
            let (sp, so) = params.placement_guess_sigma;
            station_guesses.push(Placement {
                position: place.position + Vector3::new(rng.normal(), rng.normal(), 0.0) * sp,
                yaw: place.yaw + so * rng.normal(),
            });
            stations.push(place);
        }
        let working_point = Vector3::new(1.5, 0.0, 1.0);
        let mut site = Self {
            params,
            control_true,
            control_published,
            obstacles: vec![wall],
            robot_nominal,
            robot_true,
            compliance,
            stations,
            station_guesses,
            working_point,
            wall,
            ties: Vec::new(),
            tie_pairs: Vec::new(),
            tie_plan_error: None,
        };
        if site.params.ties_per_pair > 0 {
            // The crew plans from what it knows (its placement guesses, the planned stops)
            // and sets each tie near its planned place.
            match site.plan_ties(site.params.ties_per_pair) {
                Ok(plan) => {
                    let candidates = tie_candidates(&site.wall);
                    let sigma = site.params.tie_placement_sigma;
                    site.ties = plan
                        .ties
                        .iter()
                        .enumerate()
                        .map(|(i, &c)| {
                            let c = candidates[c];
                            let off = Vector3::new(rng.normal(), rng.normal(), 0.0) * sigma;
                            // On the wall the offset stays in its face.
                            let off = if c.kind == TieKind::MiniPrism {
                                off
                            } else {
                                Vector3::new(off.x, 0.0, off.y)
                            };
                            SiteTie {
                                planned: c.position,
                                position: c.position + off,
                                kind: c.kind,
                                facing: c.facing,
                                present: !site.params.ties_missing.contains(&i),
                            }
                        })
                        .collect();
                    site.tie_pairs = plan.pairs;
                }
                Err(e) => site.tie_plan_error = Some(e.to_string()),
            }
        }
        site
    }

    /// The tie plan for `per_pair` ties per pair of consecutive setups, from the crew's
    /// placement guesses and the planned stops, keeping clear of the robot's reach and of the
    /// control prisms by the ATR's 10° initial search window (POS 150 noise).
    pub fn plan_ties(&self, per_pair: usize) -> Result<TiePlan, String> {
        let candidates = tie_candidates(&self.wall);
        let setups: Vec<_> = self
            .station_guesses
            .iter()
            .map(Placement::station_to_site)
            .collect();
        plan_ties(&TiePlanning {
            setups: &setups,
            stops: &self.robot_nominal,
            workspace: SITE_WORKSPACE,
            target: self.working_point,
            candidates: &candidates,
            obstacles: &self.obstacles,
            keep_clear: &self.control_published,
            per_pair,
            clearance: 10f64.to_radians(),
            noise: NoiseModel::new(InstrumentModel::POS150, 0.0),
        })
        .map_err(|e| e.to_string())
    }

    /// The rough setup of instrument setup `setup` with the robot at stop `stop`, as a crew
    /// writes it into a site file: from the guessed placement and the planned stop (never the
    /// truth). `None` for a setup or stop the site does not have.
    pub fn rough_setup(&self, setup: usize, stop: usize) -> Option<RoughSetup> {
        let guess = self.station_guesses.get(setup)?.station_to_site();
        let robot = self.robot_nominal.get(stop)?;
        let in_base = robot.inverse().transform_point(guess.translation());
        // The base x axis in the station frame; Hz is clockwise from the station's +y.
        let x = guess.inverse().rotation() * robot.rotation() * Vector3::x();
        Some(RoughSetup {
            position_in_base: [in_base.x, in_base.y, in_base.z],
            base_x_hz_deg: x.x.atan2(x.y).to_degrees().rem_euclid(360.0),
        })
    }

    /// Where a prism at `p` in the base frame really is when the robot stands at stop `k`: the
    /// base compliance sags it about the base by compliance × horizontal reach, then the true
    /// base pose maps it to the site.
    pub fn prism_in_site(&self, k: usize, p: &Vector3<f64>) -> Vector3<f64> {
        let reach = p.xy().norm();
        let sag = self.compliance.get(k).copied().unwrap_or(0.0) * reach;
        let bent = if reach > 1e-9 {
            let axis = Unit::new_normalize(Vector3::z().cross(&Vector3::new(p.x, p.y, 0.0)));
            Rotation3::from_axis_angle(&axis, sag) * p
        } else {
            *p
        };
        self.robot_true
            .get(k)
            .map_or(bent, |pose| pose.transform_point(&bent))
    }
}

/// The scene the virtual station sees: the prism on the simulated UR's end-effector, where the
/// arm really put it, at the robot's current stop (with the station's 360° prism error); the
/// control prisms and the tie points, each with its own error and limits.
pub struct LiveScene {
    /// The site.
    pub site: Arc<ExperimentSite>,
    /// The robot's current stop.
    pub stop: Arc<Mutex<usize>>,
    /// The simulated controller (for the prism's true position in the base frame).
    pub arm: Arc<dyn PrismCarrier>,
    /// How far the base has moved from its true place at the stop (a slip, a sinking wheel),
    /// site frame, metres.
    pub base_shift: Arc<Mutex<Vector3<f64>>>,
}

/// A simulated controller whose TCP carries the prism: where the prism truly is, base frame.
pub trait PrismCarrier: Send + Sync {
    /// The prism's true position at the real instant `at`, metres (reported TCP plus the
    /// hidden errors).
    fn true_tcp_position_at(&self, at: Instant) -> [f64; 3];
}

impl PrismCarrier for crate::ur::SimUrController {
    fn true_tcp_position_at(&self, at: Instant) -> [f64; 3] {
        crate::ur::SimUrController::true_tcp_position_at(self, at)
    }
}

impl PrismCarrier for crate::abb::SimAbbController {
    fn true_tcp_position_at(&self, at: Instant) -> [f64; 3] {
        crate::abb::SimAbbController::true_tcp_position_at(self, at)
    }
}

impl Scene for LiveScene {
    fn prisms(&self) -> Vec<Vector3<f64>> {
        self.prisms_at(Instant::now())
    }

    fn prisms_at(&self, at: Instant) -> Vec<Vector3<f64>> {
        let k = *self.stop.lock().unwrap_or_else(|p| p.into_inner());
        let tcp = self.arm.true_tcp_position_at(at);
        let shift = *self.base_shift.lock().unwrap_or_else(|p| p.into_inner());
        vec![
            self.site
                .prism_in_site(k, &Vector3::new(tcp[0], tcp[1], tcp[2]))
                + shift,
        ]
    }

    fn obstacles(&self) -> Vec<Aabb> {
        self.site.obstacles.clone()
    }

    fn reflectors(&self) -> Vec<Reflector> {
        let control = self.site.control_true.iter().map(|&position| Reflector {
            position,
            sigma: self.site.params.control_prism_sigma,
            max_range: 1000.0,
            facing: None,
        });
        let ties = self
            .site
            .ties
            .iter()
            .filter(|t| t.present)
            .map(|t| Reflector {
                position: t.position,
                sigma: t.kind.sigma(),
                max_range: t.kind.max_range(),
                facing: t.kind.max_incidence().map(|limit| (t.facing, limit)),
            });
        control.chain(ties).collect()
    }
}
