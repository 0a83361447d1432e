//! What goes wrong talking GeoCOM, and how long each kind of call may take: shared by the
//! sans-IO exchange and both shells, which depend on this module and not on each other.

use core::convert::Infallible;

use crate::geocom::codes::lookup;
use crate::geocom::reply::ReplyError;
use crate::geocom::request::EncodeError;
use crate::geocom::rpc::{Generation, rpc_info};
use crate::link::MAX_LINE;

/// Per-command read timeouts, milliseconds (positioning and search take seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Timeouts {
    /// Ordinary queries.
    pub default_ms: u32,
    /// Motorised positioning.
    pub positioning_ms: u32,
    /// ATR fine-adjust (the instrument's own limit is 5 s).
    pub fine_adjust_ms: u32,
    /// Distance measurement.
    pub measure_ms: u32,
}

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            default_ms: 3_000,
            positioning_ms: 30_000,
            fine_adjust_ms: 12_000,
            measure_ms: 15_000,
        }
    }
}

/// What went wrong talking GeoCOM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DriverError<E> {
    /// The transport failed.
    Io(E),
    /// No reply within the command's timeout.
    Timeout {
        /// The RPC waited for.
        rpc: u16,
    },
    /// The transport was closed.
    Closed,
    /// The request could not be encoded.
    Encode(EncodeError),
    /// A reply was malformed (what, and at which byte).
    Reply(ReplyError),
    /// A reply line was longer than [`MAX_LINE`].
    LineTooLong,
    /// The communication layer reported an error (COM_RC).
    Com {
        /// The RPC.
        rpc: u16,
        /// The COM return code.
        code: u16,
    },
    /// The instrument's generation does not have this RPC (checked before sending).
    Unsupported {
        /// The RPC.
        rpc: u16,
        /// The instrument's generation.
        generation: Generation,
    },
    /// The instrument refused the call (an error return code).
    Instrument {
        /// The RPC.
        rpc: u16,
        /// The return code.
        code: u16,
    },
}

/// The return codes that mean no prism was found where one was searched for.
const NO_TARGET_CODES: [u16; 4] = [
    517,  // ATA_NO_TARGETS
    8710, // AUT_NO_TARGET
    8711, // AUT_MULTIPLE_TARGETS
    8725, // AUT_NO_LOCK
];

impl<E: embedded_io::Error> crate::station::StationError for DriverError<E> {
    fn kind(&self) -> crate::station::FailureKind {
        use crate::station::FailureKind;
        match self {
            DriverError::Timeout { .. } => FailureKind::Timeout,
            DriverError::Io(_) | DriverError::Closed | DriverError::Com { .. } => FailureKind::Link,
            DriverError::Reply(_) | DriverError::LineTooLong => FailureKind::Garbled,
            DriverError::Encode(_) | DriverError::Unsupported { .. } => FailureKind::Unsupported,
            DriverError::Instrument { code, .. } if NO_TARGET_CODES.contains(code) => {
                FailureKind::NoTarget
            }
            DriverError::Instrument { code, .. } => FailureKind::Refused { code: *code },
        }
    }
}

impl<E: embedded_io::Error> core::fmt::Display for DriverError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = |code: u16| lookup(code).map_or("unknown code", |c| c.name);
        match self {
            DriverError::Io(e) => write!(
                f,
                "transport error: {}",
                crate::link::transport_error_text(e.kind())
            ),
            DriverError::Timeout { rpc } => write!(f, "no reply to RPC {rpc} within the timeout"),
            DriverError::Closed => write!(f, "transport closed"),
            DriverError::Encode(e) => write!(f, "{e}"),
            DriverError::Reply(e) => write!(f, "malformed reply: {e}"),
            DriverError::LineTooLong => write!(f, "reply line longer than {MAX_LINE} bytes"),
            DriverError::Com { rpc, code } => {
                write!(f, "RPC {rpc}: communication error {code} ({})", name(*code))
            }
            DriverError::Unsupported { rpc, generation } => write!(
                f,
                "RPC {rpc} ({}) does not exist on {generation:?} instruments",
                rpc_info(*rpc).map_or("unknown", |r| r.name)
            ),
            DriverError::Instrument { rpc, code } => {
                write!(f, "RPC {rpc}: instrument error {code} ({})", name(*code))
            }
        }
    }
}

impl<E: embedded_io::Error> core::error::Error for DriverError<E> {}

/// An error of the exchange itself: a [`DriverError`] that cannot be a transport error.
pub type ExchangeError = DriverError<Infallible>;

impl<E> DriverError<E> {
    /// An exchange error as the error of a driver over a transport with error type `E`.
    pub fn from_exchange(e: ExchangeError) -> Self {
        match e {
            DriverError::Io(never) => match never {},
            DriverError::Timeout { rpc } => DriverError::Timeout { rpc },
            DriverError::Closed => DriverError::Closed,
            DriverError::Encode(e) => DriverError::Encode(e),
            DriverError::Reply(e) => DriverError::Reply(e),
            DriverError::LineTooLong => DriverError::LineTooLong,
            DriverError::Com { rpc, code } => DriverError::Com { rpc, code },
            DriverError::Unsupported { rpc, generation } => {
                DriverError::Unsupported { rpc, generation }
            }
            DriverError::Instrument { rpc, code } => DriverError::Instrument { rpc, code },
        }
    }
}
