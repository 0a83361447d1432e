//! The localisation procedures, as plain functions generic over [`TotalStation`] and
//! [`RobotController`]: the same code runs against real devices, the simulated site and mocks.
//!
//! * [`measure_robot_points`]: move the prism to each point, wait for the settle, aim, ATR,
//!   measure — aiming from a guess that sharpens once three points are in.
//! * [`localize`]: plan, measure, solve, then the quality gate (χ² test and the predicted error
//!   at the task's targets against a tolerance); blunders are re-measured and a failed gate
//!   plans and measures more points.
//! * [`free_station`]: the instrument set up on fixed control points (Procedure B).
//! * [`chain_step`] and [`robot_in_site`]: Procedure A's open chain and Procedure B's
//!   localisation in the site frame.

use std::fmt;

use serde::Serialize;
use tsloc_robot::controller::{
    Motion, Pose as RobotPose, RobotController, RobotError, RobotFailureKind,
};
use tsloc_robot::stop::StopRequest;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{self, Aabb, PlanError, PlanMethod, Workspace};
use tsloc_solver::{
    Base, Method, NoiseModel, PointPair, PolarObservation, Pose, PoseWithCovariance, Registration,
    Site, SolveError, SolverConfig, Station, solve,
};
use tsloc_station::{FailureKind, LockStatus, SearchWindow, StationError, TotalStation};

/// One point measured: where the arm was sent, where the controller says it settled (base
/// frame), and what the station saw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Measured {
    /// Commanded TCP, base frame, metres.
    pub commanded: [f64; 3],
    /// Reached TCP (mean of the settle samples), base frame, metres.
    pub reached: [f64; 3],
    /// Hz, V (rad), slope distance (m).
    pub observation: [f64; 3],
}

impl Measured {
    fn pair(&self) -> PointPair {
        let [x, y, z] = self.reached;
        let [hz, v, sd] = self.observation;
        PointPair::polar(Vector3::new(x, y, z), PolarObservation::new(hz, v, sd))
    }
}

/// What a procedure did, in order: the journal's records and the progress shown.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "record", rename_all = "snake_case", deny_unknown_fields)]
pub enum Record {
    /// The points a round is about to measure (base frame), in order.
    Planned {
        /// The planning round (1, 2, …).
        round: usize,
        /// Measuring again the points the blunder tests rejected.
        remeasure: bool,
        /// The points, base frame, metres.
        points: Vec<[f64; 3]>,
    },
    /// A move finished and settled.
    Moved {
        /// Commanded, base frame.
        commanded: [f64; 3],
        /// Reached, base frame.
        reached: [f64; 3],
        /// Spread of the settle samples, metres.
        spread_m: [f64; 3],
    },
    /// A point measured.
    Observed(Measured),
    /// A point the station could not measure (no target, wrong target), and why.
    Missed {
        /// Commanded, base frame.
        commanded: [f64; 3],
        /// Why.
        reason: String,
    },
    /// A control point measured.
    Control {
        /// Its index.
        index: usize,
        /// Hz, V, slope distance.
        observation: [f64; 3],
    },
    /// A tie point measured.
    Tie {
        /// The setup (0 is the datum).
        setup: usize,
        /// The tie's index in the site file.
        tie: usize,
        /// Hz, V, slope distance.
        observation: [f64; 3],
    },
    /// A tie point the station could not measure, and why.
    TieMissed {
        /// The setup.
        setup: usize,
        /// The tie's index.
        tie: usize,
        /// Why.
        reason: String,
    },
    /// A registration.
    Solved {
        /// Method.
        method: String,
        /// Points used.
        points: usize,
        /// Rejected as blunders (indices into the points).
        rejected: Vec<usize>,
        /// Global test passed.
        chi2_passed: bool,
    },
    /// The quality gate.
    Gate(Gate),
}

/// Where a procedure's records go (the journal, the progress shown) and whether it may go on.
///
/// A record that cannot be kept stops the procedure before its next command to any device;
/// [`Sink::checkpoint`] is asked before every such command, so a stop request ends the
/// procedure there. Any `FnMut(Record)` closure is a sink that keeps everything and never stops.
pub trait Sink {
    /// Keeps one record; an error stops the procedure.
    fn record(&mut self, record: Record) -> Result<(), ProcedureError>;
    /// Asked before every command to a device; an error (a stop was requested) ends the
    /// procedure.
    fn checkpoint(&mut self) -> Result<(), ProcedureError> {
        Ok(())
    }
}

