//! What every protocol's exchange and shell share: transports with deadlines ([`SetTimeout`],
//! [`Polled`]), the receive buffer, and the line protocols' sans-IO exchange
//! ([`LineExchange`]) with its operations ([`LineOperation`]) and blocking shell ([`LineLink`]).

use core::convert::Infallible;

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

/// What the input so far amounts to, in every protocol's exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Progress {
    /// The reply has not arrived yet.
    Waiting,
    /// The reply is complete.
    Replied,
}

/// Bytes read at a time by the shells.
pub const RX_CHUNK: usize = 64;

/// Bytes a shell has read but not yet handed to its exchange (what follows a reply stays for
/// the next call).
#[derive(Debug, Clone)]
pub struct Received {
    buf: [u8; RX_CHUNK],
    len: usize,
    pos: usize,
}

impl Default for Received {
    fn default() -> Self {
        Self::new()
    }
}

impl Received {
    /// Nothing received.
    pub const fn new() -> Self {
        Self {
            buf: [0; RX_CHUNK],
            len: 0,
            pos: 0,
        }
    }

    /// Whether every byte read was handed over: time to read more.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.len
    }

    /// The buffer to read into next (only when [`Received::is_empty`]).
    pub fn space(&mut self) -> &mut [u8] {
        self.pos = 0;
        self.len = 0;
        &mut self.buf
    }

    /// Records that `n` bytes were read into [`Received::space`].
    pub fn filled(&mut self, n: usize) {
        self.len = n.min(RX_CHUNK);
    }

    /// Hands what is left to an exchange's input handler, which says how much it consumed.
    pub fn feed<E>(
        &mut self,
        handle: impl FnOnce(&[u8]) -> (usize, Result<Progress, E>),
    ) -> Result<Progress, E> {
        let (used, progress) = handle(self.buf.get(self.pos..self.len).unwrap_or(&[]));
        self.pos += used;
        progress
    }
}

/// One request and one reply line at a time, as a state machine without I/O or a clock of its
/// own (the GSI Online and Sokkia SET exchanges): [`LineExchange::start`] begins waiting for a
/// reply until a deadline, [`LineExchange::handle_input`] frames the bytes that arrive (CR LF,
/// LF or CR), [`LineExchange::line`] is the reply.
#[derive(Debug, Clone)]
pub struct LineExchange {
    framer: LineFramer<MAX_LINE>,
    deadline_ms: Option<u64>,
    reply_time: ReplyTime,
}

impl Default for LineExchange {
    fn default() -> Self {
        Self::new()
    }
}

impl LineExchange {
    /// An exchange waiting for nothing.
    pub const fn new() -> Self {
        Self {
            framer: LineFramer::new(),
            deadline_ms: None,
            reply_time: ReplyTime::new(),
        }
    }

    /// A request was sent at `now_ms`: its reply is due within `timeout_ms`.
    pub fn start(&mut self, timeout_ms: u32, now_ms: u64) {
        self.deadline_ms = Some(now_ms.saturating_add(u64::from(timeout_ms)));
    }

    /// When the reply waited for is due.
    pub const fn deadline(&self) -> Option<u64> {
        self.deadline_ms
    }

    /// Takes bytes that arrived at `now_ms`: how many it consumed, and whether the reply line
    /// is complete. Lines nobody waits for are dropped.
    pub fn handle_input(
        &mut self,
        bytes: &[u8],
        now_ms: u64,
    ) -> (usize, Result<Progress, LinkError<Infallible>>) {
        for (index, &byte) in bytes.iter().enumerate() {
            let outcome = match self.framer.push(byte) {
                Framed::Pending => continue,
                Framed::Overflow if self.deadline_ms.take().is_some() => {
                    Err(LinkError::LineTooLong)
                }
                Framed::Line(_) if self.deadline_ms.take().is_some() => {
                    self.reply_time.record(now_ms);
                    Ok(Progress::Replied)
                }
                Framed::Overflow | Framed::Line(_) => continue,
            };
            return (index + 1, outcome);
        }
        (bytes.len(), Ok(Progress::Waiting))
    }

    /// Gives up waiting once `now_ms` has reached the deadline.
    pub fn handle_timeout(&mut self, now_ms: u64) -> Result<(), LinkError<Infallible>> {
        match self.deadline_ms {
            Some(deadline) if now_ms >= deadline => Err(self.abandon()),
            _ => Ok(()),
        }
    }

