#![doc = include_str!("../README.md")]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

use std::time::{Duration, Instant};

use serde::Serialize;
use tsloc::choice::{Instrument, Protocol, Vendor};
use tsloc::robot::{Robot, RobotConfig, abb_config, ur_config};
use tsloc_robot::controller::{Motion, RobotController, Settle};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::stop::StopRequest;
use tsloc_sim::live::{LiveSite, LiveSiteConfig, SimRobot, SiteController};
use tsloc_sim::site::{ExperimentSite, SiteParams};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{self, Aabb, PlanMethod, SweepDesign, Workspace};
use tsloc_solver::{
    Base, Method, NoiseModel, Pose, PoseWithCovariance, Site, SolverConfig, Station,
    horizontal_sigma,
};
use tsloc_station::TotalStation;
use tsloc_station::host::{HostPort, SerialSettings};

use tsloc::network::{
    NetworkSession, SessionEstimate, TieAim, TieSpec, measure_ties, robot_points_config,
};
use tsloc::procedures::{
    DeviceClocks, LocalizeSettings, MeasureSettings, Measured, ProcedureError, Record, Sink,
    StoppableSink, SweepSettings, chain_step, free_station, localize, localize_tracking,
    robot_in_site,
};
use tsloc::site::{RobotSection, SessionConfig, StationSection, TaskSection, WorkspaceSection};
use tsloc::station::{StationDriver, StationSettings};
use tsloc_solver::kinematic::KinematicConfig;
use tsloc_solver::network::NetworkConfig;

/// What the demo runs.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSettings {
    /// The site and its errors.
    pub site: SiteParams,
    /// Instrument preset.
    pub instrument: Instrument,
    /// Device seconds per real second of the simulated site (the arm's motion and the
    /// instrument's work alike).
    pub speed: f64,
    /// Report every move and measurement through `progress`.
    pub verbose: bool,
    /// Raised (by a signal), the demo stops the arm and ends before its next device command.
    pub stop: Option<StopRequest>,
    /// The simulated controller carrying the prism.
    pub robot: SimRobot,
    /// The virtual station's latency, clock drift and tracking rate.
    pub station_timing: tsloc_sim::live::StationTiming,
}

impl Default for DemoSettings {
    fn default() -> Self {
        Self {
            site: SiteParams::default(),
            instrument: Instrument::Pos150,
            speed: 200.0,
            verbose: false,
            stop: None,
            robot: SimRobot::Ur,
            station_timing: tsloc_sim::live::StationTiming::default(),
        }
    }
}

/// One method's series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodSeries {
    /// Short name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// XY deviation of the working point, Procedure A against Procedure B, per cycle, mm.
    pub cycles_mm: Vec<f64>,
    /// XY error of the working point against the simulation's truth, per cycle, mm.
    pub truth_mm: Vec<f64>,
    /// Points measured per registration, per cycle (before and after the move; for the
    /// network, the ties measured from the setup are counted with the points before).
    pub points: Vec<[usize; 2]>,
    /// The method's own horizontal 1σ at the working point, per cycle, mm (from the
    /// covariance it reports).
    pub sigma_mm: Vec<f64>,
    /// Device seconds one localisation took, per cycle (the mean of the cycle's two, before
    /// and after the move): the devices' work at their own speed (moves, settles, searches,
    /// measurements), from the simulated site's clock.
    pub device_s: Vec<f64>,
    /// For continuous tracking: the time offset it paired the two clocks with, minus the
    /// simulator's truth, per cycle (the localisation after the move), ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_offset_error_ms: Option<Vec<f64>>,
    /// For continuous tracking: the times the lock was lost, per cycle (both localisations,
    /// before and after the move).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lock_losses: Option<Vec<usize>>,
}

/// The demo's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoReport {
    /// The methods.
    pub methods: Vec<MethodSeries>,
    /// Procedure B's XY error at the working point against the truth, per cycle, mm.
    pub procedure_b_truth_mm: Vec<f64>,
    /// The site parameters used.
    pub site: serde_json::Value,
    /// Wall-clock duration, seconds.
    pub elapsed_s: f64,
    /// Moves made, station measurements made.
    pub moves: usize,
    /// Station measurements (robot, control and tie points).
    pub measurements: usize,
    /// Robot Web Services requests the simulated ABB controller answered (none for UR).
    pub rws_requests: Option<u64>,
    /// The tie points and what the plan predicted before anything was measured.
    pub ties: TieReport,
    /// What did not go as planned (a tie not measured, a network adjustment that fell back on
    /// the chain), in order.
    pub warnings: Vec<String>,
}

/// The session's tie points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TieReport {
    /// Ties planned per pair of consecutive setups.
    pub per_pair: usize,
    /// Each tie: its kind and its planned (rough) position, site frame, m.
    pub ties: Vec<(String, [f64; 3])>,
    /// For each pair of setups, the ties both measure.
    pub pairs: Vec<Vec<usize>>,
    /// The network's predicted horizontal 1σ at the working point of every stop from the
    /// planned session (rough setups, planned stops and points, planned ties), mm.
    pub predicted_mm: Vec<f64>,
    /// Tie sightings made, and tie sightings planned but not made.
    pub sightings: [usize; 2],
}