impl<F: FnMut(Record)> Sink for F {
    fn record(&mut self, record: Record) -> Result<(), ProcedureError> {
        self(record);
        Ok(())
    }
}

/// A sink that hands every record to `keep` and stops the procedure once `stop` is raised.
#[derive(Debug)]
pub struct StoppableSink<F> {
    /// Gets every record.
    pub keep: F,
    /// Checked before every device command.
    pub stop: Option<StopRequest>,
}

impl<F: FnMut(Record)> Sink for StoppableSink<F> {
    fn record(&mut self, record: Record) -> Result<(), ProcedureError> {
        (self.keep)(record);
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<(), ProcedureError> {
        check_stop(self.stop.as_ref())
    }
}

/// `Err(Interrupted)` when `stop` is raised.
pub fn check_stop(stop: Option<&StopRequest>) -> Result<(), ProcedureError> {
    match stop {
        Some(s) if s.is_raised() => Err(ProcedureError::Interrupted),
        _ => Ok(()),
    }
}

/// A device's failure as a procedure saw it: the vendor-neutral kind (what the operator does
/// next and the exit code depend on it) and the driver's own message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceFailure<K> {
    /// The kind of failure.
    pub kind: K,
    /// The driver's message.
    pub message: String,
}

impl<K> DeviceFailure<K> {
    /// A failure of `kind` with `message`.
    pub fn new(kind: K, message: String) -> Self {
        Self { kind, message }
    }
}

impl<K> fmt::Display for DeviceFailure<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// The station failure of a driver error.
fn station_failure<E: StationError>(e: E) -> ProcedureError {
    ProcedureError::Station(DeviceFailure::new(e.kind(), e.to_string()))
}

/// Why a procedure stopped.
#[derive(Debug)]
#[non_exhaustive]
pub enum ProcedureError {
    /// The robot failed.
    Robot(DeviceFailure<RobotFailureKind>),
    /// The station failed outside target acquisition.
    Station(DeviceFailure<FailureKind>),
    /// A point to aim at is where the instrument stands (station frame, metres).
    PointAtInstrument([f64; 3]),
    /// The instrument's turn beside the arm's move panicked.
    TurnPanicked,
    /// Fewer points were measured than a registration needs.
    NotEnoughPoints {
        /// Measured.
        measured: usize,
        /// Needed.
        needed: usize,
    },
    /// The solver refused.
    Solve(SolveError),
    /// The planner refused.
    Plan(PlanError),
    /// A record could not be kept (the sink failed: the journal's own error, which callers can
    /// downcast): nothing more was sent to a device.
    Journal(Box<dyn std::error::Error + Send + Sync>),
    /// A stop was requested (a signal): nothing more was sent to a device.
    Interrupted,
}

impl fmt::Display for ProcedureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProcedureError::Robot(e) => write!(f, "robot: {e}"),
            ProcedureError::Station(e) => write!(f, "station: {e}"),
            ProcedureError::PointAtInstrument(p) => write!(
                f,
                "station: a point at the instrument ({:.3}, {:.3}, {:.3}) m",
                p[0], p[1], p[2]
            ),
            ProcedureError::TurnPanicked => write!(f, "station: the turn panicked"),
            ProcedureError::NotEnoughPoints { measured, needed } => write!(
                f,
                "only {measured} point(s) measured, {needed} needed (lines of sight blocked or targets lost)"
            ),
            ProcedureError::Solve(e) => write!(f, "solver: {e}"),
            ProcedureError::Plan(e) => write!(f, "planner: {e}"),
            ProcedureError::Journal(e) => {
                write!(f, "journal: {e}; stopped before the next command")
            }
            ProcedureError::Interrupted => {
                write!(f, "interrupted: stopped before the next command")
            }
        }
    }
}

impl std::error::Error for ProcedureError {}

/// How points are moved to and measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasureSettings {
    /// Tool orientation for every point (unit quaternion w, x, y, z, base frame).
    pub tool_orientation: [f64; 4],
    /// Speed, acceleration and settle rule.
    pub motion: Motion,
    /// ATR search half-width while aiming from the initial guess, radians.
    pub initial_window: f64,
    /// ATR search half-width once three points fix the pose, radians.
    pub refined_window: f64,
    /// Largest slope-distance difference from the predicted one accepted, metres (a
    /// different prism is refused); for the refined aim.
    pub distance_gate: f64,
    /// The same for aiming from the initial guess, metres.
    pub initial_distance_gate: f64,
    /// What the instrument does while the arm moves.
    pub overlap: Overlap,
}

