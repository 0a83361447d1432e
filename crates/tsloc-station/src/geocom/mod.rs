//! Leica GeoCOM ASCII: CRC, request encoding, reply parsing, return codes; the exchange as a
//! sans-IO state machine with its operations, and the drivers that run it.

#[cfg(feature = "async")]
pub mod asynch;
pub mod blocking;
pub mod codes;
pub mod crc;
pub mod error;
pub mod exchange;
pub mod operations;
pub mod reply;
pub mod request;
pub mod rpc;
pub mod tracking;

pub use crate::station::LockStatus;
pub use blocking::GeoCom;
pub use codes::{CodeInfo, Quality, Severity};
pub use crc::{crc16_arc, crc16_arc_update};
pub use error::{DriverError, Timeouts};
pub use exchange::{Call, Exchange, ExchangeError, Progress, Sequence, Wait};
pub use reply::{Reply, ReplyError, ReplyErrorKind, Token, Tokens, parse_reply};
pub use request::{
    EncodeError, Framing, Param, ParsedRequest, Request, TransactionId, encode_request,
    parse_request,
};
pub use rpc::{Availability, Generation, RpcInfo, rpc_info, supports};
