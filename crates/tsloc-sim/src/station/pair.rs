//! An in-memory pair, as quinn-proto's `Pair` tests its connections: one of the station
//! crate's sans-IO exchanges and the virtual station wired together with no pty, no thread
//! and no clock. Each request the exchange writes is answered by the instrument at once; the
//! reply reaches the exchange in chunks of a chosen size after a chosen latency, on a virtual
//! clock that only the pair moves; a reply can be held back (lost on the wire, then arriving
//! late, before the next one), and every line that crossed is in the log. [`GeoComPair`] runs
//! GeoCOM [`Sequence`]s through [`Exchange`], [`LinePair`] GSI Online [`LineOperation`]s
//! through [`LineExchange`]: the same operations the blocking and async drivers run.

use std::convert::Infallible;

use tsloc_station::geocom::{DriverError, Exchange, ExchangeError, Framing, Sequence, Timeouts};
use tsloc_station::link::{LineExchange, LineOperation, LinkError, ProtocolError};
use tsloc_station::{Duration, Instant, link::Progress};

use crate::station::VirtualStation;

/// One line that crossed the pair: the request, and the reply the instrument gave (`None`
/// when it gave none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Crossing {
    /// The request line, as the exchange wrote it.
    pub request: Vec<u8>,
    /// The instrument's reply line.
    pub reply: Option<Vec<u8>>,
}

/// The wire between an exchange and the instrument: the virtual clock, the chunking, the
/// latency, the replies held back, the bytes left after a reply, the log.
#[derive(Debug, Clone)]
struct Wire {
    now: Instant,
    chunk: usize,
    latency: Duration,
    hold_back: usize,
    held: Vec<u8>,
    left_over: Vec<u8>,
    log: Vec<Crossing>,
}

impl Wire {
    fn new() -> Self {
        Self {
            now: Instant::ZERO,
            chunk: usize::MAX,
            latency: Duration::from_millis(20),
            hold_back: 0,
            held: Vec::new(),
            left_over: Vec::new(),
            log: Vec::new(),
        }
    }

    /// What reaches the exchange, `latency` after `request` was answered with `reply`: the bytes
    /// left after the last reply, then the replies held back before, then this one, unless a
    /// loss was asked for (then it is held back in turn).
    fn carry(&mut self, request: &[u8], reply: Option<Vec<u8>>) -> Vec<u8> {
        self.log.push(Crossing {
            request: request.to_vec(),
            reply: reply.clone(),
        });
        let mut bytes = std::mem::take(&mut self.left_over);
        bytes.append(&mut self.held);
        if let Some(reply) = reply {
            if self.hold_back > 0 {
                self.hold_back -= 1;
                self.held.extend(reply);
            } else {
                bytes.extend(reply);
            }
        }
        self.now += self.latency;
        bytes
    }

    /// `bytes` arrive only after the deadline: they stay on the wire, ahead of anything held
    /// back, and the clock stands at the deadline.
    fn too_late(&mut self, mut bytes: Vec<u8>, deadline: Instant) {
        bytes.append(&mut self.held);
        self.held = bytes;
        self.now = deadline;
    }

    /// One call's reply: `bytes` reach the exchange through `handle`, unless they come after
    /// `deadline` (then they stay on the wire to arrive late). `Ok(false)`: no reply in time,
    /// and the clock stands at the deadline.
    fn round<E>(
        &mut self,
        bytes: Vec<u8>,
        deadline: Instant,
        handle: impl FnMut(&[u8], Instant) -> (usize, Result<Progress, E>),
    ) -> Result<bool, E> {
        if self.now >= deadline {
            self.too_late(bytes, deadline);
            return Ok(false);
        }
        let replied = self.deliver(&bytes, handle)?;
        if !replied {
            self.now = self.now.max(deadline);
        }
        Ok(replied)
    }

    /// Hands `bytes` to `handle` in chunks until it says the reply is complete or fails; what
    /// follows stays on the wire for the next call, as a shell's receive buffer keeps it.
    /// `Ok(false)`: no reply in `bytes`.
    fn deliver<E>(
        &mut self,
        bytes: &[u8],
        mut handle: impl FnMut(&[u8], Instant) -> (usize, Result<Progress, E>),
    ) -> Result<bool, E> {
        let mut offset = 0;
        while offset < bytes.len() {
            let end = bytes.len().min(offset.saturating_add(self.chunk));
            let mut piece = bytes.get(offset..end).unwrap_or(&[]);
            while !piece.is_empty() {
                let (used, progress) = handle(piece, self.now);
                piece = piece.get(used..).unwrap_or(&[]);
                let ended = match progress {
                    Ok(Progress::Waiting) => continue,
                    Ok(Progress::Replied) => Ok(true),
                    Err(e) => Err(e),
                };
                self.left_over = [piece, bytes.get(end..).unwrap_or(&[])].concat();
                return ended;
            }
            offset = end;
        }
        Ok(false)
    }
}

