//! Tracking one move, sans-IO: fed the controller's KEY messages, failures and RTDE samples with
//! the host time, it walks started → finished → settled, each phase with its own deadline, and
//! ends with the settled pose or the reason it could not.
//!
//! "Finished" is the controller's `PROGRAM_XXX_STOPPED` for this program, confirmed by an RTDE
//! sample with no program running — never the distance to the target.

use core::fmt;

use tsloc_time::{Duration, Instant};

use crate::controller::{
    FrameId, MoveReport, Phase, PhaseClock, Pose, SafetyState, Settle, SettleWindow, StampedPose,
};
pub use crate::controller::{MAX_SETTLE_SAMPLES, PhaseTimeouts, expected_duration};
use crate::primary::{PROGRAM_STARTED, PROGRAM_STOPPED};
use crate::ur::recipe::{UrSample, safety_state};

/// Why a move did not end settled.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MoveError {
    /// A phase ran past its deadline.
    Timeout {
        /// The phase.
        phase: Phase,
        /// Host time waited in that phase, ms.
        waited_ms: u64,
    },
    /// A protective stop during the move.
    ProtectiveStop {
        /// The phase it happened in.
        phase: Phase,
    },
    /// An emergency stop during the move.
    EmergencyStop {
        /// The phase it happened in.
        phase: Phase,
    },
    /// Another safety stop (raw `safety_status_bits`).
    SafetyStop {
        /// The phase it happened in.
        phase: Phase,
        /// Raw bits.
        bits: u32,
    },
    /// The program raised a URScript runtime exception.
    RuntimeException {
        /// Line in the program.
        line: i32,
        /// Column.
        column: i32,
    },
    /// The controller reported an error code (e.g. C210) at report level ≥ 2.
    ControllerError {
        /// Code.
        code: i32,
        /// Report level.
        level: i32,
    },
    /// The settle rule asks for more samples than [`MAX_SETTLE_SAMPLES`], or none.
    BadSettleRule,
    /// C210: the primary interface refuses programs (the controller is not in remote control,
    /// or the primary client interface service is off).
    RemoteControlOff,
}

/// C210, "primary interface is read-only, scripts cannot be executed".
pub const C210_READ_ONLY: i32 = 210;

/// Whether an error code ends a move: C210 always (no program of ours will run); otherwise a
/// report level of warning (2) or worse, never the developer levels DEVL_* (128–133) the
/// controller logs for its own developers (UR client library, `ReportLevel`).
pub fn fails_move(code: i32, level: i32) -> bool {
    code == C210_READ_ONLY || (2..128).contains(&level)
}

impl fmt::Display for MoveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MoveError::Timeout { phase, waited_ms } => {
                write!(f, "timed out waiting for {phase} after {waited_ms} ms")
            }
            MoveError::ProtectiveStop { phase } => write!(f, "protective stop during {phase}"),
            MoveError::EmergencyStop { phase } => write!(f, "emergency stop during {phase}"),
            MoveError::SafetyStop { phase, bits } => {
                write!(
                    f,
                    "safety stop during {phase} (safety_status_bits {bits:#06x})"
                )
            }
            MoveError::RuntimeException { line, column } => {
                write!(
                    f,
                    "URScript runtime exception at line {line}, column {column}"
                )
            }
            MoveError::ControllerError { code, level } => {
                write!(f, "controller error C{code} (report level {level})")
            }
            MoveError::RemoteControlOff => write!(
                f,
                "controller error C210: the primary interface refuses programs; switch the teach pendant to Remote Control (e-Series) and enable the Primary Client Interface under Settings → Security → Services"
            ),
            MoveError::BadSettleRule => write!(
                f,
                "settle rule must ask for 1 to {MAX_SETTLE_SAMPLES} samples"
            ),
        }
    }
}

impl core::error::Error for MoveError {}

/// Something the controller said during the move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MoveEvent<'a> {
    /// A primary-interface KEY message.
    Key {
        /// Title, e.g. `PROGRAM_XXX_STARTED`.
        title: &'a str,
        /// Text: the program name for program keys.
        text: &'a str,
    },
    /// A runtime exception of the running program.
    RuntimeException {
        /// Line.
        line: i32,
        /// Column.
        column: i32,
    },
    /// An error-code message.
    ErrorCode {
        /// Code.
        code: i32,
        /// Report level.
        level: i32,
    },
    /// An RTDE sample.
    Sample(&'a UrSample),
}

/// Where a move stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// Still waiting for this phase.
    Waiting(Phase),
    /// Settled.
    Done(MoveReport),
}

