//! A device's clock mapped onto the host's, from the exchanges themselves: each request and its
//! reply give the host's send and receive instants and the device's own time stamp in the reply
//! (GeoCOM's dDistTime, RTDE's `timestamp`, EGM's `tm`). As NTP does, the exchanges with the
//! shortest round trips say the most (minimum-delay filtering); a weighted line fit over a
//! window of them gives the offset and the drift, with their uncertainty, and keeps up as the
//! drift wanders. Sans-IO: every instant is passed in; no allocation (`N` samples at most).
//!
//! What the exchanges cannot see is a delay that is not symmetric (the device stamping long
//! before it answers): the mapping states it apart, as the bound it cannot beat (half the
//! shortest round trip), beside the random part of its uncertainty (from the scatter of the
//! fit); what remains of it is for the kinematic estimate to find from the motion.
//!
//! A stamp that is not finite, a device clock that goes back (the device restarted) or jumps
//! (a step the host's elapsed time cannot explain), a reply before its request, or host
//! instants out of order are typed errors: the mapping never re-synchronises silently.

use crate::{Duration, Instant};

/// One exchange as the host saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Exchange {
    /// When the request left the host.
    pub sent: Instant,
    /// When the reply arrived.
    pub received: Instant,
    /// The device's time stamp in the reply, milliseconds on the device's clock, taken while
    /// the exchange was under way (a fresh sample: a reply that repeats an older sample's stamp
    /// is no exchange for the mapping).
    pub device_ms: f64,
}

impl Exchange {
    fn round_trip_ms(&self) -> f64 {
        (self.received - self.sent).as_micros() as f64 * 1e-3
    }

    /// The host's midpoint of the exchange, milliseconds on the host clock.
    fn midpoint_ms(&self) -> f64 {
        (self.sent.as_micros() as f64 + self.received.as_micros() as f64) * 0.5e-3
    }
}

/// How the mapping is kept.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ClockMapConfig {
    /// An exchange whose round trip is longer says too little: it is left out (and counted).
    pub max_round_trip: Duration,
    /// The fit spans at most this much host time back from the newest exchange (and at most
    /// `N` exchanges): long enough to see the drift, short enough to follow it.
    pub window: Duration,
    /// The share of the window's exchanges, the shortest round trips first, that the fit takes
    /// (the minimum-delay filter), in (0, 1].
    pub keep_fraction: f64,
    /// The largest drift a working device clock has, parts per million: the 1σ of what the
    /// drift is taken to be before the exchanges show it (and the bound of the jump test).
    pub max_drift_ppm: f64,
    /// A device stamp farther than this from where the mapping (widened by the round trip and
    /// the drift bound) puts it is a jump of the device clock.
    pub jump_tolerance: Duration,
    /// The device clock's resolution, milliseconds: a stamp is the counter truncated to it (1
    /// for a millisecond counter), so its reading lies half a tick after the stamp on average.
    pub resolution_ms: f64,
}

impl Default for ClockMapConfig {
    fn default() -> Self {
        Self {
            max_round_trip: Duration::from_millis(1000),
            window: Duration::from_secs(300),
            keep_fraction: 0.25,
            max_drift_ppm: 500.0,
            jump_tolerance: Duration::from_millis(50),
            resolution_ms: 1.0,
        }
    }
}

/// Why an exchange or a stamp was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ClockError {
    /// The device stamp is not a finite number.
    NotFinite,
    /// The settings cannot work (a fraction outside (0, 1], a negative bound).
    BadConfig,
    /// The reply arrived before its request left.
    ReplyBeforeRequest,
    /// The host's instants went back from one exchange to the next.
    HostBackwards,
    /// The device clock went back: it restarted, or the stamp is not its clock.
    DeviceBackwards {
        /// The previous stamp, device ms.
        previous_ms: f64,
        /// This one.
        device_ms: f64,
    },
    /// The device clock stepped where the host's elapsed time says it cannot have.
    Jump {
        /// Where the mapping puts the stamp, device ms.
        expected_ms: f64,
        /// The stamp.
        device_ms: f64,
    },
    /// Fewer exchanges than a mapping needs (two in the fit).
    NotEnoughExchanges,
}

