//! Why a procedure stopped ([`ProcedureError`]), a device's failure keeping its kind
//! ([`DeviceFailure`]).

use std::fmt;

use tsloc_robot::controller::{RobotError, RobotFailureKind};
use tsloc_solver::SolveError;
use tsloc_solver::kinematic::KinematicError;
pub use tsloc_solver::plan::PathBlock;
use tsloc_solver::plan::PlanError;
use tsloc_solver::shift::ShiftError;
use tsloc_station::tracking::TrackingError;
use tsloc_station::{FailureKind, StationError};
use tsloc_time::clock_map::ClockError;

/// A device's failure as a procedure saw it: the vendor-neutral kind (what the operator does
/// next and the exit code depend on it) and the driver's own message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceFailure<K> {
    /// The kind of failure.
    pub kind: K,
    /// The driver's message.
    pub message: String,
}

impl<K> DeviceFailure<K> {
    /// A failure of `kind` with `message`.
    pub fn new(kind: K, message: String) -> Self {
        Self { kind, message }
    }
}

impl<K> fmt::Display for DeviceFailure<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// The station failure of a driver error.
pub(super) fn station_failure<E: StationError>(e: E) -> ProcedureError {
    ProcedureError::Station(DeviceFailure::new(e.kind(), e.to_string()))
}

/// The robot failure of a client error; a move stopped on request ends the procedure as
/// interrupted.
pub(super) fn robot_failure<E: RobotError>(e: E) -> ProcedureError {
    match e.kind() {
        RobotFailureKind::Interrupted => ProcedureError::Interrupted,
        kind => ProcedureError::Robot(DeviceFailure::new(kind, e.to_string())),
    }
}

/// Why a procedure stopped.
#[derive(Debug)]
#[non_exhaustive]
pub enum ProcedureError {
    /// The robot failed.
    Robot(DeviceFailure<RobotFailureKind>),
    /// The station failed outside target acquisition.
    Station(DeviceFailure<FailureKind>),
    /// A point to aim at is where the instrument stands (station frame, metres).
    PointAtInstrument([f64; 3]),
    /// The instrument's turn beside the arm's move panicked.
    TurnPanicked,
    /// Fewer points were measured than a registration needs.
    NotEnoughPoints {
        /// Measured.
        measured: usize,
        /// Needed.
        needed: usize,
    },
    /// The solver refused.
    Solve(SolveError),
    /// The planner refused.
    Plan(PlanError),
    /// A record could not be kept (the sink failed: the journal's own error, which callers can
    /// downcast): nothing more was sent to a device.
    Journal(Box<dyn std::error::Error + Send + Sync>),
    /// A stop was requested (a signal): nothing more was sent to a device.
    Interrupted,
    /// A sweep's data gave no pose (its stream, its clocks, its registration).
    Sweep(SweepError),
    /// The monitor could not watch the base.
    Monitor(MonitorError),
}

impl fmt::Display for ProcedureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProcedureError::Robot(e) => write!(f, "robot: {e}"),
            ProcedureError::Station(e) => write!(f, "station: {e}"),
            ProcedureError::PointAtInstrument(p) => write!(
                f,
                "station: a point at the instrument ({:.3}, {:.3}, {:.3}) m",
                p[0], p[1], p[2]
            ),
            ProcedureError::TurnPanicked => write!(f, "station: the turn panicked"),
            ProcedureError::NotEnoughPoints { measured, needed } => write!(
                f,
                "only {measured} point(s) measured, {needed} needed (lines of sight blocked or targets lost)"
            ),
            ProcedureError::Solve(e) => write!(f, "solver: {e}"),
            ProcedureError::Plan(e) => write!(f, "planner: {e}"),
            ProcedureError::Journal(e) => {
                write!(f, "journal: {e}; stopped before the next command")
            }
            ProcedureError::Interrupted => {
                write!(f, "interrupted: stopped before the next command")
            }
            ProcedureError::Sweep(e) => write!(f, "sweep: {e}"),
            ProcedureError::Monitor(e) => write!(f, "monitor: {e}"),
        }
    }
}

impl std::error::Error for ProcedureError {}

/// Why a sweep could not give a pose (the devices worked; the data did not do).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum SweepError {
    /// Fewer than two waypoints, or a rate that is not a positive number.
    BadSettings,
    /// The station's stream: a measurement without its time, time running backwards.
    Stream(TrackingError),
    /// A clock mapping refused a stamp (a jump, a restart, time backwards, not finite).
    Clock {
        /// Which device's clock: "station" or "robot".
        device: &'static str,
        /// Why.
        error: ClockError,
    },
    /// Too few stamps to map a clock.
    Unmapped {
        /// Which device's clock.
        device: &'static str,
    },
    /// The kinematic registration refused.
    Kinematic(KinematicError),
    /// A straight line of the sweep (0 the move from where the arm is to the first point, then 1,
    /// 2, … between the points) would pass through the base's column or an obstacle: refused
    /// before the arm moves.
    Path {
        /// The line.
        line: usize,
        /// What it would pass through.
        blocked: PathBlock,
    },
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepError::BadSettings => f.write_str(
                "a sweep needs two waypoints at least and a positive, finite tracking rate",
            ),
            SweepError::Stream(e) => write!(f, "tracking stream: {e}"),
            SweepError::Clock { device, error } => write!(f, "{device} clock: {error}"),
            SweepError::Unmapped { device } => {
                write!(
                    f,
                    "{device} clock: too few time stamps to map it onto the host's"
                )
            }
            SweepError::Kinematic(e) => write!(f, "kinematic registration: {e}"),
            SweepError::Path {
                line,
                blocked: PathBlock::Column { closest_m, min_m },
            } => write!(
                f,
                "sweep line {line} would pass {closest_m:.3} m from the base's axis, inside the {min_m:.3} m it must keep (localize.column_radius_m)"
            ),
            SweepError::Path {
                line,
                blocked: PathBlock::Obstacle(i),
            } => write!(
                f,
                "sweep line {line} would pass through task.obstacles[{i}]"
            ),
        }
    }
}

/// Why the monitor could not watch the base (the devices worked).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum MonitorError {
    /// ATR found no prism where the pose and the controller put it, base frame, metres.
    NotFound {
        /// Where it was looked for.
        position: [f64; 3],
    },
    /// The station's stream: a measurement without its time, time running backwards.
    Stream(TrackingError),
    /// The test's configuration or a sample (not finite, a covariance not positive definite).
    Test(ShiftError),
}

impl fmt::Display for MonitorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MonitorError::NotFound { position: p } => write!(
                f,
                "no prism found where the localised pose puts the TCP ({:.3}, {:.3}, {:.3}) m",
                p[0], p[1], p[2]
            ),
            MonitorError::Stream(e) => write!(f, "tracking stream: {e}"),
            MonitorError::Test(e) => write!(f, "base-shift test: {e}"),
        }
    }
}
