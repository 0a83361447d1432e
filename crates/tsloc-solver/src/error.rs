//! Typed errors of the solver: small, `Copy`, and they say what was wrong and where.

use core::fmt;

/// Which quantity of an input point was bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Quantity {
    /// The point's coordinates in the robot base frame.
    RobotPoint,
    /// The point's coordinates in the station frame.
    StationPoint,
    /// The horizontal direction Hz.
    Hz,
    /// The zenith angle V.
    ZenithAngle,
    /// The slope distance.
    SlopeDistance,
    /// A caller-supplied covariance of the station point.
    Covariance,
    /// A target point to propagate.
    Target,
}

impl Quantity {
    /// A short lower-case name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Quantity::RobotPoint => "robot point",
            Quantity::StationPoint => "station point",
            Quantity::Hz => "horizontal direction Hz",
            Quantity::ZenithAngle => "zenith angle V",
            Quantity::SlopeDistance => "slope distance",
            Quantity::Covariance => "station covariance",
            Quantity::Target => "target point",
        }
    }
}

/// Which parameter of the noise model or solver configuration was bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Parameter {
    /// The instrument's angle standard deviation.
    AngleSigma,
    /// The constant part of the distance standard deviation.
    DistanceSigmaConstant,
    /// The ppm part of the distance standard deviation.
    DistanceSigmaPpm,
    /// The isotropic prism/arm standard deviation.
    PointSigma,
    /// A significance level of a statistical test.
    Alpha,
    /// The degeneracy threshold.
    GeometryThreshold,
    /// The duplicate-point tolerance.
    DuplicateTolerance,
    /// The 1σ of a time stamp.
    TimingSigma,
    /// The 1σ of an error a group of samples shares.
    SharedSigma,
    /// The RMS of a 360° prism's cyclic error.
    PrismCyclicSigma,
    /// The 1σ of a base's compliance.
    ComplianceSigma,
    /// The 1σ of the prior on the angle–distance lag.
    AngleLagSigma,
}

impl Parameter {
    /// A short lower-case name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Parameter::AngleSigma => "angle sigma",
            Parameter::DistanceSigmaConstant => "distance sigma (constant part)",
            Parameter::DistanceSigmaPpm => "distance sigma (ppm part)",
            Parameter::PointSigma => "prism/arm point sigma",
            Parameter::Alpha => "significance level alpha",
            Parameter::GeometryThreshold => "geometry threshold",
            Parameter::DuplicateTolerance => "duplicate tolerance",
            Parameter::TimingSigma => "time stamp sigma",
            Parameter::SharedSigma => "shared error sigma",
            Parameter::PrismCyclicSigma => "prism cyclic error sigma",
            Parameter::ComplianceSigma => "base compliance sigma",
            Parameter::AngleLagSigma => "angle lag sigma",
        }
    }
}

/// In which frame two points coincide.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum PointFrame {
    /// The robot base frame B.
    Robot,
    /// The station frame S.
    Station,
}

/// Everything that can stop a registration. Point indices are zero-based positions in the input.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum SolveError {
    /// Fewer points than the method needs.
    TooFewPoints {
        /// Points given.
        count: usize,
        /// Points required.
        required: usize,
    },
    /// More points than the fixed capacity (32, [`crate::MAX_POINTS`], unless chosen with
    /// [`crate::solve_with_capacity`]; or the method's limit) allows.
    TooManyPoints {
        /// Points given.
        count: usize,
        /// Largest number accepted.
        capacity: usize,
    },
    /// A value is NaN or infinite.
    NotFinite {
        /// The point.
        point: usize,
        /// The quantity.
        quantity: Quantity,
    },
    /// A slope distance is zero or negative.
    NonPositiveDistance {
        /// The point.
        point: usize,
    },
    /// A zenith angle is outside the open interval (0, π): the point is at or beyond the zenith or nadir.
    ZenithOutOfRange {
        /// The point.
        point: usize,
    },
    /// A caller-supplied station covariance is not symmetric positive definite.
    InvalidCovariance {
        /// The point.
        point: usize,
    },
    /// A noise-model or configuration parameter is negative, zero where it must not be, or not finite.
    InvalidParameter {
        /// The parameter.
        parameter: Parameter,
    },
    /// Two points coincide (closer than the duplicate tolerance).
    DuplicatePoint {
        /// The first point.
        first: usize,
        /// The second point.
        second: usize,
        /// The frame in which they coincide.
        frame: PointFrame,
    },
    /// The points are (nearly) collinear: the rotation about their line is not observable.
    /// `ratio` is the smallest over the largest eigenvalue of the rotation information.
    Degenerate {
        /// Smallest / largest eigenvalue of the rotation block of the Fisher information.
        ratio: f64,
        /// The configured threshold below which the solve is refused.
        threshold: f64,
    },
    /// The three-point method needs exactly three points in the paper's L layout
    /// (P1 = P2 + d·x̂, P3 = P2 + d·ŷ); this point breaks it.
    NotLLayout {
        /// The offending point.
        point: usize,
    },
    /// The iterative solver did not converge within its iteration limit.
    NotConverged {
        /// Iterations run.
        iterations: u32,
    },
    /// A linear system was singular or a decomposition failed.
    SingularSystem,
}

