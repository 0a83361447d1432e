//! Leica GSI-8 and GSI-16 data (words, blocks, readers, writer) and the GSI Online driver.

#[cfg(feature = "async")]
pub mod asynch;
pub mod block;
pub mod blocking;
pub mod online;
pub mod word;
pub mod writer;

pub use block::{Block, BlockReader, GsiError, GsiErrorKind, blocks};
pub use blocking::GsiOnline;
pub use online::{OnlineReply, OnlineTimeouts, parse_online_reply};
pub use word::{FOOT, UnitCode, Value, Word, WordError, parse_word};
pub use writer::{WordSpec, WordValue, WriteError, write_block};
