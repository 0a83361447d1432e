//! Localising while the arm moves (continuous tracking): the prism is measured once at the
//! sweep's first point, the instrument locks onto it and starts its tracking programme, the
//! arm sweeps through the other points without stopping to be measured while the station's
//! stream is read as fast as the link allows and the controller's pose stream is followed; both
//! device clocks are mapped onto the host's from the exchanges themselves, and the kinematic
//! registration gives the base pose with the time offset left between the two clocks.
//!
//! Every station sample, gap and lost lock and every streamed pose goes to the sink as it comes,
//! so that nothing measured is lost; a failure or a stop request stops the arm before anything
//! else happens.

use tsloc_robot::controller::{Motion, Pose as RobotPose, Settle};
use tsloc_robot::stream::{MotionProgress, MotionSample, PoseStream};
use tsloc_solver::kinematic::{
    KinematicConfig, KinematicFit, TrackSample, TrackedObservation, register_kinematic,
};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Base, PolarObservation, Pose, Station};
use tsloc_station::tracking::{TrackingStation, TrackingStream};
use tsloc_time::clock_map::{ClockError, ClockMap, ClockMapConfig, Exchange, Mapping};
use tsloc_time::{Duration, Instant};

use super::error::{ProcedureError, SweepError, robot_failure, station_failure};
use super::measure::{MeasureSettings, Overlap, measure_robot_points, sharpened_aim};
use super::record::{Measured, Record, Sink};
use super::tracked::{Reading, journal_reading, lock_on};

/// Exchanges each clock mapping keeps (the whole of a sweep at 500 Hz for 16 s).
const MAP_CAPACITY: usize = 8192;

/// How a line of a sweep ends: once the arm has stopped (nothing is measured at rest there, so
/// there is nothing to wait or average for).
pub const SWEEP_SETTLE: Settle = Settle {
    max_speed: 1e-3,
    max_angular_speed: 1e-2,
    dwell_ms: 0,
    samples: 1,
};

/// How a sweep is made.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSettings {
    /// The prism's path, base frame, metres: measured statically and locked onto at the first
    /// point, swept through the others in straight lines.
    pub waypoints: Vec<Vector3<f64>>,
    /// The sweep's speed and acceleration (its settle rule ends each straight line).
    pub motion: Motion,
    /// The instrument's tracking rate, Hz (a step of more than 1.5 periods is a gap).
    pub rate_hz: f64,
    /// The kinematic registration: the tracking programme's noise, the timing term, the error
    /// the samples of one straight line share, the tests.
    pub kinematic: KinematicConfig,
    /// Readings taken with the arm at rest at the first point before it moves (they start the
    /// station's clock mapping).
    pub readings_at_rest: usize,
    /// After each straight line from the second on, the last excepted, the samples so far are
    /// fitted and the pose recorded ([`Record::Refined`]) for whoever follows the sweep (ROS 2
    /// publishes it); the arm waits at the waypoint for the fit.
    pub refine: bool,
}

/// What a sweep gave.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepLocalization {
    /// The kinematic registration.
    pub fit: KinematicFit,
    /// Whether its global χ² test passed at the configuration's level.
    pub chi2_passed: bool,
    /// The point measured statically at the sweep's start.
    pub start: Measured,
    /// Station samples (new measurements) read.
    pub samples: usize,
    /// Readings that repeated a measurement (nothing new yet).
    pub repeats: u32,
    /// Gaps in the stream: the sample before, measurements missed.
    pub gaps: Vec<(u32, u32)>,
    /// Times the lock was lost.
    pub lock_losses: usize,
    /// Pose samples streamed by the controller.
    pub robot_samples: usize,
    /// The station's clock on the host's.
    pub station_clock: Mapping,
    /// The controller's clock on the host's.
    pub robot_clock: Mapping,
    /// The time mapping the fit settled on, at the middle sample it fitted (an earlier sweep's
    /// in a fit with those): its station stamp (ms) and the controller time it was paired with
    /// (s).
    pub pairing: (f64, f64),
    /// The sweeps fitted together: this one and the earlier ones given to
    /// [`localize_tracking_after`].
    pub sweeps: usize,
    /// What this sweep read, for a later sweep's fit with it.
    pub recordings: SweepRecordings,
}

