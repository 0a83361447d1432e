//! # tsloc
//!
//! The orchestrator of tsloc. [`procedures`] holds the localisation procedures as plain
//! functions generic over `TotalStation` and `RobotController` (measure, localise with the
//! quality gate, free station, Procedure A's chain); [`session`] and [`journal`] run them against
//! devices with a fsynced journal and resume (`tsloc localize`), [`devices`] opens a site file's
//! devices; [`network`] is the network variant of Procedure A (tie points, one adjustment of
//! the session) and [`network_localize`] its `tsloc localize` run; [`problem`] is the registration problem format and [`outcome`] its result (`tsloc
//! solve`), [`plan_file`] the planning site file (`tsloc plan`), [`gsi_json`] GSI blocks as JSON; [`choice`] names the
//! choices a site file and the command line share. The `tsloc` command itself is the
//! `tsloc-cli` package; nothing here depends on it or on the simulators.

pub mod choice;
pub mod devices;
pub mod gsi_json;
pub mod journal;
pub mod network;
pub mod network_localize;
pub mod outcome;
pub mod plan_file;
pub mod problem;
pub mod procedures;
pub mod session;
