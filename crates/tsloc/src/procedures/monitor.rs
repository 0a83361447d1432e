//! Watching the base while the robot works: after a localisation the instrument locks onto
//! the prism and follows it; every new measurement taken with the arm at rest is compared with
//! where the localised pose puts the prism the controller reports, and a sequential test
//! ([`tsloc_solver::shift`]) tells when the base has moved by at least the configured shift.
//!
//! A measurement while the arm moves is counted and not tested: pairing it with the pose needs
//! both clocks mapped (as [`localize_tracking`](super::localize_tracking) does), which the
//! monitor does not do yet. Every sample, gap, lost lock and event goes to the sink as it comes.

use tsloc_robot::controller::RobotController;
use tsloc_solver::nalgebra::{Matrix3, Vector3};
use tsloc_solver::shift::{ShiftConfig, ShiftDetector, ShiftSample, ShiftVerdict};
use tsloc_solver::so3::skew;
use tsloc_solver::{Base, InstrumentModel, PolarObservation, PoseWithCovariance, Station};
use tsloc_station::tracking::{TrackingStation, TrackingStream};
use tsloc_time::{Duration, Instant};

use super::error::{MonitorError, ProcedureError, robot_failure, station_failure};
use super::measure::vector;
use super::record::{Record, ShiftReport, Sink};
use super::tracked::{Reading, journal_reading, lock_on};

/// What the monitor does when the base moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnShift {
    /// Report it and watch the base's new place.
    #[default]
    Report,
    /// Report it and stop the arm: the monitor ends.
    Stop,
}

/// How the base is watched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorSettings {
    /// The sequential test: the shift that is an event, the false-alarm rate, the tracking
    /// rate, the samples of the reference.
    pub test: ShiftConfig,
    /// What an event does.
    pub on_shift: OnShift,
    /// How long to watch (host time); `None` until a stop is requested.
    pub duration: Option<Duration>,
    /// The arm is at rest when its TCP moved less than this between two reads, metres; a
    /// measurement is tested when the arm rested over the two reads before it.
    pub at_rest: f64,
    /// The tracking programme's noise.
    pub tracking: InstrumentModel,
    /// ATR's half-width when the prism is looked for (at the start, after a lost lock), rad.
    pub window: f64,
    /// Host time between two attempts to find a lost prism again.
    pub relock_every: Duration,
}

/// Why the monitor ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MonitorEnd {
    /// The duration ran out.
    Elapsed,
    /// The base moved and the arm was stopped (`on_shift = "stop"`).
    ArmStopped,
}

/// What the monitor saw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MonitorOutcome {
    /// New measurements of the prism.
    pub samples: usize,
    /// Those tested (the arm at rest, the reference set).
    pub tested: usize,
    /// Those left out because the arm moved (or had only just stopped).
    pub moving: usize,
    /// Gaps in the stream.
    pub gaps: usize,
    /// Times the lock was lost.
    pub lock_losses: usize,
    /// The base shifts reported.
    pub events: Vec<ShiftReport>,
    /// The test's threshold.
    pub threshold: f64,
    /// Host seconds watched.
    pub watched_s: f64,
    /// Why it ended.
    pub ended: MonitorEnd,
}