/// What one sweep read — the station's samples, the controller's pose samples and the straight
/// line each came in — kept so that a later sweep of the same session (a second round) can be
/// fitted with it, on the clock mappings both share.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SweepRecordings {
    kept: Vec<Kept>,
    robot: Vec<MotionSample>,
    /// The straight line under way when each pose sample was drained (0 before the first).
    robot_lines: Vec<u32>,
}

/// Both device clocks mapped onto the host's, kept from one sweep to the next for a whole
/// session: the longer the mapping runs, the better it knows each clock's drift.
#[derive(Debug, Clone)]
pub struct DeviceClocks {
    station: ClockMap<MAP_CAPACITY>,
    robot: ClockMap<MAP_CAPACITY>,
    late: u32,
}

impl DeviceClocks {
    /// Both clocks unmapped, each mapping fitted over the last hour at most.
    pub fn new() -> Self {
        let config = ClockMapConfig {
            window: Duration::from_secs(3600),
            ..ClockMapConfig::default()
        };
        // The configuration is a valid one: the maps cannot be refused.
        let map = || ClockMap::new(config).unwrap_or_else(|_| unreachable!());
        Self {
            station: map(),
            robot: map(),
            late: 0,
        }
    }

    /// The station's clock on the host's, once mapped.
    pub fn station(&self) -> Option<Mapping> {
        self.station.mapping()
    }

    /// The controller's clock on the host's, once mapped.
    pub fn robot(&self) -> Option<Mapping> {
        self.robot.mapping()
    }

    /// Pose samples the controller's link delivered late (older than the drain before them),
    /// left out of the controller's mapping.
    pub fn late_robot_samples(&self) -> u32 {
        self.late
    }
}

impl Default for DeviceClocks {
    fn default() -> Self {
        Self::new()
    }
}

/// One station sample kept for the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Kept {
    device_ms: f64,
    polar: PolarObservation,
}

/// Both streams as they are read: the station's bookkeeping and clock, the controller's
/// samples and clock, what was kept.
struct Streams<'c> {
    stream: TrackingStream,
    clocks: &'c mut DeviceClocks,
    /// Earlier sweeps of the session, fitted with this one.
    earlier: &'c [SweepRecordings],
    /// What this sweep has read.
    recorded: SweepRecordings,
    gaps: Vec<(u32, u32)>,
    lock_losses: usize,
    /// The lock is lost now (no sample since it was).
    lost: bool,
    /// The straight line under way (0 before the first).
    line: u32,
    /// When the last station reading and the last drain of the pose stream were sent.
    last_reading: Option<Instant>,
    last_drain: Option<Instant>,
}

fn clock_error(device: &'static str) -> impl Fn(ClockError) -> ProcedureError {
    move |error| ProcedureError::Sweep(SweepError::Clock { device, error })
}

