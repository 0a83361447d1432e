#![doc = include_str!("../README.md")]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod choice;
pub mod devices;
pub mod error;
pub mod gsi_json;
pub mod journal;
pub mod network;
pub mod network_localize;
pub mod outcome;
pub mod plan_file;
pub mod problem;
pub mod problem_stream;
pub mod procedures;
pub mod report;
pub mod robot;
pub mod session;
pub mod site;
pub mod site_check;
pub mod station;
pub mod tracking_session;