/// Builder-style settings both pairs share.
macro_rules! wire_settings {
    () => {
        /// Delivers replies `bytes` at a time (at least 1; all at once by default).
        pub fn with_chunk(mut self, bytes: usize) -> Self {
            self.wire.chunk = bytes.max(1);
            self
        }

        /// Each reply arrives `latency` after its request (20 ms by default).
        pub fn with_latency(mut self, latency: Duration) -> Self {
            self.wire.latency = latency;
            self
        }

        /// From now on each reply arrives `latency` after its request; one later than its
        /// call's timeout times the call out and arrives late.
        pub fn set_latency(&mut self, latency: Duration) {
            self.wire.latency = latency;
        }

        /// The next `n` replies are held back: their calls time out, and they arrive late,
        /// before the reply to the call after.
        pub fn hold_back(&mut self, n: usize) {
            self.wire.hold_back = n;
        }

        /// The virtual clock.
        pub fn now(&self) -> Instant {
            self.wire.now
        }

        /// Every line that crossed, in order.
        pub fn log(&self) -> &[Crossing] {
            &self.wire.log
        }
    };
}

/// A GeoCOM [`Exchange`] and the virtual station, in memory.
#[derive(Debug)]
pub struct GeoComPair {
    /// The exchange (its generation, ATR state and drained replies can be read).
    pub exchange: Exchange,
    /// The instrument.
    pub station: VirtualStation,
    /// The timeouts each call is started with.
    pub timeouts: Timeouts,
    wire: Wire,
}

impl GeoComPair {
    /// `station` behind a fresh exchange with the default framing and timeouts.
    pub fn new(station: VirtualStation) -> Self {
        Self {
            exchange: Exchange::new(Framing::default()),
            station,
            timeouts: Timeouts::default(),
            wire: Wire::new(),
        }
    }

    wire_settings!();

    /// Runs `operation` to its end, as a driver would: each call started on the virtual
    /// clock, answered, delivered, and read; a call whose reply does not come times out at its
    /// deadline.
    pub fn run<S: Sequence>(&mut self, mut operation: S) -> Result<S::Output, ExchangeError> {
        let mut out = [0u8; tsloc_station::geocom::exchange::MAX_REQUEST];
        while let Some((n, _timeout)) =
            self.exchange
                .start_next(&mut operation, &self.timeouts, self.wire.now, &mut out)?
        {
            let request = out.get(..n).unwrap_or(&[]);
            let reply = self.station.answer(request).map(String::into_bytes);
            let bytes = self.wire.carry(request, reply);
            let deadline = self.exchange.deadline().unwrap_or(self.wire.now);
            let exchange = &mut self.exchange;
            let replied = self.wire.round(bytes, deadline, |input, now| {
                exchange.handle_input(input, now)
            })?;
            if !replied {
                self.exchange.handle_timeout(self.wire.now)?;
                return Err(self.exchange.abandon());
            }
            self.exchange
                .finish(|rc, reply| operation.accept(rc, reply))?;
        }
        operation
            .finish(&mut self.exchange)
            .map_err(DriverError::Reply)
    }
}

/// A line-protocol [`LineExchange`] and the virtual station's GSI Online dialect, in memory.
#[derive(Debug)]
pub struct LinePair {
    /// The exchange.
    pub exchange: LineExchange,
    /// The instrument.
    pub station: VirtualStation,
    wire: Wire,
}

impl LinePair {
    /// `station` behind a fresh line exchange, its replies time-stamped on the virtual clock.
    pub fn new(station: VirtualStation) -> Self {
        let mut exchange = LineExchange::new();
        exchange.set_timestamps(true);
        Self {
            exchange,
            station,
            wire: Wire::new(),
        }
    }

    wire_settings!();

