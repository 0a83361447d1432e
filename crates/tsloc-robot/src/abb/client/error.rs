//! Why an ABB operation failed ([`AbbError`], with its
//! [`RobotFailureKind`](crate::controller::RobotFailureKind)) and what stopping RAPID achieved
//! ([`StopOutcome`]).

extern crate std;

#[allow(unused_imports)]
use std::prelude::rust_2024::*;

use crate::abb::rapid::{self, RapidMoveError};
use crate::abb::rws::{ControllerState, OperationMode};
use crate::abb::tracker::AbbMoveError;
use crate::controller::{Phase, REACH_TOLERANCE_M, RobotError, RobotFailureKind, distance};

use super::config::EGM_AGREEMENT_M;

/// What went wrong.
#[derive(Debug)]
#[non_exhaustive]
pub enum AbbError {
    /// No connection could be made.
    Connect(String),
    /// The connection failed or closed.
    ConnectionLost {
        /// The phase.
        phase: Phase,
        /// What was seen.
        detail: String,
    },
    /// TLS failed (a certificate not pinned, or not the pinned one).
    Tls(String),
    /// The credentials were refused.
    Unauthorized(String),
    /// The controller answered with an error status.
    Http {
        /// Method and path.
        request: String,
        /// HTTP status.
        status: u16,
        /// RobotWare's error code and message, when given.
        rws: Option<(i64, String)>,
    },
    /// An answer did not fit the representation.
    Protocol(String),
    /// The motors are not on.
    MotorsOff(ControllerState),
    /// Not in automatic mode: a remote client may not run RAPID.
    NotAuto(OperationMode),
    /// Another client holds mastership.
    MastershipHeld(String),
    /// The RAPID move server is not loaded in the task.
    ServerMissing(String),
    /// Refused before anything was sent.
    Refused(RapidMoveError),
    /// The move failed.
    Move(AbbMoveError),
    /// The EGM socket could not be opened.
    Egm(String),
    /// A stop was requested.
    Interrupted {
        /// The phase.
        phase: Phase,
        /// What stopping RAPID achieved, when a move had been triggered.
        stop: Option<StopOutcome>,
    },
    /// The pose settled from EGM is not where the controller's RWS robtarget says the TCP is
    /// (forged or misconfigured feedback): nothing was reported as reached.
    FeedbackDisagrees {
        /// EGM's settled position, m.
        egm: [f64; 3],
        /// RWS's robtarget position, m.
        rws: [f64; 3],
    },
    /// No pose stream to follow a move with: EGM is not configured (`egm_port`), or no
    /// feedback arrived in the last [`EGM_FRESH`](super::EGM_FRESH). Refused before anything
    /// was sent.
    NoPoseStream {
        /// Whether EGM is configured (then the controller sends none).
        configured: bool,
    },
    /// The EGM feedback stopped while a streamed move was under way: none for `silent_ms`.
    /// The arm is stopped (RAPID stopped) as after any failure of a move.
    StreamStopped {
        /// The phase.
        phase: Phase,
        /// How long none came, ms.
        silent_ms: u64,
        /// What stopping RAPID achieved.
        stop: StopOutcome,
    },
    /// A move was asked for while one is under way, or a move followed with none under way:
    /// whether one was.
    MoveSequence {
        /// Whether a move was under way.
        under_way: bool,
    },
    /// The move settled farther from its target than [`REACH_TOLERANCE_M`].
    OffTarget {
        /// The distance, m.
        distance_m: f64,
    },
    /// RAPID's stop (asked for by [`RobotController::stop`](crate::controller::RobotController::stop)) could not be confirmed.
    StopUnconfirmed(StopOutcome),
}

/// What stopping RAPID after an interrupted or failed move achieved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StopOutcome {
    /// RAPID's stop was acknowledged, or why it could not be.
    pub rapid_stopped: Result<(), String>,
    /// This client's session may still hold mastership (its release failed): RobotWare
    /// frees it when the session ends or times out, or an operator releases it.
    pub mastership_held: bool,
}

impl std::fmt::Display for StopOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.rapid_stopped {
            Ok(()) => f.write_str("RAPID was stopped")?,
            Err(e) => write!(
                f,
                "RAPID's stop could not be confirmed ({e}): the arm may still be moving, stop it at the controller"
            )?,
        }
        if self.mastership_held {
            f.write_str("; mastership may still be held by this client's session")?;
        }
        Ok(())
    }
}

