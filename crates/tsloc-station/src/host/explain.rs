//! Driver errors over host transports rendered for people with the operating system's own
//! words for an I/O failure (`No space left on device`, `cannot write the trace: …`), which
//! the transport-generic `Display` of the no_std error types cannot know.

extern crate std;

use std::format;
use std::io;
use std::string::{String, ToString};

use crate::geocom::DriverError;
use crate::link::{LinkError, ProtocolError};

/// An error as a sentence, with the transport's own message where it has one.
pub trait Explain {
    /// The sentence.
    fn explain(&self) -> String;
}

impl Explain for DriverError<io::Error> {
    fn explain(&self) -> String {
        match self {
            DriverError::Io(e) => format!("transport error: {e}"),
            other => other.to_string(),
        }
    }
}

impl Explain for ProtocolError<io::Error> {
    fn explain(&self) -> String {
        match self {
            ProtocolError::Link(LinkError::Io(e)) => format!("transport error: {e}"),
            other => other.to_string(),
        }
    }
}