/// What the instrument does while the arm moves to the next point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Overlap {
    /// Nothing: the arm moves and settles, then the instrument aims, acquires with ATR and
    /// measures (the baseline).
    Sequential,
    /// It turns to where the point will be (the predicted station-frame position); once the
    /// arm has settled, ATR and the measurement are left.
    Turn,
    /// It stays locked on the prism (LOCK) and follows the arm; once the arm has settled, only
    /// the measurement is left. Where the lock is lost, the point is aimed at and acquired;
    /// an instrument without LOCK turns instead.
    #[default]
    Track,
}

fn vector(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Aims at the station-frame point `predicted`, acquires with ATR inside ± `window` and
/// measures; `Ok(Err(reason))` when no target was found or the distance is off by more than
/// `gate` (another prism).
pub fn measure_station_point<S: TotalStation>(
    station: &mut S,
    predicted: &Vector3<f64>,
    window: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    aim_and_measure(station, polar(predicted)?, window, gate)
}

/// [`measure_station_point`] for a point already in polar form: aims at its direction, then
/// ATR and the measurement gated on its distance.
fn aim_and_measure<S: TotalStation>(
    station: &mut S,
    aim: PolarObservation,
    window: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    station.aim(aim.hz, aim.v).map_err(station_failure)?;
    acquire_and_measure(station, aim.sd, window, gate)
}

/// The direction and distance of a station-frame point, refused at the instrument itself.
fn polar(p: &Vector3<f64>) -> Result<PolarObservation, ProcedureError> {
    PolarObservation::from_cartesian(p).ok_or(ProcedureError::PointAtInstrument([p.x, p.y, p.z]))
}

/// From where the telescope points: ATR inside ± `window`, then the measurement, refused when
/// the distance is off `expected_sd` by more than `gate`.
fn acquire_and_measure<S: TotalStation>(
    station: &mut S,
    expected_sd: f64,
    window: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    // Only a genuine miss is a missed point; a lost link, a timeout or a garbled reply during
    // acquisition ends the procedure with that error.
    match station.acquire(SearchWindow {
        hz: window,
        v: window,
    }) {
        Ok(()) => {}
        Err(e) if e.kind() == FailureKind::NoTarget => return Ok(Err(format!("no target: {e}"))),
        Err(e) => return Err(station_failure(e)),
    }
    measure_gated(station, expected_sd, gate)
}

/// Measures where the telescope points; refused when the distance is off `expected_sd` by
/// more than `gate` (another prism) or there is none.
fn measure_gated<S: TotalStation>(
    station: &mut S,
    expected_sd: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    let obs = station.measure().map_err(station_failure)?;
    let Some(sd) = obs.sd else {
        return Ok(Err("angles only: no distance".into()));
    };
    if (sd - expected_sd).abs() > gate {
        return Ok(Err(format!(
            "wrong target: distance {sd:.3} m, expected {expected_sd:.3} m"
        )));
    }
    Ok(Ok(PolarObservation::new(obs.hz, obs.v, sd)))
}

/// A quick registration for aiming (weighted Kabsch, no tests).
fn aiming_pose(measured: &[Measured], noise: NoiseModel) -> Option<Pose<Base, Station>> {
    let pairs: Vec<PointPair> = measured.iter().map(Measured::pair).collect();
    solve(&pairs, Method::Kabsch, &SolverConfig::new(noise))
        .ok()
        .map(|r| r.pose.pose)
}

/// The aim sharpened by the points measured so far: from three points on a fit; with one or
/// two, `aim` shifted so that it predicts the first point where it was seen.
pub fn sharpened_aim(
    aim: &Pose<Base, Station>,
    measured: &[Measured],
    noise: NoiseModel,
) -> Pose<Base, Station> {
    if measured.len() >= 3 {
        return aiming_pose(measured, noise).unwrap_or(*aim);
    }
    let Some(first) = measured.first() else {
        return *aim;
    };
    let [hz, v, sd] = first.observation;
    let seen = PolarObservation::new(hz, v, sd).to_cartesian();
    let shift = seen - aim.transform_point(&vector(&first.reached));
    Pose::new(*aim.rotation(), aim.translation() + shift)
}

/// Moves the prism to each of `points` (base frame) and measures it, aiming from `guess`
/// (station ← base) until three points give a better one. Points the station cannot see are
/// recorded as missed and skipped.
pub fn measure_robot_points<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    points: &[Vector3<f64>],
    guess: &Pose<Base, Station>,
    noise: NoiseModel,
    settings: &MeasureSettings,
    sink: &mut dyn Sink,
) -> Result<Vec<Measured>, ProcedureError> {
    let mut series = Series {
        aim: *guess,
        measured: Vec::new(),
        lock: if settings.overlap == Overlap::Track {
            Lock::Off
        } else {
            Lock::Unavailable
        },
        lock_mode_on: false,
    };
    let mut missed: Vec<Vector3<f64>> = Vec::new();
    for p in points {
        if !measure_one(station, robot, p, &mut series, noise, settings, sink)? {
            missed.push(*p);
        }
    }
    // Once three points fix the pose, aim again at the ones the first guess missed.
    if series.measured.len() >= 3 {
        for p in &missed {
            measure_one(station, robot, p, &mut series, noise, settings, sink)?;
        }
    }
    // The instrument follows nothing once the points are in: its LOCK mode goes off whenever
    // this series switched it on, locked or lost since.
    if series.lock_mode_on {
        sink.checkpoint()?;
        station.set_lock(false).map_err(station_failure)?;
    }
    Ok(series.measured)
}

