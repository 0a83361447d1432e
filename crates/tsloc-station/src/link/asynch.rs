//! The async shell of the line protocols (feature `async`): [`LineLink`] runs the same
//! [`LineExchange`] and operations as the blocking one over `embedded_io_async::{Read, Write}`,
//! each request's wait for its reply racing one timer of the firmware's
//! (`embedded_hal_async::delay::DelayNs`); [`first`] is that race, the GeoCOM shell's too.

use core::convert::Infallible;
use core::future::{Future, poll_fn};
use core::pin::pin;
use core::task::Poll;

use embedded_hal_async::delay::DelayNs;
use embedded_io::ErrorKind;
use embedded_io_async::{Read, Write};

use super::buffer::{Progress, Received};
use super::error::{LinkError, ProtocolError};
use super::exchange::{LineExchange, LineOperation, MAX_LINE_REQUEST};
use crate::station::{HostClock, read_clock};

/// Which of two futures finished first.
pub(crate) enum First<A, B> {
    /// The first.
    Left(A),
    /// The second.
    Right(B),
}

/// Polls both futures until one is ready (the left one first).
pub(crate) async fn first<A: Future, B: Future>(a: A, b: B) -> First<A::Output, B::Output> {
    let mut a = pin!(a);
    let mut b = pin!(b);
    poll_fn(|cx| {
        if let Poll::Ready(x) = a.as_mut().poll(cx) {
            return Poll::Ready(First::Left(x));
        }
        if let Poll::Ready(y) = b.as_mut().poll(cx) {
            return Poll::Ready(First::Right(y));
        }
        Poll::Pending
    })
    .await
}

/// The async shell of the line protocols: a transport, a timer, the receive buffer and the
/// [`LineExchange`].
#[derive(Debug)]
pub struct LineLink<T, D> {
    io: T,
    delay: D,
    exchange: LineExchange,
    rx: Received,
    clock: Option<HostClock>,
}

/// Reads until the exchange has its reply line.
async fn await_line<T: Read>(
    io: &mut T,
    exchange: &mut LineExchange,
    rx: &mut Received,
    clock: Option<HostClock>,
) -> Result<(), ProtocolError<T::Error>> {
    let link = |e: LinkError<Infallible>| ProtocolError::Link(LinkError::from_core(e));
    loop {
        if rx.is_empty() {
            match io.read(rx.space()).await {
                Ok(0) => return Err(link(exchange.closed())),
                Ok(n) => rx.filled(n),
                Err(e) if embedded_io::Error::kind(&e) == ErrorKind::TimedOut => {
                    return Err(link(exchange.abandon()));
                }
                Err(e) => return Err(ProtocolError::Link(LinkError::Io(e))),
            }
        }
        let now = read_clock(clock);
        if rx
            .feed(|input| exchange.handle_input(input, now))
            .map_err(link)?
            == Progress::Replied
        {
            return Ok(());
        }
    }
}

impl<T: Read + Write, D: DelayNs> LineLink<T, D> {
    /// A link on `io`, timed by `delay`.
    pub fn new(io: T, delay: D) -> Self {
        Self {
            io,
            delay,
            exchange: LineExchange::new(),
            rx: Received::new(),
            clock: None,
        }
    }

    /// Gives the transport and the timer back.
    pub fn into_inner(self) -> (T, D) {
        (self.io, self.delay)
    }

    /// What ends a reply line (CR LF, LF or CR by default).
    pub fn set_terminator(&mut self, terminator: crate::framer::Terminator) {
        self.exchange.set_terminator(terminator);
    }

    /// Time-stamps every reply with `clock`.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
        self.exchange.set_timestamps(true);
    }

    /// Runs an operation to its end, each reply against its request's timeout.
    pub async fn run<O: LineOperation>(
        &mut self,
        mut operation: O,
    ) -> Result<O::Output, ProtocolError<T::Error>> {
        let mut out = [0u8; MAX_LINE_REQUEST];
        while let Some((n, timeout)) = operation
            .next_request(&mut out)
            .map_err(ProtocolError::from_core)?
        {
            self.exchange.start(timeout, read_clock(self.clock));
            let io = |e| ProtocolError::Link(LinkError::Io(e));
            self.io
                .write_all(out.get(..n).unwrap_or(&[]))
                .await
                .map_err(io)?;
            self.io.flush().await.map_err(io)?;
            if !operation.awaits_reply() {
                self.exchange.abandon();
                continue;
            }
            let reply = await_line(&mut self.io, &mut self.exchange, &mut self.rx, self.clock);
            let outcome = match first(reply, self.delay.delay_ms(timeout.as_millis_u32())).await {
                First::Left(result) => result,
                First::Right(()) => {
                    let e = self.exchange.abandon();
                    Err(ProtocolError::Link(LinkError::from_core(e)))
                }
            };
            match outcome {
                Err(ProtocolError::Link(LinkError::Timeout)) if operation.timed_out() => continue,
                other => other?,
            }
            operation
                .accept(self.exchange.line())
                .map_err(ProtocolError::from_core)?;
        }
        operation
            .finish(self.exchange.reply_time())
            .map_err(ProtocolError::from_core)
    }
}

/// The `AsyncTotalStation` methods of a protocol without motorisation, ATR or target
/// selection: each answers [`ProtocolError::Unsupported`] naming the operation.
macro_rules! no_motion_async {
    () => {
        async fn set_target(
            &mut self,
            _target: $crate::station::Target,
        ) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "set the target",
            })
        }

        async fn aim(&mut self, _hz: f64, _v: f64) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported { operation: "aim" })
        }

        async fn acquire(
            &mut self,
            _window: $crate::station::SearchWindow,
        ) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "fine-adjust onto a prism",
            })
        }

        async fn set_lock(&mut self, _on: bool) -> Result<(), Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "lock onto a prism",
            })
        }

        async fn lock_status(&mut self) -> Result<$crate::station::LockStatus, Self::Error> {
            Err($crate::link::ProtocolError::Unsupported {
                operation: "read the lock status",
            })
        }
    };
}
pub(crate) use no_motion_async;
