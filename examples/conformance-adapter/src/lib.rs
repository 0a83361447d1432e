//! A `TotalStation` for an instrument tsloc does not know, written outside tsloc: the made-up
//! "ACME" line protocol (`M` CR LF → `M,<Hz gon>,<V gon>,<SD m>` or `E,<code>`, 404 for no
//! prism), over any `embedded_io` transport that holds a deadline for a whole exchange
//! (`tsloc_station::SetTimeout`, as tsloc's host ports do). Its tests run tsloc's conformance
//! kit (`tests/kit.rs`).
#![no_std]

use embedded_io::{ErrorKind, Read, Write};
use tsloc_station::{
    FailureKind, InstrumentInfo, LockStatus, Observation, Quality, SearchWindow, SetTimeout,
    StationError, Target, TotalStation,
};

/// Why an ACME exchange failed.
#[derive(Debug)]
pub enum AcmeError<E> {
    /// The transport failed.
    Io(E),
    /// No whole reply within the deadline.
    Timeout,
    /// The line closed.
    Closed,
    /// The reply could not be read, at this byte.
    Garbled(usize),
    /// The instrument answered `E,<code>`.
    Refused(u16),
    /// No such command.
    Unsupported(&'static str),
}

impl<E: core::fmt::Debug> core::fmt::Display for AcmeError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AcmeError::Io(e) => write!(f, "transport error: {e:?}"),
            AcmeError::Timeout => f.write_str("no reply within the deadline"),
            AcmeError::Closed => f.write_str("the line closed"),
            AcmeError::Garbled(at) => write!(f, "unreadable reply at byte {at}"),
            AcmeError::Refused(code) => write!(f, "instrument error {code}"),
            AcmeError::Unsupported(what) => write!(f, "ACME cannot {what}"),
        }
    }
}

impl<E: core::fmt::Debug> StationError for AcmeError<E> {
    fn kind(&self) -> FailureKind {
        match self {
            AcmeError::Io(_) | AcmeError::Closed => FailureKind::Link,
            AcmeError::Timeout => FailureKind::Timeout,
            AcmeError::Garbled(_) => FailureKind::Garbled,
            AcmeError::Refused(404) => FailureKind::NoTarget,
            AcmeError::Refused(code) => FailureKind::Refused { code: *code },
            AcmeError::Unsupported(_) => FailureKind::Unsupported,
        }
    }
}

/// An ACME instrument on a transport.
pub struct Acme<T> {
    io: T,
    timeout: tsloc_station::Duration,
}

impl<T, E> Acme<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io`, each exchange bounded by `timeout_ms`.
    pub fn new(io: T, timeout_ms: u32) -> Self {
        Self {
            io,
            timeout: tsloc_station::Duration::from_millis(u64::from(timeout_ms)),
        }
    }

    /// One request and its reply line (without CR LF).
    fn exchange(&mut self, request: &[u8]) -> Result<heapless::Vec<u8, 96>, AcmeError<E>> {
        self.io.set_read_timeout(self.timeout);
        self.io.write_all(request).map_err(AcmeError::Io)?;
        self.io.flush().map_err(AcmeError::Io)?;
        let mut line = heapless::Vec::new();
        let mut byte = [0u8; 1];
        loop {
            match self.io.read(&mut byte) {
                Ok(0) => return Err(AcmeError::Closed),
                Ok(_) if byte[0] == b'\n' => return Ok(line),
                Ok(_) if byte[0] == b'\r' => {}
                Ok(_) => line.push(byte[0]).map_err(|_| AcmeError::Garbled(96))?,
                Err(e) if e.kind() == ErrorKind::TimedOut => return Err(AcmeError::Timeout),
                Err(e) => return Err(AcmeError::Io(e)),
            }
        }
    }
}

/// The `index`-th comma-separated field of `line` as a number, and its byte offset.
fn field(line: &[u8], index: usize) -> Result<f64, usize> {
    let mut offset = 0;
    for (i, text) in line.split(|b| *b == b',').enumerate() {
        if i == index {
            return core::str::from_utf8(text)
                .ok()
                .and_then(|t| t.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or(offset);
        }
        offset += text.len() + 1;
    }
    Err(line.len())
}

fn gon(g: f64) -> f64 {
    g * core::f64::consts::PI / 200.0
}

impl<T, E> TotalStation for Acme<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = AcmeError<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        let mut name = heapless::String::new();
        let _ = name.push_str("ACME (not identified)");
        Ok(InstrumentInfo::named(name, 0))
    }

    fn set_target(&mut self, _: Target) -> Result<(), Self::Error> {
        Err(AcmeError::Unsupported("set the target"))
    }

    fn aim(&mut self, _: f64, _: f64) -> Result<(), Self::Error> {
        Err(AcmeError::Unsupported("aim"))
    }

    fn acquire(&mut self, _: SearchWindow) -> Result<(), Self::Error> {
        Err(AcmeError::Unsupported("fine-adjust"))
    }

    fn set_lock(&mut self, _: bool) -> Result<(), Self::Error> {
        Err(AcmeError::Unsupported("lock"))
    }

    fn lock_status(&mut self) -> Result<LockStatus, Self::Error> {
        Err(AcmeError::Unsupported("read the lock"))
    }

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        let line = self.exchange(b"M\r\n")?;
        match line.first() {
            Some(b'E') => {
                let code = field(&line, 1).map_err(AcmeError::Garbled)?;
                Err(AcmeError::Refused(code as u16))
            }
            Some(b'M') => {
                let value = |i| field(&line, i).map_err(AcmeError::Garbled);
                let (hz, v, sd) = (gon(value(1)?), gon(value(2)?), value(3)?);
                let tau = core::f64::consts::TAU;
                if !(0.0..tau).contains(&hz) || !(0.0..tau).contains(&v) || sd <= 0.0 {
                    return Err(AcmeError::Garbled(0));
                }
                Ok(Observation {
                    hz,
                    v,
                    sd: Some(sd),
                    quality: Quality::Full,
                    instrument_time_ms: None,
                    host_time_ms: None,
                })
            }
            _ => Err(AcmeError::Garbled(0)),
        }
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        Err(AcmeError::Unsupported("abort"))
    }
}
