//! Recording a device link into a trace, and reading a trace file into vectors. The format, the
//! records and the replay are in [`crate::trace`] (no_std); this module adds what needs std.

extern crate std;

use std::string::String;
use std::time::Instant;
use std::vec::Vec;

use embedded_io::{ErrorKind, Read, Write};

use crate::link::SetTimeout;
use crate::trace::{TraceError, trace_lines, write_escaped};

/// One record with its bytes in a vector.
pub type TraceRecord = crate::trace::TraceRecord<Vec<u8>>;

/// A replay of records held in a vector.
pub type Replay = crate::trace::Replay<Vec<TraceRecord>>;

/// Escapes bytes for the trace format.
pub fn escape(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    let _ = write_escaped(&mut s, bytes);
    s
}

/// Parses a trace file; errors name the line.
pub fn parse_trace(text: &str) -> Result<Vec<TraceRecord>, TraceError> {
    trace_lines(text)
        .map(|line| {
            let line = line?;
            let mut bytes = Vec::with_capacity(line.escaped.len());
            line.unescape(|b| {
                bytes.push(b);
                Ok(())
            })?;
            Ok(TraceRecord {
                time: line.time,
                direction: line.direction,
                bytes,
            })
        })
        .collect()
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
    fn set_read_timeout(&mut self, timeout: tsloc_time::Duration) {
        self.inner.set_read_timeout(timeout);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::string::ToString;

    #[test]
    fn escaping_round_trips_every_byte() {
        let all: Vec<u8> = (0..=255).collect();
        let text = std::format!("# tsloc trace v1\n0.0 > {}", escape(&all));
        let parsed = parse_trace(&text).unwrap();
        assert_eq!(parsed[0].bytes, all);
        assert!(
            parse_trace("x > a")
                .unwrap_err()
                .to_string()
                .contains("not a tsloc trace")
        );
        assert!(
            parse_trace("# tsloc trace v1\nx > a")
                .unwrap_err()
                .to_string()
                .contains("line 2")
        );
        assert!(
            parse_trace("# tsloc trace v1\n0.1 ? a")
                .unwrap_err()
                .to_string()
                .contains("expected")
        );
        assert!(
            parse_trace("# tsloc trace v1\n0.1 > \\q")
                .unwrap_err()
                .to_string()
                .contains("unknown escape")
        );
    }
}
