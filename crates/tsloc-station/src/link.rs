//! A line-oriented link over an `embedded_io` transport: send a request, read reply lines.
//! Shared by every line protocol's driver.

use embedded_io::{ErrorKind, Read, Write};

use crate::framer::{Framed, LineFramer};
use crate::station::HostClock;

/// Longest reply line accepted.
pub const MAX_LINE: usize = 512;

/// A transport whose deadline a driver sets per command.
pub trait SetTimeout {
    /// Starts the command's deadline: reads fail with a `TimedOut` error once `ms`
    /// milliseconds have passed since this call, however many bytes arrive in between (the
    /// host ports do this; a transport that only has a per-read timeout bounds each read, not
    /// the command).
    fn set_read_timeout(&mut self, ms: u32);
}

/// Adapts a transport that keeps one timeout of its own.
#[derive(Debug)]
pub struct FixedTimeout<T>(pub T);

impl<T> SetTimeout for FixedTimeout<T> {
    fn set_read_timeout(&mut self, _ms: u32) {}
}
impl<T: embedded_io::ErrorType> embedded_io::ErrorType for FixedTimeout<T> {
    type Error = T::Error;
}
impl<T: Read> Read for FixedTimeout<T> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        self.0.read(buf)
    }
}
impl<T: Write> Write for FixedTimeout<T> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        self.0.flush()
    }
}

/// A monotonic clock in milliseconds that firmware gives a driver (a timer peripheral, a
/// SysTick count, embassy-time's `Instant`); any `FnMut() -> u64` is one.
pub trait Clock {
    /// Milliseconds since any fixed start; never goes back.
    fn now_ms(&mut self) -> u64;
}

impl<F: FnMut() -> u64> Clock for F {
    fn now_ms(&mut self) -> u64 {
        self()
    }
}

/// A transport error, or the deadline of [`Polled`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PolledError<E> {
    /// The transport failed.
    Io(E),
    /// The command's deadline passed before a byte arrived.
    TimedOut,
}

impl<E: embedded_io::Error> embedded_io::Error for PolledError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            PolledError::Io(e) => e.kind(),
            PolledError::TimedOut => ErrorKind::TimedOut,
        }
    }
}

impl<E: core::fmt::Debug> core::fmt::Display for PolledError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PolledError::Io(e) => write!(f, "transport error: {e:?}"),
            PolledError::TimedOut => f.write_str("the command's deadline passed"),
        }
    }
}

impl<E: core::fmt::Debug> core::error::Error for PolledError<E> {}

/// A transport without read timeouts of its own (a UART, a USB CDC class) given whole-command
/// deadlines from the firmware's clock: [`SetTimeout`] starts a deadline on `clock`, and reads
/// wait for `read_ready` — pausing `poll_us` on `delay` between polls — until a byte is there
/// or the deadline has passed (then `TimedOut`). Without a deadline set, reads wait as long as
/// the transport does.
#[derive(Debug)]
pub struct Polled<T, C, D> {
    io: T,
    clock: C,
    delay: D,
    poll_us: u32,
    deadline_ms: Option<u64>,
}

impl<T, C: Clock, D: embedded_hal::delay::DelayNs> Polled<T, C, D> {
    /// `io` with deadlines on `clock`, polling every `poll_us` microseconds on `delay`.
    pub fn new(io: T, clock: C, delay: D, poll_us: u32) -> Self {
        Self {
            io,
            clock,
            delay,
            poll_us,
            deadline_ms: None,
        }
    }

    /// Gives the transport, the clock and the delay back.
    pub fn into_inner(self) -> (T, C, D) {
        (self.io, self.clock, self.delay)
    }
}

impl<T, C: Clock, D> SetTimeout for Polled<T, C, D> {
    fn set_read_timeout(&mut self, ms: u32) {
        self.deadline_ms = Some(self.clock.now_ms().saturating_add(u64::from(ms)));
    }
}

impl<T: embedded_io::ErrorType, C, D> embedded_io::ErrorType for Polled<T, C, D> {
    type Error = PolledError<T::Error>;
}

