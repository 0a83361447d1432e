//! Universal Robots: the move program, the RTDE recipe, the sans-IO RTDE setup and move
//! tracker, and (with
//! the `std` feature) the client that implements [`RobotController`](crate::controller::RobotController)
//! over RTDE (30004) and the primary interface (30001).

pub mod handshake;
pub mod prepare;
pub mod recipe;
pub mod script;
pub mod tracker;

#[cfg(feature = "std")]
pub mod client;

pub use prepare::{PreparedMove, prepare_move};
