//! Host-side parts (feature `std`): serial and TCP transports, trace recording and replay.

pub mod explain;
pub mod port;
pub mod trace;

pub use crate::trace::{Direction, ReplayError, TraceError};
pub use explain::Explain;
pub use port::{HostPort, Parity, SerialSettings};
pub use trace::{Recorder, Replay, TraceRecord, escape, parse_trace};

pub use tsloc_time::host::{SinceStart, unix_now};
