//! The line protocols' sans-IO exchange ([`LineExchange`]: one request, one reply line, a
//! deadline) and their operations ([`LineOperation`], [`SingleLine`]), written once for the
//! blocking and the async shell.

use core::convert::Infallible;

use tsloc_time::{Duration, Instant};

use super::buffer::{MAX_LINE, Progress};
use super::error::{LinkError, ProtocolError};
use super::stamp::ReplyTime;
use crate::framer::{Framed, LineFramer, Terminator};

/// Longest request a line operation writes.
pub const MAX_LINE_REQUEST: usize = 128;

/// One request and one reply line at a time, as a state machine without I/O or a clock of its
/// own (the GSI Online and Sokkia SET exchanges): [`LineExchange::start`] begins waiting for a
/// reply until a deadline, [`LineExchange::handle_input`] frames the bytes that arrive (CR LF,
/// LF or CR), [`LineExchange::line`] is the reply.
#[derive(Debug, Clone)]
pub struct LineExchange {
    framer: LineFramer<MAX_LINE>,
    deadline: Option<Instant>,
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
            deadline: None,
            reply_time: ReplyTime::new(),
        }
    }

    /// What ends a reply line from now on (CR LF, LF or CR by default).
    pub fn set_terminator(&mut self, terminator: Terminator) {
        self.framer.set_terminator(terminator);
    }

    /// A request was sent at `now`: its reply is due within `timeout`.
    pub fn start(&mut self, timeout: Duration, now: Instant) {
        self.deadline = Some(now + timeout);
    }

    /// When the reply waited for is due.
    pub const fn deadline(&self) -> Option<Instant> {
        self.deadline
    }

    /// Takes bytes that arrived at `now`: how many it consumed, and whether the reply line is
    /// complete. Lines nobody waits for are dropped.
    pub fn handle_input(
        &mut self,
        bytes: &[u8],
        now: Instant,
    ) -> (usize, Result<Progress, LinkError<Infallible>>) {
        for (index, &byte) in bytes.iter().enumerate() {
            let outcome = match self.framer.push(byte) {
                Framed::Pending => continue,
                Framed::Overflow if self.deadline.take().is_some() => Err(LinkError::LineTooLong),
                Framed::Line(_) if self.deadline.take().is_some() => {
                    self.reply_time.record(now);
                    Ok(Progress::Replied)
                }
                Framed::Overflow | Framed::Line(_) => continue,
            };
            return (index + 1, outcome);
        }
        (bytes.len(), Ok(Progress::Waiting))
    }

    /// Gives up waiting once `now` has reached the deadline.
    pub fn handle_timeout(&mut self, now: Instant) -> Result<(), LinkError<Infallible>> {
        match self.deadline {
            Some(deadline) if now >= deadline => Err(self.abandon()),
            _ => Ok(()),
        }
    }

    /// Gives up waiting (the transport's own deadline passed): the partial line is dropped so
    /// the next exchange starts clean.
    pub fn abandon(&mut self) -> LinkError<Infallible> {
        self.framer.reset();
        self.deadline = None;
        LinkError::Timeout
    }

    /// The transport closed.
    pub fn closed(&mut self) -> LinkError<Infallible> {
        self.deadline = None;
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
    pub const fn reply_time(&self) -> Option<Instant> {
        self.reply_time.get()
    }
}

/// A line protocol's operation, written once for the blocking and the async shell: requests
/// out, reply lines in.
pub trait LineOperation {
    /// What the operation gives.
    type Output;

    /// Writes the next request into `out` (a line end included where the protocol wants one):
    /// its length and the time its reply may take, or `None` when the operation is complete.
    fn next_request(
        &mut self,
        out: &mut [u8],
    ) -> Result<Option<(usize, Duration)>, ProtocolError<Infallible>>;

    /// Reads the reply line to the request just sent (without its line end).
    fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>>;

    /// Whether the request just written is answered (an acknowledgement the host sends after a
    /// record is not): without a reply the shell goes straight on to the next request.
    fn awaits_reply(&self) -> bool {
        true
    }

    /// The reply to the request just sent did not come in time: `true` when the operation goes
    /// on (its next request sends it again), `false` (the default) when the timeout is the
    /// operation's error.
    fn timed_out(&mut self) -> bool {
        false
    }

    /// The result; `reply_time` is when the last reply arrived (with a clock).
    fn finish(self, reply_time: Option<Instant>)
    -> Result<Self::Output, ProtocolError<Infallible>>;
}

/// One request, one reply line: the operation most line-protocol commands are. `decode` reads
/// the reply, `stamp` adds the time it arrived (with a clock) to the result.
#[derive(Debug, Clone)]
pub struct SingleLine<T> {
    request: &'static [u8],
    timeout: Duration,
    decode: fn(&[u8]) -> Result<T, ProtocolError<Infallible>>,
    stamp: fn(T, Option<Instant>) -> T,
    sent: bool,
    value: Option<T>,
}

/// A [`SingleLine`] that sends `request` (its line end included) and waits `timeout_ms`.
pub fn single_line<T>(
    request: &'static [u8],
    timeout_ms: u32,
    decode: fn(&[u8]) -> Result<T, ProtocolError<Infallible>>,
    stamp: fn(T, Option<Instant>) -> T,
) -> SingleLine<T> {
    SingleLine {
        request,
        timeout: Duration::from_millis(u64::from(timeout_ms)),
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
    ) -> Result<Option<(usize, Duration)>, ProtocolError<Infallible>> {
        if core::mem::replace(&mut self.sent, true) {
            return Ok(None);
        }
        out.get_mut(..self.request.len())
            .ok_or(ProtocolError::Malformed { offset: 0 })?
            .copy_from_slice(self.request);
        Ok(Some((self.request.len(), self.timeout)))
    }

    fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>> {
        self.value = Some((self.decode)(line)?);
        Ok(())
    }

    fn finish(self, reply_time: Option<Instant>) -> Result<T, ProtocolError<Infallible>> {
        let value = self.value.ok_or(ProtocolError::Malformed { offset: 0 })?;
        Ok((self.stamp)(value, reply_time))
    }
}
