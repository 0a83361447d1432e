//! The GeoCOM exchange as a state machine, without I/O and without a clock of its own (as
//! quinn-proto's `Connection`): [`Exchange::start`] writes a request into the caller's buffer,
//! [`Exchange::handle_input`] takes whatever bytes arrived, [`Exchange::deadline`] says until
//! when the reply may take, [`Exchange::handle_timeout`] abandons the call once the caller's
//! clock has passed it, and [`Exchange::finish`] reads the reply. The blocking driver
//! ([`super::GeoCom`]) and the async one (`asynch::GeoCom`, feature `async`) are shells that
//! move bytes and time between it and a transport.
//!
//! Every request carries a fresh transaction id; a reply with another id (a late answer to an
//! earlier, timed-out request) is drained, never taken as the answer. Lines that are not GeoCOM
//! replies (noise on the line, also before a reply on its line) are skipped. RPCs the
//! identified generation lacks are refused before anything is sent.

use tsloc_time::{Duration, Instant};

use crate::framer::{Framed, LineFramer};
use crate::geocom::codes::{AUT_NOT_ENABLED, Severity, severity};
use crate::geocom::error::{DriverError, Timeouts};
use crate::geocom::reply::{Reply, ReplyError, ReplyErrorKind, parse_reply};
use crate::geocom::request::{Framing, Param, Request, TransactionId, encode_request};
use crate::geocom::rpc::{Generation, supports};
use crate::link::{MAX_LINE, ReplyTime};
pub use crate::link::{Progress, Received};

pub use crate::geocom::error::ExchangeError;

/// Longest request [`Exchange::start`] writes (the caller's buffer needs no more).
pub const MAX_REQUEST: usize = 256;

/// Which of the [`Timeouts`] a call waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Wait {
    /// An ordinary query.
    Default,
    /// Motorised positioning or a search.
    Positioning,
    /// ATR fine adjustment or locking in.
    FineAdjust,
    /// A distance measurement.
    Measure,
    /// An explicit number of milliseconds.
    Millis(u32),
}

impl Timeouts {
    /// The timeout of a wait class.
    pub const fn of(&self, wait: Wait) -> Duration {
        let ms = match wait {
            Wait::Default => self.default_ms,
            Wait::Positioning => self.positioning_ms,
            Wait::FineAdjust => self.fine_adjust_ms,
            Wait::Measure => self.measure_ms,
            Wait::Millis(ms) => ms,
        };
        Duration::from_millis(ms as u64)
    }
}

/// One RPC to make.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Call<'a> {
    /// The RPC number.
    pub rpc: u16,
    /// Its parameters.
    pub params: &'a [Param<'a>],
    /// How long its reply may take.
    pub wait: Wait,
    /// Return codes that count as success although the table calls them errors (e.g. 5,
    /// "already on", for COM_SwitchOnTPS).
    pub success_codes: &'static [u16],
    /// What the call does to the ATR, once it succeeded: `Some(true)` when it leaves the ATR
    /// (or LOCK, which includes it) on, `Some(false)` when it may leave it off.
    pub sets_atr: Option<bool>,
}

impl<'a> Call<'a> {
    /// A call whose error codes are errors.
    pub const fn new(rpc: u16, params: &'a [Param<'a>], wait: Wait) -> Self {
        Self {
            rpc,
            params,
            wait,
            success_codes: &[],
            sets_atr: None,
        }
    }

    /// The call, recorded as switching the ATR `on` (or off) when it succeeds.
    pub const fn setting_atr(mut self, on: bool) -> Self {
        self.sets_atr = Some(on);
        self
    }
}

/// The call in progress.
#[derive(Debug, Clone, Copy)]
struct Pending {
    rpc: u16,
    id: TransactionId,
    deadline: Instant,
    success_codes: &'static [u16],
    sets_atr: Option<bool>,
    replied: bool,
}

/// The GeoCOM exchange state: framing, transaction ids, the identified generation, the call in
/// progress and the reply line.
#[derive(Debug, Clone)]
pub struct Exchange {
    framing: Framing,
    last_id: TransactionId,
    generation: Generation,
    drained: u32,
    framer: LineFramer<MAX_LINE>,
    pending: Option<Pending>,
    reply_time: ReplyTime,
    atr_enabled: bool,
}