impl Streams<'_> {
    /// The sweeps a fit of these streams is of: the earlier ones and this.
    fn sweeps(&self) -> usize {
        self.earlier.len() + 1
    }

    /// Reads the station's stream once: a new measurement is journalled, kept and given to
    /// the station's clock mapping (as an exchange from the previous reading's request, after
    /// which it was taken, to this reply); a gap or a lost lock is journalled.
    fn read_station<S: TrackingStation>(
        &mut self,
        station: &mut S,
        clock: &dyn Fn() -> Instant,
        sink: &mut dyn Sink,
    ) -> Result<(), ProcedureError> {
        let sent = clock();
        let reading = station.tracking_reading().map_err(station_failure)?;
        let received = clock();
        let since = self.last_reading.replace(sent).unwrap_or(sent);
        let event = self
            .stream
            .accept(reading)
            .map_err(|e| ProcedureError::Sweep(SweepError::Stream(e)))?;
        let sample = match journal_reading(event, sink)? {
            Reading::Sample { sample, gap } => {
                self.gaps.extend(gap);
                sample
            }
            Reading::LockLost => {
                self.lock_losses += 1;
                self.lost = true;
                return Ok(());
            }
            Reading::StillLost | Reading::NotYet | Reading::Repeat => return Ok(()),
        };
        self.lost = false;
        let o = sample.observation;
        let sd = o.sd.unwrap_or(f64::NAN);
        let device_ms = sample.device_ms as f64;
        self.clocks
            .station
            .add(Exchange {
                sent: since,
                received,
                device_ms,
            })
            .map_err(clock_error("station"))?;
        self.recorded.kept.push(Kept {
            device_ms,
            polar: PolarObservation::new(o.hz, o.v, sd),
        });
        Ok(())
    }

    /// Drains the pose stream once: every sample journalled and kept, the newest given to the
    /// controller's clock mapping (it arrived after the previous drain); the move's end, if it
    /// came.
    fn drain_robot<R: PoseStream>(
        &mut self,
        robot: &mut R,
        clock: &dyn Fn() -> Instant,
        sink: &mut dyn Sink,
    ) -> Result<MotionProgress, ProcedureError> {
        let drained = clock();
        let recorded = &mut self.recorded;
        let before = recorded.robot.len();
        let progress = robot
            .poll_motion(&mut |s| recorded.robot.push(s))
            .map_err(robot_failure)?;
        let since = self.last_drain.replace(drained).unwrap_or(drained);
        recorded.robot_lines.resize(recorded.robot.len(), self.line);
        let fresh = recorded.robot.get(before..).unwrap_or(&[]);
        for s in fresh {
            let [x, y, z] = s.pose.translation;
            sink.record(Record::Streamed {
                controller_time: s.controller_time,
                position: [x, y, z],
                velocity: [s.velocity[0], s.velocity[1], s.velocity[2]],
            })?;
        }
        if let Some(newest) = fresh.last()
            && since < drained
        {
            let taken = self.clocks.robot.add(Exchange {
                sent: since,
                received: drained,
                device_ms: newest.controller_time * 1e3,
            });
            match taken {
                // Older than the mapping puts it: the link held it back (its delay is not
                // bounded by the drain before), which is no step of the controller's clock.
                Err(ClockError::Jump {
                    expected_ms,
                    device_ms,
                }) if device_ms < expected_ms => self.clocks.late += 1,
                other => {
                    other.map_err(clock_error("robot"))?;
                }
            }
        }
        Ok(progress)
    }
}

/// Measures the prism at the first waypoint, locks onto it, sweeps through the others while
/// both streams are read, stops tracking and registers kinematically. `clock` is the host
/// clock every instant is taken from (the same for both devices); `clocks` the devices'
/// mappings onto it, carried on from earlier sweeps of the session.
#[allow(clippy::too_many_arguments)]
pub fn localize_tracking<S: TrackingStation + Send, R: PoseStream>(
    station: &mut S,
    robot: &mut R,
    guess: &Pose<Base, Station>,
    sweep: &SweepSettings,
    measure: &MeasureSettings,
    clocks: (&dyn Fn() -> Instant, &mut DeviceClocks),
    sink: &mut dyn Sink,
) -> Result<SweepLocalization, ProcedureError> {
    localize_tracking_after(&[], station, robot, guess, sweep, measure, clocks, sink)
}

