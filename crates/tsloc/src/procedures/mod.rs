//! The localisation procedures, as plain functions generic over
//! [`TotalStation`](tsloc_station::TotalStation) and
//! [`RobotController`](tsloc_robot::controller::RobotController): the same code runs against
//! real devices, the simulated site and mocks.
//!
//! * [`measure_robot_points`]: move the prism to each point, wait for the settle, aim, ATR,
//!   measure — aiming from a guess that sharpens once three points are in.
//! * [`localize`]: plan, measure, solve, then the quality gate (χ² test and the predicted error
//!   at the task's targets against a tolerance); blunders are re-measured and a failed gate
//!   plans and measures more points.
//! * [`free_station`]: the instrument set up on fixed control points (Procedure B).
//! * [`localize_tracking`]: continuous tracking — one static point locked onto, a sweep with
//!   the station's stream and the controller's pose stream read together, both clocks mapped
//!   onto the host's, the kinematic registration with the time offset left between them.
//! * [`monitor`]: the base watched while the robot works — the prism followed in LOCK, each
//!   measurement at rest tested against the localised pose, a shift reported (or the arm
//!   stopped).
//! * [`chain_step`] and [`robot_in_site`]: Procedure A's open chain and Procedure B's
//!   localisation in the site frame.

mod error;
mod localize;
mod measure;
mod monitor;
mod record;
mod setup;
mod sweep;
mod tracked;

pub use error::{DeviceFailure, MonitorError, PathBlock, ProcedureError, SweepError};
pub use localize::{Localization, LocalizeSettings, localize, route, target_sigmas};
pub use measure::{
    MeasureSettings, Overlap, measure_robot_points, measure_station_point, sharpened_aim,
};
pub use monitor::{MonitorEnd, MonitorOutcome, MonitorSettings, OnShift, monitor};
pub(crate) use record::one_sweep;
pub use record::{Gate, Measured, Record, ShiftReport, Sink, StoppableSink, check_stop};
pub use setup::{chain_step, free_station, register, robot_in_site};
pub use sweep::{
    DeviceClocks, SWEEP_SETTLE, SweepLocalization, SweepRecordings, SweepSettings,
    localize_tracking, localize_tracking_after,
};
