//! Why a command against a device failed, in the two kinds the exit codes tell apart: the
//! device (or a file beside it) could not be reached at all, or it was reached and the exchange
//! failed or was refused.

/// A device command's failure, as a sentence of its kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeviceFailure {
    /// The port, host or a file it needs could not be opened, connected, read or written.
    Unreachable(String),
    /// The device answered wrongly, not at all within the timeout, or the request was refused.
    Failed(String),
}

impl std::fmt::Display for DeviceFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeviceFailure::Unreachable(e) | DeviceFailure::Failed(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for DeviceFailure {}