/// [`localize_tracking`] fitted with the samples of `earlier` sweeps of the same session (made
/// with the same `clocks`, the robot's base unmoved): a second round's sweep adds its lines to
/// the first's, one time offset and one set of the model's nuisances for all. Each sweep's
/// station samples are paired only with its own pose stream.
#[allow(clippy::too_many_arguments)]
pub fn localize_tracking_after<S: TrackingStation + Send, R: PoseStream>(
    earlier: &[SweepRecordings],
    station: &mut S,
    robot: &mut R,
    guess: &Pose<Base, Station>,
    sweep: &SweepSettings,
    measure: &MeasureSettings,
    (clock, clocks): (&dyn Fn() -> Instant, &mut DeviceClocks),
    sink: &mut dyn Sink,
) -> Result<SweepLocalization, ProcedureError> {
    let bad = || ProcedureError::Sweep(SweepError::BadSettings);
    let (first, path) = sweep.waypoints.split_first().ok_or_else(bad)?;
    if path.is_empty() || !(sweep.rate_hz.is_finite() && sweep.rate_hz > 0.0) {
        return Err(bad());
    }
    // A controller that cannot stream its pose is refused before anything moves.
    robot.stream_ready().map_err(robot_failure)?;
    // The first point as any static point: moved to, aimed at, acquired and measured (the
    // instrument turning while the arm moves).
    let static_settings = MeasureSettings {
        overlap: Overlap::Turn,
        ..*measure
    };
    let start = measure_robot_points(
        station,
        robot,
        core::slice::from_ref(first),
        guess,
        sweep.kinematic.noise,
        &static_settings,
        sink,
    )?
    .into_iter()
    .next()
    .ok_or(ProcedureError::NotEnoughPoints {
        measured: 0,
        needed: 1,
    })?;
    sink.checkpoint()?;
    station.start_tracking().map_err(station_failure)?;
    let mut streams = Streams {
        stream: TrackingStream::new(1e3 / sweep.rate_hz)
            .map_err(|e| ProcedureError::Sweep(SweepError::Stream(e)))?,
        clocks,
        earlier,
        recorded: SweepRecordings::default(),
        gaps: Vec::new(),
        lock_losses: 0,
        lost: false,
        line: 0,
        last_reading: None,
        last_drain: None,
    };
    // Where a lost lock is looked for again: the guess put right by the point just measured.
    let aim = sharpened_aim(guess, core::slice::from_ref(&start), sweep.kinematic.noise);
    let swept = sweep_path(
        station,
        robot,
        path,
        Relock {
            sweep,
            orientation: measure.tool_orientation,
            aim,
            window: measure.refined_window,
        },
        &mut streams,
        clock,
        sink,
    );
    // The programme and LOCK end whatever happened; the arm was stopped by the move's own
    // failure handling.
    let stopped = station.stop_tracking().map_err(station_failure);
    swept?;
    stopped?;
    finish(streams, start, sweep, sink)
}

/// The sweep itself: readings at rest, then each straight line with both streams read until
/// the move has settled. A failure stops the arm.
fn sweep_path<S: TrackingStation, R: PoseStream>(
    station: &mut S,
    robot: &mut R,
    path: &[Vector3<f64>],
    Relock {
        sweep,
        orientation,
        aim,
        window,
    }: Relock<'_>,
    streams: &mut Streams<'_>,
    clock: &dyn Fn() -> Instant,
    sink: &mut dyn Sink,
) -> Result<(), ProcedureError> {
    for _ in 0..sweep.readings_at_rest {
        sink.checkpoint()?;
        streams.read_station(station, clock, sink)?;
    }
    for (line, point) in (1..).zip(path) {
        sink.checkpoint()?;
        streams.line = line;
        let target = RobotPose {
            translation: [point.x, point.y, point.z],
            rotation: orientation,
        };
        robot
            .start_linear(&target, &sweep.motion)
            .map_err(robot_failure)?;
        streams.last_drain = None;
        let report = loop {
            let step = sink
                .checkpoint()
                .and_then(|()| streams.read_station(station, clock, sink))
                .and_then(|()| streams.drain_robot(robot, clock, sink));
            match step {
                Ok(MotionProgress::Moving) => {}
                Ok(MotionProgress::Done(report)) => break report,
                Err(e) => {
                    let _ = robot.stop();
                    return Err(e);
                }
            }
        };
        let reached = report.reached.pose.translation;
        sink.record(Record::moved(target.translation, &report))?;
        // Lost on the way (out of sight, too fast, too close): with the arm at rest, the
        // prism is aimed at where the pose puts it, acquired and locked onto again.
        if streams.lost {
            lock_on(station, &aim, reached, window, sink)?;
        }
        // The pose so far, once two lines can show it; the last line's is the sweep's own.
        // A fit that fails here (too little motion yet) is no failure of the sweep.
        let lines = path.len() as u32;
        if sweep.refine
            && line >= 2
            && line < lines
            && let Ok(so_far) = fit_so_far(streams, sweep)
        {
            let fit = &so_far.fit;
            sink.record(Record::Refined {
                line,
                lines,
                pose: Box::new(fit.pose),
                points: fit.used,
                sweeps: streams.sweeps(),
                chi2_passed: so_far.chi2_passed,
                time_offset_ms: fit.time_offset * 1e3,
                time_offset_sigma_ms: fit.time_offset_sigma * 1e3,
            })?;
        }
    }
    Ok(())
}