impl core::fmt::Display for ClockError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ClockError::NotFinite => f.write_str("the device's time stamp is not a finite number"),
            ClockError::BadConfig => f.write_str("the clock mapping's settings cannot work"),
            ClockError::ReplyBeforeRequest => {
                f.write_str("a reply arrived before its request left")
            }
            ClockError::HostBackwards => f.write_str("the host's clock went back"),
            ClockError::DeviceBackwards {
                previous_ms,
                device_ms,
            } => write!(
                f,
                "the device clock went back from {previous_ms} ms to {device_ms} ms (restarted?)"
            ),
            ClockError::Jump {
                expected_ms,
                device_ms,
            } => write!(
                f,
                "the device clock jumped: {device_ms} ms where {expected_ms:.1} ms was due"
            ),
            ClockError::NotEnoughExchanges => {
                f.write_str("too few exchanges to map the device clock yet")
            }
        }
    }
}

impl core::error::Error for ClockError {}

impl ClockError {
    /// A stable kebab-case name for machine consumers and firmware logs (the `Display` text
    /// formats numbers, kilobytes of flash).
    pub const fn kind(&self) -> &'static str {
        match self {
            ClockError::NotFinite => "not-finite",
            ClockError::BadConfig => "bad-config",
            ClockError::ReplyBeforeRequest => "reply-before-request",
            ClockError::HostBackwards => "host-backwards",
            ClockError::DeviceBackwards { .. } => "device-backwards",
            ClockError::Jump { .. } => "jump",
            ClockError::NotEnoughExchanges => "not-enough-exchanges",
        }
    }
}

/// What became of an exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Taken {
    /// Kept for the fit.
    Kept,
    /// Its round trip was too long to say anything: left out.
    TooSlow,
    /// Its stamp repeats the last one (an older sample read again): no exchange for the
    /// mapping, left out.
    Repeat,
}

/// The mapping as fitted: device time = host time + offset + drift × 10⁻⁶ × (host time −
/// reference), all in ms.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Mapping {
    /// The host instant the offset is given at (the fit's weighted centre), host ms.
    pub reference_ms: f64,
    /// Device minus host time at the reference, ms.
    pub offset_ms: f64,
    /// How much faster the device clock runs, parts per million.
    pub drift_ppm: f64,
    /// 1σ of the offset at the reference, ms, from the scatter of the fit (a symmetric link's
    /// whole uncertainty).
    pub offset_sigma_ms: f64,
    /// What an asymmetric link could shift the offset by and no exchange can show, ms (half
    /// the shortest round trip: a device that stamps at the very start or end of it).
    pub asymmetry_ms: f64,
    /// 1σ of the drift, ppm.
    pub drift_sigma_ppm: f64,
    /// The exchanges the fit took.
    pub exchanges: usize,
}

impl Mapping {
    /// The device clock's reading at host time `host_ms`, ms (the mapping's own line; its
    /// inverse is [`ClockMap::to_host`]).
    pub fn to_device(&self, host_ms: f64) -> f64 {
        host_ms + self.offset_ms + self.drift_ppm * 1e-6 * (host_ms - self.reference_ms)
    }
}

/// A device stamp on the host clock.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HostTime {
    /// The host instant, ms on the host clock (fractional).
    pub host_ms: f64,
    /// Its 1σ, ms, from the fit (offset and drift).
    pub sigma_ms: f64,
    /// The asymmetry bound of the mapping ([`Mapping::asymmetry_ms`]), ms.
    pub asymmetry_ms: f64,
}

impl HostTime {
    /// The host instant, to the microsecond (zero before the host clock's start).
    pub fn instant(&self) -> Instant {
        let micros = self.host_ms * 1e3;
        if micros.is_finite() && micros > 0.0 {
            Instant::from_micros(libm::round(micros) as u64)
        } else {
            Instant::ZERO
        }
    }
}

