//! Why a command against a device failed: the device (or a file beside it) could not be
//! reached at all, or it was reached and the exchange failed or was refused — the latter with
//! the driver's kind of failure, the station's [`FailureKind`] or the robot's
//! [`RobotFailureKind`]. The exit code is derived from it in one place ([`crate::exit`]).

use tsloc::procedures;
use tsloc_robot::controller::RobotFailureKind;
use tsloc_station::FailureKind;

/// A device command's failure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeviceFailure {
    /// The port, host or a file it needs could not be opened, connected, read or written.
    Unreachable(String),
    /// The station answered wrongly, not at all within the timeout, or refused the request.
    Station(procedures::DeviceFailure<FailureKind>),
    /// The controller failed the exchange, refused the request, or the move failed.
    Robot(procedures::DeviceFailure<RobotFailureKind>),
}

impl DeviceFailure {
    /// A robot failure of `kind` with `message`.
    pub fn robot(kind: RobotFailureKind, message: impl Into<String>) -> Self {
        DeviceFailure::Robot(procedures::DeviceFailure::new(kind, message.into()))
    }
}

impl std::fmt::Display for DeviceFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeviceFailure::Unreachable(e) => write!(f, "{e}"),
            DeviceFailure::Station(e) => write!(f, "{}", e.message),
            DeviceFailure::Robot(e) => write!(f, "{}", e.message),
        }
    }
}

impl std::error::Error for DeviceFailure {}