    /// Gives up waiting (the transport's own deadline passed): the partial line is dropped so
    /// the next exchange starts clean.
    pub fn abandon(&mut self) -> LinkError<Infallible> {
        self.framer.reset();
        self.deadline_ms = None;
        LinkError::Timeout
    }

    /// The transport closed.
    pub fn closed(&mut self) -> LinkError<Infallible> {
        self.deadline_ms = None;
        LinkError::Closed
    }

    /// The reply line (empty before one arrived).
    pub fn line(&self) -> &[u8] {
        self.framer.last_line()
    }

    /// Whether the times passed in are a real clock's, reported with the replies.
    pub fn set_timestamps(&mut self, on: bool) {
        self.reply_time.set_clocked(on);
    }

    /// When the last reply arrived, with a real clock.
    pub const fn reply_time_ms(&self) -> Option<u64> {
        self.reply_time.get()
    }
}

/// A line protocol's operation, written once for the blocking and the async shell: requests
/// out, reply lines in.
pub trait LineOperation {
    /// What the operation gives.
    type Output;

    /// Writes the next request into `out` (a line end included where the protocol wants one):
    /// its length and timeout, or `None` when the operation is complete.
    fn next_request(
        &mut self,
        out: &mut [u8],
    ) -> Result<Option<(usize, u32)>, ProtocolError<Infallible>>;

    /// Reads the reply line to the request just sent (without its line end).
    fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>>;

    /// The result; `reply_time_ms` is when the last reply arrived (with a clock).
    fn finish(self, reply_time_ms: Option<u64>) -> Result<Self::Output, ProtocolError<Infallible>>;
}

/// One request, one reply line: the operation most line-protocol commands are. `decode` reads
/// the reply, `stamp` adds the time it arrived (with a clock) to the result.
#[derive(Debug, Clone)]
pub struct SingleLine<T> {
    request: &'static [u8],
    timeout_ms: u32,
    decode: fn(&[u8]) -> Result<T, ProtocolError<Infallible>>,
    stamp: fn(T, Option<u64>) -> T,
    sent: bool,
    value: Option<T>,
}

/// A [`SingleLine`] that sends `request` (its line end included) and waits `timeout_ms`.
pub fn single_line<T>(
    request: &'static [u8],
    timeout_ms: u32,
    decode: fn(&[u8]) -> Result<T, ProtocolError<Infallible>>,
    stamp: fn(T, Option<u64>) -> T,
) -> SingleLine<T> {
    SingleLine {
        request,
        timeout_ms,
        decode,
        stamp,
        sent: false,
        value: None,
    }
}

impl<T> LineOperation for SingleLine<T> {
    type Output = T;

    fn next_request(
        &mut self,
        out: &mut [u8],
    ) -> Result<Option<(usize, u32)>, ProtocolError<Infallible>> {
        if core::mem::replace(&mut self.sent, true) {
            return Ok(None);
        }
        out.get_mut(..self.request.len())
            .ok_or(ProtocolError::Malformed { offset: 0 })?
            .copy_from_slice(self.request);
        Ok(Some((self.request.len(), self.timeout_ms)))
    }

    fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>> {
        self.value = Some((self.decode)(line)?);
        Ok(())
    }

    fn finish(self, reply_time_ms: Option<u64>) -> Result<T, ProtocolError<Infallible>> {
        let value = self.value.ok_or(ProtocolError::Malformed { offset: 0 })?;
        Ok((self.stamp)(value, reply_time_ms))
    }
}

/// A measurement stamped with the time its reply arrived.
pub fn stamp_observation(
    observation: crate::station::Observation,
    reply_time_ms: Option<u64>,
) -> crate::station::Observation {
    crate::station::Observation {
        host_time_ms: reply_time_ms,
        ..observation
    }
}

/// When the last reply arrived, kept only when the times passed in are a real clock's (a shell
/// without a clock passes zeros and leaves it off).
#[derive(Debug, Clone, Copy, Default)]
pub struct ReplyTime {
    at_ms: Option<u64>,
    clocked: bool,
}

impl ReplyTime {
    /// No reply yet, no clock.
    pub const fn new() -> Self {
        Self {
            at_ms: None,
            clocked: false,
        }
    }

