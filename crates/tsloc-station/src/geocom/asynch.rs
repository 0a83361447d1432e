//! The async GeoCOM driver (feature `async`): the same [`Exchange`] and
//! [`operations`] as the blocking one, over
//! `embedded_io_async::{Read, Write}`. Each call's whole exchange — every read until its reply —
//! races one timer of the firmware's (`embedded_hal_async::delay::DelayNs`): when the timer
//! wins, the call is [`DriverError::Timeout`] and its late reply will be drained. Nothing needs
//! a transport timeout or an executor of a particular kind; embassy's UARTs and timers fit.

use embedded_hal_async::delay::DelayNs;
use embedded_io::ErrorKind;
use embedded_io_async::{Read, Write};

use crate::geocom::error::{DriverError, Timeouts};
use crate::geocom::exchange::{Exchange, MAX_REQUEST, Progress, Received, Sequence, Wait};
use crate::geocom::operations;
use crate::geocom::reply::{Reply, ReplyError};
use crate::geocom::request::{Framing, Param};
use crate::geocom::rpc::Generation;
use crate::link::asynch::{First, first};
use crate::station::{
    AsyncTotalStation, HostClock, InstrumentInfo, LockStatus, Observation, SearchWindow, Target,
    read_clock,
};

/// A GeoCOM instrument on an async transport, with a timer for its deadlines.
#[derive(Debug)]
pub struct GeoCom<T, D> {
    io: T,
    delay: D,
    exchange: Exchange,
    timeouts: Timeouts,
    rx: Received,
    clock: Option<HostClock>,
}

/// Reads until the exchange has its reply.
async fn await_reply<T: Read>(
    io: &mut T,
    exchange: &mut Exchange,
    rx: &mut Received,
    clock: Option<HostClock>,
) -> Result<(), DriverError<T::Error>> {
    loop {
        if rx.is_empty() {
            match io.read(rx.space()).await {
                Ok(0) => return Err(DriverError::from_exchange(exchange.closed())),
                Ok(n) => rx.filled(n),
                Err(e) if embedded_io::Error::kind(&e) == ErrorKind::TimedOut => {
                    return Err(DriverError::from_exchange(exchange.abandon()));
                }
                Err(e) => return Err(DriverError::Io(e)),
            }
        }
        let now = read_clock(clock);
        if rx
            .feed(|input| exchange.handle_input(input, now))
            .map_err(DriverError::from_exchange)?
            == Progress::Replied
        {
            return Ok(());
        }
    }
}

/// Writes `request`, then reads until the exchange has its reply.
async fn exchange<T: Read + Write>(
    io: &mut T,
    request: &[u8],
    exchange: &mut Exchange,
    rx: &mut Received,
    clock: Option<HostClock>,
) -> Result<(), DriverError<T::Error>> {
    io.write_all(request).await.map_err(DriverError::Io)?;
    io.flush().await.map_err(DriverError::Io)?;
    await_reply(io, exchange, rx, clock).await
}

impl<T, D> GeoCom<T, D>
where
    T: Read + Write,
    D: DelayNs,
{
    /// A driver on `io` with the given framing and timeouts, timed by `delay`.
    pub fn new(io: T, delay: D, framing: Framing, timeouts: Timeouts) -> Self {
        Self {
            io,
            delay,
            exchange: Exchange::new(framing),
            timeouts,
            rx: Received::new(),
            clock: None,
        }
    }

    /// Gives the transport and the timer back.
    pub fn into_inner(self) -> (T, D) {
        (self.io, self.delay)
    }

    /// The generation found by the last `identify` (unknown before).
    pub fn generation(&self) -> Generation {
        self.exchange.generation()
    }

    /// Time-stamps every measurement with `clock` when its reply arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.clock = Some(clock);
        self.exchange.set_timestamps(true);
    }

    /// Late replies with a stale transaction id dropped so far.
    pub fn drained(&self) -> u32 {
        self.exchange.drained()
    }

    /// Runs an operation to its end, each call against its own timeout.
    pub async fn run<S: Sequence>(
        &mut self,
        mut operation: S,
    ) -> Result<S::Output, DriverError<T::Error>> {
        let mut out = [0u8; MAX_REQUEST];
        loop {
            let now = read_clock(self.clock);
            let started = self
                .exchange
                .start_next(&mut operation, &self.timeouts, now, &mut out)
                .map_err(DriverError::from_exchange)?;
            let Some((n, timeout)) = started else {
                break;
            };
            // The deadline bounds the whole exchange: a request that cannot go out (a UART
            // whose line never drains) times out as a reply that never comes does.
            let whole = exchange(
                &mut self.io,
                out.get(..n).unwrap_or(&[]),
                &mut self.exchange,
                &mut self.rx,
                self.clock,
            );
            let raced = first(whole, self.delay.delay_ms(timeout.as_millis_u32())).await;
            match raced {
                First::Left(result) => result?,
                First::Right(()) => {
                    return Err(DriverError::from_exchange(self.exchange.abandon()));
                }
            }
            self.exchange
                .finish(|rc, reply| operation.accept(rc, reply))
                .map_err(DriverError::from_exchange)?;
        }
        operation
            .finish(&mut self.exchange)
            .map_err(DriverError::Reply)
    }

    /// Sends one request and waits for its reply, as the blocking driver's `call`.
    pub async fn call<R>(
        &mut self,
        rpc: u16,
        params: &[Param<'_>],
        timeout_ms: u32,
        decode: impl FnOnce(&Reply<'_>) -> Result<R, ReplyError>,
    ) -> Result<(u16, R), DriverError<T::Error>> {
        self.run(operations::single(
            rpc,
            params,
            Wait::Millis(timeout_ms),
            decode,
        ))
        .await
    }
}

impl<T, D> AsyncTotalStation for GeoCom<T, D>
where
    T: Read + Write,
    D: DelayNs,
{
    type Error = DriverError<T::Error>;

    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.run(operations::identify()).await
    }

    async fn set_target(&mut self, target: Target) -> Result<(), Self::Error> {
        self.run(operations::set_target(target)).await
    }

    async fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error> {
        self.run(operations::aim(hz, v)).await.map(drop)
    }

    async fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error> {
        self.run(operations::acquire(window)).await.map(drop)
    }

    async fn set_lock(&mut self, on: bool) -> Result<(), Self::Error> {
        self.run(operations::set_lock(on)).await
    }

    async fn lock_status(&mut self) -> Result<LockStatus, Self::Error> {
        self.run(operations::lock_status())
            .await
            .map(|(_, status)| status)
    }

    async fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.run(operations::measure(self.timeouts.measure_ms))
            .await
    }

    async fn abort(&mut self) -> Result<(), Self::Error> {
        self.run(operations::abort()).await.map(drop)
    }
}

impl<T, D> crate::tracking::AsyncTrackingStation for GeoCom<T, D>
where
    T: Read + Write,
    D: DelayNs,
{
    /// Refused before anything is sent on an instrument older than TPS1200 (no
    /// TMC_GetFullMeas, so no time of its distance), as the blocking driver does.
    async fn start_tracking(&mut self) -> Result<(), Self::Error> {
        crate::geocom::tracking::check_generation(self.exchange.generation())
            .map_err(DriverError::from_exchange)?;
        self.run(crate::geocom::tracking::start_tracking()).await
    }

    async fn tracking_reading(&mut self) -> Result<Observation, Self::Error> {
        self.run(crate::geocom::tracking::reading(0)).await
    }

    async fn stop_tracking(&mut self) -> Result<(), Self::Error> {
        self.run(crate::geocom::tracking::stop_tracking()).await
    }
}
