//! Byte traces of a device link, read and played back without std (protocol tests on a device).
//!
//! Text format, one record per line:
//!
//! ```text
//! # tsloc trace v1
//! # any comment lines
//! 0.000125 > %R1Q,5004,1:\r\n
//! 0.153311 < %R1P,0,1:0,"TS16 1\" R500"\r\n
//! 3.001442 ! timeout
//! ```
//!
//! The first field is seconds since the recording started; `>` is host → device, `<` device →
//! host, `!` a read timeout. Bytes 0x20–0x7E are written as they are except `\`, which is `\\`;
//! CR and LF are `\r` and `\n`; every other byte is `\xHH`. The host module (feature `std`)
//! records such traces and reads them into vectors; [`parse_trace_fixed`] reads one into fixed
//! capacity, and [`Replay`] plays either back as an `embedded_io` transport.

use core::ops::Deref;

use embedded_io::{ErrorKind, Read, Write};

use crate::link::SetTimeout;

/// Who sent a record's bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Direction {
    /// Host to device.
    ToDevice,
    /// Device to host.
    FromDevice,
    /// A read that timed out.
    Timeout,
}

/// One trace record; `B` holds its bytes (a `Vec<u8>` on a host, a `heapless::Vec` on a device).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRecord<B> {
    /// Seconds since the recording started.
    pub time: f64,
    /// Direction.
    pub direction: Direction,
    /// The bytes (empty for a timeout).
    pub bytes: B,
}

/// What is wrong with a trace's text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum TraceErrorKind {
    /// The text does not start with the `# tsloc trace v1` header.
    NotATrace,
    /// The time field is missing, not a number or not finite.
    BadTime,
    /// Neither `>`, `<` nor `! timeout` follows the time.
    BadDirection,
    /// A `\x` escape without two hex digits.
    BadHexEscape {
        /// One-based column of the backslash in the record's bytes field.
        column: usize,
    },
    /// A backslash before another character than `\`, `r`, `n` or `x`.
    UnknownEscape {
        /// One-based column of the backslash in the record's bytes field.
        column: usize,
    },
    /// More records, or a longer record, than the fixed capacity holds.
    Capacity,
}

/// A trace that could not be read: what, and on which line (one-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TraceError {
    /// One-based line.
    pub line: usize,
    /// What is wrong.
    pub kind: TraceErrorKind,
}

impl core::fmt::Display for TraceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let line = self.line;
        match self.kind {
            TraceErrorKind::NotATrace => {
                write!(
                    f,
                    "line {line}: not a tsloc trace (no '# tsloc trace v1' header)"
                )
            }
            TraceErrorKind::BadTime => write!(f, "line {line}: missing or bad time"),
            TraceErrorKind::BadDirection => write!(
                f,
                "line {line}: expected '>', '<' or '! timeout' after the time"
            ),
            TraceErrorKind::BadHexEscape { column } => {
                write!(f, "line {line}: bad \\x escape at column {column}")
            }
            TraceErrorKind::UnknownEscape { column } => {
                write!(f, "line {line}: unknown escape at column {column}")
            }
            TraceErrorKind::Capacity => {
                write!(f, "line {line}: more than the fixed capacity holds")
            }
        }
    }
}

impl core::error::Error for TraceError {}

/// One record's line, not yet unescaped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceLine<'a> {
    /// One-based line number in the text.
    pub line: usize,
    /// Seconds since the recording started.
    pub time: f64,
    /// Direction.
    pub direction: Direction,
    /// The escaped bytes (empty for a timeout).
    pub escaped: &'a str,
}

