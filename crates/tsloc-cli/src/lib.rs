#![doc = include_str!("../README.md")]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod args;
pub mod check_command;
pub mod demo;
pub mod exit;
pub mod failure;
pub mod gsi_command;
pub mod init_command;
pub mod input;
pub mod interrupt;
pub mod localize_command;
pub mod monitor_command;
#[cfg(test)]
mod pixels;
pub mod plan_command;
pub mod probe_command;
pub mod progress;
pub mod robot_command;
pub mod ros2_command;
pub mod shell_command;
pub mod sim_command;
pub mod site_plan;
pub mod solve_command;
pub mod station_command;
pub mod study_command;
pub mod svg;
pub mod text;
