//! Tracking one move of the RAPID move server, sans-IO: fed what the controller reports (the
//! server's request counters, RAPID execution, the motors, new event-log errors) and TCP pose
//! samples with their times, it walks started → finished → settled, each phase with its own
//! host-time deadline (the same [`PhaseTimeouts`] as the UR tracker), and ends with the
//! settled pose or the reason it could not.
//!
//! "Finished" is the server's `tsloc_done` reaching this move's request number — MoveL with a
//! fine point returns only once the arm stands at it — never the distance to the target.
//! "Settled" is the vendor-neutral [`SettleWindow`] over samples that carry no speed (RWS
//! robtargets, EGM poses): the speed is the displacement over at least [`SPEED_BASELINE_S`].

use core::fmt;

use tsloc_time::{Duration, Instant};

use crate::abb::rws::EventLogEntry;
pub use crate::controller::PhaseTimeouts;
use crate::controller::{
    FrameId, MoveReport, Phase, PhaseClock, Pose, Settle, SettleWindow, StampedPose,
};

/// Shortest time between the two samples a speed is taken from, seconds: long enough that
/// micrometre jitter of a standing arm reads as far less than the settle rule's 0.1 mm/s.
pub const SPEED_BASELINE_S: f64 = 0.2;

/// Samples the speed estimate keeps (250 Hz EGM over [`SPEED_BASELINE_S`] needs 50).
const SPEED_HISTORY: usize = 96;

/// Linear and angular speed of a pose stream from samples at least a baseline apart.
#[derive(Debug, Clone, Default)]
pub struct SpeedEstimate {
    history: heapless::Deque<(f64, Pose), SPEED_HISTORY>,
}

/// The angle of the rotation between two unit quaternions, radians.
fn angle_between(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().abs();
    2.0 * libm::acos(dot.min(1.0))
}

impl SpeedEstimate {
    /// Adds the sample at `time` (s) and returns the speeds (m/s, rad/s) over the newest
    /// sample at least [`SPEED_BASELINE_S`] older; `None` until the history is that long, or
    /// when time does not move forward.
    pub fn push(&mut self, time: f64, pose: Pose) -> Option<(f64, f64)> {
        if self.history.back().is_some_and(|(t, _)| time <= *t) {
            return None;
        }
        if self.history.is_full() {
            self.history.pop_front();
        }
        let _ = self.history.push_back((time, pose));
        let (t0, p0) = self
            .history
            .iter()
            .rev()
            .find(|(t, _)| time - t >= SPEED_BASELINE_S)?;
        let dt = time - t0;
        let d: f64 = (0..3)
            .map(|k| {
                let d = pose.translation[k] - p0.translation[k];
                d * d
            })
            .sum::<f64>();
        Some((
            libm::sqrt(d) / dt,
            angle_between(&pose.rotation, &p0.rotation) / dt,
        ))
    }

    /// Forgets every sample (a new move).
    pub fn clear(&mut self) {
        self.history.clear();
    }
}

/// What the RAPID move server and the controller say at one poll.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServerState {
    /// `tsloc_started`.
    pub started: f64,
    /// `tsloc_done`.
    pub done: f64,
    /// `tsloc_error` (ERRNO of a failed move, 0 none).
    pub error: f64,
    /// RAPID execution is running.
    pub running: bool,
    /// The controller is in `motoron`.
    pub motors_on: bool,
}

/// Something observed during the move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AbbMoveEvent<'a> {
    /// A poll of the server and the controller.
    Server(ServerState),
    /// Event-log errors (type 3) logged since the move was sent.
    Errors(&'a [EventLogEntry]),
    /// A TCP pose sample at `time` s (the EGM time stamp, or the host time of an RWS read).
    Sample {
        /// Time, seconds.
        time: f64,
        /// The pose.
        pose: Pose,
    },
}

/// Why a move did not end settled.
#[derive(Debug, Clone, PartialEq)]
pub enum AbbMoveError {
    /// A phase ran past its deadline.
    Timeout {
        /// The phase.
        phase: Phase,
        /// Host time waited in it, ms.
        waited_ms: u64,
    },
    /// The controller logged an error: the newest one's code and title.
    ExecutionError {
        /// The phase.
        phase: Phase,
        /// Event code (e.g. 50204 motion supervision).
        code: u32,
        /// Its title.
        title: heapless::String<96>,
    },
    /// RAPID stopped before the move was done, with no error logged.
    RapidStopped {
        /// The phase.
        phase: Phase,
        /// `tsloc_error`, when the server set one.
        errno: Option<i64>,
    },
    /// The motors went off (an emergency or guard stop, or the enabling device).
    MotorsOff {
        /// The phase.
        phase: Phase,
    },
    /// The settle rule asks for none or too many samples.
    BadSettleRule,
}