/// Locks onto the prism where `localized` and the controller put it, then watches the base
/// until the duration runs out, a stop is requested or (with [`OnShift::Stop`]) it moved.
/// `clock` is the host clock.
pub fn monitor<S: TrackingStation, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    localized: &PoseWithCovariance<Base, Station>,
    settings: &MonitorSettings,
    clock: &dyn Fn() -> Instant,
    sink: &mut dyn Sink,
) -> Result<MonitorOutcome, ProcedureError> {
    let test = |e| ProcedureError::Monitor(MonitorError::Test(e));
    let rotation_covariance = localized.covariance.fixed_view::<3, 3>(0, 0).into_owned();
    let mut detector = ShiftDetector::new(settings.test, rotation_covariance).map_err(test)?;
    let period_ms = 1e3 / settings.test.rate_hz;
    let mut stream = TrackingStream::new(period_ms)
        .map_err(|e| ProcedureError::Monitor(MonitorError::Stream(e)))?;
    let started = clock();
    let mut outcome = MonitorOutcome {
        samples: 0,
        tested: 0,
        moving: 0,
        gaps: 0,
        lock_losses: 0,
        events: Vec::new(),
        threshold: detector.threshold(),
        watched_s: 0.0,
        ended: MonitorEnd::Elapsed,
    };
    let mut tcp = prism_now(robot, sink)?;
    if !lock_on(
        station,
        &localized.pose,
        [tcp.x, tcp.y, tcp.z],
        settings.window,
        sink,
    )? {
        return Err(ProcedureError::Monitor(MonitorError::NotFound {
            position: [tcp.x, tcp.y, tcp.z],
        }));
    }
    // Since when no measurement has come (the programme just started, or the lock was lost).
    let mut unseen_since = Some(clock());
    // Reads in a row that found the arm where it was: the first after a motion is not tested.
    let mut at_rest_reads = 0usize;
    loop {
        let now = clock();
        if settings
            .duration
            .is_some_and(|d| now.saturating_duration_since(started) >= d)
        {
            break;
        }
        sink.checkpoint()?;
        let reading = station.tracking_reading().map_err(station_failure)?;
        let event = stream
            .accept(reading)
            .map_err(|e| ProcedureError::Monitor(MonitorError::Stream(e)))?;
        let sample = match journal_reading(event, sink)? {
            Reading::Sample { sample, gap } => {
                outcome.gaps += usize::from(gap.is_some());
                sample
            }
            Reading::LockLost => {
                outcome.lock_losses += 1;
                unseen_since = Some(now);
                continue;
            }
            Reading::StillLost | Reading::NotYet => {
                // Looked for again where the pose puts the prism, once in a while.
                if unseen_since
                    .is_some_and(|at| now.saturating_duration_since(at) >= settings.relock_every)
                {
                    unseen_since = Some(now);
                    tcp = prism_now(robot, sink)?;
                    lock_on(
                        station,
                        &localized.pose,
                        [tcp.x, tcp.y, tcp.z],
                        settings.window,
                        sink,
                    )?;
                }
                continue;
            }
            Reading::Repeat => continue,
        };
        unseen_since = None;
        outcome.samples += 1;
        let o = sample.observation;
        let sd = o.sd.unwrap_or(f64::NAN);
        let before = tcp;
        tcp = prism_now(robot, sink)?;
        at_rest_reads = if (tcp - before).norm() < settings.at_rest {
            at_rest_reads + 1
        } else {
            0
        };
        // Tested only when the arm rested over two reads: the measurement, taken at most a
        // tracking period before the reading that brought it, lies in that span.
        if at_rest_reads < 2 || !sd.is_finite() {
            outcome.moving += 1;
            continue;
        }
        let observation = PolarObservation::new(o.hz, o.v, sd);
        let predicted = localized.pose.transform_point(&tcp);
        let shift_sample = ShiftSample {
            residual: observation.to_cartesian() - predicted,
            covariance: settings.tracking.covariance(&observation),
            rotation_jacobian: -skew(&(localized.pose.rotation() * tcp)),
        };
        let verdict = detector.push(&shift_sample).map_err(test)?;
        if !matches!(verdict, ShiftVerdict::Reference { .. }) {
            outcome.tested += 1;
        }
        let ShiftVerdict::Shifted(event) = verdict else {
            continue;
        };
        let report = shift_report(&event, detector.threshold(), sample.device_ms, {
            clock().saturating_duration_since(started).as_secs_f64()
        });
        sink.record(Record::BaseShift(report.clone()))?;
        outcome.events.push(report);
        if settings.on_shift == OnShift::Stop {
            robot.stop().map_err(robot_failure)?;
            outcome.ended = MonitorEnd::ArmStopped;
            break;
        }
        // The base's new place is the one watched from now on.
        detector.restart();
    }
    station.stop_tracking().map_err(station_failure)?;
    outcome.watched_s = clock().saturating_duration_since(started).as_secs_f64();
    Ok(outcome)
}

/// The prism's position now, base frame: the controller's TCP.
fn prism_now<R: RobotController>(
    robot: &mut R,
    sink: &mut dyn Sink,
) -> Result<Vector3<f64>, ProcedureError> {
    sink.checkpoint()?;
    let pose = robot.tcp_pose().map_err(robot_failure)?;
    Ok(vector(&pose.pose.translation))
}

/// An event in millimetres, with its horizontal size and 1σ.
fn shift_report(
    event: &tsloc_solver::shift::ShiftEvent,
    threshold: f64,
    device_ms: i64,
    t: f64,
) -> ShiftReport {
    let s = event.shift * 1e3;
    let horizontal: Matrix3<f64> = event.covariance * 1e6;
    ShiftReport {
        shift_mm: [s.x, s.y, s.z],
        horizontal_mm: s.xy().norm(),
        horizontal_sigma_mm: tsloc_solver::horizontal_sigma(&horizontal),
        samples: event.samples,
        statistic: event.statistic,
        threshold,
        device_ms,
        t,
    }
}
