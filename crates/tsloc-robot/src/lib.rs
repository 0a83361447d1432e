#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(feature = "abb")]
pub mod abb;
pub mod assembler;
pub mod controller;
pub mod envelope;
pub mod primary;
pub mod rtde;
#[cfg(feature = "std")]
pub mod stop;
pub mod stream;
pub mod ur;
