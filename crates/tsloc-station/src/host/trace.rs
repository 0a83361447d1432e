//! Byte traces of a device link, recorded and replayed.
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
//! CR and LF are `\r` and `\n`; every other byte is `\xHH`.

extern crate std;

use std::fmt::Write as _;
use std::string::String;
use std::time::Instant;
use std::vec::Vec;

use embedded_io::{ErrorKind, Read, Write};

use crate::link::SetTimeout;

/// Who sent a record's bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Host to device.
    ToDevice,
    /// Device to host.
    FromDevice,
    /// A read that timed out.
    Timeout,
}

/// One trace record.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRecord {
    /// Seconds since the recording started.
    pub time: f64,
    /// Direction.
    pub direction: Direction,
    /// The bytes (empty for a timeout).
    pub bytes: Vec<u8>,
}

/// Escapes bytes for the trace format.
pub fn escape(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    for &b in bytes {
        match b {
            b'\\' => s.push_str("\\\\"),
            b'\r' => s.push_str("\\r"),
            b'\n' => s.push_str("\\n"),
            0x20..=0x7e => s.push(char::from(b)),
            _ => {
                let _ = write!(s, "\\x{b:02x}");
            }
        }
    }
    s
}

fn unescape(text: &str, line: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(text.len());
    let bytes = text.as_bytes();
    let mut i = 0;
    while let Some(&b) = bytes.get(i) {
        if b != b'\\' {
            out.push(b);
            i += 1;
            continue;
        }
        match bytes.get(i + 1) {
            Some(b'\\') => out.push(b'\\'),
            Some(b'r') => out.push(b'\r'),
            Some(b'n') => out.push(b'\n'),
            Some(b'x') => {
                let hex = text
                    .get(i + 2..i + 4)
                    .ok_or_else(|| std::format!("line {line}: truncated \\x escape"))?;
                out.push(
                    u8::from_str_radix(hex, 16)
                        .map_err(|_| std::format!("line {line}: bad \\x escape {hex:?}"))?,
                );
                i += 2;
            }
            _ => {
                return Err(std::format!(
                    "line {line}: unknown escape at column {}",
                    i + 1
                ));
            }
        }
        i += 2;
    }
    Ok(out)
}

/// Parses a trace file; errors name the line.
pub fn parse_trace(text: &str) -> Result<Vec<TraceRecord>, String> {
    // A file that is not a trace (empty, or another format) is refused, not replayed as nothing.
    if !text.trim_start().starts_with("# tsloc trace") {
        return Err("line 1: not a tsloc trace (no '# tsloc trace v1' header)".into());
    }
    let mut records = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = index + 1;
        if raw.starts_with('#') || raw.trim().is_empty() {
            continue;
        }
        let mut parts = raw.splitn(3, ' ');
        let time: f64 = parts
            .next()
            .and_then(|t| t.parse().ok())
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| std::format!("line {line}: missing or bad time"))?;
        let (direction, bytes) = match (parts.next(), parts.next()) {
            (Some(">"), Some(rest)) => (Direction::ToDevice, unescape(rest, line)?),
            (Some("<"), Some(rest)) => (Direction::FromDevice, unescape(rest, line)?),
            (Some("!"), Some("timeout")) => (Direction::Timeout, Vec::new()),
            _ => {
                return Err(std::format!(
                    "line {line}: expected '>', '<' or '! timeout' after the time"
                ));
            }
        };
        records.push(TraceRecord {
            time,
            direction,
            bytes,
        });
    }
    Ok(records)
}

/// A transport that tees every byte, with direction and time, into a trace.
#[derive(Debug)]
pub struct Recorder<T, W> {
    inner: T,
    sink: W,
    start: Instant,
}

impl<T, W: std::io::Write> Recorder<T, W> {
    /// Starts a recording of `inner` into `sink` (a file, typically) with a header comment.
    pub fn new(inner: T, mut sink: W, comment: &str) -> std::io::Result<Self> {
        writeln!(sink, "# tsloc trace v1")?;
        for line in comment.lines() {
            writeln!(sink, "# {line}")?;
        }
        Ok(Self {
            inner,
            sink,
            start: Instant::now(),
        })
    }

    /// Writes and flushes one record (nothing measured is lost); a trace that cannot be
    /// written fails the transport, so the command fails instead of leaving an empty trace.
    fn record(&mut self, direction: &str, body: &str) -> std::io::Result<()> {
        let t = self.start.elapsed().as_secs_f64();
        writeln!(self.sink, "{t:.6} {direction} {body}")
            .and_then(|()| self.sink.flush())
            .map_err(|e| std::io::Error::new(e.kind(), std::format!("cannot write the trace: {e}")))
    }

