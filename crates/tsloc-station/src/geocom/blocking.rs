//! The blocking GeoCOM driver: a thin shell that moves bytes between an
//! `embedded_io::{Read, Write}` transport and the sans-IO [`Exchange`], and runs the
//! [`operations`] on it.
//!
//! The transport keeps each command's deadline ([`SetTimeout`]: the host ports do; a firmware
//! UART without read timeouts gets one from the firmware's clock through
//! [`Polled`](crate::link::Polled)). A read that fails with `ErrorKind::TimedOut` is
//! [`DriverError::Timeout`]; with a clock given ([`GeoCom::set_clock`]) the exchange's own
//! deadline applies as well. The driver stays usable after a timeout: the late reply is drained.

use embedded_io::{ErrorKind, Read, Write};
use tsloc_time::Instant;

use crate::geocom::codes::{Quality, quality_of};
pub use crate::geocom::error::{DriverError, Timeouts};
use crate::geocom::exchange::{Exchange, MAX_REQUEST, Progress, Received, Sequence, Wait};
use crate::geocom::operations;
use crate::geocom::reply::{Reply, ReplyError};
use crate::geocom::request::{Framing, Param};
use crate::geocom::rpc::Generation;
use crate::link::SetTimeout;
use crate::station::{
    HostClock, InstrumentInfo, LockStatus, Observation, SearchWindow, Target, TotalStation,
    read_clock,
};

pub use crate::geocom::operations::{capabilities_of, generation_of, rpc};

/// A GeoCOM instrument on a transport.
#[derive(Debug)]
pub struct GeoCom<T> {
    io: T,
    exchange: Exchange,
    timeouts: Timeouts,
    rx: Received,
    clock: Option<HostClock>,
}

