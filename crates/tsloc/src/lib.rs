//! # tsloc
//!
//! The orchestrator of tsloc. [`procedures`] holds the localisation procedures as plain
//! functions generic over `TotalStation` and `RobotController` (measure, localise with the
//! quality gate, free station, Procedure A's chain); [`session`] and [`journal`] run them against
//! real devices with a fsynced journal and resume (`tsloc localize`); [`demo`] and [`svg`]
//! reproduce the paper's experiment on the simulated site (`tsloc demo`). The rest are the other
//! commands: `tsloc solve` (problem format, runner), `tsloc plan`, `tsloc gsi`, `tsloc station`,
//! `tsloc robot`, `tsloc sim`, `tsloc study`, with their text and JSON renderings. The `tsloc`
//! binary only parses arguments and calls these.

pub mod demo;
pub mod failure;
pub mod gsi_command;
pub mod interrupt;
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