impl<T, C, D> Read for Polled<T, C, D>
where
    T: Read + embedded_io::ReadReady,
    C: Clock,
    D: embedded_hal::delay::DelayNs,
{
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        loop {
            if self.io.read_ready().map_err(PolledError::Io)? {
                return self.io.read(buf).map_err(PolledError::Io);
            }
            if self
                .deadline_ms
                .is_some_and(|deadline| self.clock.now_ms() >= deadline)
            {
                return Err(PolledError::TimedOut);
            }
            self.delay.delay_us(self.poll_us);
        }
    }
}

impl<T: Write, C, D> Write for Polled<T, C, D> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.io.write(buf).map_err(PolledError::Io)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.io.flush().map_err(PolledError::Io)
    }
}

/// Why no line arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LinkError<E> {
    /// The transport failed.
    Io(E),
    /// The read timed out.
    Timeout,
    /// The transport was closed (read returned 0).
    Closed,
    /// A line was longer than [`MAX_LINE`].
    LineTooLong,
}

/// Bytes read from the transport at a time.
const RX_CHUNK: usize = 64;

/// The link: a transport, a receive buffer and a line framer.
#[derive(Debug)]
pub struct LineLink<T> {
    io: T,
    framer: LineFramer<MAX_LINE>,
    rx: [u8; RX_CHUNK],
    rx_len: usize,
    rx_pos: usize,
    clock: Option<HostClock>,
    line_time: Option<u64>,
}

impl<T, E> LineLink<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A link on `io`.
    pub fn new(io: T) -> Self {
        Self {
            io,
            framer: LineFramer::new(),
            rx: [0; RX_CHUNK],
            rx_len: 0,
            rx_pos: 0,
            clock: None,
            line_time: None,
        }
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.io
    }

    /// Time-stamps every line that arrives with `clock`.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
    }

    /// The host time at which the last line arrived (with a clock set).
    pub fn line_time(&self) -> Option<u64> {
        self.line_time
    }

    /// Sets the read timeout and writes `bytes` completely.
    pub fn send(&mut self, bytes: &[u8], timeout_ms: u32) -> Result<(), LinkError<E>> {
        self.io.set_read_timeout(timeout_ms);
        self.io.write_all(bytes).map_err(LinkError::Io)?;
        self.io.flush().map_err(LinkError::Io)
    }

    /// Reads until a complete line (CR LF, LF or CR); after a timeout the partial line is
    /// dropped so the next exchange starts clean.
    pub fn read_line(&mut self) -> Result<&[u8], LinkError<E>> {
        loop {
            if self.rx_pos >= self.rx_len {
                self.rx_pos = 0;
                self.rx_len = 0;
                match self.io.read(&mut self.rx) {
                    Ok(0) => return Err(LinkError::Closed),
                    Ok(n) => self.rx_len = n.min(RX_CHUNK),
                    Err(e) if e.kind() == ErrorKind::TimedOut => {
                        self.framer.reset();
                        return Err(LinkError::Timeout);
                    }
                    Err(e) => return Err(LinkError::Io(e)),
                }
            }
            let Some(&byte) = self.rx.get(self.rx_pos) else {
                continue;
            };
            self.rx_pos += 1;
            // Two-step borrow: decide on the framed result first, then hand out the line.
            match self.framer.push(byte) {
                Framed::Pending => {}
                Framed::Overflow => return Err(LinkError::LineTooLong),
                Framed::Line(_) => break,
            }
        }
        self.line_time = self.clock.map(|now| now());
        Ok(self.framer.last_line())
    }
}

/// What went wrong in one exchange of a simple line protocol (GSI Online, Sokkia SET).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ProtocolError<E> {
    /// The link failed (transport error, timeout, closed, overlong line).
    Link(LinkError<E>),
    /// The protocol has no command for this operation.
    Unsupported {
        /// The operation asked for.
        operation: &'static str,
    },
    /// The instrument answered with an error code (GSI Online `@Ennn`, Sokkia `E`).
    Refused {
        /// The code (0 when the protocol gives none).
        code: u16,
    },
    /// The instrument answered with a warning (`@Wnnn`) where data was expected.
    Warning {
        /// The code.
        code: u16,
    },
    /// The reply could not be read; `offset` is the byte in the line.
    Malformed {
        /// Zero-based byte offset.
        offset: usize,
    },
    /// The reply's checksum does not match its text.
    Checksum {
        /// The checksum on the wire.
        received: u16,
        /// The checksum of the text.
        computed: u16,
    },
}

