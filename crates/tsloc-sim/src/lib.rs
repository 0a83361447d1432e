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
