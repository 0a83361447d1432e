//! Why a session stopped: the site file, the journal, a device, or the procedure.

use tsloc_robot::controller::RobotFailureKind;
use tsloc_station::FailureKind;

use crate::journal;
use crate::procedures::DeviceFailure;

/// Why a session stopped.
#[derive(Debug)]
pub enum SessionError {
    /// The site file: what is wrong and at which key.
    Config(crate::site::SiteError),
    /// The journal.
    Journal(journal::JournalError),
    /// The instrument could not be opened or identified (the message names the port).
    Station(DeviceFailure<FailureKind>),
    /// The controller's configuration was refused or it could not be reached (the message
    /// names the host).
    Robot(DeviceFailure<RobotFailureKind>),
    /// The procedure (what was measured is in the journal).
    Procedure(crate::procedures::ProcedureError),
}

impl std::fmt::Display for SessionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SessionError::Config(e) => write!(f, "site file: {e}"),
            SessionError::Journal(e) => write!(f, "journal: {e}"),
            SessionError::Station(e) => write!(f, "{e}"),
            SessionError::Robot(e) => write!(f, "{e}"),
            SessionError::Procedure(e) => write!(f, "{e} (measurements so far are in the journal)"),
        }
    }
}

impl std::error::Error for SessionError {}