/// The state of one move.
#[derive(Debug, Clone)]
pub struct MoveTracker {
    program: heapless::String<32>,
    commanded: Pose,
    clock: PhaseClock,
    stop_seen: bool,
    window: SettleWindow,
    last_time: Option<f64>,
}

impl MoveTracker {
    /// Starts tracking `program`, sent at host time `now`, moving to `commanded` over
    /// `expected` (see [`expected_duration`]).
    pub fn new(
        program: &str,
        commanded: Pose,
        settle: Settle,
        timeouts: PhaseTimeouts,
        expected: Duration,
        now: Instant,
    ) -> Result<Self, MoveError> {
        let window = SettleWindow::new(settle).ok_or(MoveError::BadSettleRule)?;
        let mut name = heapless::String::new();
        name.push_str(program)
            .map_err(|_| MoveError::BadSettleRule)?;
        Ok(Self {
            program: name,
            commanded,
            clock: PhaseClock::new(timeouts, expected, settle.dwell_ms, now),
            stop_seen: false,
            window,
            last_time: None,
        })
    }

    /// The phase being waited for.
    pub fn phase(&self) -> Phase {
        self.clock.phase()
    }

    /// The host time at which the current phase times out ([`MoveTracker::poll`] fails from
    /// then on): a shell sleeps until an event arrives or this passes.
    pub fn deadline(&self) -> Instant {
        self.clock.deadline()
    }

    /// Checks the current phase's deadline at host time `now`.
    pub fn poll(&self, now: Instant) -> Result<Progress, MoveError> {
        self.clock
            .check(now)
            .map(Progress::Waiting)
            .map_err(|(phase, waited)| MoveError::Timeout {
                phase,
                waited_ms: waited.as_millis(),
            })
    }

    /// Feeds one event received at host time `now`.
    pub fn on_event(&mut self, event: MoveEvent<'_>, now: Instant) -> Result<Progress, MoveError> {
        match event {
            MoveEvent::Key { title, text } if text.trim() == self.program.as_str() => {
                if title == PROGRAM_STARTED && self.clock.phase() == Phase::Started {
                    self.clock.enter(Phase::Finished, now);
                } else if title == PROGRAM_STOPPED && self.clock.phase() <= Phase::Finished {
                    // A stop before its start was seen still means the program ran and ended.
                    self.stop_seen = true;
                    self.clock.enter(Phase::Finished, now);
                }
            }
            MoveEvent::Key { .. } => {}
            MoveEvent::RuntimeException { line, column } => {
                return Err(MoveError::RuntimeException { line, column });
            }
            MoveEvent::ErrorCode { code, level } if fails_move(code, level) => {
                return Err(if code == C210_READ_ONLY {
                    MoveError::RemoteControlOff
                } else {
                    MoveError::ControllerError { code, level }
                });
            }
            MoveEvent::ErrorCode { .. } => {}
            MoveEvent::Sample(sample) => return self.on_sample(sample, now),
        }
        self.poll(now)
    }

    fn on_sample(&mut self, s: &UrSample, now: Instant) -> Result<Progress, MoveError> {
        let phase = self.clock.phase();
        match safety_state(s.safety_status_bits) {
            SafetyState::Normal => {}
            SafetyState::ProtectiveStop => return Err(MoveError::ProtectiveStop { phase }),
            SafetyState::EmergencyStop => return Err(MoveError::EmergencyStop { phase }),
            SafetyState::OtherStop => {
                return Err(MoveError::SafetyStop {
                    phase,
                    bits: s.safety_status_bits,
                });
            }
        }
        if self.last_time.is_some_and(|t| s.timestamp <= t) {
            // A repeated package says nothing new about stillness.
            return self.poll(now);
        }
        self.last_time = Some(s.timestamp);
        if self.clock.phase() == Phase::Finished && self.stop_seen && !s.program_running() {
            self.clock.enter(Phase::Settled, now);
        }
        if self.clock.phase() == Phase::Settled {
            let (linear, angular) = s.speeds();
            if self.window.feed(s.timestamp, s.pose(), linear, angular) {
                return Ok(Progress::Done(self.report(s, now)));
            }
        }
        self.poll(now)
    }

    fn report(&self, last: &UrSample, now: Instant) -> MoveReport {
        let (mean, spread) = self.window.statistics().unwrap_or((last.pose(), [0.0; 6]));
        MoveReport {
            commanded: self.commanded,
            reached: StampedPose {
                frame: FrameId::ControllerBase,
                pose: mean,
                controller_time: Some(last.timestamp),
                host_time_ms: Some(now.as_millis()),
            },
            spread,
            samples: self.window.len() as u16,
        }
    }
}
