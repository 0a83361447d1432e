//! Host-side parts (feature `std`): serial and TCP transports, trace recording and replay.

pub mod description;
pub mod explain;
pub mod port;
pub mod probe;
pub mod trace;

pub use crate::trace::{Direction, ReplayError, TraceError};
pub use description::{DescriptionError, parse_description};
pub use explain::Explain;
pub use port::{HostPort, Parity, SerialSettings};
pub use trace::{Recorder, Replay, TraceRecord, escape, parse_trace};

pub use tsloc_time::host::{SinceStart, unix_now};
