//! SIGINT, SIGTERM and SIGHUP as a stop request: the handler only sets a flag; the procedures
//! and the robot client see it between device commands and within one polling period of a
//! move, stop the arm and the instrument, journal what happened and return, and the command
//! exits with 128 + the signal's number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
//!
//! A second signal (an operator who will not wait, or `timeout` signalling the whole process
//! group) ends the process sooner, but never before the stop the arm is owed is on the wire:
//! while a motion is in progress it waits for the client to send the stop, at most
//! [`FORCED_EXIT_WAIT`]. (Two signals that arrive before the watcher reads the first may count
//! as one: the process then ends as after one, once the stop is done.) A signal the process
//! was started ignoring (SIGHUP under `nohup`) is left ignored.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use tsloc_robot::stop::StopRequest;

/// The signals that stop a command.
pub const STOP_SIGNALS: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// The longest a second signal's exit waits for the stop of a moving arm to be sent: a
/// request under way ends within its connect time (3 s) once the stop is raised, and the
/// robot clients' stop paths are bounded by 3 s more.
pub const FORCED_EXIT_WAIT: Duration = Duration::from_secs(8);

/// A stop request raised by SIGINT, SIGTERM or SIGHUP, and which one came last.
#[derive(Debug, Clone)]
pub struct SignalStop {
    request: StopRequest,
    signal: Arc<AtomicUsize>,
}

impl SignalStop {
    /// Installs the handlers and the thread that answers a second signal. The first signal
    /// raises the stop request; a second one ends the process with 128 + the newest one's
    /// number as soon as no motion is in progress (at once when none was sent; else once the
    /// client has sent the stop, at most [`FORCED_EXIT_WAIT`]).
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        // A signal the process was started ignoring stays ignored: `nohup tsloc …` must
        // outlive the terminal it was started from.
        let signals: Vec<i32> = STOP_SIGNALS
            .into_iter()
            .filter(|s| !ignored_at_start(*s))
            .collect();
        for &sig in &signals {
            // In the handler itself, so the flag and the signal are set before anything sees
            // the request raised.
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        let request = StopRequest::from_flag(flag);
        let mut signals = Signals::new(&signals)?;
        let (watched, seen) = (request.clone(), Arc::clone(&signal));
        std::thread::Builder::new()
            .name("tsloc-signals".into())
            .spawn(move || {
                let mut count = 0usize;
                for sig in signals.forever() {
                    watched.raise();
                    count += 1;
                    if count >= 2 {
                        watched.wait_motion_over(FORCED_EXIT_WAIT);
                        let code = 128 + seen.load(Ordering::SeqCst) as i32;
                        eprintln!(
                            "tsloc: {} again: exiting{}",
                            name_of(sig),
                            if watched.motion_in_progress() {
                                " although the stop could not be confirmed on the wire"
                            } else {
                                ""
                            }
                        );
                        std::process::exit(code);
                    }
                }
            })?;
        Ok(Self { request, signal })
    }

    /// The stop request the devices and procedures check.
    pub fn request(&self) -> StopRequest {
        self.request.clone()
    }

    /// The signal that came last, if one did.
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
        self.signal().map_or("a signal", name_of)
    }
}

/// Whether the process started with `signal` ignored (as `nohup` leaves SIGHUP), from the
/// `SigIgn` mask of Linux's `/proc/self/status`; elsewhere, not known to be. A child inherits
/// the mask: a test run under `nohup` starts every `tsloc` with SIGHUP ignored.
pub fn ignored_at_start(signal: i32) -> bool {
    let Ok(status) = std::fs::read_to_string("/proc/self/status") else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("SigIgn:"))
        .and_then(|mask| u64::from_str_radix(mask.trim(), 16).ok())
        .is_some_and(|mask| signal > 0 && mask & (1u64 << (signal - 1)) != 0)
}

/// A stop signal's name.
fn name_of(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

/// SIGINT and SIGTERM as a stop request for the command that installs them.
pub fn install_signals() -> anyhow::Result<SignalStop> {
    use anyhow::Context;
    SignalStop::install().context("cannot install the signal handlers")
}
