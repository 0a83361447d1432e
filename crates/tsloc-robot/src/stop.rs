//! A request to stop (`std`): raised by whoever must end the motion now (a signal handler, an
//! operator's button, a supervisor) and seen by a client between any two reads of its
//! controller, so a running move is stopped within one polling period.

extern crate std;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A shared stop flag; clones see the same flag.
#[derive(Debug, Clone, Default)]
pub struct StopRequest(Arc<AtomicBool>);

impl StopRequest {
    /// A request not raised yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The request over an existing flag (e.g. one a signal handler sets).
    pub fn from_flag(flag: Arc<AtomicBool>) -> Self {
        Self(flag)
    }

    /// Raises the request; it stays raised.
    pub fn raise(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the request was raised.
    pub fn is_raised(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

impl PartialEq for StopRequest {
    /// Two requests are equal when they share the flag.
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}