/// Whether the instrument is following the prism from one point to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lock {
    /// Not now: the next point is aimed at and acquired.
    Off,
    /// Locked on the prism: it follows the arm.
    On,
    /// Not used (another overlap) or the instrument has none.
    Unavailable,
}

/// What measuring a series of points carries from one point to the next.
#[derive(Debug)]
struct Series {
    /// Station ← base, sharpened as points come in.
    aim: Pose<Base, Station>,
    /// The points measured so far.
    measured: Vec<Measured>,
    /// The instrument's lock.
    lock: Lock,
    /// Whether this series switched the instrument's LOCK mode on.
    lock_mode_on: bool,
}

/// Moves to `p`, measures it and sharpens the series' aim: after the first point its
/// translation is corrected by what the point showed, from three points on it is a fit.
/// Returns whether the point was measured.
fn measure_one<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    p: &Vector3<f64>,
    series: &mut Series,
    noise: NoiseModel,
    settings: &MeasureSettings,
    sink: &mut dyn Sink,
) -> Result<bool, ProcedureError> {
    let station_error = station_failure::<S::Error>;
    let target = RobotPose {
        translation: [p.x, p.y, p.z],
        rotation: settings.tool_orientation,
    };
    sink.checkpoint()?;
    // Overlapped, the instrument turns to where the point will be while the arm moves,
    // unless it is locked on the prism and follows it anyway.
    let turn_to = match settings.overlap {
        Overlap::Sequential => None,
        _ if series.lock == Lock::On => None,
        _ => Some(polar(&series.aim.transform_point(p))?),
    };
    let report = move_while_turning(station, robot, &target, &settings.motion, turn_to)?;
    let reached = report.reached.pose.translation;
    sink.record(Record::Moved {
        commanded: target.translation,
        reached,
        spread_m: [report.spread[0], report.spread[1], report.spread[2]],
    })?;
    let (window, gate) = if series.measured.len() >= 3 {
        (settings.refined_window, settings.distance_gate)
    } else {
        (settings.initial_window, settings.initial_distance_gate)
    };
    let predicted = polar(&series.aim.transform_point(&vector(&reached)))?;
    // Locked: when the instrument still follows the prism, only the measurement is left; its
    // direction and distance must be where the point was predicted, or the point is aimed at
    // and acquired as if there were no lock.
    let mut locked_outcome = None;
    if series.lock == Lock::On {
        sink.checkpoint()?;
        if station.lock_status().map_err(station_error)? == LockStatus::LockedIn {
            sink.checkpoint()?;
            locked_outcome = measure_gated(station, predicted.sd, gate)?
                .ok()
                .filter(|o| angle_between(o, &predicted) <= window);
        }
        if locked_outcome.is_none() {
            series.lock = Lock::Off;
        }
    }
    let mut outcome = match (locked_outcome, turn_to) {
        (Some(o), _) => Ok(o),
        // Where the arm settled is within a tenth of the ATR window of where the telescope
        // turned: only the fine adjustment is left.
        (None, Some(turned)) if angle_between(&turned, &predicted) <= 0.1 * window => {
            sink.checkpoint()?;
            acquire_and_measure(station, predicted.sd, window, gate)?
        }
        (None, _) => {
            sink.checkpoint()?;
            aim_and_measure(station, predicted, window, gate)?
        }
    };
    // Nothing found yet at all: the guess may be off by more than the window; search wider
    // (twice, then four times), the distance gate still refusing any other prism.
    let mut wider = window;
    while series.measured.is_empty() && outcome.is_err() && wider < 4.0 * window {
        wider *= 2.0;
        sink.checkpoint()?;
        outcome = aim_and_measure(station, predicted, wider, gate)?;
    }
    match outcome {
        Ok(o) => {
            let m = Measured {
                commanded: target.translation,
                reached,
                observation: [o.hz, o.v, o.sd],
            };
            sink.record(Record::Observed(m))?;
            series.measured.push(m);
            if series.measured.len() >= 3 || series.measured.len() == 1 {
                series.aim = sharpened_aim(&series.aim, &series.measured, noise);
            }
            // Tracking: lock onto the prism just measured, so the instrument follows the arm
            // to the next point; an instrument without LOCK turns instead from now on.
            if series.lock == Lock::Off {
                sink.checkpoint()?;
                series.lock = match station.set_lock(true) {
                    Ok(()) => {
                        series.lock_mode_on = true;
                        Lock::On
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            FailureKind::Unsupported | FailureKind::Refused { .. }
                        ) =>
                    {
                        Lock::Unavailable
                    }
                    // The mode may be on with nothing locked: it goes off at the end.
                    Err(e) if e.kind() == FailureKind::NoTarget => {
                        series.lock_mode_on = true;
                        Lock::Off
                    }
                    Err(e) => return Err(station_error(e)),
                };
            }
            Ok(true)
        }
        Err(reason) => {
            sink.record(Record::Missed {
                commanded: target.translation,
                reason,
            })?;
            Ok(false)
        }
    }
}

