//! What every protocol's exchange and shell share, laid out as atat lays out its client:
//! transports with whole-command deadlines ([`SetTimeout`], [`Polled`]), the receive buffer
//! ([`Received`]), reply time stamps ([`ReplyTime`]), the errors ([`LinkError`],
//! [`ProtocolError`]), and the line protocols' sans-IO exchange ([`LineExchange`]) with its
//! operations ([`LineOperation`]), blocking shell ([`LineLink`]) and, with feature `async`, async
//! shell (`asynch::LineLink`). Time is [`tsloc_time`]'s `Instant` and `Duration`.

#[cfg(feature = "async")]
pub(crate) mod asynch;
mod blocking;
mod buffer;
mod error;
mod exchange;
mod stamp;
mod transport;

pub use blocking::LineLink;
pub use buffer::{MAX_LINE, Progress, RX_CHUNK, Received};
pub use error::{LinkError, ProtocolError, transport_error_text};
pub use exchange::{LineExchange, LineOperation, MAX_LINE_REQUEST, SingleLine, single_line};
pub use stamp::{ReplyTime, stamp_observation};
pub use transport::{FixedTimeout, Polled, PolledError, SetTimeout};

/// The `TotalStation` methods of a protocol without motorisation, ATR or target selection:
/// each answers [`ProtocolError::Unsupported`] naming the operation.
macro_rules! no_motion {
    () => {
        fn set_target(&mut self, _target: $crate::station::Target) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "set the target",
            })
        }

        fn aim(&mut self, _hz: f64, _v: f64) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported { operation: "aim" })
        }

        fn acquire(&mut self, _window: $crate::station::SearchWindow) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "fine-adjust onto a prism",
            })
        }

        fn set_lock(&mut self, _on: bool) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "lock onto a prism",
            })
        }

        fn lock_status(&mut self) -> Result<$crate::station::LockStatus, Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "read the lock status",
            })
        }
    };
}
pub(crate) use no_motion;