impl Exchange {
    /// An exchange with `framing`, before any call, generation unknown.
    pub const fn new(framing: Framing) -> Self {
        Self {
            framing,
            last_id: TransactionId::MAX_ID,
            generation: Generation::Unknown,
            drained: 0,
            framer: LineFramer::new(),
            pending: None,
            reply_time: ReplyTime::new(),
            atr_enabled: false,
        }
    }

    /// Whether the instrument's ATR (or LOCK, which includes it) was switched on by this
    /// exchange and not refused since: an instrument keeps its own mode from the last session,
    /// and answers AUT_FineAdjust and AUT_Search with AUT_NOT_ENABLED while it is off.
    pub const fn atr_enabled(&self) -> bool {
        self.atr_enabled
    }

    /// Records the ATR mode as unknown-off (an instrument identified again may have been
    /// restarted, or its user may have changed the mode).
    pub fn forget_atr(&mut self) {
        self.atr_enabled = false;
    }

    /// The instrument generation RPCs are checked against (unknown until identified).
    pub const fn generation(&self) -> Generation {
        self.generation
    }

    /// Sets the generation (what identification found).
    pub fn set_generation(&mut self, generation: Generation) {
        self.generation = generation;
    }

    /// The request framing (CRC field, line start, decimals of doubles).
    pub fn framing_mut(&mut self) -> &mut Framing {
        &mut self.framing
    }

    /// Late replies with a stale transaction id dropped so far.
    pub const fn drained(&self) -> u32 {
        self.drained
    }

    /// Whether the times passed in are a real clock's, to be reported with the replies (a
    /// shell without a clock passes [`Instant::ZERO`] and leaves this off).
    pub fn set_timestamps(&mut self, on: bool) {
        self.reply_time.set_clocked(on);
    }

    /// The time (as passed to [`Exchange::handle_input`]) at which the last reply arrived, when
    /// the times are a clock's ([`Exchange::set_timestamps`]).
    pub const fn reply_time(&self) -> Option<Instant> {
        self.reply_time.get()
    }

    /// `preferred`, unless the RPC table says the identified generation lacks it (TPS1000's
    /// AUT_SetATRStatus / AUT_SetLockStatus stand in for the later AUS_* calls).
    pub fn rpc_or(&self, preferred: u16, fallback: u16) -> u16 {
        if supports(self.generation, preferred) == Some(false) {
            fallback
        } else {
            preferred
        }
    }

    /// Starts `call` at `now` with `timeout` for its reply: writes the request into `out`
    /// and returns its length. A call still in progress is abandoned (its late reply will be
    /// drained).
    pub fn start(
        &mut self,
        call: &Call<'_>,
        timeout: Duration,
        now: Instant,
        out: &mut [u8],
    ) -> Result<usize, ExchangeError> {
        self.pending = None;
        if supports(self.generation, call.rpc) == Some(false) {
            return Err(DriverError::Unsupported {
                rpc: call.rpc,
                generation: self.generation,
            });
        }
        let id = self.last_id.next();
        self.last_id = id;
        let request = Request {
            rpc: call.rpc,
            transaction: Some(id),
            params: call.params,
        };
        let n = encode_request(&request, &self.framing, out).map_err(DriverError::Encode)?;
        self.pending = Some(Pending {
            rpc: call.rpc,
            id,
            deadline: now + timeout,
            success_codes: call.success_codes,
            sets_atr: call.sets_atr,
            replied: false,
        });
        Ok(n)
    }

    /// The time by which the reply of the call in progress must have arrived.
    pub fn deadline(&self) -> Option<Instant> {
        self.pending
            .filter(|p| !p.replied)
            .map(|pending| pending.deadline)
    }

    /// Takes bytes that arrived at `now`: returns how many it consumed (also when the call
    /// failed on them) and whether the reply is complete; the bytes after it stay with the
    /// caller for the next call. Without a call in progress every byte is consumed and dropped.
    pub fn handle_input(
        &mut self,
        bytes: &[u8],
        now: Instant,
    ) -> (usize, Result<Progress, ExchangeError>) {
        for (index, &byte) in bytes.iter().enumerate() {
            let outcome = match self.framer.push(byte) {
                Framed::Pending => continue,
                Framed::Overflow => match self.pending.take() {
                    Some(_) => Err(DriverError::LineTooLong),
                    None => continue,
                },
                Framed::Line(_) => match self.take_line() {
                    Ok(false) => continue,
                    Ok(true) => {
                        self.reply_time.record(now);
                        Ok(Progress::Replied)
                    }
                    Err(e) => Err(e),
                },
            };
            return (index + 1, outcome);
        }
        (bytes.len(), Ok(Progress::Waiting))
    }