/// A device clock's mapping onto the host's over the last `N` exchanges at most.
#[derive(Debug, Clone)]
pub struct ClockMap<const N: usize> {
    config: ClockMapConfig,
    ring: [Option<Exchange>; N],
    next: usize,
    last: Option<Exchange>,
    too_slow: u32,
    mapping: Option<Mapping>,
}

impl<const N: usize> ClockMap<N> {
    /// An empty mapping with `config`.
    pub fn new(config: ClockMapConfig) -> Result<Self, ClockError> {
        let ok = config.keep_fraction > 0.0
            && config.keep_fraction <= 1.0
            && config.max_drift_ppm >= 0.0
            && config.resolution_ms >= 0.0
            && N >= 2;
        if !ok {
            return Err(ClockError::BadConfig);
        }
        Ok(Self {
            config,
            ring: [None; N],
            next: 0,
            last: None,
            too_slow: 0,
            mapping: None,
        })
    }

    /// Takes one exchange: checked against the last one and the mapping, then kept (and the
    /// mapping fitted again) or left out as too slow.
    pub fn add(&mut self, exchange: Exchange) -> Result<Taken, ClockError> {
        if !exchange.device_ms.is_finite() {
            return Err(ClockError::NotFinite);
        }
        if exchange.received < exchange.sent {
            return Err(ClockError::ReplyBeforeRequest);
        }
        if let Some(last) = self.last {
            if exchange.sent < last.sent || exchange.received < last.received {
                return Err(ClockError::HostBackwards);
            }
            if exchange.device_ms == last.device_ms {
                return Ok(Taken::Repeat);
            }
            if exchange.device_ms < last.device_ms {
                return Err(ClockError::DeviceBackwards {
                    previous_ms: last.device_ms,
                    device_ms: exchange.device_ms,
                });
            }
            self.check_jump(&last, &exchange)?;
        }
        self.last = Some(exchange);
        if exchange.received - exchange.sent > self.config.max_round_trip {
            self.too_slow = self.too_slow.saturating_add(1);
            return Ok(Taken::TooSlow);
        }
        self.ring[self.next] = Some(exchange);
        self.next = (self.next + 1) % N;
        self.mapping = self.fit();
        Ok(Taken::Kept)
    }

    /// The stamp must lie where the host's elapsed time (from the mapping, or from the last
    /// exchange before there is one) puts it, give or take the round trips, the drift bound
    /// and the tolerance.
    fn check_jump(&self, last: &Exchange, exchange: &Exchange) -> Result<(), ClockError> {
        let host = exchange.midpoint_ms();
        let tolerance = self.config.jump_tolerance.as_micros() as f64 * 1e-3;
        let (expected, slack) = match &self.mapping {
            Some(m) => {
                let since = libm::fabs(host - m.reference_ms);
                (
                    host + m.offset_ms + m.drift_ppm * 1e-6 * (host - m.reference_ms),
                    exchange.round_trip_ms()
                        + m.asymmetry_ms
                        + 4.0 * m.offset_sigma_ms
                        + (libm::fabs(m.drift_ppm) + self.config.max_drift_ppm) * 1e-6 * since,
                )
            }
            None => {
                let elapsed = host - last.midpoint_ms();
                (
                    last.device_ms + elapsed,
                    last.round_trip_ms()
                        + exchange.round_trip_ms()
                        + self.config.max_drift_ppm * 1e-6 * elapsed,
                )
            }
        };
        if libm::fabs(exchange.device_ms - expected) > slack + tolerance {
            return Err(ClockError::Jump {
                expected_ms: expected,
                device_ms: exchange.device_ms,
            });
        }
        Ok(())
    }

