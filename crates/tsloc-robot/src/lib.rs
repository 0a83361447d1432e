//! # tsloc-robot
//!
//! Robot controllers for tsloc. `#![no_std]` (the UR client needs feature `std`), no allocation
//! in the codecs, no panic on any input.
//!
//! * [`rtde`]: the Universal Robots RTDE codec (protocol 2): requests written into the caller's
//!   buffer, replies and data packages read with typed values.
//!
//! * [`primary`]: the UR primary interface's ROBOT_STATE packet (robot mode, joints, TCP pose
//!   and offset, kinematics, robot type), walked by sub-package size, and ROBOT_MESSAGE packets (KEY `PROGRAM_XXX_STARTED` / `_STOPPED`, errors, exceptions).
//!
//! * [`ur`]: named URScript move programs and the rotation-vector ↔ quaternion conversion, the
//!   RTDE recipe, the sans-IO move tracker (started → finished → settled), and with feature
//!   `std` the client implementing [`controller::RobotController`].
//!
//! * [`assembler`]: length-prefixed frames (RTDE, primary packets) reassembled from chunks.
//!
//! * [`envelope`]: the safety envelope checked before anything is sent.
//!
//! * [`controller`]: the vendor-neutral `RobotController` trait, its types, and the settle
//!   statistics.
//!
//! * `abb` (feature `abb`, needs `alloc`): ABB controllers — EGM messages, HTTP framing,
//!   Digest/Basic authentication, the Robot Web Services 1.0/2.0 resources, the RAPID move
//!   server's protocol and its sans-IO move tracker; with feature `abb-client` (std) the client
//!   implementing [`controller::RobotController`] over RWS (rustls for RWS 2.0) and EGM.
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
pub mod ur;