    /// Ends the recording and gives the transport and the sink back.
    pub fn into_inner(self) -> (T, W) {
        (self.inner, self.sink)
    }
}

impl<T: embedded_io::ErrorType, W> embedded_io::ErrorType for Recorder<T, W> {
    type Error = T::Error;
}

impl<T: Read, W: std::io::Write> Read for Recorder<T, W>
where
    T::Error: From<std::io::Error>,
{
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        match self.inner.read(buf) {
            Ok(n) => {
                if n > 0 {
                    let body = escape(buf.get(..n).unwrap_or(&[]));
                    self.record("<", &body)?;
                }
                Ok(n)
            }
            Err(e) => {
                if embedded_io::Error::kind(&e) == ErrorKind::TimedOut {
                    self.record("!", "timeout")?;
                }
                Err(e)
            }
        }
    }
}

impl<T: Write, W: std::io::Write> Write for Recorder<T, W>
where
    T::Error: From<std::io::Error>,
{
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        let n = self.inner.write(buf)?;
        let body = escape(buf.get(..n).unwrap_or(&[]));
        self.record(">", &body)?;
        Ok(n)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.inner.flush()
    }
}

impl<T: SetTimeout, W> SetTimeout for Recorder<T, W> {
    fn set_read_timeout(&mut self, ms: u32) {
        self.inner.set_read_timeout(ms);
    }
}

/// Why a replay failed.
#[derive(Debug, Clone, PartialEq, Eq)]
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

impl core::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReplayError::WriteMismatch {
                record,
                offset,
                expected,
                got,
            } => write!(
                f,
                "trace record {record}, byte {offset}: the driver wrote {:?}, the trace has {:?}",
                escape(&[*got]),
                escape(&[*expected])
            ),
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
/// host write recorded before them has been made, as on a real line.
#[derive(Debug, Clone)]
pub struct Replay {
    records: Vec<TraceRecord>,
    /// Next host record to match, and the offset in it.
    write: (usize, usize),
    /// Next device record (or timeout) to serve, and the offset in it.
    read: (usize, usize),
    chunk: usize,
}

impl Replay {
    /// A replay of `records`, reading at most `chunk` bytes at a time.
    pub fn new(records: Vec<TraceRecord>, chunk: usize) -> Self {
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
        let records = &self.records;
        let done = |r: &TraceRecord, offset: usize| {
            r.direction != Direction::Timeout && offset >= r.bytes.len()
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
        let last_unread = |(index, offset): (usize, usize)| {
            index + 1 >= self.records.len()
                && self.records.get(index).is_some_and(|r| {
                    r.direction == Direction::FromDevice
                        && matches!(r.bytes.get(offset..), Some(b"" | b"\n"))
                })
        };
        self.write.0 >= self.records.len()
            && (self.read.0 >= self.records.len() || last_unread(self.read))
    }
}

impl embedded_io::ErrorType for Replay {
    type Error = ReplayError;
}

impl Read for Replay {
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
        let rest = r.bytes.get(offset..).unwrap_or(&[]);
        let n = rest.len().min(buf.len()).min(self.chunk);
        buf.get_mut(..n)
            .unwrap_or(&mut [])
            .copy_from_slice(rest.get(..n).unwrap_or(&[]));
        self.read = (index, offset + n);
        Ok(n)
    }
}

impl Write for Replay {
    fn write(&mut self, buf: &[u8]) -> Result<usize, ReplayError> {
        for &got in buf {
            self.skip();
            let (record, offset) = self.write;
            let Some(r) = self.records.get(record) else {
                return Err(ReplayError::UnexpectedWrite { record });
            };
            let expected = r.bytes.get(offset).copied().unwrap_or(0);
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

impl SetTimeout for Replay {
    fn set_read_timeout(&mut self, _ms: u32) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_round_trips_every_byte() {
        let all: Vec<u8> = (0..=255).collect();
        let text = std::format!("# tsloc trace v1\n0.0 > {}", escape(&all));
        let parsed = parse_trace(&text).unwrap();
        assert_eq!(parsed[0].bytes, all);
        assert!(
            parse_trace("x > a")
                .unwrap_err()
                .contains("not a tsloc trace")
        );
        assert!(
            parse_trace("# tsloc trace v1\nx > a")
                .unwrap_err()
                .contains("line 2")
        );
        assert!(
            parse_trace("# tsloc trace v1\n0.1 ? a")
                .unwrap_err()
                .contains("expected")
        );
        assert!(
            parse_trace("# tsloc trace v1\n0.1 > \\q")
                .unwrap_err()
                .contains("unknown escape")
        );
    }
}