/// The larger of the Hz and V differences of two directions, radians.
fn angle_between(a: &PolarObservation, b: &PolarObservation) -> f64 {
    let hz = (a.hz - b.hz + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    hz.abs().max((a.v - b.v).abs())
}

/// Moves the arm to `target`; with `turn_to`, the instrument turns there at the same time (on
/// a scoped thread, joined before returning whatever happened, so nothing is left running).
/// The move's own stop handling is untouched: a stop request ends it while the instrument
/// finishes its turn.
fn move_while_turning<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    target: &RobotPose,
    motion: &Motion,
    turn_to: Option<PolarObservation>,
) -> Result<tsloc_robot::controller::MoveReport, ProcedureError> {
    let robot_error = |e: R::Error| match e.kind() {
        // The move was stopped on request: the procedure ends as interrupted.
        RobotFailureKind::Interrupted => ProcedureError::Interrupted,
        kind => ProcedureError::Robot(DeviceFailure::new(kind, e.to_string())),
    };
    let Some(turn) = turn_to else {
        return robot.move_linear(target, motion).map_err(robot_error);
    };
    let (moved, turned) = std::thread::scope(|scope| {
        let turning = scope.spawn(|| station.aim(turn.hz, turn.v).map_err(station_failure));
        let moved = robot.move_linear(target, motion).map_err(robot_error);
        let turned = turning.join().unwrap_or(Err(ProcedureError::TurnPanicked));
        (moved, turned)
    });
    let report = moved?;
    turned?;
    Ok(report)
}

/// Solves the registration of the measured points.
pub fn register(
    measured: &[Measured],
    method: Method,
    config: &SolverConfig,
    sink: &mut dyn Sink,
) -> Result<Registration, ProcedureError> {
    if measured.len() < 3 {
        return Err(ProcedureError::NotEnoughPoints {
            measured: measured.len(),
            needed: 3,
        });
    }
    let pairs: Vec<PointPair> = measured.iter().map(Measured::pair).collect();
    let reg = solve(&pairs, method, config).map_err(ProcedureError::Solve)?;
    sink.record(Record::Solved {
        method: method.name().to_string(),
        points: measured.len(),
        rejected: reg.rejected().collect(),
        chi2_passed: reg.fit.passed,
    })?;
    Ok(reg)
}

