//! Why a Universal Robots operation failed ([`UrError`]), with its [`RobotFailureKind`](crate::controller::RobotFailureKind).

extern crate std;

use std::string::String;

use std::fmt;

use crate::controller::{Phase, REACH_TOLERANCE_M, RobotStatus};
use crate::ur::prepare::PrepareError;
use crate::ur::tracker::MoveError;

/// What went wrong, and in which phase.
#[derive(Debug)]
#[non_exhaustive]
pub enum UrError {
    /// Could not connect to a port.
    Connect {
        /// The port.
        port: u16,
        /// Why.
        source: std::io::Error,
    },
    /// A connection closed or failed.
    ConnectionLost {
        /// Which interface.
        interface: &'static str,
        /// The phase it was lost in.
        phase: Phase,
        /// What the reader saw.
        detail: String,
    },
    /// No answer within a phase's timeout.
    Timeout {
        /// The phase.
        phase: Phase,
        /// Waited, ms.
        waited_ms: u64,
    },
    /// The controller refused RTDE protocol 2.
    Unsupported(String),
    /// An RTDE input is owned by another client (`IN_USE`).
    ResourceInUse(String),
    /// An RTDE output name is unknown to the controller (`NOT_FOUND`).
    NotFound(String),
    /// The controller sent something that does not fit the protocol.
    Protocol(String),
    /// The robot is not ready to move: the status and why.
    NotReady(RobotStatus, &'static str),
    /// Refused before sending: envelope or program.
    Refused(PrepareError),
    /// The move failed.
    Move(MoveError),
    /// A stop was requested: the move was stopped (or never sent).
    Interrupted {
        /// The phase the move was in.
        phase: Phase,
        /// Whether the arm was seen at rest (TCP speed below 1 mm/s) after the stop.
        at_rest: bool,
    },
    /// The move settled farther from its target than [`REACH_TOLERANCE_M`].
    OffTarget {
        /// The distance, m.
        distance_m: f64,
    },
    /// A move was asked for while one is under way, or a move followed with none under way:
    /// whether one was.
    MoveSequence {
        /// Whether a move was under way.
        under_way: bool,
    },
}

impl fmt::Display for UrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrError::Connect { port, source } => {
                write!(f, "cannot connect to port {port}: {source}")
            }
            UrError::ConnectionLost {
                interface,
                phase,
                detail,
            } => write!(f, "{interface} connection lost during {phase}: {detail}"),
            UrError::Timeout { phase, waited_ms } => {
                write!(f, "timed out waiting for {phase} after {waited_ms} ms")
            }
            UrError::Unsupported(what) => write!(f, "unsupported: {what}"),
            UrError::ResourceInUse(names) => {
                write!(f, "RTDE inputs in use by another client: {names}")
            }
            UrError::NotFound(names) => {
                write!(f, "RTDE outputs unknown to the controller: {names}")
            }
            UrError::Protocol(what) => write!(f, "protocol error: {what}"),
            UrError::NotReady(s, why) => write!(
                f,
                "robot not ready ({why}): arm {}, program running {}, safety {}",
                s.arm.name(),
                s.program_running,
                s.safety.name()
            ),
            UrError::Refused(e) => write!(f, "move refused, nothing sent: {e}"),
            UrError::Move(e) => write!(f, "move failed: {e}"),
            UrError::Interrupted { phase, at_rest } => write!(
                f,
                "interrupted during {phase}: the arm was stopped{}",
                if *at_rest {
                    " and is at rest"
                } else {
                    ", but was not seen at rest"
                }
            ),
            UrError::OffTarget { distance_m } => write!(
                f,
                "the move settled {:.2} mm from its target (more than {:.1} mm)",
                distance_m * 1e3,
                REACH_TOLERANCE_M * 1e3
            ),
            UrError::MoveSequence { under_way: true } => {
                f.write_str("refused, nothing sent: a move is under way")
            }
            UrError::MoveSequence { under_way: false } => {
                f.write_str("refused: no move under way to follow")
            }
        }
    }
}

impl crate::controller::RobotError for UrError {
    fn kind(&self) -> crate::controller::RobotFailureKind {
        use crate::controller::RobotFailureKind as K;
        use crate::ur::tracker::MoveError as M;
        match self {
            UrError::Connect { .. } | UrError::ConnectionLost { .. } => K::Link,
            UrError::Timeout { .. } | UrError::Move(M::Timeout { .. }) => K::Timeout,
            UrError::Unsupported(_) | UrError::NotFound(_) | UrError::ResourceInUse(_) => {
                K::Unsupported
            }
            UrError::Protocol(_) => K::Garbled,
            UrError::NotReady(..)
            | UrError::Refused(_)
            | UrError::MoveSequence { .. }
            | UrError::Move(M::BadSettleRule) => K::Refused,
            UrError::Move(
                M::ProtectiveStop { .. } | M::EmergencyStop { .. } | M::SafetyStop { .. },
            ) => K::SafetyStop,
            UrError::Move(_) | UrError::OffTarget { .. } => K::Fault,
            UrError::Interrupted { .. } => K::Interrupted,
        }
    }
}

impl std::error::Error for UrError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            UrError::Connect { source, .. } => Some(source),
            _ => None,
        }
    }
}
