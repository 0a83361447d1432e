#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(feature = "async")]
pub mod asynch;
#[cfg(feature = "conformance")]
pub mod conformance;
pub mod decimal;
pub mod described;
pub mod framer;
pub mod geocom;
pub mod gsi;
#[cfg(feature = "std")]
pub mod host;
pub mod link;
pub mod probe;
pub mod serial;
pub mod sokkia;
pub mod station;
pub mod trace;
pub mod tracking;

pub use link::{FixedTimeout, LineLink, LinkError, Polled, PolledError, ProtocolError, SetTimeout};
#[cfg(feature = "async")]
pub use station::AsyncTotalStation;
pub use station::{
    Capabilities, FailureKind, InstrumentInfo, LockStatus, Observation, Quality, Reflector,
    SearchWindow, StationError, Target, TotalStation, Version,
};
pub use tsloc_time::{Clock, Duration, Instant};