/// The instrument set up on fixed control points with published site coordinates (a free
/// station, Procedure B): aims from `guess` (station ← site) and returns station ← site.
pub fn free_station<S: TotalStation>(
    station: &mut S,
    control: &[Vector3<f64>],
    guess: &Pose<Site, Station>,
    config: &SolverConfig,
    settings: &MeasureSettings,
    sink: &mut dyn Sink,
) -> Result<PoseWithCovariance<Site, Station>, ProcedureError> {
    let mut pairs = Vec::new();
    for (index, p) in control.iter().enumerate() {
        let predicted = guess.transform_point(p);
        let window = settings.initial_window;
        sink.checkpoint()?;
        if let Ok(o) =
            measure_station_point(station, &predicted, window, settings.initial_distance_gate)?
        {
            sink.record(Record::Control {
                index,
                observation: [o.hz, o.v, o.sd],
            })?;
            pairs.push(PointPair::polar(*p, o));
        }
    }
    if pairs.len() < 3 {
        return Err(ProcedureError::NotEnoughPoints {
            measured: pairs.len(),
            needed: 3,
        });
    }
    let reg = solve(&pairs, Method::Ml, config).map_err(ProcedureError::Solve)?;
    Ok(reg.pose.cast_frames())
}

/// Procedure A's step: the robot's new pose in the site from its previous one and two
/// registrations from the same instrument setup, `before` (the robot at its previous stop) and
/// `after` (at the new stop): B̂ₖ₊₁ = B̂ₖ ∘ Âₖ⁻¹ ∘ Ĉₖ, with the covariance propagated.
pub fn chain_step(
    previous: &PoseWithCovariance<Base, Site>,
    before: &PoseWithCovariance<Base, Station>,
    after: &PoseWithCovariance<Base, Station>,
) -> PoseWithCovariance<Base, Site> {
    let step: PoseWithCovariance<Base, Base> = before.inverse().compose(after);
    previous.compose(&step)
}

/// Procedure B's localisation: the robot in the site from a free station and a registration
/// from the same setup.
pub fn robot_in_site(
    station: &PoseWithCovariance<Site, Station>,
    robot: &PoseWithCovariance<Base, Station>,
) -> PoseWithCovariance<Base, Site> {
    station.inverse().compose(robot)
}

/// What `localize` plans for and checks.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizeSettings {
    /// The arm's reach.
    pub workspace: Workspace,
    /// The task's targets, base frame.
    pub targets: Vec<Vector3<f64>>,
    /// The structure, base frame.
    pub obstacles: Vec<Aabb>,
    /// End-effector half extents.
    pub end_effector: Option<Vector3<f64>>,
    /// How the points are chosen.
    pub plan_method: PlanMethod,
    /// How the pose is estimated.
    pub method: Method,
    /// Points in the first round.
    pub points: usize,
    /// Most points overall.
    pub max_points: usize,
    /// Largest predicted horizontal 1σ at any target, metres.
    pub tolerance: f64,
    /// Apply the quality gate (re-measure blunders, add points); off for the paper's method.
    pub gate: bool,
    /// Measure these points (base frame) in the first round instead of planning: the points
    /// of an earlier registration at the same stop, so that the arm's errors at those
    /// configurations are the same in both and cancel along a chain.
    pub reuse_points: Vec<Vector3<f64>>,
}

