//! The blocking shell of the line protocols ([`LineLink`]): a transport, the receive buffer and
//! the [`LineExchange`].

use core::convert::Infallible;

use embedded_io::{ErrorKind, Read, Write};

use super::buffer::{Progress, Received};
use super::error::{LinkError, ProtocolError};
use super::exchange::{LineExchange, LineOperation, MAX_LINE_REQUEST};
use super::transport::SetTimeout;
use crate::station::{HostClock, read_clock};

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

    /// What ends a reply line (CR LF, LF or CR by default).
    pub fn set_terminator(&mut self, terminator: crate::framer::Terminator) {
        self.exchange.set_terminator(terminator);
    }

    /// Time-stamps every reply with `clock`, and holds each to its deadline on that clock as
    /// well as the transport's.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
        self.exchange.set_timestamps(true);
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
            self.exchange.start(timeout, read_clock(self.clock));
            self.io.set_read_timeout(timeout);
            self.io
                .write_all(out.get(..n).unwrap_or(&[]))
                .map_err(|e| ProtocolError::Link(LinkError::Io(e)))?;
            self.io
                .flush()
                .map_err(|e| ProtocolError::Link(LinkError::Io(e)))?;
            if !operation.awaits_reply() {
                self.exchange.abandon();
                continue;
            }
            match self.await_line() {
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
            let now = read_clock(self.clock);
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
