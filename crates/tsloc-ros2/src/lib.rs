//! # tsloc-ros2
//!
//! tsloc's localisations for ROS 2 robots, without a ROS installation: [`msg`] holds the ROS 2
//! messages as ROS 2 defines them (plain CDR through serde), [`convert`] tsloc's poses and
//! covariances in ROS's conventions (REP 103, REP 105, the covariance order, a local origin),
//! [`publish`] one DDS participant (RustDDS, pure Rust) that publishes them as a ROS 2 node
//! would, so that Humble and Jazzy nodes (Nav2, robot_localization) subscribe as to any other.

pub mod convert;
pub mod msg;
pub mod publish;
