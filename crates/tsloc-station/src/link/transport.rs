//! Transports with whole-command deadlines: [`SetTimeout`], what a driver needs of its
//! transport, [`FixedTimeout`] for one that keeps its own, and [`Polled`] for one that has none
//! (a UART), its deadlines on the firmware's [`Clock`].

use embedded_io::{ErrorKind, Read, Write};
use tsloc_time::{Clock, Duration, Instant};

/// A transport whose deadline a driver sets per command.
pub trait SetTimeout {
    /// Starts the command's deadline: reads fail with a `TimedOut` error once `timeout` has
    /// passed since this call, however many bytes arrive in between (the host ports do this; a
    /// transport that only has a per-read timeout bounds each read, not the command).
    fn set_read_timeout(&mut self, timeout: Duration);
}

/// Adapts a transport that keeps one timeout of its own.
#[derive(Debug)]
pub struct FixedTimeout<T>(pub T);

impl<T> SetTimeout for FixedTimeout<T> {
    fn set_read_timeout(&mut self, _timeout: Duration) {}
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
    deadline: Option<Instant>,
}

impl<T, C: Clock, D: embedded_hal::delay::DelayNs> Polled<T, C, D> {
    /// `io` with deadlines on `clock`, polling every `poll_us` microseconds on `delay`.
    pub fn new(io: T, clock: C, delay: D, poll_us: u32) -> Self {
        Self {
            io,
            clock,
            delay,
            poll_us,
            deadline: None,
        }
    }

    /// Gives the transport, the clock and the delay back.
    pub fn into_inner(self) -> (T, C, D) {
        (self.io, self.clock, self.delay)
    }
}

impl<T, C: Clock, D> SetTimeout for Polled<T, C, D> {
    fn set_read_timeout(&mut self, timeout: Duration) {
        self.deadline = Some(self.clock.now() + timeout);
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
                .deadline
                .is_some_and(|deadline| self.clock.now() >= deadline)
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
