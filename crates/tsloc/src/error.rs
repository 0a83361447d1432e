//! Why a session stopped: the site file, the journal, a device, or the procedure.

use crate::journal;

/// Why a session stopped.
#[derive(Debug)]
pub enum SessionError {
    /// The site file.
    Config(String),
    /// The journal.
    Journal(journal::JournalError),
    /// A device could not be opened.
    Device(String),
    /// The procedure (what was measured is in the journal).
    Procedure(crate::procedures::ProcedureError),
}

impl std::fmt::Display for SessionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SessionError::Config(e) => write!(f, "site file: {e}"),
            SessionError::Journal(e) => write!(f, "journal: {e}"),
            SessionError::Device(e) => write!(f, "{e}"),
            SessionError::Procedure(e) => write!(f, "{e} (measurements so far are in the journal)"),
        }
    }
}

impl std::error::Error for SessionError {}
