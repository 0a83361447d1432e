//! # tsloc-robot
//!
//! Robot-controller protocols for tsloc. `#![no_std]`, no allocation, no panic on any input.
//!
//! * [`rtde`]: the Universal Robots RTDE codec (protocol 2): requests written into the caller's
//!   buffer, replies and data packages read with typed values.
//!
//! * [`primary`]: the UR primary interface's ROBOT_STATE packet (robot mode, joints, TCP pose
//!   and offset, kinematics), walked by sub-package size.
//!
//! * [`ur_script`]: named URScript move programs and the rotation-vector ↔ quaternion
//!   conversion; [`envelope`]: the safety envelope checked before anything is sent.
//!
//! * [`controller`]: the `RobotController` trait, its types, and the settle statistics.
//!
//! In progress (the robot-controller issue): program-state messages, the UR session and client
//! implementing the trait, the simulated controller.
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod controller;
pub mod envelope;
pub mod primary;
pub mod rtde;
pub mod ur_script;