impl std::fmt::Display for AbbError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AbbError::Connect(d) => write!(f, "cannot connect: {d}"),
            AbbError::ConnectionLost { phase, detail } => {
                write!(f, "connection lost during {phase}: {detail}")
            }
            AbbError::Tls(d) => f.write_str(d),
            AbbError::Unauthorized(d) => write!(f, "authentication refused: {d}"),
            AbbError::Http {
                request,
                status,
                rws,
            } => {
                write!(f, "{request}: HTTP {status}")?;
                match rws {
                    Some((code, msg)) => write!(f, ", RobotWare {code}: {msg}"),
                    None => Ok(()),
                }
            }
            AbbError::Protocol(d) => write!(f, "protocol error: {d}"),
            AbbError::MotorsOff(s) => write!(
                f,
                "motors are not on (controller state {}): switch them on at the controller",
                s.name()
            ),
            AbbError::NotAuto(m) => write!(
                f,
                "operation mode is {}, not AUTO: RAPID can be run remotely only in automatic mode",
                m.name()
            ),
            AbbError::MastershipHeld(d) => write!(f, "mastership refused: {d}"),
            AbbError::ServerMissing(d) => write!(
                f,
                "the RAPID move server {} is not loaded in {} ({d}): install it with `tsloc robot install --abb URL`",
                rapid::MODULE,
                rapid::TASK
            ),
            AbbError::Refused(e) => write!(f, "move refused, nothing sent: {e}"),
            AbbError::Move(e) => write!(f, "move failed: {e}"),
            AbbError::Egm(d) => write!(f, "EGM: {d}"),
            AbbError::Interrupted { phase, stop: None } => {
                write!(
                    f,
                    "interrupted during {phase}, before any move was triggered"
                )
            }
            AbbError::Interrupted {
                phase,
                stop: Some(outcome),
            } => write!(f, "interrupted during {phase}: {outcome}"),
            AbbError::FeedbackDisagrees { egm, rws } => {
                write!(
                    f,
                    "the pose settled from EGM is {:.1} mm from the controller's RWS robtarget (more than {:.1} mm): EGM feedback is forged or not of the TCP in the base frame; nothing was taken as reached",
                    distance(*egm, *rws) * 1e3,
                    EGM_AGREEMENT_M * 1e3
                )
            }
            AbbError::OffTarget { distance_m } => write!(
                f,
                "the move settled {:.2} mm from its target (more than {:.1} mm)",
                distance_m * 1e3,
                REACH_TOLERANCE_M * 1e3
            ),
            AbbError::StopUnconfirmed(outcome) => write!(f, "stop: {outcome}"),
            AbbError::NoPoseStream { configured: false } => f.write_str(
                "no pose stream: EGM is not configured (robot.egm_port, and tsloc_egm := TRUE in the RAPID server); nothing was sent",
            ),
            AbbError::NoPoseStream { configured: true } => write!(
                f,
                "no pose stream: no EGM feedback in the last {} ms (is tsloc_egm TRUE and the UdpUc device TSLOC_EGM sending to this host?); nothing was sent",
                super::EGM_FRESH.as_millis()
            ),
            AbbError::StreamStopped {
                phase,
                silent_ms,
                stop,
            } => write!(
                f,
                "EGM feedback stopped during {phase} (none for {silent_ms} ms): {stop}"
            ),
            AbbError::MoveSequence { under_way: true } => {
                f.write_str("refused, nothing sent: a move is under way")
            }
            AbbError::MoveSequence { under_way: false } => {
                f.write_str("refused: no move under way to follow")
            }
        }
    }
}

impl std::error::Error for AbbError {}

impl RobotError for AbbError {
    fn kind(&self) -> RobotFailureKind {
        use RobotFailureKind as K;
        match self {
            AbbError::Connect(_)
            | AbbError::ConnectionLost { .. }
            | AbbError::Egm(_)
            | AbbError::StreamStopped { .. }
            | AbbError::StopUnconfirmed(_) => K::Link,
            AbbError::FeedbackDisagrees { .. } | AbbError::OffTarget { .. } => K::Fault,
            AbbError::Tls(_) | AbbError::Unauthorized(_) => K::Refused,
            AbbError::Http { .. } | AbbError::Protocol(_) => K::Garbled,
            AbbError::MotorsOff(_)
            | AbbError::NotAuto(_)
            | AbbError::MastershipHeld(_)
            | AbbError::Refused(_)
            | AbbError::MoveSequence { .. }
            | AbbError::Move(AbbMoveError::BadSettleRule) => K::Refused,
            AbbError::ServerMissing(_) | AbbError::NoPoseStream { .. } => K::Unsupported,
            AbbError::Move(AbbMoveError::Timeout { .. }) => K::Timeout,
            AbbError::Move(AbbMoveError::MotorsOff { .. }) => K::SafetyStop,
            AbbError::Move(_) => K::Fault,
            AbbError::Interrupted { .. } => K::Interrupted,
        }
    }
}