impl TraceLine<'_> {
    /// Unescapes the bytes, handing each to `push`; `push` failing means no room
    /// ([`TraceErrorKind::Capacity`]).
    pub fn unescape(&self, mut push: impl FnMut(u8) -> Result<(), ()>) -> Result<(), TraceError> {
        let error = |kind| TraceError {
            line: self.line,
            kind,
        };
        // Columns count from the start of the escaped bytes, one-based.
        let column_of = |i: usize| i + 1;
        let bytes = self.escaped.as_bytes();
        let mut i = 0;
        while let Some(&b) = bytes.get(i) {
            let (byte, width) = if b != b'\\' {
                (b, 1)
            } else {
                match bytes.get(i + 1) {
                    Some(b'\\') => (b'\\', 2),
                    Some(b'r') => (b'\r', 2),
                    Some(b'n') => (b'\n', 2),
                    Some(b'x') => {
                        let hex = self.escaped.get(i + 2..i + 4).and_then(|h| {
                            h.bytes()
                                .all(|c| c.is_ascii_hexdigit())
                                .then(|| u8::from_str_radix(h, 16).ok())
                                .flatten()
                        });
                        match hex {
                            Some(v) => (v, 4),
                            None => {
                                return Err(error(TraceErrorKind::BadHexEscape {
                                    column: column_of(i),
                                }));
                            }
                        }
                    }
                    _ => {
                        return Err(error(TraceErrorKind::UnknownEscape {
                            column: column_of(i),
                        }));
                    }
                }
            };
            push(byte).map_err(|()| error(TraceErrorKind::Capacity))?;
            i += width;
        }
        Ok(())
    }
}

/// The record lines of a trace, in order; comment and blank lines are skipped. The first item
/// is an error when the text has no `# tsloc trace` header (a file of another format is refused,
/// not replayed as nothing).
pub fn trace_lines(text: &str) -> impl Iterator<Item = Result<TraceLine<'_>, TraceError>> {
    let header = text.trim_start().starts_with("# tsloc trace");
    let refusal = (!header).then_some(Err(TraceError {
        line: 1,
        kind: TraceErrorKind::NotATrace,
    }));
    let lines = text
        .lines()
        .enumerate()
        .filter(move |_| header)
        .filter(|(_, raw)| !(raw.starts_with('#') || raw.trim().is_empty()))
        .map(|(index, raw)| parse_line(index + 1, raw));
    refusal.into_iter().chain(lines)
}

fn parse_line(line: usize, raw: &str) -> Result<TraceLine<'_>, TraceError> {
    let error = |kind| TraceError { line, kind };
    let mut parts = raw.splitn(3, ' ');
    let time = parts
        .next()
        .and_then(crate::decimal::parse_decimal)
        .filter(|t| t.is_finite())
        .ok_or(error(TraceErrorKind::BadTime))?;
    let (direction, escaped) = match (parts.next(), parts.next()) {
        (Some(">"), Some(rest)) => (Direction::ToDevice, rest),
        (Some("<"), Some(rest)) => (Direction::FromDevice, rest),
        (Some("!"), Some("timeout")) => (Direction::Timeout, ""),
        _ => return Err(error(TraceErrorKind::BadDirection)),
    };
    Ok(TraceLine {
        line,
        time,
        direction,
        escaped,
    })
}

/// Reads a trace into fixed capacity: at most `R` records of at most `L` bytes each.
pub fn parse_trace_fixed<const R: usize, const L: usize>(
    text: &str,
) -> Result<heapless::Vec<TraceRecord<heapless::Vec<u8, L>>, R>, TraceError> {
    let mut records = heapless::Vec::new();
    for line in trace_lines(text) {
        let line = line?;
        let mut bytes = heapless::Vec::<u8, L>::new();
        line.unescape(|b| bytes.push(b).map_err(|_| ()))?;
        let record = TraceRecord {
            time: line.time,
            direction: line.direction,
            bytes,
        };
        records.push(record).map_err(|_| TraceError {
            line: line.line,
            kind: TraceErrorKind::Capacity,
        })?;
    }
    Ok(records)
}

/// Why a replay failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ReplayError {
    /// The driver wrote a different byte than the trace holds.
    WriteMismatch {
        /// Index of the trace record.
        record: usize,
        /// Byte offset within it.
        offset: usize,
        /// The byte in the trace.
        expected: u8,
        /// The byte the driver wrote.
        got: u8,
    },
    /// The driver wrote more than the trace holds.
    UnexpectedWrite {
        /// Index of the trace record.
        record: usize,
    },
    /// The driver read before writing what the trace records ahead of the device's answer.
    ReadBeforeWrite {
        /// Index of the device's record.
        record: usize,
    },
    /// The trace has a timeout here.
    Timeout,
}