    /// Runs `operation` to its end against the GSI Online dialect.
    pub fn run<O: LineOperation>(
        &mut self,
        mut operation: O,
    ) -> Result<O::Output, ProtocolError<Infallible>> {
        let mut out = [0u8; tsloc_station::link::MAX_LINE_REQUEST];
        while let Some((n, timeout)) = operation.next_request(&mut out)? {
            self.exchange.start(timeout, self.wire.now);
            let deadline = self.wire.now + timeout;
            let request = out.get(..n).unwrap_or(&[]);
            let reply = self.station.answer_gsi(request).map(String::into_bytes);
            let bytes = self.wire.carry(request, reply);
            let exchange = &mut self.exchange;
            let replied = self.wire.round(bytes, deadline, |input, now| {
                exchange.handle_input(input, now)
            })?;
            if !replied {
                self.exchange.handle_timeout(self.wire.now)?;
                return Err(ProtocolError::Link(LinkError::Timeout));
            }
            operation.accept(self.exchange.line())?;
        }
        operation.finish(self.exchange.reply_time())
    }
}

#[cfg(test)]
mod tests {

    use tsloc_station::SearchWindow;
    use tsloc_station::geocom::operations;
    use tsloc_station::geocom::operations::rpc;
    use tsloc_station::gsi::online::operations as gsi;
    use tsloc_station::gsi::{OnlineReply, OnlineTimeouts, parse_online_reply};
    use tsloc_station::link::single_line;

    use super::*;

    use crate::station::one_prism_station as station;

    fn window() -> SearchWindow {
        SearchWindow { hz: 0.05, v: 0.05 }
    }

    #[test]
    fn identify_aim_acquire_and_measure_agree_at_every_chunk_size() {
        let mut results = Vec::new();
        for chunk in [1, 2, 3, 7, 64, usize::MAX] {
            let mut pair = GeoComPair::new(station()).with_chunk(chunk);
            let info = pair.run(operations::identify()).unwrap();
            pair.run(operations::aim(0.01, 1.56)).unwrap();
            pair.run(operations::acquire(window())).unwrap();
            let o = pair.run(operations::measure(5000)).unwrap();
            results.push((info.name.to_string(), o.hz, o.v, o.sd));
        }
        assert_eq!(results[0].0, "Virtual TS16");
        assert!(
            (results[0].3.unwrap() - 10.0).abs() < 0.01,
            "{:?}",
            results[0]
        );
        assert!(results.iter().all(|r| *r == results[0]), "{results:?}");
    }

    #[test]
    fn the_exchange_switches_the_atr_on_before_the_fine_adjustment_the_strict_station_needs() {
        let mut pair = GeoComPair::new(station());
        pair.run(operations::identify()).unwrap();
        let identified = pair.log().len();
        pair.run(operations::acquire(window())).unwrap();
        let rpcs: Vec<u16> = pair.log()[identified..]
            .iter()
            .filter_map(|c| {
                let text = std::str::from_utf8(&c.request).ok()?;
                text.strip_prefix("%R1Q,")?
                    .split([',', ':'])
                    .next()?
                    .parse()
                    .ok()
            })
            .collect();
        // The ATR switched on (AUS_SetUserAtrState) before the fine adjustment, which the
        // strict station refuses with ATR off, and nothing refused on the way.
        assert_eq!(rpcs.first(), Some(&rpc::SET_USER_ATR_STATE), "{rpcs:?}");
        assert_eq!(rpcs.len(), 2, "{rpcs:?}");
        assert!(pair.exchange.atr_enabled());
    }

    #[test]
    fn a_reply_lost_on_the_wire_times_out_at_its_deadline_and_is_drained_when_it_comes() {
        let mut pair = GeoComPair::new(station()).with_latency(Duration::from_millis(5));
        pair.run(operations::identify()).unwrap();
        let started = pair.now();
        pair.hold_back(1);
        let lost = pair.run(operations::angles());
        assert!(matches!(lost, Err(DriverError::Timeout { .. })), "{lost:?}");
        // The deadline is the call's timeout after it started, on the virtual clock.
        let waited = pair.now() - started;
        assert_eq!(
            waited,
            Duration::from_millis(u64::from(pair.timeouts.default_ms))
        );
        // The late reply arrives before the next one and is dropped by its transaction id.
        let (_, (hz, v)) = pair.run(operations::angles()).unwrap();
        assert!(hz.is_finite() && v.is_finite());
        assert_eq!(pair.exchange.drained(), 1);
    }

    #[test]
    fn a_reply_slower_than_its_timeout_times_the_call_out_and_arrives_before_the_next() {
        let mut pair = GeoComPair::new(station());
        pair.run(operations::identify()).unwrap();
        let timeout = Duration::from_millis(u64::from(pair.timeouts.default_ms));
        let started = pair.now();
        pair.set_latency(timeout + Duration::from_millis(1));
        let slow = pair.run(operations::angles());
        assert!(matches!(slow, Err(DriverError::Timeout { .. })), "{slow:?}");
        assert_eq!(pair.now() - started, timeout);
        pair.set_latency(Duration::from_millis(20));
        pair.run(operations::angles()).unwrap();
        assert_eq!(pair.exchange.drained(), 1);
    }

