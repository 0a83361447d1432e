//! Leica GSI-8 and GSI-16 data (words, blocks, readers, writer) and the GSI Online driver.

pub mod block;
pub mod online;
pub mod word;
pub mod writer;

pub use block::{Block, BlockReader, GsiError, GsiErrorKind, blocks};
pub use online::{GsiOnline, OnlineReply, OnlineTimeouts, parse_online_reply};
pub use word::{FOOT, UnitCode, Value, Word, WordError, parse_word};
pub use writer::{WordSpec, WordValue, WriteError, write_block};