    /// Whether the line just framed is the reply to the call in progress; noise and stale
    /// replies are skipped, a malformed reply ends the call.
    fn take_line(&mut self) -> Result<bool, ExchangeError> {
        let line = self.framer.last_line();
        // Line noise before the reply on the same line (a glitch, XON/XOFF) is dropped: the
        // reply starts at its last `%R1P,`; errors count bytes from there.
        let Some(start) = line.windows(5).rposition(|w| w == b"%R1P,") else {
            return Ok(false);
        };
        let reply = match parse_reply(line.get(start..).unwrap_or(&[])) {
            Ok(r) => r,
            Err(ReplyError {
                kind: ReplyErrorKind::WrongPrefix,
                ..
            }) => return Ok(false),
            Err(e) => {
                return match self.pending.take() {
                    Some(_) => Err(DriverError::Reply(e)),
                    None => Ok(false),
                };
            }
        };
        match &mut self.pending {
            Some(pending) if !pending.replied && reply.transaction == pending.id.get() => {
                pending.replied = true;
                Ok(true)
            }
            _ => {
                self.drained = self.drained.saturating_add(1);
                Ok(false)
            }
        }
    }

    /// Abandons the call in progress when `now` has reached its deadline
    /// ([`DriverError::Timeout`]); its partial line is dropped and a late reply will be drained.
    pub fn handle_timeout(&mut self, now: Instant) -> Result<(), ExchangeError> {
        match self.deadline() {
            Some(deadline) if now >= deadline => Err(self.abandon()),
            _ => Ok(()),
        }
    }

    /// Abandons the call in progress because the transport's own deadline passed.
    pub fn abandon(&mut self) -> ExchangeError {
        self.framer.reset();
        let rpc = self.pending.take().map_or(0, |p| p.rpc);
        DriverError::Timeout { rpc }
    }

    /// Ends the call in progress because the transport closed.
    pub fn closed(&mut self) -> ExchangeError {
        self.pending = None;
        DriverError::Closed
    }

    /// Reads the completed reply: `decode` gets its return code and parameters. COM errors
    /// and error return codes are errors; warnings that come with data are not.
    pub fn finish<R>(
        &mut self,
        decode: impl FnOnce(u16, &Reply<'_>) -> Result<R, ReplyError>,
    ) -> Result<(u16, R), ExchangeError> {
        let Some(pending) = self.pending.take().filter(|p| p.replied) else {
            return Err(DriverError::Reply(ReplyError {
                kind: ReplyErrorKind::WrongPrefix,
                offset: 0,
            }));
        };
        let line = self.framer.last_line();
        let start = line.windows(5).rposition(|w| w == b"%R1P,").unwrap_or(0);
        let reply = parse_reply(line.get(start..).unwrap_or(&[])).map_err(DriverError::Reply)?;
        let rpc = pending.rpc;
        if reply.com_rc != 0 {
            return Err(DriverError::Com {
                rpc,
                code: reply.com_rc,
            });
        }
        if reply.rc == AUT_NOT_ENABLED {
            // Switched off behind our back (the keyboard, a restart): the next aim turns it on.
            self.atr_enabled = false;
        }
        let tolerated = pending.success_codes.contains(&reply.rc);
        match severity(reply.rc) {
            Severity::Ok | Severity::Data(_) => {}
            Severity::Retry | Severity::Error if tolerated => {}
            Severity::Retry | Severity::Error => {
                return Err(DriverError::Instrument {
                    rpc,
                    code: reply.rc,
                });
            }
        }
        let value = decode(reply.rc, &reply).map_err(DriverError::Reply)?;
        if let Some(on) = pending.sets_atr {
            self.atr_enabled = on;
        }
        Ok((reply.rc, value))
    }
}

impl Exchange {
    /// Starts the operation's next call, if it has one: its request is in `out` (the length is
    /// returned with the call's timeout from `timeouts`).
    pub fn start_next<S: Sequence>(
        &mut self,
        operation: &mut S,
        timeouts: &Timeouts,
        now: Instant,
        out: &mut [u8],
    ) -> Result<Option<(usize, Duration)>, ExchangeError> {
        let Some(call) = operation.next_call(self) else {
            return Ok(None);
        };
        let timeout = timeouts.of(call.wait);
        let n = self.start(&call, timeout, now, out)?;
        Ok(Some((n, timeout)))
    }
}

/// A GeoCOM operation of one or more calls, written once for every shell: the shell asks for
/// the next call, makes it, hands the reply back, and takes the result at the end.
pub trait Sequence {
    /// What the operation gives.
    type Output;