    #[test]
    fn a_held_reply_still_arrives_when_the_next_request_gets_no_answer() {
        let timeouts = OnlineTimeouts::default();
        let mut pair = LinePair::new(station());
        pair.hold_back(1);
        assert!(pair.run(gsi::measure(&timeouts)).is_err());
        // No reply to this one of its own: the late measurement reply is what arrives, and
        // the exchange takes it as this call's line, as a real link would hand it over.
        let blank = single_line(b"\r\n", 1000, |l| Ok(l.to_vec()), |v, _| v);
        let got = pair.run(blank).unwrap();
        let Ok(OnlineReply::Data(block)) = parse_online_reply(&got) else {
            panic!("{:?}", String::from_utf8_lossy(&got));
        };
        let words: Vec<u16> = block.words().map(|w| w.wi).collect();
        assert_eq!(words, [21, 22, 31]);
    }

    #[test]
    fn rapid_tracking_gives_a_new_measurement_each_tick_stamped_on_the_instruments_clock() {
        use tsloc_station::geocom::tracking;
        use tsloc_station::tracking::{TrackingEvent, TrackingStream};
        let mut instrument = station();
        instrument.config.tracking_rate_hz = 20.0;
        instrument.config.clock_offset_ms = 3_600_000.0;
        instrument.config.clock_drift_ppm = 200.0;
        let mut pair = GeoComPair::new(instrument);
        pair.run(operations::identify()).unwrap();
        pair.run(operations::acquire(window())).unwrap();
        pair.run(tracking::start_tracking()).unwrap();
        let mut stream = TrackingStream::new(50.0).unwrap();
        let mut times = Vec::new();
        let started = std::time::Instant::now();
        for _ in 0..60 {
            std::thread::sleep(std::time::Duration::from_millis(10));
            match stream
                .accept(pair.run(tracking::reading(0)).unwrap())
                .unwrap()
            {
                TrackingEvent::Sample(s) | TrackingEvent::AfterGap { sample: s, .. } => {
                    assert_eq!(s.number as usize, times.len());
                    assert!((s.observation.sd.unwrap() - 10.0).abs() < 0.02);
                    times.push(s.device_ms);
                }
                TrackingEvent::Repeat => {}
                other => panic!("{other:?}"),
            }
        }
        pair.run(tracking::stop_tracking()).unwrap();
        // 60 readings 10 ms apart (or more, on a busy machine) at 20 Hz: every reading a new
        // measurement or a repeat, never more measurements than 50 ms periods went by, never
        // two within one period of the instrument's clock (200 ppm fast), each stamped on that
        // clock (3 600 s ahead).
        let periods = started.elapsed().as_secs_f64() / 0.05;
        assert_eq!(times.len() as u32 + stream.repeats(), 60);
        assert!(
            times.len() >= 8 && times.len() as f64 <= periods + 1.0,
            "{times:?}"
        );
        assert!(times[0] >= 3_600_000, "{times:?}");
        for w in times.windows(2) {
            assert!(w[1] - w[0] >= 50, "{times:?}");
        }
        // Cleared: a reading now has no distance.
        let after = pair.run(tracking::reading(0)).unwrap();
        assert_eq!(after.sd, None);
    }

    #[test]
    fn gsi_online_identifies_and_measures_with_reply_times_on_the_virtual_clock() {
        let timeouts = OnlineTimeouts::default();
        let mut pair = LinePair::new(station())
            .with_chunk(3)
            .with_latency(Duration::from_millis(40));
        let info = pair.run(gsi::identify(&timeouts)).unwrap();
        // GSI-8 carries eight characters of the name (WI 13).
        assert_eq!(info.name.as_str(), "VIRTUAL");
        let o = pair.run(gsi::measure(&timeouts)).unwrap();
        assert!((o.sd.unwrap() - 10.0).abs() < 0.01, "{o:?}");
        // Two identification requests and one measurement, 40 ms each.
        assert_eq!(o.host_time_ms, Some(120));
        assert_eq!(pair.log().len(), 3);
        pair.hold_back(1);
        assert_eq!(
            pair.run(gsi::measure(&timeouts)).unwrap_err(),
            ProtocolError::Link(LinkError::Timeout)
        );
    }
}
