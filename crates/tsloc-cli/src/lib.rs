//! # tsloc-cli
//!
//! The `tsloc` command's modules: one per command (`tsloc solve`, `plan`, `gsi`, `station`,
//! `robot`, `sim`, `study`, `demo`) with its text and JSON renderings, signal handling, and the
//! failure kinds that choose exit codes. The work itself is in the `tsloc` library (procedures,
//! session, journal, problem format) and the device crates; the binary (`src/main.rs`) only
//! parses arguments and calls these.

pub mod demo;
pub mod failure;
pub mod gsi_command;
pub mod interrupt;
pub mod plan_command;
pub mod progress;
pub mod robot_command;
pub mod ros2_command;
pub mod sim_command;
pub mod solve_command;
pub mod station_command;
pub mod study_command;
pub mod svg;
pub mod text;
