//! # tsloc-station
//!
//! Total-station protocols for tsloc. Pure codecs: `&[u8]` in, typed values out (or bytes into
//! the caller's buffer); no I/O, no clock, no allocation, no panic on any input. `#![no_std]`.
//!
//! * [`geocom`]: Leica GeoCOM ASCII — CRC-16/ARC, requests with transaction ids and the optional
//!   CRC field, replies with quote-aware parameter tokens, and the return-code table with what
//!   each warning means for the data that comes with it.
//!
//! * [`gsi`]: Leica GSI-8 and GSI-16 words and blocks, with whole-buffer and streaming readers.
//! * [`framer`]: a fixed-buffer line framer for CR LF, LF and CR-only streams.
//!
//! * [`gsi::GsiOnline`]: the GSI Online driver; [`sokkia::SokkiaSet`]: the Sokkia SET
//!   measurement protocol with its byte-sum checksum.
//! * [`TotalStation`]: the trait every driver implements; [`geocom::GeoCom`] is the GeoCOM
//!   driver over `embedded_io::{Read, Write}`.
//!
//! * `asynch` (feature `async`): the async shells of GSI Online and Sokkia SET;
//!   `geocom::asynch` the async GeoCOM driver.
//! * [`trace`]: recorded byte traces read into fixed capacity and replayed as a transport.
//! * [`host`] (feature `std`): serial (serialport crate) and TCP transports, trace recording and
//!   replay.
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(feature = "async")]
pub mod asynch;
pub mod decimal;
pub mod framer;
pub mod geocom;
pub mod gsi;
#[cfg(feature = "std")]
pub mod host;
pub mod link;
pub mod sokkia;
pub mod station;
pub mod trace;

pub use link::{
    Clock, FixedTimeout, LineLink, LinkError, Polled, PolledError, ProtocolError, SetTimeout,
};
#[cfg(feature = "async")]
pub use station::AsyncTotalStation;
pub use station::{
    Capabilities, FailureKind, InstrumentInfo, LockStatus, Observation, Quality, Reflector,
    SearchWindow, StationError, Target, TotalStation, Version,
};