/// Why the demo stopped.
#[derive(Debug)]
pub enum DemoError {
    /// A simulated device could not start.
    Start(String),
    /// A procedure failed.
    Procedure(ProcedureError),
}

impl std::fmt::Display for DemoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DemoError::Start(e) => write!(f, "cannot start the simulated site: {e}"),
            DemoError::Procedure(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for DemoError {}

impl From<ProcedureError> for DemoError {
    fn from(e: ProcedureError) -> Self {
        DemoError::Procedure(e)
    }
}

/// One method's registration at a stop, and the points it used.
struct Registered {
    pose: PoseWithCovariance<Base, Station>,
    measured: Vec<Measured>,
    /// Where its points were commanded, or its sweep's waypoints (to measure them again from
    /// the next setup).
    commanded: Vec<Vector3<f64>>,
    /// Device seconds it took.
    device_s: f64,
    /// A sweep's time offset error against the simulator's truth, ms.
    time_offset_error_ms: Option<f64>,
    /// A sweep's lost locks.
    lock_losses: Option<usize>,
}

impl Registered {
    /// A static registration's points.
    fn of_points(
        pose: PoseWithCovariance<Base, Station>,
        measured: Vec<Measured>,
        device_s: f64,
    ) -> Self {
        let commanded = measured
            .iter()
            .map(|m| Vector3::from(m.commanded))
            .collect();
        Self {
            pose,
            measured,
            commanded,
            device_s,
            time_offset_error_ms: None,
            lock_losses: None,
        }
    }
}

/// Prism positions a tracking sweep passes through (the first measured statically).
const SWEEP_WAYPOINTS: usize = 4;

/// The nearest a demo sweep comes to where the last method put the instrument, m: LOCK's
/// minimum range to a 360° prism and 0.5 m besides, as the site file's default.
const SWEEP_MIN_RANGE: f64 = tsloc_sim::station::instrument::LOCK_MIN_RANGE + 0.5;

/// The robot's reach for the demo: the paper's In-Situ Fabricator (h = 1 m, r = 2.55 m).
pub const WORKSPACE: Workspace = Workspace {
    h: 1.0,
    r: 2.55,
    z_min: 0.05,
};

/// How the demo moves to and measures a static point: 1.5 m/s, 3 m/s², the default settle,
/// ATR windows of 10° from the first guess and 0.5° once three points are in, the instrument
/// locked on the prism between points.
pub fn measure_settings() -> MeasureSettings {
    MeasureSettings {
        tool_orientation: [0.0, 0.0, 1.0, 0.0],
        motion: Motion {
            speed: 1.5,
            acceleration: 3.0,
            settle: Settle::default(),
        },
        initial_window: 10f64.to_radians(),
        refined_window: 0.5f64.to_radians(),
        distance_gate: 0.05,
        initial_distance_gate: 1.5,
        overlap: tsloc::procedures::Overlap::Track,
    }
}

/// How the demo sweeps through `waypoints` on the site of `settings`: 1 m/s and 2 m/s², slower
/// than between static points (the lock follows it at short range, the timing term stays
/// small), at the virtual station's tracking rate, with the instrument's tracking noise and the
/// stated point error.
pub fn sweep_settings(waypoints: Vec<Vector3<f64>>, settings: &DemoSettings) -> SweepSettings {
    SweepSettings {
        // At the demo's 200× a fit between lines would cost the devices seconds of waiting.
        refine: false,
        waypoints,
        motion: Motion {
            speed: 1.0,
            acceleration: 2.0,
            settle: tsloc::procedures::SWEEP_SETTLE,
        },
        rate_hz: settings.station_timing.rate_hz,
        kinematic: KinematicConfig {
            noise: NoiseModel::new(settings.instrument.tracking_model(), SAMPLE_SIGMA),
            shared_sigma: shared_line_sigma(&settings.site),
            prism_cyclic_sigma: settings.site.prism_sigma,
            compliance_sigma: settings.site.compliance_sigma,
            timing_sigma: 1e-3,
            ..KinematicConfig::default()
        },
        readings_at_rest: 5,
    }
}

/// What the demo's sweep planner plans for: four waypoints, the sweep's motion, rate and fit
/// ([`sweep_settings`]), every line 5.5 m or more from the instrument (LOCK's minimum range and
/// 0.5 m) and the site file's default clearance of the base's column.
pub fn sweep_design(settings: &DemoSettings) -> SweepDesign {
    let sweep = sweep_settings(Vec::new(), settings);
    SweepDesign {
        waypoints: SWEEP_WAYPOINTS,
        speed: sweep.motion.speed,
        acceleration: sweep.motion.acceleration,
        rate_hz: sweep.rate_hz,
        min_range: SWEEP_MIN_RANGE,
        column_radius: tsloc::site::LocalizeSection::default().column_radius_m,
        time_budget_s: None,
        kinematic: sweep.kinematic,
    }
}

/// The host clock of a site running `speed` times the devices' own pace: real time since now,
/// times `speed`, so that the devices' time and the host's agree (a sweep's instants are
/// taken on it).
pub fn site_clock(speed: f64) -> impl Fn() -> tsloc_time::Instant {
    let epoch = Instant::now();
    move || tsloc_time::Instant::from_micros((epoch.elapsed().as_secs_f64() * speed * 1e6) as u64)
}

fn site_json(site: &ExperimentSite, instrument: Instrument) -> serde_json::Value {
    let p = &site.params;
    let q = site.working_point;
    serde_json::json!({
        "seed": p.seed,
        "instrument": instrument.name(),
        "cycles": p.cycles,
        "step_m": p.step,
        "station_distance_m": p.station_distance,
        "prism_sigma_mm": p.prism_sigma * 1e3,
        "arm_sigma_mm": p.arm_sigma * 1e3,
        "kinematic_sigma_mm_per_m": p.kinematic_sigma * 1e3,
        "compliance_sigma_mrad_per_m": p.compliance_sigma * 1e3,
        "tilt_sigma_mrad": p.tilt_sigma * 1e3,
        "drive_error": {"fraction": p.drive_error.0, "yaw_deg": p.drive_error.1.to_degrees()},
        "control_sigma_mm": p.control_sigma * 1e3,
        "control_prism_sigma_mm": p.control_prism_sigma * 1e3,
        "workspace": {"h": WORKSPACE.h, "r": WORKSPACE.r, "z_min": WORKSPACE.z_min},
        "working_point_base_m": [q.x, q.y, q.z],
    })
}

/// The task's targets at every stop: the working point `q`, and along the wall (base y) where
/// the chain carries the frame next — the next stops, 4 and 8 m away.
fn task_targets(q: &Vector3<f64>) -> Vec<Vector3<f64>> {
    let mut t = vec![*q];
    for y in [-8.0, -4.0, 4.0, 8.0] {
        t.push(Vector3::new(q.x, y, q.z));
    }
    t
}

/// The wall as a box in a base frame (poses are levelled, so it stays axis-aligned).
fn box_in_base(b: &Aabb, base: &Pose<Base, Site>) -> Aabb {
    let inv = base.inverse();
    let corners: Vec<Vector3<f64>> = (0..8)
        .map(|i| {
            let pick = |bit: usize, lo: f64, hi: f64| if i & bit == 0 { lo } else { hi };
            inv.transform_point(&Vector3::new(
                pick(1, b.min.x, b.max.x),
                pick(2, b.min.y, b.max.y),
                pick(4, b.min.z, b.max.z),
            ))
        })
        .collect();
    let min = corners
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |a, c| a.inf(c));
    let max = corners
        .iter()
        .fold(Vector3::repeat(f64::NEG_INFINITY), |a, c| a.sup(c));
    Aabb::new(min, max)
}

