#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(feature = "std")]
extern crate std;

pub mod clock_map;

use core::fmt;
use core::ops::{Add, AddAssign, Sub};

/// A point on a monotonic clock: whole microseconds since the clock's own start (a host's
/// process start, a firmware's boot). Two instants compare only when they come from one clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Instant {
    micros: u64,
}

impl Instant {
    /// The clock's start.
    pub const ZERO: Instant = Instant { micros: 0 };

    /// The instant `millis` milliseconds after the clock's start (saturating).
    pub const fn from_millis(millis: u64) -> Self {
        Self {
            micros: millis.saturating_mul(1000),
        }
    }

    /// The instant `micros` microseconds after the clock's start.
    pub const fn from_micros(micros: u64) -> Self {
        Self { micros }
    }

    /// Whole milliseconds since the clock's start, rounded down (what records and journals
    /// store).
    pub const fn as_millis(self) -> u64 {
        self.micros / 1000
    }

    /// Microseconds since the clock's start.
    pub const fn as_micros(self) -> u64 {
        self.micros
    }

    /// Seconds since the clock's start (for estimators that work in seconds).
    pub fn as_secs_f64(self) -> f64 {
        self.micros as f64 * 1e-6
    }

    /// The time from `earlier` to this instant; zero when `earlier` is later.
    pub const fn saturating_duration_since(self, earlier: Instant) -> Duration {
        Duration::from_micros(self.micros.saturating_sub(earlier.micros))
    }

    /// This instant `duration` later, at most the clock's last representable instant.
    pub const fn saturating_add(self, duration: Duration) -> Instant {
        Instant::from_micros(self.micros.saturating_add(duration.micros))
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;

    /// Saturates (see [`Instant::saturating_add`]).
    fn add(self, duration: Duration) -> Instant {
        self.saturating_add(duration)
    }
}

impl AddAssign<Duration> for Instant {
    fn add_assign(&mut self, duration: Duration) {
        *self = self.saturating_add(duration);
    }
}

impl Sub<Instant> for Instant {
    type Output = Duration;

    /// Saturates at zero (see [`Instant::saturating_duration_since`]).
    fn sub(self, earlier: Instant) -> Duration {
        self.saturating_duration_since(earlier)
    }
}

impl fmt::Display for Instant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "t = {}.{:03} ms", self.micros / 1000, self.micros % 1000)
    }
}

/// A span of time in whole microseconds: a timeout, a time waited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Duration {
    micros: u64,
}

impl Duration {
    /// No time.
    pub const ZERO: Duration = Duration { micros: 0 };

    /// `millis` milliseconds (saturating).
    pub const fn from_millis(millis: u64) -> Self {
        Self {
            micros: millis.saturating_mul(1000),
        }
    }

    /// `micros` microseconds.
    pub const fn from_micros(micros: u64) -> Self {
        Self { micros }
    }

    /// `secs` seconds, saturating.
    pub const fn from_secs(secs: u64) -> Self {
        Self::from_millis(secs.saturating_mul(1000))
    }

    /// The span in whole milliseconds, rounded down.
    pub const fn as_millis(self) -> u64 {
        self.micros / 1000
    }

    /// The span in microseconds.
    pub const fn as_micros(self) -> u64 {
        self.micros
    }

    /// The span in seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.micros as f64 * 1e-6
    }

    /// The span in whole milliseconds as a `u32`, rounded down and saturating (what
    /// `embedded_hal::delay::DelayNs` and a transport's timeout take).
    pub fn as_millis_u32(self) -> u32 {
        u32::try_from(self.as_millis()).unwrap_or(u32::MAX)
    }

    /// The span as `core::time::Duration` (for a host's timers and sleeps).
    pub const fn to_core(self) -> core::time::Duration {
        core::time::Duration::from_micros(self.micros)
    }

    /// A `core::time::Duration` in whole microseconds (rounded down, saturating).
    pub fn from_core(duration: core::time::Duration) -> Self {
        Self::from_micros(u64::try_from(duration.as_micros()).unwrap_or(u64::MAX))
    }

    /// The sum, saturating.
    pub const fn saturating_add(self, other: Duration) -> Duration {
        Duration::from_micros(self.micros.saturating_add(other.micros))
    }

    /// The difference, zero when `other` is longer.
    pub const fn saturating_sub(self, other: Duration) -> Duration {
        Duration::from_micros(self.micros.saturating_sub(other.micros))
    }
}

impl Add for Duration {
    type Output = Duration;

    /// Saturates (see [`Duration::saturating_add`]).
    fn add(self, other: Duration) -> Duration {
        self.saturating_add(other)
    }
}

impl Sub for Duration {
    type Output = Duration;

    /// Saturates at zero (see [`Duration::saturating_sub`]).
    fn sub(self, other: Duration) -> Duration {
        self.saturating_sub(other)
    }
}