    /// Fits the line over the window's shortest round trips.
    fn fit(&self) -> Option<Mapping> {
        let newest = self.last?;
        let window_ms = self.config.window.as_micros() as f64 * 1e-3;
        let in_window = |e: &&Exchange| newest.midpoint_ms() - e.midpoint_ms() <= window_ms;
        let count = self.ring.iter().flatten().filter(in_window).count();
        if count < 2 {
            return None;
        }
        // The minimum-delay filter: the round trip at the kept share's edge.
        let keep = libm::ceil(count as f64 * self.config.keep_fraction) as usize;
        let keep = keep.clamp(2, count);
        let mut trips = [f64::INFINITY; N];
        for (slot, e) in trips
            .iter_mut()
            .zip(self.ring.iter().flatten().filter(in_window))
        {
            *slot = e.round_trip_ms();
        }
        let trips = &mut trips[..count];
        trips.sort_unstable_by(f64::total_cmp);
        let edge = trips[keep - 1];
        let shortest = trips[0];
        let kept = || {
            self.ring
                .iter()
                .flatten()
                .filter(in_window)
                .filter(move |e| e.round_trip_ms() <= edge)
        };
        // Each stamp lies somewhere in its round trip and is read at the device's resolution:
        // in the worst case uniformly ((r² + res²)/12), which weights the exchanges; the
        // scatter of the fit then says how large the variance really is.
        let resolution = self.config.resolution_ms;
        let weight = |e: &Exchange| {
            let r = e.round_trip_ms();
            1.0 / (r * r + resolution * resolution + 1e-9)
        };
        let offset = |e: &Exchange| e.device_ms + 0.5 * resolution - e.midpoint_ms();
        let (mut sw, mut swx, mut n) = (0.0, 0.0, 0usize);
        for e in kept() {
            let w = weight(e);
            sw += w;
            swx += w * e.midpoint_ms();
            n += 1;
        }
        let reference = swx / sw;
        let (mut swo, mut swxx, mut swxo) = (0.0, 0.0, 0.0);
        for e in kept() {
            let (w, x, o) = (weight(e), e.midpoint_ms() - reference, offset(e));
            swo += w * o;
            swxx += w * x * x;
            swxo += w * x * o;
        }
        let a = swo / sw;
        let b = if swxx > 0.0 { swxo / swxx } else { 0.0 };
        // The variance per unit weight from the scatter; with two exchanges there is none, and
        // the worst case (uniform over the round trip) stands.
        let chi2: f64 = kept()
            .map(|e| {
                let r = offset(e) - a - b * (e.midpoint_ms() - reference);
                weight(e) * r * r
            })
            .sum();
        let scale = if n > 2 {
            chi2 / (n - 2) as f64
        } else {
            1.0 / 12.0
        };
        let offset_variance = scale / sw;
        // The drift the exchanges show, weighed against what a working clock can have (0 ±
        // the drift bound): over a span too short to see it, the bound says more than the
        // scatter, and a long span leaves the estimate as it is.
        let prior = (self.config.max_drift_ppm * 1e-6) * (self.config.max_drift_ppm * 1e-6);
        let (b, drift_variance) = if swxx > 0.0 && prior > 0.0 {
            let measured = scale / swxx;
            (
                b * prior / (prior + measured),
                measured * prior / (prior + measured),
            )
        } else {
            (0.0, prior)
        };
        Some(Mapping {
            reference_ms: reference,
            offset_ms: a,
            drift_ppm: b * 1e6,
            offset_sigma_ms: libm::sqrt(offset_variance),
            asymmetry_ms: 0.5 * shortest,
            drift_sigma_ppm: libm::sqrt(drift_variance) * 1e6,
            exchanges: n,
        })
    }

    /// The mapping, once two exchanges are in.
    pub fn mapping(&self) -> Option<Mapping> {
        self.mapping
    }

    /// Exchanges left out as too slow so far.
    pub fn too_slow(&self) -> u32 {
        self.too_slow
    }

