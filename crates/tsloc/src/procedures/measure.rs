//! Measuring: a station point, and the robot's points — the arm moved (the instrument turning
//! meanwhile), settled, the prism aimed at, fine-adjusted and measured, aiming from a guess that
//! sharpens once three points are in.

use tsloc_robot::controller::{Motion, Pose as RobotPose, RobotController};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{
    Base, Method, NoiseModel, PointPair, PolarObservation, Pose, SolverConfig, Station, solve,
};
use tsloc_station::{FailureKind, LockStatus, SearchWindow, StationError, TotalStation};

use super::error::{ProcedureError, robot_failure, station_failure};
use super::record::{Measured, Record, Sink};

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

pub(super) fn vector(p: &[f64; 3]) -> Vector3<f64> {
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
pub(super) fn aim_and_measure<S: TotalStation>(
    station: &mut S,
    aim: PolarObservation,
    window: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    station.aim(aim.hz, aim.v).map_err(station_failure)?;
    acquire_and_measure(station, aim.sd, window, gate)
}

/// The direction and distance of a station-frame point, refused at the instrument itself.
pub(super) fn polar(p: &Vector3<f64>) -> Result<PolarObservation, ProcedureError> {
    PolarObservation::from_cartesian(p).ok_or(ProcedureError::PointAtInstrument([p.x, p.y, p.z]))
}

/// From where the telescope points: ATR inside ± `window`, then the measurement, refused when
/// the distance is off `expected_sd` by more than `gate`.
pub(super) fn acquire_and_measure<S: TotalStation>(
    station: &mut S,
    expected_sd: f64,
    window: f64,
    gate: f64,
) -> Result<Result<PolarObservation, String>, ProcedureError> {
    if let Err(reason) = acquire(station, window)? {
        return Ok(Err(reason));
    }
    measure_gated(station, expected_sd, gate)
}

/// ATR inside ± `window` from where the telescope points; `Ok(Err(reason))` when no target was
/// found. Only a genuine miss is a miss: a lost link, a timeout or a garbled reply during
/// acquisition ends the procedure with that error.
pub(super) fn acquire<S: TotalStation>(
    station: &mut S,
    window: f64,
) -> Result<Result<(), String>, ProcedureError> {
    match station.acquire(SearchWindow {
        hz: window,
        v: window,
    }) {
        Ok(()) => Ok(Ok(())),
        Err(e) if e.kind() == FailureKind::NoTarget => Ok(Err(format!("no target: {e}"))),
        Err(e) => Err(station_failure(e)),
    }
}

/// Measures where the telescope points; refused when the distance is off `expected_sd` by
/// more than `gate` (another prism) or there is none.
pub(super) fn measure_gated<S: TotalStation>(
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
pub(super) fn aiming_pose(measured: &[Measured], noise: NoiseModel) -> Option<Pose<Base, Station>> {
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
pub(super) enum Lock {
    /// Not now: the next point is aimed at and acquired.
    Off,
    /// Locked on the prism: it follows the arm.
    On,
    /// Not used (another overlap) or the instrument has none.
    Unavailable,
}

/// What measuring a series of points carries from one point to the next.
#[derive(Debug)]
pub(super) struct Series {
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
pub(super) fn measure_one<S: TotalStation + Send, R: RobotController>(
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
    sink.record(Record::moved(target.translation, &report))?;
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
pub(super) fn angle_between(a: &PolarObservation, b: &PolarObservation) -> f64 {
    let hz = (a.hz - b.hz + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    hz.abs().max((a.v - b.v).abs())
}

/// Moves the arm to `target`; with `turn_to`, the instrument turns there at the same time (on
/// a scoped thread, joined before returning whatever happened, so nothing is left running).
/// The move's own stop handling is untouched: a stop request ends it while the instrument
/// finishes its turn.
pub(super) fn move_while_turning<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    target: &RobotPose,
    motion: &Motion,
    turn_to: Option<PolarObservation>,
) -> Result<tsloc_robot::controller::MoveReport, ProcedureError> {
    let Some(turn) = turn_to else {
        return robot.move_linear(target, motion).map_err(robot_failure);
    };
    let (moved, turned) = std::thread::scope(|scope| {
        let turning = scope.spawn(|| station.aim(turn.hz, turn.v).map_err(station_failure));
        let moved = robot.move_linear(target, motion).map_err(robot_failure);
        let turned = turning.join().unwrap_or(Err(ProcedureError::TurnPanicked));
        (moved, turned)
    });
    let report = moved?;
    turned?;
    Ok(report)
}
