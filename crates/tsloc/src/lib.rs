//! # tsloc
//!
//! The orchestrator of tsloc: the `tsloc solve` problem format and runner, `tsloc plan`, `tsloc gsi`, `tsloc station`,
//! `tsloc robot` and `tsloc sim robot`,
//! the accuracy study, and their text and JSON renderings. The `tsloc` binary only parses arguments and calls these.

pub mod demo;
pub mod gsi_command;
pub mod journal;
pub mod plan_command;
pub mod problem;
pub mod procedures;
pub mod robot_command;
pub mod session;
pub mod sim_command;
pub mod solve_command;
pub mod station_command;
pub mod study_command;
pub mod svg;
pub mod text;
