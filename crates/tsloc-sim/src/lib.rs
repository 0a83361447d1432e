#![doc = include_str!("../README.md")]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod abb;
pub mod geocom_device;
pub mod geometry;
pub mod live;
pub mod measure;
pub mod rng;
pub mod shift_study;
pub mod site;
pub mod station;
pub mod study;
pub mod ur;

pub use rng::SimRng;

/// `to − from`, seconds: negative when `to` is the earlier instant (a simulated controller's
/// clock at an instant before it started).
pub(crate) fn seconds_between(from: std::time::Instant, to: std::time::Instant) -> f64 {
    match to.checked_duration_since(from) {
        Some(d) => d.as_secs_f64(),
        None => -from.saturating_duration_since(to).as_secs_f64(),
    }
}