/// The working point's XY in the site for a base pose.
fn working_xy(pose: &Pose<Base, Site>, q: &Vector3<f64>) -> Vector3<f64> {
    let p = pose.transform_point(q);
    Vector3::new(p.x, p.y, 0.0)
}

/// The simulated site's devices, connected through the real paths: the GeoCOM driver on the
/// pty of the virtual station, the UR client on the simulated controller's TCP ports.
pub struct Devices {
    /// The station driver.
    pub station: StationDriver<HostPort>,
    /// The robot client.
    pub robot: Robot,
    /// The coupled site they talk to (re-place the station, drive the robot, read the truth).
    pub site: LiveSite,
}

/// The simulated site's configuration for `params` and the demo's settings, on free loopback
/// ports.
pub fn live_config(params: &SiteParams, s: &DemoSettings) -> LiveSiteConfig {
    LiveSiteConfig {
        site: params.clone(),
        speed: s.speed,
        rtde_port: 0,
        primary_port: 0,
        robot: s.robot,
        station_timing: s.station_timing,
        ..LiveSiteConfig::new((s.instrument.virtual_name().into(), s.instrument.model()))
    }
}

/// Starts the coupled simulated site for `params` and connects to both of its devices.
pub fn start(params: &SiteParams, s: &DemoSettings) -> Result<Devices, DemoError> {
    let mut live = live_config(params, s);
    // An ABB arm settles from EGM (its time stamps run with the simulated clock); the port
    // is a free one found now.
    let egm_port = match s.robot {
        SimRobot::Ur => None,
        SimRobot::Abb(_) => Some(
            std::net::UdpSocket::bind("127.0.0.1:0")
                .and_then(|u| u.local_addr())
                .map_err(|e| DemoError::Start(format!("EGM port: {e}")))?
                .port(),
        ),
    };
    live.egm_to = egm_port.map(|p| std::net::SocketAddr::from(([127, 0, 0, 1], p)));
    let site = LiveSite::start(&live).map_err(|e| DemoError::Start(e.to_string()))?;
    let mut station = StationDriver::open(
        site.station_path(),
        &SerialSettings::default(),
        Duration::from_secs(5),
        &StationSettings::new(Protocol::Geocom),
    )
    .map_err(|e| DemoError::Start(format!("{}: {e}", site.station_path())))?;
    station
        .identify()
        .map_err(|e| DemoError::Start(format!("station: {e}")))?;
    let envelope = SafetyEnvelope {
        reach_centre: [0.0, 0.0, WORKSPACE.h],
        reach_radius: WORKSPACE.r + 0.01,
        min_z: WORKSPACE.z_min - 0.01,
        max_speed: 1.5,
        max_acceleration: 3.0,
    };
    let config = match site.controller() {
        SiteController::Ur(_) => {
            let mut config =
                ur_config("127.0.0.1", site.rtde_port(), site.primary_port(), envelope);
            config.frequency = 500.0;
            RobotConfig::Ur(config)
        }
        SiteController::Abb(c) => {
            let mut config = abb_config(
                &c.url("127.0.0.1"),
                tsloc_robot::abb::client::DEFAULT_USER,
                tsloc_robot::abb::client::DEFAULT_PASSWORD,
                c.fingerprint(),
                egm_port,
                envelope,
            )
            .map_err(|e| DemoError::Start(format!("robot: {e}")))?;
            config.egm_bind = Some(std::net::Ipv4Addr::LOCALHOST.into());
            RobotConfig::Abb(config)
        }
    };
    let robot = config
        .with_stop(s.stop.clone())
        .connect()
        .map_err(|e| DemoError::Start(format!("robot: {e}")))?;
    Ok(Devices {
        station,
        robot,
        site,
    })
}