    /// Whether the times are a clock's.
    pub fn set_clocked(&mut self, on: bool) {
        self.clocked = on;
    }

    /// A reply arrived at `now_ms`.
    pub fn record(&mut self, now_ms: u64) {
        self.at_ms = Some(now_ms);
    }

    /// When the last reply arrived, with a clock.
    pub const fn get(&self) -> Option<u64> {
        if self.clocked { self.at_ms } else { None }
    }
}

/// The blocking shell of the line protocols: a transport, the receive buffer and the
/// [`LineExchange`].
#[derive(Debug)]
pub struct LineLink<T> {
    io: T,
    exchange: LineExchange,
    rx: Received,
    clock: Option<HostClock>,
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
            exchange: LineExchange::new(),
            rx: Received::new(),
            clock: None,
        }
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.io
    }

    /// Time-stamps every reply with `clock`, and holds each to its deadline on that clock as
    /// well as the transport's.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
        self.exchange.set_timestamps(true);
    }

    fn now(&self) -> u64 {
        self.clock.map_or(0, |clock| clock())
    }

    /// Runs an operation to its end.
    pub fn run<O: LineOperation>(
        &mut self,
        mut operation: O,
    ) -> Result<O::Output, ProtocolError<E>> {
        let mut out = [0u8; MAX_LINE_REQUEST];
        while let Some((n, timeout)) = operation
            .next_request(&mut out)
            .map_err(ProtocolError::from_core)?
        {
            self.exchange.start(timeout, self.now());
            self.io.set_read_timeout(timeout);
            self.io
                .write_all(out.get(..n).unwrap_or(&[]))
                .map_err(|e| ProtocolError::Link(LinkError::Io(e)))?;
            self.io
                .flush()
                .map_err(|e| ProtocolError::Link(LinkError::Io(e)))?;
            self.await_line()?;
            operation
                .accept(self.exchange.line())
                .map_err(ProtocolError::from_core)?;
        }
        operation
            .finish(self.exchange.reply_time_ms())
            .map_err(ProtocolError::from_core)
    }

    fn await_line(&mut self) -> Result<(), ProtocolError<E>> {
        let link = |e: LinkError<Infallible>| ProtocolError::Link(LinkError::from_core(e));
        loop {
            if self.rx.is_empty() {
                match self.io.read(self.rx.space()) {
                    Ok(0) => return Err(link(self.exchange.closed())),
                    Ok(n) => self.rx.filled(n),
                    Err(e) if e.kind() == ErrorKind::TimedOut => {
                        return Err(link(self.exchange.abandon()));
                    }
                    Err(e) => return Err(ProtocolError::Link(LinkError::Io(e))),
                }
            }
            let now = self.now();
            let exchange = &mut self.exchange;
            if self
                .rx
                .feed(|input| exchange.handle_input(input, now))
                .map_err(link)?
                == Progress::Replied
            {
                return Ok(());
            }
            if self.clock.is_some() {
                self.exchange.handle_timeout(now).map_err(link)?;
            }
        }
    }
}

/// Longest request a line operation writes.
pub const MAX_LINE_REQUEST: usize = 128;

impl<E> LinkError<E> {
    /// A link error of an exchange (which has no transport) as one over transport error `E`.
    pub fn from_core(e: LinkError<Infallible>) -> Self {
        match e {
            LinkError::Io(never) => match never {},
            LinkError::Timeout => LinkError::Timeout,
            LinkError::Closed => LinkError::Closed,
            LinkError::LineTooLong => LinkError::LineTooLong,
        }
    }
}

impl<E> ProtocolError<E> {
    /// An operation's error (which has no transport) as one over transport error `E`.
    pub fn from_core(e: ProtocolError<Infallible>) -> Self {
        match e {
            ProtocolError::Link(l) => ProtocolError::Link(LinkError::from_core(l)),
            ProtocolError::Unsupported { operation } => ProtocolError::Unsupported { operation },
            ProtocolError::Refused { code } => ProtocolError::Refused { code },
            ProtocolError::Warning { code } => ProtocolError::Warning { code },
            ProtocolError::Malformed { offset } => ProtocolError::Malformed { offset },
            ProtocolError::Checksum { received, computed } => {
                ProtocolError::Checksum { received, computed }
            }
        }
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