    /// The host instant at which the device clock read `device_ms` exactly, with its
    /// uncertainty (the offset's, and the drift's grown over the time from the reference). A
    /// stamp truncated to the resolution was taken somewhere in the following tick: its middle
    /// is `to_host(stamp + resolution / 2)`, and the tick adds `resolution / √12` of spread.
    pub fn to_host(&self, device_ms: f64) -> Result<HostTime, ClockError> {
        if !device_ms.is_finite() {
            return Err(ClockError::NotFinite);
        }
        let m = self.mapping.ok_or(ClockError::NotEnoughExchanges)?;
        let rate = m.drift_ppm * 1e-6;
        let host = (device_ms - m.offset_ms + rate * m.reference_ms) / (1.0 + rate);
        let since = host - m.reference_ms;
        let sigma = libm::sqrt(
            m.offset_sigma_ms * m.offset_sigma_ms
                + (since * m.drift_sigma_ppm * 1e-6) * (since * m.drift_sigma_ppm * 1e-6),
        );
        Ok(HostTime {
            host_ms: host,
            sigma_ms: sigma,
            asymmetry_ms: m.asymmetry_ms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn exponential(&mut self, mean: f64) -> f64 {
            -mean * libm::log(1.0 - self.uniform())
        }
    }

    /// A device whose clock is `offset_ms` ahead of the host's and runs `drift_ppm` fast,
    /// reached over a link with `latency_ms` each way plus exponential jitter of mean
    /// `jitter_ms` each way; it stamps when the request arrives, to a millisecond.
    struct Device {
        offset_ms: f64,
        drift_ppm: f64,
        latency_ms: f64,
        jitter_ms: f64,
        rng: Rng,
    }

    impl Device {
        fn clock(&self, host_ms: f64) -> f64 {
            self.offset_ms + host_ms * (1.0 + self.drift_ppm * 1e-6)
        }

        /// The exchange sent at `host_ms`, and the host instant of the stamp (the truth).
        fn exchange(&mut self, host_ms: f64) -> (Exchange, f64) {
            let up = self.latency_ms + self.rng.exponential(self.jitter_ms);
            let down = self.latency_ms + self.rng.exponential(self.jitter_ms);
            let at = host_ms + up;
            let us = |ms: f64| Instant::from_micros(libm::round(ms * 1e3) as u64);
            let e = Exchange {
                sent: us(host_ms),
                received: us(at + down),
                device_ms: libm::floor(self.clock(at)),
            };
            (e, at)
        }
    }

    fn device(drift_ppm: f64, latency_ms: f64, seed: u64) -> Device {
        Device {
            offset_ms: 3_600_123.4,
            drift_ppm,
            latency_ms,
            jitter_ms: 5.0,
            rng: Rng(seed),
        }
    }

    /// Maps stamps at 10 Hz for `seconds` and returns the RMS error of the mapped stamps of
    /// the last minute against the truth, and the share within 2σ.
    fn study(drift_ppm: f64, latency_ms: f64, seconds: u32, seed: u64) -> (f64, f64, Mapping) {
        let mut map = ClockMap::<512>::new(ClockMapConfig::default()).unwrap();
        let mut dev = device(drift_ppm, latency_ms, seed);
        let (mut sum, mut n, mut inside) = (0.0, 0, 0);
        for k in 0..seconds * 10 {
            let t = 1_000.0 + f64::from(k) * 100.0;
            let (e, truth) = dev.exchange(t);
            map.add(e).unwrap();
            if k >= seconds * 10 - 600 {
                let h = map.to_host(e.device_ms).unwrap();
                // The stamp was read to a millisecond: its truth is the start of that ms.
                let truth_of_stamp = truth - (dev.clock(truth) - e.device_ms);
                let err = h.host_ms - truth_of_stamp;
                sum += err * err;
                n += 1;
                if libm::fabs(err) <= 2.0 * h.sigma_ms {
                    inside += 1;
                }
            }
        }
        (
            libm::sqrt(sum / f64::from(n)),
            f64::from(inside) / f64::from(n),
            map.mapping().unwrap(),
        )
    }

    #[test]
    fn offset_and_drift_come_out_of_the_shortest_round_trips() {
        // 10 Hz for 5 min over a link of 5, 20 or 50 ms each way with 5 ms of jitter each way;
        // 20 seeds each (`cargo test -p tsloc-time clock_map -- --nocapture` prints the figures).
        for (drift, latency) in [(50.0, 20.0), (200.0, 50.0), (-120.0, 5.0)] {
            let seeds = 20;
            let (mut rms, mut covered, mut drift_sq, mut sigma) = (0.0, 0.0, 0.0, 0.0);
            for seed in 1..=seeds {
                let (r, c, m) = study(drift, latency, 300, seed);
                assert!(m.asymmetry_ms >= latency, "{m:?}");
                let n = seeds as f64;
                rms += r * r / n;
                covered += c / n;
                drift_sq += (m.drift_ppm - drift) * (m.drift_ppm - drift) / n;
                sigma += m.offset_sigma_ms / n;
            }
            let (rms, drift_rms) = (libm::sqrt(rms), libm::sqrt(drift_sq));
            extern crate std;
            std::eprintln!(
                "drift {drift} ppm, {latency} ms each way: mapped stamps {rms:.3} ms RMS, 2σ covers {:.1} %, drift {drift_rms:.2} ppm RMS, stated offset 1σ {sigma:.3} ms",
                covered * 100.0
            );
            assert!(rms < 0.3, "RMS {rms} ms");
            assert!(covered >= 0.9, "2σ covers {covered}");
            assert!(drift_rms < 10.0, "drift RMS {drift_rms} ppm");
            // Honest, not wide: the stated 1σ stays at the scale of the error.
            assert!(sigma < 0.3, "stated 1σ {sigma} ms");
        }
    }

    #[test]
    fn a_restarted_or_jumping_device_clock_is_an_error_not_a_resync() {
        let mut map = ClockMap::<64>::new(ClockMapConfig::default()).unwrap();
        let mut dev = device(50.0, 20.0, 3);
        for k in 0..50 {
            map.add(dev.exchange(1_000.0 + f64::from(k) * 100.0).0)
                .unwrap();
        }
        let (e, _) = dev.exchange(6_000.0);
        let restarted = Exchange {
            device_ms: 12.0,
            ..e
        };
        assert!(matches!(
            map.add(restarted),
            Err(ClockError::DeviceBackwards { .. })
        ));
        let jumped = Exchange {
            device_ms: e.device_ms + 5_000.0,
            ..e
        };
        let jump = map.add(jumped).unwrap_err();
        assert!(matches!(jump, ClockError::Jump { .. }));
        assert_eq!(jump.kind(), "jump");
        assert_eq!(
            map.add(Exchange {
                device_ms: f64::NAN,
                ..e
            }),
            Err(ClockError::NotFinite)
        );
        assert_eq!(
            map.add(Exchange {
                received: e.sent,
                sent: e.received,
                ..e
            }),
            Err(ClockError::ReplyBeforeRequest)
        );
        // A refused exchange changed nothing: the honest one after it is taken, and the same
        // stamp again (an older sample read once more) is no exchange.
        assert_eq!(map.add(e), Ok(Taken::Kept));
        let again = Exchange {
            sent: e.sent + Duration::from_millis(100),
            received: e.received + Duration::from_millis(100),
            ..e
        };
        assert_eq!(map.add(again), Ok(Taken::Repeat));
        let old = Exchange {
            sent: Instant::from_millis(10),
            received: Instant::from_millis(40),
            ..e
        };
        assert_eq!(map.add(old), Err(ClockError::HostBackwards));
    }

    #[test]
    fn a_slow_exchange_is_left_out_and_nothing_maps_before_two() {
        let mut map = ClockMap::<8>::new(ClockMapConfig::default()).unwrap();
        assert_eq!(map.to_host(5.0), Err(ClockError::NotEnoughExchanges));
        let e = Exchange {
            sent: Instant::from_millis(0),
            received: Instant::from_millis(1_500),
            device_ms: 100.0,
        };
        assert_eq!(map.add(e), Ok(Taken::TooSlow));
        assert_eq!(map.too_slow(), 1);
        assert_eq!(map.to_host(5.0), Err(ClockError::NotEnoughExchanges));
        assert!(
            ClockMap::<8>::new(ClockMapConfig {
                keep_fraction: 0.0,
                ..ClockMapConfig::default()
            })
            .is_err()
        );
    }
}
