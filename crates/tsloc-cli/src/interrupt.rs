//! SIGINT and SIGTERM as a stop request: the handler only sets flags; the procedures and the
//! robot client see them between device commands and within one polling period of a move,
//! stop the arm and the instrument, journal what happened and return, and the command exits
//! with 128 + the signal's number (130 for SIGINT, 143 for SIGTERM).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use tsloc_robot::stop::StopRequest;

/// The signals that stop a command.
pub const STOP_SIGNALS: [i32; 2] = [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM];

/// A stop request raised by SIGINT or SIGTERM, and which one came.
#[derive(Debug, Clone)]
pub struct SignalStop {
    request: StopRequest,
    signal: Arc<AtomicUsize>,
}

impl SignalStop {
    /// Installs the handlers. The first signal raises the stop request; a second one, while
    /// the stop is under way, ends the process at once with 128 + its number (for an operator
    /// who will not wait for a device's timeout; the arm was told to stop at the first).
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        for sig in STOP_SIGNALS {
            // Runs before the flag is set: it exits only when an earlier signal set it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&flag))?;
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self {
            request: StopRequest::from_flag(flag),
            signal,
        })
    }

    /// The stop request the devices and procedures check.
    pub fn request(&self) -> StopRequest {
        self.request.clone()
    }

    /// The signal that came, if one did.
    pub fn signal(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            sig => i32::try_from(sig).ok(),
        }
    }

    /// The exit code for the signal that came (128 + its number), if one did.
    pub fn exit_code(&self) -> Option<u8> {
        self.signal().and_then(|s| u8::try_from(128 + s).ok())
    }

    /// The signal's name, for messages.
    pub fn signal_name(&self) -> &'static str {
        match self.signal() {
            Some(signal_hook::consts::SIGINT) => "SIGINT",
            Some(signal_hook::consts::SIGTERM) => "SIGTERM",
            _ => "a signal",
        }
    }
}