impl fmt::Display for AbbMoveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AbbMoveError::Timeout { phase, waited_ms } => {
                write!(f, "timed out waiting for {phase} after {waited_ms} ms")
            }
            AbbMoveError::ExecutionError { phase, code, title } => {
                write!(
                    f,
                    "RAPID execution error during {phase}: event {code} \"{title}\""
                )
            }
            AbbMoveError::RapidStopped { phase, errno } => {
                write!(f, "RAPID execution stopped during {phase}")?;
                match errno {
                    Some(e) => write!(f, " (tsloc_error = ERRNO {e})"),
                    None => Ok(()),
                }
            }
            AbbMoveError::MotorsOff { phase } => write!(f, "motors off during {phase}"),
            AbbMoveError::BadSettleRule => write!(
                f,
                "settle rule must ask for 1 to {} samples",
                crate::controller::MAX_SETTLE_SAMPLES
            ),
        }
    }
}

impl core::error::Error for AbbMoveError {}

/// Where a move stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AbbProgress {
    /// Waiting for this phase.
    Waiting(Phase),
    /// Settled.
    Done(MoveReport),
}

/// The state of one move.
#[derive(Debug, Clone)]
pub struct AbbMoveTracker {
    request: f64,
    commanded: Pose,
    clock: PhaseClock,
    window: SettleWindow,
    speeds: SpeedEstimate,
}

impl AbbMoveTracker {
    /// Starts tracking request number `request`, triggered at host time `now`, expected to
    /// take `expected`.
    pub fn new(
        request: f64,
        commanded: Pose,
        settle: Settle,
        timeouts: PhaseTimeouts,
        expected: Duration,
        now: Instant,
    ) -> Result<Self, AbbMoveError> {
        Ok(Self {
            request,
            commanded,
            clock: PhaseClock::new(timeouts, expected, settle.dwell_ms, now),
            window: SettleWindow::new(settle).ok_or(AbbMoveError::BadSettleRule)?,
            speeds: SpeedEstimate::default(),
        })
    }

    /// The phase waited for.
    pub fn phase(&self) -> Phase {
        self.clock.phase()
    }

    /// The request number followed.
    pub fn request(&self) -> f64 {
        self.request
    }

    /// Starts the settle over: the speed history and the settle window forgotten. For a
    /// change of the samples' source (EGM's controller clock, RWS reads stamped with the host
    /// clock), whose times must not meet in one speed or one dwell.
    pub fn restart_settle(&mut self) {
        self.speeds.clear();
        self.window.restart();
    }

    /// The host time at which the current phase times out.
    pub fn deadline(&self) -> Instant {
        self.clock.deadline()
    }

    /// Checks the current phase's deadline at host time `now`.
    pub fn poll(&self, now: Instant) -> Result<AbbProgress, AbbMoveError> {
        self.clock
            .check(now)
            .map(AbbProgress::Waiting)
            .map_err(|(phase, waited)| AbbMoveError::Timeout {
                phase,
                waited_ms: waited.as_millis(),
            })
    }

    /// Feeds one observation made at host time `now`.
    pub fn on_event(
        &mut self,
        event: AbbMoveEvent<'_>,
        now: Instant,
    ) -> Result<AbbProgress, AbbMoveError> {
        let phase = self.clock.phase();
        match event {
            AbbMoveEvent::Errors(errors) => {
                if let Some(e) = errors
                    .iter()
                    .filter(|e| e.msgtype >= 3)
                    .max_by_key(|e| e.seqnum)
                {
                    return Err(AbbMoveError::ExecutionError {
                        phase,
                        code: e.code,
                        title: crate::controller::truncated(&e.title),
                    });
                }
            }
            AbbMoveEvent::Server(s) => {
                if !s.motors_on {
                    return Err(AbbMoveError::MotorsOff { phase });
                }
                let done = s.done >= self.request;
                if !done && !s.running {
                    return Err(AbbMoveError::RapidStopped {
                        phase,
                        errno: (s.error != 0.0).then_some(s.error as i64),
                    });
                }
                if phase == Phase::Started && (s.started >= self.request || done) {
                    self.clock.enter(Phase::Finished, now);
                }
                if self.clock.phase() == Phase::Finished && done {
                    self.clock.enter(Phase::Settled, now);
                }
            }
            AbbMoveEvent::Sample { time, pose } => {
                if self.clock.phase() != Phase::Settled {
                    self.speeds.clear();
                    return self.poll(now);
                }
                if let Some((linear, angular)) = self.speeds.push(time, pose)
                    && self.window.feed(time, pose, linear, angular)
                {
                    return Ok(AbbProgress::Done(self.report(pose, time, now)));
                }
            }
        }
        self.poll(now)
    }