/// Writes bytes in the trace's escaped form.
pub fn write_escaped(f: &mut impl core::fmt::Write, bytes: &[u8]) -> core::fmt::Result {
    for &b in bytes {
        match b {
            b'\\' => f.write_str("\\\\")?,
            b'\r' => f.write_str("\\r")?,
            b'\n' => f.write_str("\\n")?,
            0x20..=0x7e => f.write_char(char::from(b))?,
            _ => write!(f, "\\x{b:02x}")?,
        }
    }
    Ok(())
}

impl core::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReplayError::WriteMismatch {
                record,
                offset,
                expected,
                got,
            } => {
                write!(
                    f,
                    "trace record {record}, byte {offset}: the driver wrote \""
                )?;
                write_escaped(f, &[*got])?;
                f.write_str("\", the trace has \"")?;
                write_escaped(f, &[*expected])?;
                f.write_str("\"")
            }
            ReplayError::UnexpectedWrite { record } => {
                write!(
                    f,
                    "trace record {record}: the driver wrote more than the trace holds"
                )
            }
            ReplayError::ReadBeforeWrite { record } => write!(
                f,
                "trace record {record}: the driver waits for the device before sending what the trace has it send"
            ),
            ReplayError::Timeout => write!(f, "recorded timeout"),
        }
    }
}

impl core::error::Error for ReplayError {}

impl embedded_io::Error for ReplayError {
    fn kind(&self) -> ErrorKind {
        match self {
            ReplayError::Timeout => ErrorKind::TimedOut,
            _ => ErrorKind::InvalidData,
        }
    }
}

/// A transport that plays a trace back: reads return the device's bytes (at most `chunk` per
/// read), writes must equal the host's recorded bytes. Device bytes become readable once every
/// host write recorded before them has been made, as on a real line. `S` is any slice-like
/// holder of records (a `Vec`, a `heapless::Vec`, a `&[TraceRecord<&[u8]>]`).
#[derive(Debug, Clone)]
pub struct Replay<S> {
    records: S,
    /// Next host record to match, and the offset in it.
    write: (usize, usize),
    /// Next device record (or timeout) to serve, and the offset in it.
    read: (usize, usize),
    chunk: usize,
}

impl<S, B> Replay<S>
where
    S: Deref<Target = [TraceRecord<B>]>,
    B: AsRef<[u8]>,
{
    /// A replay of `records`, reading at most `chunk` bytes at a time.
    pub fn new(records: S, chunk: usize) -> Self {
        let mut replay = Self {
            records,
            write: (0, 0),
            read: (0, 0),
            chunk: chunk.max(1),
        };
        replay.skip();
        replay
    }

    /// Moves both cursors past records they have finished or that are not theirs.
    fn skip(&mut self) {
        let records = &*self.records;
        let done = |r: &TraceRecord<B>, offset: usize| {
            r.direction != Direction::Timeout && offset >= r.bytes.as_ref().len()
        };
        while let Some(r) = records.get(self.write.0) {
            if r.direction != Direction::ToDevice || done(r, self.write.1) {
                self.write = (self.write.0 + 1, 0);
            } else {
                break;
            }
        }
        while let Some(r) = records.get(self.read.0) {
            if r.direction == Direction::ToDevice
                || (r.direction == Direction::FromDevice && done(r, self.read.1))
            {
                self.read = (self.read.0 + 1, 0);
            } else {
                break;
            }
        }
    }

    /// Whether every record was played. The LF of a final CR LF counts as read: a line framer
    /// ends the line at the CR and has no reason to wait for it.
    pub fn is_finished(&self) -> bool {
        let records = &*self.records;
        let last_unread = |(index, offset): (usize, usize)| {
            index + 1 >= records.len()
                && records.get(index).is_some_and(|r| {
                    r.direction == Direction::FromDevice
                        && matches!(r.bytes.as_ref().get(offset..), Some(b"" | b"\n"))
                })
        };
        self.write.0 >= records.len() && (self.read.0 >= records.len() || last_unread(self.read))
    }
}

impl<S> embedded_io::ErrorType for Replay<S> {
    type Error = ReplayError;
}