impl<T, E> GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io` with the given framing and timeouts.
    pub fn new(io: T, framing: Framing, timeouts: Timeouts) -> Self {
        Self {
            io,
            exchange: Exchange::new(framing),
            timeouts,
            rx: Received::new(),
            clock: None,
        }
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.io
    }

    /// The generation found by the last `identify` (unknown before): RPCs it lacks are refused
    /// before anything is sent.
    pub fn generation(&self) -> Generation {
        self.exchange.generation()
    }

    /// Time-stamps every measurement with `clock` when its reply arrives, and holds every call
    /// to its deadline on that clock as well as the transport's.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
        self.exchange.set_timestamps(true);
    }

    /// Late replies with a stale transaction id dropped so far.
    pub fn drained(&self) -> u32 {
        self.exchange.drained()
    }

    fn now(&self) -> Instant {
        read_clock(self.clock)
    }

    /// Runs an operation to its end: each call is sent with its timeout set on the transport,
    /// and its reply fed to the operation.
    pub fn run<S: Sequence>(&mut self, mut operation: S) -> Result<S::Output, DriverError<E>> {
        let mut out = [0u8; MAX_REQUEST];
        loop {
            let started = self
                .exchange
                .start_next(&mut operation, &self.timeouts, self.now(), &mut out)
                .map_err(DriverError::from_exchange)?;
            let Some((n, timeout)) = started else {
                break;
            };
            self.io.set_read_timeout(timeout);
            self.io
                .write_all(out.get(..n).unwrap_or(&[]))
                .map_err(DriverError::Io)?;
            self.io.flush().map_err(DriverError::Io)?;
            self.await_reply()?;
            self.exchange
                .finish(|rc, reply| operation.accept(rc, reply))
                .map_err(DriverError::from_exchange)?;
        }
        operation
            .finish(&mut self.exchange)
            .map_err(DriverError::Reply)
    }

    /// Reads until the exchange has its reply, the transport's deadline passes, or (with a
    /// clock) the exchange's.
    fn await_reply(&mut self) -> Result<(), DriverError<E>> {
        loop {
            if self.rx.is_empty() {
                match self.io.read(self.rx.space()) {
                    Ok(0) => return Err(DriverError::from_exchange(self.exchange.closed())),
                    Ok(n) => self.rx.filled(n),
                    Err(e) if e.kind() == ErrorKind::TimedOut => {
                        return Err(DriverError::from_exchange(self.exchange.abandon()));
                    }
                    Err(e) => return Err(DriverError::Io(e)),
                }
            }
            let now = self.now();
            let exchange = &mut self.exchange;
            let progress = self.rx.feed(|input| exchange.handle_input(input, now));
            if progress.map_err(DriverError::from_exchange)? == Progress::Replied {
                return Ok(());
            }
            if self.clock.is_some() {
                self.exchange
                    .handle_timeout(now)
                    .map_err(DriverError::from_exchange)?;
            }
        }
    }

    /// Sends one request and waits for its reply; `decode` reads the parameters whatever the
    /// return code, which is returned beside them. COM errors and error return codes are errors;
    /// warnings (with data) are not.
    pub fn call<R>(
        &mut self,
        rpc: u16,
        params: &[Param<'_>],
        timeout_ms: u32,
        decode: impl FnOnce(&Reply<'_>) -> Result<R, ReplyError>,
    ) -> Result<(u16, R), DriverError<E>> {
        self.run(operations::single(
            rpc,
            params,
            Wait::Millis(timeout_ms),
            decode,
        ))
    }
}

/// Typed calls beyond the `TotalStation` trait, for tracking and set-up workflows.
impl<T, E> GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// COM_SwitchOnTPS in remote mode; "already on" (RC 5) counts as success.
    pub fn switch_on(&mut self) -> Result<(), DriverError<E>> {
        self.run(operations::switch_on()).map(drop)
    }

    /// COM_GetDoublePrecision: the decimals the instrument writes doubles with; the driver
    /// encodes its own doubles with the same precision from then on.
    pub fn read_double_precision(&mut self) -> Result<u8, DriverError<E>> {
        self.run(operations::double_precision())
    }

    /// AUT_Search: search for a prism in a window around the current direction (returns to the
    /// start if nothing is found; then [`DriverError::Instrument`] with AUT_NO_TARGET).
    pub fn search(&mut self, window: SearchWindow) -> Result<(), DriverError<E>> {
        self.run(operations::search(window)).map(drop)
    }

    /// AUT_PS_SearchWindow: PowerSearch in the configured window (TPS1200 on).
    pub fn power_search(&mut self) -> Result<(), DriverError<E>> {
        self.run(operations::power_search()).map(drop)
    }

    /// AUT_ChangeFace: turns the telescope to the other face.
    pub fn change_face(&mut self) -> Result<(), DriverError<E>> {
        self.run(operations::change_face()).map(drop)
    }

    /// AUS_SetUserAtrState (AUT_SetATRStatus on TPS1000).
    pub fn set_atr(&mut self, on: bool) -> Result<(), DriverError<E>> {
        self.run(operations::set_atr(on))
    }

    /// AUT_SetTimeout: the instrument's own positioning timeout per axis, seconds (7..60).
    pub fn set_positioning_timeout(&mut self, hz_s: f64, v_s: f64) -> Result<(), DriverError<E>> {
        self.run(operations::positioning_timeout(hz_s, v_s))
            .map(drop)
    }

    /// TMC_GetAngle5: Hz and V without a distance (radians), with the call's quality.
    pub fn angles(&mut self) -> Result<(f64, f64, Quality), DriverError<E>> {
        let (rc, (hz, v)) = self.run(operations::angles())?;
        Ok((hz, v, quality_of(rc)))
    }

    /// TMC_QuickDist: starts tracking and waits for a distance; Hz, V (radians), slope
    /// distance (metres).
    pub fn quick_distance(&mut self) -> Result<(f64, f64, f64), DriverError<E>> {
        self.run(operations::quick_distance()).map(|(_, v)| v)
    }
}

impl<T, E> TotalStation for GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = DriverError<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.run(operations::identify())
    }

    fn set_target(&mut self, target: Target) -> Result<(), Self::Error> {
        self.run(operations::set_target(target))
    }

    fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error> {
        self.run(operations::aim(hz, v)).map(drop)
    }

    fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error> {
        self.run(operations::acquire(window)).map(drop)
    }

    fn set_lock(&mut self, on: bool) -> Result<(), Self::Error> {
        self.run(operations::set_lock(on))
    }

    fn lock_status(&mut self) -> Result<LockStatus, Self::Error> {
        self.run(operations::lock_status())
            .map(|(_, status)| status)
    }

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.run(operations::measure(self.timeouts.measure_ms))
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        self.run(operations::abort()).map(drop)
    }
}

impl<T, E> crate::tracking::TrackingStation for GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// Refused before anything is sent on an instrument identified as older than TPS1200: it
    /// has no TMC_GetFullMeas, so no time of its distance.
    fn start_tracking(&mut self) -> Result<(), Self::Error> {
        crate::geocom::tracking::check_generation(self.exchange.generation())
            .map_err(DriverError::from_exchange)?;
        self.run(crate::geocom::tracking::start_tracking())
    }

    fn tracking_reading(&mut self) -> Result<Observation, Self::Error> {
        // No waiting for a distance: the reading is the latest the programme has.
        self.run(crate::geocom::tracking::reading(0))
    }

    fn stop_tracking(&mut self) -> Result<(), Self::Error> {
        self.run(crate::geocom::tracking::stop_tracking())
    }
}