/// The order to measure `points` in: the first `spread` of them spread out (the plan's first,
/// then each time the one farthest from those chosen, so that the first three points fix the
/// aim well), the rest a nearest-neighbour tour from the last chosen (or from `from`, where
/// the arm is, when none need spreading), so the arm does not cross its reach between
/// neighbouring points.
pub fn route(
    points: &[Vector3<f64>],
    from: Option<Vector3<f64>>,
    spread: usize,
) -> Vec<Vector3<f64>> {
    let mut left: Vec<Vector3<f64>> = points.to_vec();
    let mut order: Vec<Vector3<f64>> = Vec::with_capacity(points.len());
    let distance_to = |p: &Vector3<f64>, set: &[Vector3<f64>]| {
        set.iter()
            .map(|q| (p - q).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let take = |left: &mut Vec<Vector3<f64>>, best: Option<usize>| best.map(|i| left.remove(i));
    while order.len() < spread.min(points.len()) {
        let best = if order.is_empty() {
            Some(0)
        } else {
            (0..left.len()).max_by(|&a, &b| {
                distance_to(&left[a], &order).total_cmp(&distance_to(&left[b], &order))
            })
        };
        order.extend(take(&mut left, best));
    }
    let mut at = order.last().copied().or(from);
    while !left.is_empty() {
        let best = match at {
            Some(here) => (0..left.len())
                .min_by(|&a, &b| (left[a] - here).norm().total_cmp(&(left[b] - here).norm())),
            None => Some(0),
        };
        at = take(&mut left, best);
        order.extend(at);
    }
    order
}

/// The quality gate's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Gate {
    /// The global χ² test passed.
    pub chi2_passed: bool,
    /// The worst predicted horizontal 1σ at the targets, metres.
    pub worst_sigma_m: f64,
    /// The tolerance, metres.
    pub tolerance_m: f64,
    /// Both hold.
    pub passed: bool,
}

/// The result of `localize`.
#[derive(Debug, Clone)]
pub struct Localization {
    /// The registration (station ← base).
    pub registration: Registration,
    /// Every point used, in measuring order.
    pub measured: Vec<Measured>,
    /// The predicted horizontal 1σ at each target, metres.
    pub target_sigmas: Vec<f64>,
    /// The gate.
    pub gate: Gate,
    /// Planning rounds.
    pub rounds: usize,
}

/// Predicted horizontal 1σ at each target (station frame, levelled), metres.
pub fn target_sigmas(
    pose: &PoseWithCovariance<Base, Station>,
    targets: &[Vector3<f64>],
) -> Vec<f64> {
    targets
        .iter()
        .map(|q| {
            let (_, c) = pose.transform_point(q);
            tsloc_solver::horizontal_sigma(&c)
        })
        .collect()
}

/// Plans points for the robot seen from an instrument at `guess`, measures them (skipping any
/// already in `done`), solves, and applies the quality gate: rejected points are measured again
/// once, and a failed gate plans two more points per round up to the maximum.
#[allow(clippy::too_many_arguments)]
pub fn localize<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    guess: &Pose<Base, Station>,
    settings: &LocalizeSettings,
    config: &SolverConfig,
    measure: &MeasureSettings,
    done: &[Measured],
    sink: &mut dyn Sink,
) -> Result<Localization, ProcedureError> {
    let mut measured: Vec<Measured> = done.to_vec();
    // A resumed session plans its first round as the interrupted one did (from the guess),
    // so it goes on with the same points, but aims from what its journal holds, however few
    // points that is; the total stays within the maximum.
    let mut aim = sharpened_aim(guess, done, config.noise);
    let mut n = settings
        .points
        .max(done.len())
        .min(settings.max_points.max(settings.points));
    let mut rounds = 0;
    let mut remeasured = false;
    loop {
        rounds += 1;
        let plan_from = if rounds == 1 { guess } else { &aim };
        let station_in_base = plan_from.inverse().transform_point(&Vector3::zeros());
        let site = plan::Site {
            workspace: settings.workspace,
            station: station_in_base,
            noise: config.noise,
            targets: &settings.targets,
            obstacles: &settings.obstacles,
            end_effector: settings.end_effector,
        };
        let planned: Vec<Vector3<f64>> = if rounds == 1 && !settings.reuse_points.is_empty() {
            settings.reuse_points.clone()
        } else {
            plan::plan(&site, settings.plan_method, n)
                .map_err(ProcedureError::Plan)?
                .points
                .to_vec()
        };
        // Points within the planner's 5 cm spacing of one already measured are not repeated,
        // and a round adds no more than brings the total to n: the farthest from those
        // measured first.
        let mut new: Vec<Vector3<f64>> = planned
            .iter()
            .filter(|p| {
                !measured
                    .iter()
                    .any(|m| (vector(&m.commanded) - *p).norm() < 0.05)
            })
            .copied()
            .collect();
        let distance_to_measured = |p: &Vector3<f64>| {
            measured
                .iter()
                .map(|m| (vector(&m.commanded) - p).norm())
                .fold(f64::INFINITY, f64::min)
        };
        new.sort_by(|a, b| distance_to_measured(b).total_cmp(&distance_to_measured(a)));
        if rounds == 1 && !settings.reuse_points.is_empty() {
            n = n.max(new.len());
        } else {
            let room = settings.max_points.saturating_sub(measured.len());
            new.truncate(
                n.saturating_sub(measured.len())
                    .max(if measured.is_empty() { n } else { 1 })
                    .min(room),
            );
        }
        let new = route(
            &new,
            measured.last().map(|m| vector(&m.commanded)),
            3usize.saturating_sub(measured.len()),
        );
        sink.record(Record::Planned {
            round: rounds,
            remeasure: false,
            points: new.iter().map(|p| [p.x, p.y, p.z]).collect(),
        })?;
        measured.extend(measure_robot_points(
            station,
            robot,
            &new,
            &aim,
            config.noise,
            measure,
            sink,
        )?);
        let mut reg = register(&measured, settings.method, config, sink)?;
        let rejected: Vec<usize> = reg.rejected().collect();
        if settings.gate && !rejected.is_empty() && !remeasured {
            // A wrong lock or a bumped prism: measure those points again, once.
            remeasured = true;
            let again: Vec<Vector3<f64>> = rejected
                .iter()
                .map(|&i| vector(&measured[i].commanded))
                .collect();
            let keep: Vec<Measured> = measured
                .iter()
                .enumerate()
                .filter(|(i, _)| !rejected.contains(i))
                .map(|(_, m)| *m)
                .collect();
            measured = keep;
            sink.record(Record::Planned {
                round: rounds,
                remeasure: true,
                points: again.iter().map(|p| [p.x, p.y, p.z]).collect(),
            })?;
            measured.extend(measure_robot_points(
                station,
                robot,
                &again,
                &reg.pose.pose,
                config.noise,
                measure,
                sink,
            )?);
            reg = register(&measured, settings.method, config, sink)?;
        }
        let sigmas = target_sigmas(&reg.pose, &settings.targets);
        let worst = sigmas.iter().copied().fold(0.0, f64::max);
        let gate = Gate {
            chi2_passed: reg.fit.passed,
            worst_sigma_m: worst,
            tolerance_m: settings.tolerance,
            passed: reg.fit.passed && worst <= settings.tolerance,
        };
        sink.record(Record::Gate(gate.clone()))?;
        if !settings.gate || gate.passed || n >= settings.max_points {
            return Ok(Localization {
                registration: reg,
                measured,
                target_sigmas: sigmas,
                gate,
                rounds,
            });
        }
        n = (n + 2).min(settings.max_points);
        aim = reg.pose.pose;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(from: Vector3<f64>, points: &[Vector3<f64>]) -> f64 {
        let mut at = from;
        points
            .iter()
            .map(|p| {
                let d = (p - at).norm();
                at = *p;
                d
            })
            .sum()
    }

    #[test]
    fn the_route_spreads_the_first_points_then_tours_the_rest() {
        // Two clusters 5 m apart, alternating as a planner may give them.
        let left = |i: f64| Vector3::new(0.1 * i, 2.5, 1.0);
        let right = |i: f64| Vector3::new(0.1 * i, -2.5, 1.0);
        let plan: Vec<Vector3<f64>> = (0..4)
            .flat_map(|i| [left(f64::from(i)), right(f64::from(i))])
            .collect();
        let start = Vector3::new(1.2, 0.0, 1.5);
        let routed = route(&plan, None, 3);
        // The same points, each once.
        assert_eq!(routed.len(), plan.len());
        assert!(plan.iter().all(|p| routed.contains(p)));
        // The first is the plan's first, the second the farthest from it.
        assert_eq!(routed[0], plan[0]);
        assert!((routed[1] - routed[0]).norm() > 5.0);
        // The cluster crossings drop from seven to at most three.
        let crossings =
            |r: &[Vector3<f64>]| r.windows(2).filter(|w| (w[0] - w[1]).norm() > 4.0).count();
        assert_eq!(crossings(&plan), 7);
        assert!(crossings(&routed) <= 3, "{routed:?}");
        assert!(path(start, &routed) < 0.5 * path(start, &plan));
        // With the aim fixed already, a nearest-neighbour tour from where the arm is.
        let toured = route(&plan, Some(right(3.0)), 0);
        assert_eq!(toured[0], right(3.0));
        assert_eq!(crossings(&toured), 1);
    }
}
