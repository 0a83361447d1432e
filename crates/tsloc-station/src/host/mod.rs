//! Host-side parts (feature `std`): serial and TCP transports, trace recording and replay.

pub mod port;
pub mod trace;

pub use port::{HostPort, Parity, SerialSettings};
pub use trace::{Direction, Recorder, Replay, ReplayError, TraceRecord, escape, parse_trace};