/// What the sweep needs besides its path: its settings, the tool's orientation, and where
/// and how widely a lost lock is looked for again.
struct Relock<'a> {
    sweep: &'a SweepSettings,
    orientation: [f64; 4],
    aim: Pose<Base, Station>,
    window: f64,
}

/// A pose sample faster than this (m/s) is the arm moving.
const MOVING_SPEED: f64 = 1e-3;

/// When each straight line's move began on the host clock, in order: the last pose sample at
/// rest before the first moving one streamed while the line was under way (its first sample
/// when it never moved). `timed`: each pose sample's host time, line and whether it moved.
fn line_starts(timed: &[(f64, u32, bool)]) -> Vec<f64> {
    let lines = timed.iter().map(|(_, line, _)| *line).max().unwrap_or(0);
    (1..=lines)
        .filter_map(|line| {
            let first = timed.iter().position(|(_, l, _)| *l == line)?;
            let moving = timed
                .iter()
                .enumerate()
                .skip(first)
                .find(|(_, (_, l, moving))| *l == line && *moving)
                .map_or(first, |(at, _)| at);
            let at_rest = moving.saturating_sub(1);
            timed.get(at_rest).map(|(t, _, _)| *t)
        })
        .collect()
}

/// How near the junction of two sweeps' pose streams a station sample is left out of their
/// joint fit, seconds: more than any time offset and lag the fit could find (tens of ms), so
/// that none is paired across the gap between the sweeps (each sweep ends and begins at rest:
/// a few samples at rest are lost).
const JUNCTION_GUARD_S: f64 = 0.25;

/// Station samples a fit takes at most; a longer sweep is thinned evenly.
const MAX_FIT_SAMPLES: usize = tsloc_solver::kinematic::MAX_KINEMATIC_SAMPLES;

/// The kinematic registration of the samples read so far, on the clocks mapped so far.
struct FitSoFar {
    fit: KinematicFit,
    chi2_passed: bool,
    /// The samples fitted: each one's instrument time (ms) and observation.
    samples: Vec<(f64, TrackedObservation)>,
    station_clock: Mapping,
    robot_clock: Mapping,
}

/// Both clocks mapped, each sweep's pose stream and samples put on the host clock (the earlier
/// sweeps' first), the kinematic registration of them all.
fn fit_so_far(streams: &Streams<'_>, sweep: &SweepSettings) -> Result<FitSoFar, ProcedureError> {
    let unmapped = |device| ProcedureError::Sweep(SweepError::Unmapped { device });
    let station_clock = streams
        .clocks
        .station
        .mapping()
        .ok_or_else(|| unmapped("station"))?;
    let robot_clock = streams
        .clocks
        .robot
        .mapping()
        .ok_or_else(|| unmapped("robot"))?;
    let recorded = streams.earlier.iter().chain([&streams.recorded]);
    let mut track: Vec<TrackSample> = Vec::new();
    let mut samples: Vec<(f64, TrackedObservation)> = Vec::new();
    let mut first_group = 0u32;
    let sweeps = streams.sweeps();
    for (k, one) in recorded.enumerate() {
        // Where one sweep's pose stream ends and the next one's begins, the station samples
        // within JUNCTION_GUARD_S of the junction are left out: shifted by the time offset
        // (or the lag) they would be paired across the gap between the sweeps.
        let guard = (k > 0, k + 1 < sweeps);
        first_group =
            one.put_on_host(streams.clocks, first_group, guard, &mut track, &mut samples)?;
    }
    if track.is_empty() {
        return Err(unmapped("robot"));
    }
    let step = samples.len().div_ceil(MAX_FIT_SAMPLES).max(1);
    let samples: Vec<(f64, TrackedObservation)> = samples.into_iter().step_by(step).collect();
    let observations: Vec<TrackedObservation> = samples.iter().map(|(_, o)| *o).collect();
    let fit = register_kinematic(&track, &observations, &sweep.kinematic)
        .map_err(|e| ProcedureError::Sweep(SweepError::Kinematic(e)))?;
    let critical = tsloc_solver::stats::chi2_critical(sweep.kinematic.alpha, fit.dof as u32);
    let chi2_passed = fit.chi2 <= critical;
    Ok(FitSoFar {
        fit,
        chi2_passed,
        samples,
        station_clock,
        robot_clock,
    })
}