    fn report(&self, last: Pose, time: f64, now: Instant) -> MoveReport {
        let (mean, spread) = self.window.statistics().unwrap_or((last, [0.0; 6]));
        MoveReport {
            commanded: self.commanded,
            reached: StampedPose {
                frame: FrameId::ControllerBase,
                pose: mean,
                controller_time: Some(time),
                host_time_ms: Some(now.as_millis()),
            },
            spread,
            samples: self.window.len() as u16,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64) -> Pose {
        Pose {
            translation: [x, 0.0, 0.5],
            rotation: [0.0, 1.0, 0.0, 0.0],
        }
    }

    fn server(started: f64, done: f64) -> AbbMoveEvent<'static> {
        AbbMoveEvent::Server(ServerState {
            started,
            done,
            error: 0.0,
            running: true,
            motors_on: true,
        })
    }

    fn at(ms: u64) -> Instant {
        Instant::from_millis(ms)
    }

    fn ms(ms: u64) -> Duration {
        Duration::from_millis(ms)
    }

    fn tracker() -> AbbMoveTracker {
        AbbMoveTracker::new(
            3.0,
            pose(0.4),
            Settle::default(),
            PhaseTimeouts::default(),
            ms(1000),
            at(0),
        )
        .unwrap()
    }

    #[test]
    fn started_finished_settled_in_order_with_samples_only_after_the_finish() {
        let mut t = tracker();
        assert_eq!(
            t.on_event(server(2.0, 2.0), at(10)),
            Ok(AbbProgress::Waiting(Phase::Started))
        );
        // A sample before the finish says nothing about the settle.
        let _ = t.on_event(
            AbbMoveEvent::Sample {
                time: 0.0,
                pose: pose(0.4),
            },
            at(10),
        );
        assert_eq!(
            t.on_event(server(3.0, 2.0), at(20)),
            Ok(AbbProgress::Waiting(Phase::Finished))
        );
        assert_eq!(
            t.on_event(server(3.0, 3.0), at(900)),
            Ok(AbbProgress::Waiting(Phase::Settled))
        );
        let mut done = None;
        for k in 0..400u32 {
            let time = 1.0 + f64::from(k) * 0.004;
            // 2 µm of jitter: still.
            let jitter = if k % 2 == 0 { 2e-6 } else { -2e-6 };
            if let Ok(AbbProgress::Done(r)) = t.on_event(
                AbbMoveEvent::Sample {
                    time,
                    pose: pose(0.4 + jitter),
                },
                at(1000 + u64::from(k)),
            ) {
                done = Some((k, r));
                break;
            }
        }
        let (k, r) = done.expect("settled");
        // Baseline 0.2 s (50 samples), dwell 0.5 s (125 samples), then 10 samples.
        assert!((170..=190).contains(&k), "{k}");
        assert_eq!(r.samples, 10);
        assert!((r.reached.pose.translation[0] - 0.4).abs() < 3e-6);
    }

    #[test]
    fn a_moving_arm_does_not_settle_and_errors_end_the_move() {
        let mut t = tracker();
        let _ = t.on_event(server(3.0, 3.0), at(10));
        for k in 0..400u32 {
            let time = f64::from(k) * 0.004;
            // 1 mm/s: over the 0.1 mm/s rule.
            let r = t.on_event(
                AbbMoveEvent::Sample {
                    time,
                    pose: pose(0.4 + time * 1e-3),
                },
                at(10 + u64::from(k)),
            );
            assert!(
                matches!(r, Ok(AbbProgress::Waiting(Phase::Settled))),
                "{r:?}"
            );
        }
        let mut t = tracker();
        let stopped = AbbMoveEvent::Server(ServerState {
            started: 3.0,
            done: 2.0,
            error: 41617.0,
            running: false,
            motors_on: true,
        });
        assert_eq!(
            t.on_event(stopped, at(10)),
            Err(AbbMoveError::RapidStopped {
                phase: Phase::Started,
                errno: Some(41617)
            })
        );
        let mut t = tracker();
        let entry = EventLogEntry {
            seqnum: 7,
            msgtype: 3,
            code: 50204,
            timestamp: "".into(),
            title: "Motion supervision".into(),
            description: "".into(),
        };
        let info = EventLogEntry {
            msgtype: 1,
            seqnum: 8,
            code: 10012,
            ..entry.clone()
        };
        assert!(matches!(
            t.on_event(AbbMoveEvent::Errors(&[entry, info]), at(10)),
            Err(AbbMoveError::ExecutionError { code: 50204, .. })
        ));
        let t = tracker();
        assert!(matches!(
            t.poll(at(3_002)),
            Err(AbbMoveError::Timeout {
                phase: Phase::Started,
                ..
            })
        ));
    }
}
