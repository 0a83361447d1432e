//! The async shell of the line protocols (feature `async`): [`LineLink`] runs the same
//! [`LineExchange`] and operations as the blocking one over `embedded_io_async::{Read, Write}`,
//! each request's whole exchange — its write and the wait for its reply — racing one timer of
//! the firmware's (`embedded_hal_async::delay::DelayNs`); [`first`] is that race, the GeoCOM
//! shell's too. A request that awaits no reply (an acknowledgement) races
//! [`WRITE_ONLY_DEADLINE_MS`] for its write alone.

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

/// How long the write of a request that awaits no reply may take, milliseconds: its
/// operation gives it no timeout of its own, and [`MAX_LINE_REQUEST`] bytes take 1.07 s at
/// 1 200 baud with 10 bits a character.
pub(crate) const WRITE_ONLY_DEADLINE_MS: u32 = 2_000;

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

/// Writes `request` and, with `reply`, reads until the exchange has its reply line.
async fn exchange<T: Read + Write>(
    io: &mut T,
    request: &[u8],
    reply: Option<(&mut LineExchange, &mut Received, Option<HostClock>)>,
) -> Result<(), ProtocolError<T::Error>> {
    let failed = |e| ProtocolError::Link(LinkError::Io(e));
    io.write_all(request).await.map_err(failed)?;
    io.flush().await.map_err(failed)?;
    match reply {
        Some((exchange, rx, clock)) => await_line(io, exchange, rx, clock).await,
        None => Ok(()),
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
            let awaits_reply = operation.awaits_reply();
            // The deadline bounds the whole exchange: a write that cannot go out (a UART whose
            // line never drains) times out as a reply that never comes does.
            let request = out.get(..n).unwrap_or(&[]);
            let whole = exchange(
                &mut self.io,
                request,
                awaits_reply.then_some((&mut self.exchange, &mut self.rx, self.clock)),
            );
            let deadline_ms = if awaits_reply {
                timeout.as_millis_u32()
            } else {
                timeout.as_millis_u32().max(WRITE_ONLY_DEADLINE_MS)
            };
            let raced = first(whole, self.delay.delay_ms(deadline_ms)).await;
            let outcome = match raced {
                First::Left(result) => result,
                First::Right(()) => Err(ProtocolError::Link(LinkError::from_core(
                    self.exchange.abandon(),
                ))),
            };
            if !awaits_reply {
                // Nothing to wait for: the exchange ends with the write.
                if outcome.is_ok() {
                    self.exchange.abandon();
                }
                outcome?;
                continue;
            }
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