impl fmt::Display for Duration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:03} ms", self.micros / 1000, self.micros % 1000)
    }
}

/// The monotonic clock a shell or firmware reads `now` from and passes to a core (a timer
/// peripheral, a SysTick count, embassy-time's `Instant`, a host's `std::time::Instant`); any
/// `FnMut() -> Instant` is one.
pub trait Clock {
    /// The current instant; never earlier than one read before.
    fn now(&mut self) -> Instant;
}

impl<F: FnMut() -> Instant> Clock for F {
    fn now(&mut self) -> Instant {
        self()
    }
}

/// The host's clocks (feature `std`).
#[cfg(feature = "std")]
pub mod host {
    use super::{Clock, Duration, Instant};

    /// A monotonic clock whose start is when it was made (`std::time::Instant` underneath):
    /// what a host shell reads `now` from for its cores.
    #[derive(Debug, Clone, Copy)]
    pub struct SinceStart {
        start: std::time::Instant,
    }

    impl Default for SinceStart {
        fn default() -> Self {
            Self::new()
        }
    }

    impl SinceStart {
        /// A clock starting now.
        pub fn new() -> Self {
            Self {
                start: std::time::Instant::now(),
            }
        }

        /// The current instant.
        pub fn now(&self) -> Instant {
            self.instant_of(std::time::Instant::now())
        }

        /// Seconds since the start at the host clock's full resolution (sample times that
        /// whole milliseconds would round).
        pub fn elapsed_seconds(&self) -> f64 {
            self.start.elapsed().as_secs_f64()
        }

        /// `t` on this clock (zero when it is before the start).
        pub fn instant_of(&self, t: std::time::Instant) -> Instant {
            Instant::ZERO + Duration::from_core(t.saturating_duration_since(self.start))
        }
    }

    impl Clock for SinceStart {
        fn now(&mut self) -> Instant {
            SinceStart::now(self)
        }
    }

    /// The wall clock: the instant since the Unix epoch, for time stamps that other processes
    /// and journals read (zero on a clock set before 1970). Not monotonic: deadlines belong on
    /// a [`SinceStart`].
    pub fn unix_now() -> Instant {
        let since_epoch = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Instant::ZERO + Duration::from_core(since_epoch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_saturates_instead_of_wrapping() {
        let late = Instant::from_micros(u64::MAX - 5);
        assert_eq!(
            late + Duration::from_millis(10),
            Instant::from_micros(u64::MAX)
        );
        assert_eq!(
            Instant::from_millis(u64::MAX),
            Instant::from_micros(u64::MAX)
        );
        assert_eq!(Instant::ZERO - late, Duration::ZERO);
        assert_eq!(
            Duration::from_millis(3) - Duration::from_millis(4),
            Duration::ZERO
        );
        assert_eq!(
            Duration::from_secs(u64::MAX),
            Duration::from_millis(u64::MAX)
        );
        assert_eq!(Duration::from_millis(1 << 40).as_millis_u32(), u32::MAX);
        assert_eq!(Duration::from_secs(3).as_millis_u32(), 3000);
    }

    #[test]
    fn core_durations_convert_in_whole_microseconds() {
        let d = Duration::from_core(core::time::Duration::from_nanos(2_999_999));
        assert_eq!(d, Duration::from_micros(2_999));
        assert_eq!(d.as_millis(), 2);
        assert_eq!(d.to_core(), core::time::Duration::from_micros(2_999));
        assert_eq!(
            Duration::from_core(core::time::Duration::MAX),
            Duration::from_micros(u64::MAX)
        );
        assert_eq!(Instant::from_micros(1_500).as_secs_f64(), 0.0015);
        extern crate alloc;
        assert_eq!(
            alloc::format!("{}", Duration::from_micros(20_050)),
            "20.050 ms"
        );
    }

    #[cfg(feature = "std")]
    #[test]
    fn the_host_clocks_read_forward_from_their_starts() {
        let clock = host::SinceStart::new();
        let start = std::time::Instant::now();
        let later = start + core::time::Duration::from_millis(1_500);
        assert!(clock.instant_of(later) >= Instant::from_millis(1_500));
        assert!(clock.now() <= clock.instant_of(later));
        // 2020-01-01 in Unix milliseconds: any working wall clock is past it.
        assert!(host::unix_now() > Instant::from_millis(1_577_836_800_000));
    }

    #[test]
    fn a_closure_is_a_clock() {
        let mut t = 0;
        let mut clock = || {
            t += 7;
            Instant::from_millis(t)
        };
        assert_eq!(clock.now(), Instant::from_millis(7));
        assert_eq!(
            clock.now() - Instant::from_millis(7),
            Duration::from_millis(7)
        );
    }
}
