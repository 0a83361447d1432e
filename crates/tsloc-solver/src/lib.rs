#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

mod error;
mod frames;
mod information;
mod kabsch;
pub mod kinematic;
mod linearized;
mod ml;
#[cfg(feature = "network")]
pub mod network;
mod noise;
mod observation;
mod paper;
pub mod plan;
mod polar;
mod pose;
mod registration;
pub mod shift;
pub mod so3;
pub mod stats;
mod sum_of_norms;

pub use error::{Parameter, PointFrame, Quantity, SolveError};
pub use frames::{Base, Site, Station};
pub use information::{cramer_rao_bound, fisher_information};
pub use kabsch::{RIGID_FIT_MIN_SPREAD, rigid_fit};
pub use nalgebra;
pub use noise::{ARCSEC, InstrumentModel, NoiseModel};
pub use observation::{PointPair, StationPoint};
pub use polar::PolarObservation;
pub use pose::{Pose, PoseWithCovariance, horizontal_sigma};
pub use registration::{
    Fit, LocalTest, Method, PointReport, Registration, SolverConfig, solve, solve_with_capacity,
};

/// The number of point pairs [`solve`] takes at most (fixed capacity, no allocation); firmware
/// that needs less stack chooses its own with [`solve_with_capacity`].
pub const MAX_POINTS: usize = 32;

/// The largest capacity [`solve_with_capacity`] accepts.
pub const MAX_CAPACITY: usize = 256;
