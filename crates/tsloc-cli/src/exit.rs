//! The exit codes, the same for every command, and the failures that carry them: one table
//! here, chosen from the kind of what failed (docs/reliability.md lists them).

use std::io::Write;

use tsloc::error::SessionError;

use crate::failure::DeviceFailure;
use crate::interrupt::SignalStop;

/// Bad content in an input, or a result refused (a failed problem, an envelope refusal).
pub const CONTENT: u8 = 1;
/// A usage error, or a file or device that could not be read, written or reached.
pub const USAGE_OR_IO: u8 = 2;
/// The localisation's quality gate failed.
pub const GATE: u8 = 3;
/// `tsloc monitor`: the base moved (at least one base shift was reported).
pub const BASE_SHIFT: u8 = 4;

/// Prints a failure: a sentence on stderr, and with `--json` a JSON object on stdout.
pub fn report_failure(json: bool, code: u8, message: &str) {
    if json {
        let j = serde_json::json!({"ok": false, "exit_code": code, "error": message});
        let _ = writeln!(std::io::stdout().lock(), "{j}");
    }
    eprintln!("tsloc: {message}");
}

/// An error with an exit code other than [`USAGE_OR_IO`].
#[derive(Debug)]
pub struct Failure {
    /// The exit code.
    pub code: u8,
    /// What failed.
    pub error: anyhow::Error,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.error)
    }
}

impl std::error::Error for Failure {}

/// Fails with `code`.
pub fn fail(code: u8, error: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(Failure {
        code,
        error: error.into(),
    })
}

/// The exit code of a device command's failure: 2 when the device could not be reached, 1
/// when it failed or refused.
pub fn device_code(e: &DeviceFailure) -> u8 {
    match e {
        DeviceFailure::Unreachable(_) => USAGE_OR_IO,
        DeviceFailure::Station(_) | DeviceFailure::Robot(_) => CONTENT,
    }
}

/// The exit code of a session that stopped: 1 when the procedure stopped (what was measured is
/// in the journal), 2 when the site file, the journal or a device could not be read or opened.
pub fn session_code(e: &SessionError) -> u8 {
    match e {
        SessionError::Procedure(_) => CONTENT,
        SessionError::Config(_)
        | SessionError::Journal(_)
        | SessionError::Station(_)
        | SessionError::Robot(_) => USAGE_OR_IO,
    }
}

/// The exit code an error carries ([`USAGE_OR_IO`] when it carries none), and the error.
pub fn code_of(e: anyhow::Error) -> (u8, anyhow::Error) {
    match e.downcast::<Failure>() {
        Ok(f) => (f.code, f.error),
        Err(e) => (USAGE_OR_IO, e),
    }
}

/// Fails with 130 / 143 when a stop signal came, else with `code`.
pub fn fail_or_interrupted(
    stop: &SignalStop,
    code: u8,
    error: impl Into<anyhow::Error>,
) -> anyhow::Error {
    match stop.exit_code() {
        Some(signal_code) => fail(
            signal_code,
            anyhow::anyhow!("stopped by {}: {:#}", stop.signal_name(), error.into()),
        ),
        None => fail(code, error),
    }
}