impl<S, B> Read for Replay<S>
where
    S: Deref<Target = [TraceRecord<B>]>,
    B: AsRef<[u8]>,
{
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, ReplayError> {
        self.skip();
        let (index, offset) = self.read;
        let Some(r) = self.records.get(index) else {
            return Ok(0);
        };
        if self.write.0 < index {
            // The driver waits for a reply to something it has not sent yet.
            return Err(ReplayError::ReadBeforeWrite { record: index });
        }
        if r.direction == Direction::Timeout {
            self.read = (index + 1, 0);
            return Err(ReplayError::Timeout);
        }
        let rest = r.bytes.as_ref().get(offset..).unwrap_or(&[]);
        let n = rest.len().min(buf.len()).min(self.chunk);
        buf.get_mut(..n)
            .unwrap_or(&mut [])
            .copy_from_slice(rest.get(..n).unwrap_or(&[]));
        self.read = (index, offset + n);
        Ok(n)
    }
}

impl<S, B> embedded_io::ReadReady for Replay<S>
where
    S: Deref<Target = [TraceRecord<B>]>,
    B: AsRef<[u8]>,
{
    /// Ready when the trace has device bytes (or a recorded timeout, or its end) to serve now.
    fn read_ready(&mut self) -> Result<bool, ReplayError> {
        self.skip();
        Ok(self.write.0 >= self.read.0 || self.read.0 >= self.records.len())
    }
}

impl<S, B> Write for Replay<S>
where
    S: Deref<Target = [TraceRecord<B>]>,
    B: AsRef<[u8]>,
{
    fn write(&mut self, buf: &[u8]) -> Result<usize, ReplayError> {
        for &got in buf {
            self.skip();
            let (record, offset) = self.write;
            let Some(r) = self.records.get(record) else {
                return Err(ReplayError::UnexpectedWrite { record });
            };
            let expected = r.bytes.as_ref().get(offset).copied().unwrap_or(0);
            if expected != got {
                return Err(ReplayError::WriteMismatch {
                    record,
                    offset,
                    expected,
                    got,
                });
            }
            self.write = (record, offset + 1);
        }
        self.skip();
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), ReplayError> {
        Ok(())
    }
}

impl<S> SetTimeout for Replay<S> {
    fn set_read_timeout(&mut self, _timeout: tsloc_time::Duration) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRACE: &str = "# tsloc trace v1\n# c\n0.1 > ab\\r\\n\n0.2 < \\x41\\\\\n0.3 ! timeout\n";

    #[test]
    fn fixed_capacity_reading_and_its_limits() {
        let records = parse_trace_fixed::<4, 8>(TRACE).unwrap();
        assert_eq!(records.len(), 3);
        assert_eq!(records[0].bytes.as_slice(), b"ab\r\n");
        assert_eq!(records[1].bytes.as_slice(), b"A\\");
        assert_eq!(records[2].direction, Direction::Timeout);
        let short = parse_trace_fixed::<2, 8>(TRACE).unwrap_err();
        assert_eq!((short.line, short.kind), (5, TraceErrorKind::Capacity));
        let narrow = parse_trace_fixed::<4, 3>(TRACE).unwrap_err();
        assert_eq!((narrow.line, narrow.kind), (3, TraceErrorKind::Capacity));
        let refused = parse_trace_fixed::<4, 8>("0.1 > a").unwrap_err();
        assert_eq!(refused.kind, TraceErrorKind::NotATrace);
        let hex = parse_trace_fixed::<4, 8>("# tsloc trace v1\n0.1 > \\x4").unwrap_err();
        assert_eq!(hex.kind, TraceErrorKind::BadHexEscape { column: 1 });
    }

    #[test]
    fn a_fixed_replay_plays_back_and_checks_writes() {
        let records = parse_trace_fixed::<4, 8>(TRACE).unwrap();
        let mut replay = Replay::new(records, 1);
        let mut buf = [0u8; 4];
        assert_eq!(
            replay.read(&mut buf),
            Err(ReplayError::ReadBeforeWrite { record: 1 })
        );
        assert!(!embedded_io::ReadReady::read_ready(&mut replay).unwrap());
        replay.write_all(b"ab\r\n").unwrap();
        assert!(embedded_io::ReadReady::read_ready(&mut replay).unwrap());
        assert_eq!(replay.read(&mut buf), Ok(1));
        assert_eq!(replay.read(&mut buf), Ok(1));
        assert_eq!(replay.read(&mut buf), Err(ReplayError::Timeout));
        assert!(replay.is_finished());
        assert_eq!(
            replay.write(b"x"),
            Err(ReplayError::UnexpectedWrite { record: 3 })
        );
    }
}
