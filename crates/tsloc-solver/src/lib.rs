//! # tsloc-solver
//!
//! Localises a robot base in a total station's frame from points the robot knows in its own
//! base frame and the station measured (Hz, V, slope distance). `#![no_std]`, no allocation,
//! no panic on any input: bad input gets a typed [`SolveError`].
//!
//! * [`solve`] with [`Method::Ml`] (the default): weighted Kabsch, then maximum-likelihood
//!   Gauss–Newton on SE(3) with each point's full polar covariance, the χ² global test and
//!   Baarda local tests with automatic blunder rejection.
//! * The paper's baselines (Ercan et al., ISARC 2019): [`Method::ThreePoint`] (Eq. 1–6),
//!   [`Method::ThreePointGramSchmidt`], [`Method::PaperLeastSquares`] and
//!   [`Method::SumOfNorms`] (Eq. 7–8; the least-squares form from the authors' four initial
//!   guesses, the sum of norms by majorise–minimise reweighting).
//! * Design evaluation before measuring: [`fisher_information`], [`cramer_rao_bound`].
//! * With feature `network` (needs `alloc`): `network`, one adjustment of a whole session —
//!   setups, stops, tie points, arm-configuration errors — with its tests.
//! * Planning ([`plan`]): the paper's point selection and obstacle search, and a
//!   line-of-sight-aware target-optimal design.
//! * Propagation: [`PoseWithCovariance::transform_point`], [`PoseWithCovariance::inverse`],
//!   [`PoseWithCovariance::compose`].
//!
//! Conventions: SI units; station frame x = sd·sinV·sinHz, y = sd·sinV·cosHz, z = sd·cosV;
//! pose covariance over (δθ, δt), rotation first, `R_est = Exp([δθ]×)·R_true`,
//! `t_est = t_true + δt`, in the station frame.
//!
//! ```
//! use nalgebra::Vector3;
//! use tsloc_solver::{InstrumentModel, Method, NoiseModel, PointPair, SolverConfig, solve};
//!
//! // Robot base 10 m north of the station, axes aligned, floor 1.5 m below the trunnion axis.
//! let t = Vector3::new(0.0, 10.0, -1.5);
//! let robot = [
//!     Vector3::new(2.0, 0.0, 1.0),
//!     Vector3::new(0.0, 2.0, 1.0),
//!     Vector3::new(0.0, -2.0, 1.0),
//!     Vector3::new(1.0, 1.0, 2.5),
//! ];
//! let pairs = robot.map(|p| PointPair::cartesian(p, p + t));
//! let config = SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, 0.5e-3));
//! let result = solve(&pairs, Method::Ml, &config)?;
//! assert!((result.pose.pose.translation() - t).norm() < 1e-9);
//! # Ok::<(), tsloc_solver::SolveError>(())
//! ```
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

mod error;
mod frames;
mod information;
mod kabsch;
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
