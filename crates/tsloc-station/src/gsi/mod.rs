//! Leica GSI-8 and GSI-16 data: words, blocks, readers.

pub mod block;
pub mod word;

pub use block::{Block, BlockReader, GsiError, GsiErrorKind, blocks};
pub use word::{FOOT, UnitCode, Value, Word, WordError, parse_word};
