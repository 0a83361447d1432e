//! What goes wrong on a line protocol's link ([`LinkError`]) and in its exchanges
//! ([`ProtocolError`], with the [`FailureKind`] it is), used by the core and both shells.

use core::convert::Infallible;

use embedded_io::ErrorKind;

use super::buffer::MAX_LINE;
use crate::station::{FailureKind, StationError};

/// Why no line arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LinkError<E> {
    /// The transport failed.
    Io(E),
    /// The read timed out.
    Timeout,
    /// The transport was closed (read returned 0).
    Closed,
    /// A line was longer than [`MAX_LINE`].
    LineTooLong,
}

impl<E> LinkError<E> {
    /// A link error of an exchange (which has no transport) as one over transport error `E`.
    pub fn from_core(e: LinkError<Infallible>) -> Self {
        match e {
            LinkError::Io(never) => match never {},
            LinkError::Timeout => LinkError::Timeout,
            LinkError::Closed => LinkError::Closed,
            LinkError::LineTooLong => LinkError::LineTooLong,
        }
    }
}

impl<E> ProtocolError<E> {
    /// An operation's error (which has no transport) as one over transport error `E`.
    pub fn from_core(e: ProtocolError<Infallible>) -> Self {
        match e {
            ProtocolError::Link(l) => ProtocolError::Link(LinkError::from_core(l)),
            ProtocolError::Unsupported { operation } => ProtocolError::Unsupported { operation },
            ProtocolError::Refused { code } => ProtocolError::Refused { code },
            ProtocolError::Warning { code } => ProtocolError::Warning { code },
            ProtocolError::Malformed { offset } => ProtocolError::Malformed { offset },
            ProtocolError::Checksum { received, computed } => {
                ProtocolError::Checksum { received, computed }
            }
        }
    }
}

/// What went wrong in one exchange of a simple line protocol (GSI Online, Sokkia SET).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ProtocolError<E> {
    /// The link failed (transport error, timeout, closed, overlong line).
    Link(LinkError<E>),
    /// The protocol has no command for this operation.
    Unsupported {
        /// The operation asked for.
        operation: &'static str,
    },
    /// The instrument answered with an error code (GSI Online `@Ennn`, Sokkia `E`).
    Refused {
        /// The code (0 when the protocol gives none).
        code: u16,
    },
    /// The instrument answered with a warning (`@Wnnn`) where data was expected.
    Warning {
        /// The code.
        code: u16,
    },
    /// The reply could not be read; `offset` is the byte in the line.
    Malformed {
        /// Zero-based byte offset.
        offset: usize,
    },
    /// The reply's checksum does not match its text.
    Checksum {
        /// The checksum on the wire.
        received: u16,
        /// The checksum of the text.
        computed: u16,
    },
}

impl<E: embedded_io::Error> StationError for ProtocolError<E> {
    fn kind(&self) -> FailureKind {
        match self {
            ProtocolError::Link(LinkError::Timeout) => FailureKind::Timeout,
            ProtocolError::Link(LinkError::Io(_) | LinkError::Closed) => FailureKind::Link,
            ProtocolError::Link(LinkError::LineTooLong)
            | ProtocolError::Malformed { .. }
            | ProtocolError::Checksum { .. } => FailureKind::Garbled,
            ProtocolError::Unsupported { .. } => FailureKind::Unsupported,
            ProtocolError::Refused { code } | ProtocolError::Warning { code } => {
                FailureKind::Refused { code: *code }
            }
        }
    }
}

/// A transport error in words, from its kind (the transport's own error type may have no
/// readable text, and its `Debug` form is not for people).
pub fn transport_error_text(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::NotFound => "the device was not found",
        ErrorKind::PermissionDenied => "permission denied",
        ErrorKind::ConnectionRefused => "the connection was refused",
        ErrorKind::ConnectionReset => "the connection was reset by the device",
        ErrorKind::ConnectionAborted => "the connection was aborted",
        ErrorKind::NotConnected => "not connected",
        ErrorKind::BrokenPipe => "the line is broken (the device or the other end went away)",
        ErrorKind::TimedOut => "timed out",
        ErrorKind::Interrupted => "interrupted",
        ErrorKind::OutOfMemory => "out of memory",
        ErrorKind::InvalidInput | ErrorKind::InvalidData => "invalid data on the line",
        ErrorKind::WriteZero => "the device accepted no more bytes",
        ErrorKind::Unsupported => "the transport does not support this",
        _ => "an I/O error of the transport",
    }
}

impl<E: embedded_io::Error> core::fmt::Display for ProtocolError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ProtocolError::Link(LinkError::Io(e)) => {
                write!(f, "transport error: {}", transport_error_text(e.kind()))
            }
            ProtocolError::Link(LinkError::Timeout) => write!(f, "no reply within the timeout"),
            ProtocolError::Link(LinkError::Closed) => write!(f, "transport closed"),
            ProtocolError::Link(LinkError::LineTooLong) => {
                write!(f, "reply line longer than {MAX_LINE} bytes")
            }
            ProtocolError::Unsupported { operation } => {
                write!(f, "the protocol cannot {operation}")
            }
            ProtocolError::Refused { code } => write!(f, "instrument error {code}"),
            ProtocolError::Warning { code } => {
                write!(f, "instrument warning {code} instead of data")
            }
            ProtocolError::Malformed { offset } => write!(f, "malformed reply at byte {offset}"),
            ProtocolError::Checksum { received, computed } => {
                write!(
                    f,
                    "checksum mismatch: received {received:#x}, computed {computed:#x}"
                )
            }
        }
    }
}

impl<E: embedded_io::Error> core::error::Error for ProtocolError<E> {}

impl<E> From<LinkError<E>> for ProtocolError<E> {
    fn from(e: LinkError<E>) -> Self {
        ProtocolError::Link(e)
    }
}
