//! GSI blocks (one line each): GSI-16 lines start with `*`; words are separated by blanks.
//! A reader over whole buffers and a streaming one fed in chunks.

use crate::framer::{Framed, LineFramer};
use crate::gsi::word::{Word, WordError, parse_word};

/// A GSI error with its place: 1-based line and 0-based byte column within the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GsiError {
    /// What was wrong.
    pub kind: GsiErrorKind,
    /// 1-based line number.
    pub line: usize,
    /// 0-based byte column of the offending word.
    pub column: usize,
}

/// What was wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum GsiErrorKind {
    /// A word could not be read.
    Word(WordError),
    /// A line is longer than the reader's buffer.
    LineTooLong,
    /// The input has bytes but no block at all.
    NoBlocks,
    /// A word was read but its value cannot be decoded (an unknown unit code, data that is
    /// not a number).
    UndecodableWord {
        /// Its word index.
        wi: u16,
    },
}

impl core::fmt::Display for GsiError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "line {}, column {}: ", self.line, self.column)?;
        match self.kind {
            GsiErrorKind::Word(WordError::Length) => {
                write!(f, "word is neither 15 (GSI-8) nor 23 (GSI-16) characters")
            }
            GsiErrorKind::Word(WordError::WordIndex) => write!(f, "bad word index"),
            GsiErrorKind::Word(WordError::Sign) => write!(f, "sign is not + or -"),
            GsiErrorKind::LineTooLong => write!(f, "line too long"),
            GsiErrorKind::NoBlocks => write!(f, "no GSI block in a non-empty input"),
            GsiErrorKind::UndecodableWord { wi } => write!(
                f,
                "the value of word WI {wi} cannot be decoded (unknown unit or not a number)"
            ),
        }
    }
}

impl core::error::Error for GsiError {}

/// One block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Block<'a> {
    /// 1-based line number.
    pub line: usize,
    /// GSI-16 (`*`) or GSI-8.
    pub wide: bool,
    text: &'a [u8],
    offset: usize,
}

impl<'a> Block<'a> {
    /// Reads a block from one line (without terminator); `None` for a blank line.
    pub fn parse(line_no: usize, line: &'a [u8]) -> Result<Option<Self>, GsiError> {
        let trimmed_end = line
            .iter()
            .rposition(|b| !b.is_ascii_whitespace())
            .map_or(0, |i| i + 1);
        let line = line.get(..trimmed_end).unwrap_or(&[]);
        if line.is_empty() {
            return Ok(None);
        }
        let (wide, offset) = if line.first() == Some(&b'*') {
            (true, 1)
        } else {
            (false, 0)
        };
        let block = Block {
            line: line_no,
            wide,
            text: line.get(offset..).unwrap_or(&[]),
            offset,
        };
        // Validate every word now so that iteration cannot fail.
        for w in block.raw_words() {
            parse_word(w.1, wide).map_err(|e| GsiError {
                kind: GsiErrorKind::Word(e),
                line: line_no,
                column: w.0,
            })?;
        }
        Ok(Some(block))
    }

    fn raw_words(&self) -> impl Iterator<Item = (usize, &'a [u8])> + 'a {
        let base = self.offset;
        let text = self.text;
        let mut start = 0usize;
        core::iter::from_fn(move || {
            while text.get(start) == Some(&b' ') {
                start += 1;
            }
            let rest = text.get(start..)?;
            if rest.is_empty() {
                return None;
            }
            let len = rest.iter().position(|b| *b == b' ').unwrap_or(rest.len());
            let word = (base + start, rest.get(..len)?);
            start += len;
            Some(word)
        })
    }

    /// The block's words, in order, with the 0-based byte column each starts at.
    pub fn words_with_columns(&self) -> impl Iterator<Item = (usize, Word<'a>)> + 'a {
        let wide = self.wide;
        self.raw_words()
            .filter_map(move |(column, w)| parse_word(w, wide).ok().map(|w| (column, w)))
    }

    /// The block's words, in order.
    pub fn words(&self) -> impl Iterator<Item = Word<'a>> + 'a {
        self.words_with_columns().map(|(_, w)| w)
    }
}

/// Iterates over the blocks of a whole buffer; CR LF, LF and CR-only line ends; blank lines
/// skipped; a non-empty input without blocks is an error.
pub fn blocks(input: &[u8]) -> impl Iterator<Item = Result<Block<'_>, GsiError>> + '_ {
    let mut rest = input;
    let mut line_no = 0usize;
    let mut any = false;
    let mut finished = false;
    core::iter::from_fn(move || {
        loop {
            if finished {
                return None;
            }
            if rest.is_empty() {
                finished = true;
                let has_content = input.iter().any(|b| !b.is_ascii_whitespace());
                return (!any && has_content).then_some(Err(GsiError {
                    kind: GsiErrorKind::NoBlocks,
                    line: 1,
                    column: 0,
                }));
            }
            line_no += 1;
            let end = rest
                .iter()
                .position(|b| *b == b'\r' || *b == b'\n')
                .unwrap_or(rest.len());
            let line = rest.get(..end).unwrap_or(&[]);
            let next = match (rest.get(end), rest.get(end + 1)) {
                (Some(b'\r'), Some(b'\n')) => end + 2,
                (Some(_), _) => end + 1,
                (None, _) => end,
            };
            rest = rest.get(next..).unwrap_or(&[]);
            match Block::parse(line_no, line) {
                Ok(Some(b)) => {
                    any = true;
                    return Some(Ok(b));
                }
                Ok(None) => continue,
                Err(e) => {
                    any = true;
                    return Some(Err(e));
                }
            }
        }
    })
}

/// A streaming block reader fed bytes in chunks of any size, with a line buffer of `N` bytes.
#[derive(Debug, Clone, Default)]
pub struct BlockReader<const N: usize> {
    framer: LineFramer<N>,
    line_no: usize,
}

impl<const N: usize> BlockReader<N> {
    /// A reader at line 1.
    pub const fn new() -> Self {
        Self {
            framer: LineFramer::new(),
            line_no: 0,
        }
    }

    /// Feeds bytes; calls `sink` with every complete block or error, in order.
    pub fn consume(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<Block<'_>, GsiError>)) {
        for &b in bytes {
            let line_no = self.line_no + 1;
            match self.framer.push(b) {
                Framed::Pending => {}
                Framed::Line(line) => {
                    self.line_no = line_no;
                    if let Some(result) = Block::parse(line_no, line).transpose() {
                        sink(result);
                    }
                }
                Framed::Overflow => {
                    self.line_no = line_no;
                    sink(Err(GsiError {
                        kind: GsiErrorKind::LineTooLong,
                        line: line_no,
                        column: N,
                    }));
                }
            }
        }
    }

    /// Ends the input: a last line without terminator is read too.
    pub fn finish(&mut self, mut sink: impl FnMut(Result<Block<'_>, GsiError>)) {
        let line_no = self.line_no + 1;
        if let Some(result) = Block::parse(line_no, self.framer.pending()).transpose() {
            sink(result);
        }
        self.framer.reset();
    }
}