impl SweepRecordings {
    /// This sweep's pose samples onto `track` and its station samples within their span onto
    /// `samples`, on the host clock, its lines numbered from `first_group` on; the number after
    /// its last. `(after, before)`: another sweep's pose stream comes before this one's, after
    /// it — the samples within [`JUNCTION_GUARD_S`] of that end are left out.
    fn put_on_host(
        &self,
        clocks: &DeviceClocks,
        first_group: u32,
        (after, before): (bool, bool),
        track: &mut Vec<TrackSample>,
        samples: &mut Vec<(f64, TrackedObservation)>,
    ) -> Result<u32, ProcedureError> {
        let mut timed: Vec<(f64, u32, bool)> = Vec::with_capacity(self.robot.len());
        let from = track.len();
        for (s, line) in self.robot.iter().zip(&self.robot_lines) {
            let t = clocks
                .robot
                .to_host(s.controller_time * 1e3)
                .map_err(clock_error("robot"))?
                .host_ms
                * 1e-3;
            let velocity = Vector3::new(s.velocity[0], s.velocity[1], s.velocity[2]);
            timed.push((t, *line, velocity.norm() > MOVING_SPEED));
            // The controller's own order; a repeated stamp adds nothing.
            if track.last().is_some_and(|last| t <= last.t) {
                continue;
            }
            let [x, y, z] = s.pose.translation;
            track.push(TrackSample {
                t,
                position: Vector3::new(x, y, z),
                velocity,
            });
        }
        let lines = self.robot_lines.iter().copied().max().unwrap_or(0);
        let (Some(first), Some(last)) = (track.get(from), track.last()) else {
            return Ok(first_group + lines + 1);
        };
        let (first, last) = (first.t, last.t);
        let guard = |joined: bool| if joined { JUNCTION_GUARD_S } else { 0.0 };
        let (first, last) = (first + guard(after), last - guard(before));
        let starts = line_starts(&timed);
        for k in &self.kept {
            let t = clocks
                .station
                .to_host(k.device_ms)
                .map_err(clock_error("station"))?
                .host_ms
                * 1e-3;
            // Samples before this sweep's pose stream began (at rest, before the first line)
            // or after it ended have no prism position to pair with.
            if (first..=last).contains(&t) && k.polar.sd.is_finite() {
                samples.push((
                    k.device_ms,
                    TrackedObservation {
                        t,
                        polar: k.polar,
                        // The line whose move had begun when it was measured: its samples
                        // share the arm's error of that move (one at rest at a waypoint, read
                        // after the next line was commanded, still has the line's before).
                        group: first_group + starts.partition_point(|&start| start <= t) as u32,
                    },
                ));
            }
        }
        Ok(first_group + lines + 1)
    }
}

/// The kinematic registration of the whole sweep and its record.
fn finish(
    streams: Streams<'_>,
    start: Measured,
    sweep: &SweepSettings,
    sink: &mut dyn Sink,
) -> Result<SweepLocalization, ProcedureError> {
    let FitSoFar {
        fit,
        chi2_passed,
        samples,
        station_clock,
        robot_clock,
    } = fit_so_far(&streams, sweep)?;
    let sweeps = streams.sweeps();
    sink.record(Record::Solved {
        method: "kinematic".into(),
        points: fit.used,
        rejected: fit.rejected.iter().copied().collect(),
        chi2_passed,
    })?;
    let pairing = samples
        .get(samples.len() / 2)
        .map(|(device_ms, o)| {
            let robot_host_ms = (o.t + fit.time_offset) * 1e3;
            (*device_ms, robot_clock.to_device(robot_host_ms) * 1e-3)
        })
        .unwrap_or((f64::NAN, f64::NAN));
    Ok(SweepLocalization {
        fit,
        chi2_passed,
        start,
        samples: streams.recorded.kept.len(),
        repeats: streams.stream.repeats(),
        gaps: streams.gaps,
        lock_losses: streams.lock_losses,
        robot_samples: streams.recorded.robot.len(),
        station_clock,
        robot_clock,
        pairing,
        sweeps,
        recordings: streams.recorded,
    })
}
