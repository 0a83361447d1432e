//! Leica GeoCOM ASCII: CRC, request encoding, reply parsing, return codes, and the driver.

pub mod codes;
pub mod crc;
pub mod driver;
pub mod reply;
pub mod request;
pub mod rpc;

pub use crate::station::LockStatus;
pub use codes::{CodeInfo, Quality, Severity};
pub use crc::{crc16_arc, crc16_arc_update};
pub use driver::{DriverError, GeoCom, Timeouts};
pub use reply::{Reply, ReplyError, ReplyErrorKind, Token, Tokens, parse_reply};
pub use request::{
    EncodeError, Framing, Param, ParsedRequest, Request, TransactionId, encode_request,
    parse_request,
};
pub use rpc::{Availability, RpcInfo, rpc_info, supports};