impl<E: embedded_io::Error> crate::station::StationError for ProtocolError<E> {
    fn kind(&self) -> crate::station::FailureKind {
        use crate::station::FailureKind;
        match self {
            ProtocolError::Link(LinkError::Timeout) => FailureKind::Timeout,
            ProtocolError::Link(LinkError::Io(_) | LinkError::Closed) => FailureKind::Link,
            ProtocolError::Link(LinkError::LineTooLong)
            | ProtocolError::Malformed { .. }
            | ProtocolError::Checksum { .. } => FailureKind::Garbled,
            ProtocolError::Unsupported { .. } => FailureKind::Unsupported,
            ProtocolError::Refused { code } | ProtocolError::Warning { code } => {
                FailureKind::Refused { code: *code }
            }
        }
    }
}

/// A transport error in words, from its kind (the transport's own error type may have no
/// readable text, and its `Debug` form is not for people).
pub fn transport_error_text(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::NotFound => "the device was not found",
        ErrorKind::PermissionDenied => "permission denied",
        ErrorKind::ConnectionRefused => "the connection was refused",
        ErrorKind::ConnectionReset => "the connection was reset by the device",
        ErrorKind::ConnectionAborted => "the connection was aborted",
        ErrorKind::NotConnected => "not connected",
        ErrorKind::BrokenPipe => "the line is broken (the device or the other end went away)",
        ErrorKind::TimedOut => "timed out",
        ErrorKind::Interrupted => "interrupted",
        ErrorKind::OutOfMemory => "out of memory",
        ErrorKind::InvalidInput | ErrorKind::InvalidData => "invalid data on the line",
        ErrorKind::WriteZero => "the device accepted no more bytes",
        ErrorKind::Unsupported => "the transport does not support this",
        _ => "an I/O error of the transport",
    }
}

impl<E: embedded_io::Error> core::fmt::Display for ProtocolError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ProtocolError::Link(LinkError::Io(e)) => {
                write!(f, "transport error: {}", transport_error_text(e.kind()))
            }
            ProtocolError::Link(LinkError::Timeout) => write!(f, "no reply within the timeout"),
            ProtocolError::Link(LinkError::Closed) => write!(f, "transport closed"),
            ProtocolError::Link(LinkError::LineTooLong) => {
                write!(f, "reply line longer than {MAX_LINE} bytes")
            }
            ProtocolError::Unsupported { operation } => {
                write!(f, "the protocol cannot {operation}")
            }
            ProtocolError::Refused { code } => write!(f, "instrument error {code}"),
            ProtocolError::Warning { code } => {
                write!(f, "instrument warning {code} instead of data")
            }
            ProtocolError::Malformed { offset } => write!(f, "malformed reply at byte {offset}"),
            ProtocolError::Checksum { received, computed } => {
                write!(
                    f,
                    "checksum mismatch: received {received:#x}, computed {computed:#x}"
                )
            }
        }
    }
}

impl<E: embedded_io::Error> core::error::Error for ProtocolError<E> {}

impl<E> From<LinkError<E>> for ProtocolError<E> {
    fn from(e: LinkError<E>) -> Self {
        ProtocolError::Link(e)
    }
}

/// The `TotalStation` methods of a protocol without motorisation, ATR or target selection:
/// each answers [`ProtocolError::Unsupported`] naming the operation.
macro_rules! no_motion {
    () => {
        fn set_target(&mut self, _target: $crate::station::Target) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "set the target",
            })
        }

        fn aim(&mut self, _hz: f64, _v: f64) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported { operation: "aim" })
        }

        fn acquire(&mut self, _window: $crate::station::SearchWindow) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "fine-adjust onto a prism",
            })
        }

        fn set_lock(&mut self, _on: bool) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "lock onto a prism",
            })
        }

        fn lock_status(&mut self) -> Result<$crate::station::LockStatus, Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "read the lock status",
            })
        }
    };
}
pub(crate) use no_motion;