impl SolveError {
    /// The input point the error is about, when it is about one (the second of two that
    /// coincide).
    pub const fn point(&self) -> Option<usize> {
        match *self {
            SolveError::NotFinite { point, .. }
            | SolveError::NonPositiveDistance { point }
            | SolveError::ZenithOutOfRange { point }
            | SolveError::InvalidCovariance { point }
            | SolveError::NotLLayout { point } => Some(point),
            SolveError::DuplicatePoint { second, .. } => Some(second),
            _ => None,
        }
    }
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            SolveError::TooFewPoints { count, required } => {
                write!(f, "{count} point(s) given, at least {required} required")
            }
            SolveError::TooManyPoints { count, capacity } => {
                write!(f, "{count} points given, at most {capacity} accepted")
            }
            SolveError::NotFinite { point, quantity } => {
                write!(f, "point {point}: {} is NaN or infinite", quantity.name())
            }
            SolveError::NonPositiveDistance { point } => {
                write!(f, "point {point}: slope distance must be positive")
            }
            SolveError::ZenithOutOfRange { point } => write!(
                f,
                "point {point}: zenith angle V must lie strictly between 0 and pi radians"
            ),
            SolveError::InvalidCovariance { point } => write!(
                f,
                "point {point}: station covariance is not symmetric positive definite"
            ),
            SolveError::InvalidParameter { parameter } => {
                write!(
                    f,
                    "{} is negative, out of range or not finite",
                    parameter.name()
                )
            }
            SolveError::DuplicatePoint {
                first,
                second,
                frame,
            } => write!(
                f,
                "points {first} and {second} coincide in the {} frame",
                match frame {
                    PointFrame::Robot => "robot",
                    PointFrame::Station => "station",
                }
            ),
            SolveError::Degenerate { ratio, threshold } => write!(
                f,
                "points are (nearly) collinear: rotation information ratio {ratio:.3e} is below {threshold:.1e}"
            ),
            SolveError::NotLLayout { point } => write!(
                f,
                "point {point} breaks the three-point L layout (P1 = P2 + d*x, P3 = P2 + d*y in the robot frame)"
            ),
            SolveError::NotConverged { iterations } => {
                write!(f, "solver did not converge in {iterations} iterations")
            }
            SolveError::SingularSystem => {
                write!(f, "singular linear system or failed decomposition")
            }
        }
    }
}

impl core::error::Error for SolveError {}

impl SolveError {
    /// A stable kebab-case category for machine consumers: `invalid-input`, `degenerate`,
    /// `capacity` or `numerical`.
    pub const fn kind(&self) -> &'static str {
        match self {
            SolveError::Degenerate { .. }
            | SolveError::DuplicatePoint { .. }
            | SolveError::TooFewPoints { .. } => "degenerate",
            SolveError::TooManyPoints { .. } => "capacity",
            SolveError::NotConverged { .. } | SolveError::SingularSystem => "numerical",
            _ => "invalid-input",
        }
    }
}