/// A tracking sample's own error besides the instrument's: what is left of the arm's error
/// from one sample to the next along a line (its stream's noise, the interpolation), metres.
const SAMPLE_SIGMA: f64 = 0.0005;

/// The error the samples of one line of a sweep share: the arm's error of the move and its
/// distortion at the demo's reach (the prism's error, a function of the direction, and the
/// base's compliance, of the reach, are modelled on their own).
fn shared_line_sigma(p: &SiteParams) -> f64 {
    let reach = 2.0;
    (p.arm_sigma.powi(2) + (p.kinematic_sigma * reach).powi(2)).sqrt()
}

/// The stated accuracy of a prism point an integrator would configure: prism, arm, and the
/// kinematic and compliance terms at a typical 2 m reach, root-sum-square.
fn stated_point_sigma(p: &SiteParams) -> f64 {
    let reach = 2.0;
    (p.prism_sigma.powi(2)
        + p.arm_sigma.powi(2)
        + (p.kinematic_sigma * reach).powi(2)
        + (p.compliance_sigma * reach * reach).powi(2))
    .sqrt()
}

/// What the demo tells as it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemoStep<'a> {
    /// A step begins.
    Doing(&'a str),
    /// A repositioning cycle ended, with its deviations.
    CycleDone(&'a str),
    /// Something did not go as planned (a tie not measured); the demo goes on.
    Warning(&'a str),
}

/// Runs the experiment; `progress` hears of every step and every cycle done.
pub fn run_demo(
    settings: &DemoSettings,
    progress: &mut dyn FnMut(DemoStep<'_>),
) -> Result<DemoReport, DemoError> {
    let started = Instant::now();
    let mut dev = start(&settings.site, settings)?;
    let site = dev.site.site.clone();
    let p = &site.params;
    let instrument = settings.instrument.model();
    let noise = NoiseModel::new(instrument, stated_point_sigma(p));
    let robot_config = SolverConfig::new(noise);
    // A control point's error: its published coordinates and its prism as the instrument
    // sees it.
    let control_config = SolverConfig::new(NoiseModel::new(
        instrument,
        p.control_sigma.hypot(p.control_prism_sigma),
    ));
    let measure = measure_settings();
    let q = site.working_point;
    let device_clock = site_clock(settings.speed);
    // The devices' clocks, mapped over the whole session; the sweep runs with the UR arm only:
    // the simulated ABB controller sends its EGM every 4 ms of real time whatever the site's
    // speed, one sample per 0.8 s of the devices' time at the demo's 200×.
    let mut clocks = DeviceClocks::new();
    let tracking = settings.robot == SimRobot::Ur;
    let mut swept_again = 0usize;
    let methods = [
        (
            "paper",
            "Ercan et al.: Eq. 9–11 design (N = 4) with the sphere search, Eq. 7–8 as coded (least squares)",
            PlanMethod::Paper,
            Method::PaperLeastSquares,
            4,
            false,
        ),
        (
            "tsloc",
            "tsloc: target-optimal line-of-sight-aware design (N = 8, up to 12) measured again from the next setup, maximum likelihood with blunder tests and the quality gate",
            PlanMethod::TargetOptimal,
            Method::Ml,
            8,
            true,
        ),
    ];
    let mut moves = 0usize;
    let mut measurements = 0usize;
    let verbose = settings.verbose;
    let keep = |r: Record| {
        match &r {
            Record::Moved { .. } => moves += 1,
            Record::Observed(_) | Record::Control { .. } | Record::Tie { .. } => measurements += 1,
            _ => {}
        }
        if verbose {
            eprintln!(
                "{:8.3} s  {}",
                started.elapsed().as_secs_f64(),
                serde_json::to_string(&r).unwrap_or_default()
            );
        }
    };
    let mut sink = StoppableSink {
        keep,
        stop: settings.stop.clone(),
    };

    // One registration per method at the robot's current stop from the current setup.
    let mut register_all = |dev: &mut Devices,
                            stop: usize,
                            setup: usize,
                            reuse: &[Vec<Vector3<f64>>],
                            sink: &mut dyn Sink|
     -> Result<Vec<Registered>, DemoError> {
        dev.site.drive_robot(stop).map_err(DemoError::Start)?;
        let guess_station = site.station_guesses[setup].station_to_site();
        let mut guess: Pose<Base, Station> =
            guess_station.inverse().compose(&site.robot_nominal[stop]);
        let obstacles: Vec<Aabb> = site
            .obstacles
            .iter()
            .map(|b| box_in_base(b, &site.robot_nominal[stop]))
            .collect();
        let mut out = Vec::new();
        for (i, (_, _, plan_method, method, n, gate)) in methods.into_iter().enumerate() {
            let settings = LocalizeSettings {
                workspace: WORKSPACE,
                targets: task_targets(&q),
                obstacles: obstacles.clone(),
                end_effector: None,
                plan_method,
                method,
                points: n,
                max_points: 12,
                tolerance: 9.5e-3,
                gate,
                // tsloc measures a stop's points again from the next setup (the arm's errors
                // there cancel in the chain); the paper plans its fixed design each time.
                reuse_points: if gate {
                    reuse.get(i).cloned().unwrap_or_default()
                } else {
                    Vec::new()
                },
            };
            let started = dev.site.device_seconds();
            let l = localize(
                &mut dev.station,
                &mut dev.robot,
                &guess,
                &settings,
                &robot_config,
                &measure,
                &[],
                sink,
            )?;
            // The next method aims from this one's pose (aiming only: its points and its
            // estimate are its own).
            guess = l.registration.pose.pose;
            out.push(Registered::of_points(
                l.registration.pose,
                l.measured,
                dev.site.device_seconds() - started,
            ));
        }
        if !tracking {
            return Ok(out);
        }
        // Continuous tracking: a sweep planned for its path, toured around the base, locked
        // onto the first waypoint, every line beyond LOCK's range from where the last method
        // put the instrument — or the one swept at this stop from the setup before, in the
        // same order, where its path is still clear from this setup (the arm's errors at its
        // waypoints then cancel in the chain, as tsloc's points' do).
        // Unreadable, the tour starts at either end (the sweep's first move then tells what is
        // wrong with the arm).
        let at = dev
            .robot
            .tcp_pose()
            .ok()
            .map(|p| Vector3::from(p.pose.translation));
        let targets = task_targets(&q);
        let plan_site = plan::Site {
            workspace: WORKSPACE,
            station: guess.inverse().transform_point(&Vector3::zeros()),
            noise,
            targets: &targets,
            obstacles: &obstacles,
            end_effector: None,
        };
        let design = sweep_design(settings);
        let waypoints: Vec<Vector3<f64>> = match reuse.get(2) {
            Some(w)
                if !w.is_empty() && plan::evaluate_sweep(&plan_site, &design, w, at).is_ok() =>
            {
                w.clone()
            }
            _ => plan::plan_sweep(&plan_site, &design, at)
                .map_err(ProcedureError::Plan)?
                .waypoints
                .to_vec(),
        };
        let sweep = sweep_settings(waypoints.clone(), settings);
        let started = dev.site.device_seconds();
        let mut sweep_once = |dev: &mut Devices, sink: &mut dyn Sink| {
            localize_tracking(
                &mut dev.station,
                &mut dev.robot,
                &guess,
                &sweep,
                &measure,
                (&device_clock, &mut clocks),
                sink,
            )
        };
        // A sweep whose data gave no pose (the devices worked) is swept once more, as a crew
        // would, and said; a second failure ends the demo.
        let tracked = match sweep_once(dev, sink) {
            Err(ProcedureError::Sweep(e)) => {
                sink.record(Record::Missed {
                    commanded: [waypoints[0].x, waypoints[0].y, waypoints[0].z],
                    reason: format!("sweep at stop {stop} swept again: {e}"),
                })?;
                swept_again += 1;
                sweep_once(dev, sink)?
            }
            other => other?,
        };
        let time_offset_error_ms = dev
            .site
            .controller_time_of_station_clock(tracked.pairing.0)
            .map(|truth| (tracked.pairing.1 - truth) * 1e3);
        out.push(Registered {
            pose: tracked.fit.pose,
            measured: vec![tracked.start],
            commanded: waypoints,
            device_s: dev.site.device_seconds() - started,
            time_offset_error_ms,
            lock_losses: Some(tracked.lock_losses),
        });
        Ok(out)
    };

    let b_truth = |pose: &Pose<Base, Site>, stop: usize| {
        (working_xy(pose, &q) - working_xy(&site.robot_true[stop], &q)).norm() * 1e3
    };
    let sigma_mm =
        |pose: &PoseWithCovariance<Base, Site>| horizontal_sigma(&pose.transform_point(&q).1) * 1e3;
    let mut warnings: Vec<String> = Vec::new();

    progress(DemoStep::Doing(&format!(
        "setup 0: free station on {} control points, robot at stop 0",
        site.control_published.len()
    )));
    let free0 = free_station(
        &mut dev.station,
        &site.control_published,
        &site.station_guesses[0].station_to_site().inverse(),
        &control_config,
        &measure,
        &mut sink,
    )?;
    let first = register_all(&mut dev, 0, 0, &[], &mut sink)?;
    let mut last_points: Vec<Vec<Vector3<f64>>> =
        first.iter().map(|r| r.commanded.clone()).collect();
    // Both chains and the network start from Procedure B's pose at stop 0: the network's datum
    // is setup 0 as the free station placed it.
    let start_pose = robot_in_site(&free0, &first[1].pose);
    let mut chains = [start_pose, start_pose, start_pose];
    let mut network = network_session(&site, &free0.inverse(), p, stated_point_sigma(p), noise);
    network.add_stop(&start_pose.pose);
    network.add_robot_points(0, 0, &first[1].measured);
    let tie_aim = TieAim {
        window: 2f64.to_radians(),
        distance_gate: 0.3,
    };
    let mut sightings = [0usize; 2];
    // Measures the ties of a setup; a tie not measured is a warning, the session goes on.
    let mut tie_step = |dev: &mut Devices,
                        network: &mut NetworkSession,
                        setup: usize,
                        sink: &mut dyn Sink,
                        progress: &mut dyn FnMut(DemoStep<'_>),
                        warnings: &mut Vec<String>|
     -> Result<usize, DemoError> {
        let ties = ties_of_setup(&site, setup);
        let missed = measure_ties(&mut dev.station, network, setup, &ties, &tie_aim, sink)?;
        sightings[0] += ties.len() - missed.len();
        sightings[1] += missed.len();
        for m in &missed {
            let text = format!(
                "setup {setup}: tie {} not measured ({}); this link leans on the robot's points alone for it",
                m.tie, m.reason
            );
            progress(DemoStep::Warning(&text));
            warnings.push(text);
        }
        Ok(ties.len() - missed.len())
    };
    tie_step(
        &mut dev,
        &mut network,
        0,
        &mut sink,
        progress,
        &mut warnings,
    )?;
    let mut series: Vec<MethodSeries> = methods
        .iter()
        .map(|(name, description, ..)| (name.to_string(), description.to_string()))
        .chain(std::iter::once((
            "tsloc-network".to_string(),
            format!(
                "tsloc's robot points and {} tie points per pair of setups in one network adjustment of the session (every setup, stop, tie and arm configuration), datum setup 0",
                p.ties_per_pair
            ),
        )))
        .chain(tracking.then(|| (
            "tsloc-tracking".to_string(),
            format!(
                "continuous tracking: a sweep planned for its path through {} waypoints, the first measured and locked onto, the others swept to with the station's stream (LOCK, rapid tracking) and the controller's pose stream, both clocks mapped onto the host's, kinematic registration with the time offset",
                SWEEP_WAYPOINTS
            ),
        )))
        .map(|(name, description)| MethodSeries {
            time_offset_error_ms: (name == "tsloc-tracking").then(Vec::new),
            lock_losses: (name == "tsloc-tracking").then(Vec::new),
            name,
            description,
            cycles_mm: Vec::new(),
            truth_mm: Vec::new(),
            points: Vec::new(),
            sigma_mm: Vec::new(),
            device_s: Vec::new(),
        })
        .collect();
    let mut b_series = Vec::new();
    for k in 1..=p.cycles {
        dev.site.place_station(k).map_err(DemoError::Start)?;
        progress(DemoStep::Doing(&format!(
            "cycle {k}/{}: station re-placed; robot points at stop {}",
            p.cycles,
            k - 1
        )));
        let before = register_all(&mut dev, k - 1, k, &last_points, &mut sink)?;
        // The new setup from the network's estimate of the stop it sees first.
        let previous_stop = network.stop_pose(k - 1).unwrap_or(chains[1].pose);
        let approximate = previous_stop.compose(&before[1].pose.pose.inverse());
        let setup = network.add_setup(&approximate);
        network.add_robot_points(setup, k - 1, &before[1].measured);
        let ties_started = dev.site.device_seconds();
        let ties_seen = tie_step(
            &mut dev,
            &mut network,
            setup,
            &mut sink,
            progress,
            &mut warnings,
        )?;
        let ties_device_s = dev.site.device_seconds() - ties_started;
        progress(DemoStep::Doing(&format!(
            "cycle {k}/{}: robot drove {:.0} m; robot points at stop {k}",
            p.cycles, p.step
        )));
        let after = register_all(&mut dev, k, k, &[], &mut sink)?;
        last_points = after.iter().map(|r| r.commanded.clone()).collect();
        let setup_pose = network.setup_pose(setup).unwrap_or(approximate);
        let stop = network.add_stop(&setup_pose.compose(&after[1].pose.pose));
        network.add_robot_points(setup, stop, &after[1].measured);
        progress(DemoStep::Doing(&format!(
            "cycle {k}/{}: free station on the control points (Procedure B)",
            p.cycles
        )));
        let free = free_station(
            &mut dev.station,
            &site.control_published,
            &site.station_guesses[k].station_to_site().inverse(),
            &control_config,
            &measure,
            &mut sink,
        )?;
        let b = robot_in_site(&free, &after[1].pose);
        b_series.push(b_truth(&b.pose, k));
        for ((chain, before), after) in chains.iter_mut().zip(&before).zip(&after) {
            *chain = chain_step(chain, &before.pose, &after.pose);
        }
        let networked = match network.adjust() {
            SessionEstimate::Network(_) => network.stop_in_site(stop).unwrap_or(chains[1]),
            SessionEstimate::Chain(e) => {
                let text = format!(
                    "cycle {k}: the network adjustment failed ({e}); stop {k} is on tsloc's chain"
                );
                progress(DemoStep::Warning(&text));
                warnings.push(text);
                chains[1]
            }
        };
        for (i, s) in series.iter_mut().enumerate() {
            // The series' own registrations: the network's are tsloc's and its ties.
            let own = if i >= 2 { i - 1 } else { i };
            let (estimate, ties, ties_s) = if i == 2 {
                (networked, ties_seen, ties_device_s)
            } else {
                (chains[own], 0, 0.0)
            };
            let a = &estimate.pose;
            s.cycles_mm
                .push((working_xy(a, &q) - working_xy(&b.pose, &q)).norm() * 1e3);
            s.truth_mm.push(b_truth(a, k));
            s.points
                .push([before[own].measured.len() + ties, after[own].measured.len()]);
            s.sigma_mm.push(sigma_mm(&estimate));
            s.device_s
                .push((before[own].device_s + after[own].device_s + ties_s) / 2.0);
            if let Some(errors) = s.time_offset_error_ms.as_mut() {
                errors.push(after[own].time_offset_error_ms.unwrap_or(f64::NAN));
            }
            if let Some(losses) = s.lock_losses.as_mut() {
                losses.push(
                    before[own].lock_losses.unwrap_or(0) + after[own].lock_losses.unwrap_or(0),
                );
            }
        }
        progress(DemoStep::CycleDone(&format!(
            "cycle {k}/{}: XY deviation A − B at the working point: {}",
            p.cycles,
            series
                .iter()
                .map(|s| format!("{} {:.1} mm", s.name, s.cycles_mm[k - 1]))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if swept_again > 0 {
        warnings.push(format!(
            "{swept_again} tracking sweep(s) gave no pose and were swept again (their first try is in the journal as a missed point)"
        ));
    }
    let _ = dev.robot.stop();
    let rws_requests = match dev.site.controller() {
        tsloc_sim::live::SiteController::Abb(c) => Some(c.with_state(|s| s.requests)),
        tsloc_sim::live::SiteController::Ur(_) => None,
    };
    Ok(DemoReport {
        methods: series,
        procedure_b_truth_mm: b_series,
        site: site_json(&site, settings.instrument),
        elapsed_s: started.elapsed().as_secs_f64(),
        moves,
        measurements,
        rws_requests,
        ties: TieReport {
            per_pair: p.ties_per_pair,
            ties: site
                .ties
                .iter()
                .map(|t| {
                    (
                        t.kind.name().to_string(),
                        [t.planned.x, t.planned.y, t.planned.z],
                    )
                })
                .collect(),
            pairs: site.tie_pairs.clone(),
            predicted_mm: predicted_session(&site, noise, stated_point_sigma(p))
                .unwrap_or_default(),
            sightings,
        },
        warnings,
    })
}

/// The ties setup `setup` is to measure: those of its pairs with the setups before and after.
fn ties_of_setup(site: &ExperimentSite, setup: usize) -> Vec<usize> {
    let mut ties: Vec<usize> = Vec::new();
    for pair in [setup.checked_sub(1), Some(setup)].into_iter().flatten() {
        for &t in site.tie_pairs.get(pair).into_iter().flatten() {
            if !ties.contains(&t) {
                ties.push(t);
            }
        }
    }
    ties
}

/// The network configuration for the demo's robot points: each measurement has the 360°
/// prism's error, each arm configuration the rest of the stated point error (arm, kinematic,
/// compliance), shared by every setup that sees it.
fn network_config(p: &SiteParams, point_sigma: f64, noise: NoiseModel) -> NetworkConfig {
    robot_points_config(noise.instrument, point_sigma, p.prism_sigma)
}

/// The network session of the demo: datum setup 0, the site's ties at their planned places.
fn network_session(
    site: &ExperimentSite,
    datum: &PoseWithCovariance<Station, Site>,
    p: &SiteParams,
    point_sigma: f64,
    noise: NoiseModel,
) -> NetworkSession {
    let ties: Vec<TieSpec> = site
        .ties
        .iter()
        .map(|t| TieSpec {
            rough: t.planned,
            kind: t.kind,
        })
        .collect();
    NetworkSession::new(
        datum,
        &ties,
        p.prism_sigma,
        network_config(p, point_sigma, noise),
    )
}

/// The predicted horizontal 1σ at the working point of every stop, mm, before anything is
/// measured: the crew's rough setups, the planned stops, tsloc's planned points (N = 8) seen
/// from both setups of each stop, the planned ties.
fn predicted_session(
    site: &ExperimentSite,
    noise: NoiseModel,
    point_sigma: f64,
) -> Option<Vec<f64>> {
    let p = &site.params;
    let setups: Vec<Pose<Station, Site>> = site
        .station_guesses
        .iter()
        .map(|g| g.station_to_site())
        .collect();
    let ties = site
        .ties
        .iter()
        .map(|t| (t.planned, t.kind))
        .collect::<Vec<_>>();
    let mut points = Vec::new();
    for (k, stop) in site.robot_nominal.iter().enumerate() {
        let station = stop.inverse().transform_point(setups.get(k)?.translation());
        let obstacles: Vec<Aabb> = site
            .obstacles
            .iter()
            .map(|b| box_in_base(b, stop))
            .collect();
        let targets = task_targets(&site.working_point);
        let planned = tsloc_solver::plan::plan(
            &tsloc_solver::plan::Site {
                workspace: WORKSPACE,
                station,
                noise,
                targets: &targets,
                obstacles: &obstacles,
                end_effector: None,
            },
            PlanMethod::TargetOptimal,
            8,
        )
        .ok()?;
        points.push(planned.points.to_vec());
    }
    tsloc::network::predict_session(
        &setups,
        &site.robot_nominal,
        &ties,
        &site.tie_pairs,
        &points,
        p.prism_sigma,
        &network_config(p, point_sigma, noise),
    )
    .ok()
    .map(|a| {
        (0..site.robot_nominal.len())
            .filter_map(|k| a.target(k, &site.working_point))
            .map(|(_, c)| horizontal_sigma(&c) * 1e3)
            .collect()
    })
}

/// The site file a crew would write for the simulated site's setup 0 with the robot at stop 0:
/// the rough placement for aiming, the demo's robot and a task at the working point and 8 m
/// along the wall.
pub fn session_config(site: &ExperimentSite) -> SessionConfig {
    // Every site has setup 0 and stop 0.
    let rough = site.rough_setup(0, 0).unwrap_or_default();
    SessionConfig {
        station: StationSection {
            port: "simulated".into(),
            protocol: Protocol::Geocom,
            baud: 19200,
            instrument: Instrument::Pos150,
            position_in_base: rough.position_in_base,
            base_x_hz_deg: rough.base_x_hz_deg,
            search_window_deg: 10.0,
        },
        robot: RobotSection {
            vendor: Vendor::Ur,
            host: "127.0.0.1".into(),
            user: tsloc_robot::abb::client::DEFAULT_USER.into(),
            password: tsloc_robot::abb::client::DEFAULT_PASSWORD.into(),
            fingerprint: None,
            egm_port: None,
            rtde_port: 0,
            primary_port: 0,
            speed: 1.5,
            acceleration: 3.0,
            tool_orientation: [0.0, 0.0, 1.0, 0.0],
            workspace: WorkspaceSection {
                h: WORKSPACE.h,
                r: WORKSPACE.r,
                z_min: WORKSPACE.z_min,
            },
            max_speed: 1.5,
            max_acceleration: 3.0,
        },
        task: TaskSection {
            targets: vec![[1.5, 0.0, 1.0], [1.5, 8.0, 1.0]],
            tolerance_mm: 9.5,
            point_sigma_mm: 7.0,
            points: 8,
            max_points: 10,
            obstacles: Vec::new(),
            method: Default::default(),
        },
        network: None,
        monitor: None,
        localize: None,
    }
}