    /// The next call, or `None` when the operation is complete.
    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>>;

    /// Reads the reply to the call just made (`rc`: success or a warning with data).
    fn accept(&mut self, rc: u16, reply: &Reply<'_>) -> Result<(), ReplyError>;

    /// The result, once [`Sequence::next_call`] has returned `None`; may update the exchange
    /// (the generation an identification found, the decimals of doubles).
    fn finish(self, exchange: &mut Exchange) -> Result<Self::Output, ReplyError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ms: u64) -> Instant {
        Instant::from_millis(ms)
    }

    fn ms(ms: u64) -> Duration {
        Duration::from_millis(ms)
    }

    fn call(rpc: u16) -> Call<'static> {
        Call::new(rpc, &[], Wait::Default)
    }

    #[test]
    fn a_reply_in_any_chunks_completes_the_call_and_leaves_the_rest() {
        let mut ex = Exchange::new(Framing::default());
        let mut out = [0u8; MAX_REQUEST];
        let n = ex.start(&call(5003), ms(3000), at(100), &mut out).unwrap();
        assert_eq!(&out[..n], b"%R1Q,5003,1:\r\n");
        assert_eq!(ex.deadline(), Some(at(3100)));
        let input = b"noise\r\n%R1P,0,1:0,1234567\r\n%R1P";
        let (used, progress) = ex.handle_input(&input[..10], at(150));
        assert_eq!((used, progress), (10, Ok(Progress::Waiting)));
        let (used, progress) = ex.handle_input(&input[10..], at(160));
        assert_eq!(progress, Ok(Progress::Replied));
        assert_eq!(&input[10 + used..], b"\n%R1P");
        assert_eq!(ex.reply_time(), None);
        ex.set_timestamps(true);
        assert_eq!(ex.reply_time(), Some(at(160)));
        assert_eq!(ex.deadline(), None);
        let (rc, serial) = ex.finish(|_, r| r.param(0)?.long()).unwrap();
        assert_eq!((rc, serial), (0, 1234567));
    }

    #[test]
    fn the_deadline_abandons_the_call_and_its_late_reply_is_drained() {
        let mut ex = Exchange::new(Framing::default());
        let mut out = [0u8; MAX_REQUEST];
        ex.start(&call(0), ms(1000), at(0), &mut out).unwrap();
        assert_eq!(ex.handle_timeout(at(999)), Ok(()));
        ex.handle_input(b"%R1P,0,1", at(999)).1.unwrap();
        assert_eq!(
            ex.handle_timeout(at(1000)),
            Err(DriverError::Timeout { rpc: 0 })
        );
        ex.start(&call(0), ms(1000), at(2000), &mut out).unwrap();
        let (_, progress) = ex.handle_input(b"%R1P,0,1:0\r\n%R1P,0,2:0\r\n", at(2100));
        assert_eq!((progress, ex.drained()), (Ok(Progress::Replied), 1));
        assert_eq!(ex.finish(|_, _| Ok(())), Ok((0, ())));
    }

    #[test]
    fn error_codes_fail_unless_tolerated_and_unsupported_rpcs_are_not_sent() {
        let mut ex = Exchange::new(Framing::default());
        let mut out = [0u8; MAX_REQUEST];
        let mut switch_on = Call::new(111, &[Param::Long(1)], Wait::Positioning);
        switch_on.success_codes = &[5];
        ex.start(&switch_on, ms(1000), at(0), &mut out).unwrap();
        ex.handle_input(b"%R1P,0,1:5\r\n", at(1)).1.unwrap();
        assert_eq!(ex.finish(|_, _| Ok(())), Ok((5, ())));
        ex.start(&call(111), ms(1000), at(0), &mut out).unwrap();
        ex.handle_input(b"%R1P,0,2:5\r\n", at(1)).1.unwrap();
        assert_eq!(
            ex.finish(|_, _| Ok(())),
            Err(DriverError::Instrument { rpc: 111, code: 5 })
        );
        ex.set_generation(Generation::Tps1000);
        assert_eq!(
            ex.start(&call(2167), ms(1000), at(0), &mut out),
            Err(DriverError::Unsupported {
                rpc: 2167,
                generation: Generation::Tps1000
            })
        );
    }
}
