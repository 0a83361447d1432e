//! Host-side parts (feature `std`): serial and TCP transports, trace recording and replay.

pub mod explain;
pub mod port;
pub mod trace;

pub use explain::Explain;
pub use port::{HostPort, Parity, SerialSettings};
pub use trace::{Direction, Recorder, Replay, ReplayError, TraceRecord, escape, parse_trace};
