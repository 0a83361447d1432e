//! The simulated site of the paper's experiment (Ercan et al. 2019, §5, Fig. 7): a robot that
//! steps along a wall, a total station re-placed near it for every setup, fixed control prisms
//! as ground truth, and the errors a real mobile robot adds to its arm's points.

use std::sync::{Arc, Mutex};

use tsloc_solver::nalgebra::{Rotation3, Unit, Vector3};
use tsloc_solver::plan::Aabb;
use tsloc_solver::{Base, Pose, Site};

use crate::SimRng;
use crate::station::{Placement, Scene};
use crate::ur::SimUrController;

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
    /// 1σ of the 360° prism centre per measurement, metres.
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
    /// The operator's placement guess: position 1σ (m) and orientation 1σ (rad).
    pub placement_guess_sigma: (f64, f64),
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
            placement_guess_sigma: (0.3, 2f64.to_radians()),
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
        Self {
            params,
            control_true,
            control_published,
            obstacles: vec![wall],
            robot_nominal,
            robot_true,
            compliance,
            stations,
            station_guesses,
            working_point: Vector3::new(1.5, 0.0, 1.0),
            wall,
        }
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

/// The scene the virtual station sees: the control prisms and the prism on the simulated UR's
/// end-effector, where the arm really put it, at the robot's current stop.
pub struct LiveScene {
    /// The site.
    pub site: Arc<ExperimentSite>,
    /// The robot's current stop.
    pub stop: Arc<Mutex<usize>>,
    /// The simulated controller (for the prism's true position in the base frame).
    pub ur: Arc<SimUrController>,
}

impl Scene for LiveScene {
    fn prisms(&self) -> Vec<Vector3<f64>> {
        let k = *self.stop.lock().unwrap_or_else(|p| p.into_inner());
        let tcp = self.ur.true_tcp_position();
        let mut all = self.site.control_true.clone();
        all.push(
            self.site
                .prism_in_site(k, &Vector3::new(tcp[0], tcp[1], tcp[2])),
        );
        all
    }

    fn obstacles(&self) -> Vec<Aabb> {
        self.site.obstacles.clone()
    }
}
