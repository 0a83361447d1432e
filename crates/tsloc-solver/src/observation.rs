//! Input point pairs and their validation into a fixed-capacity working set.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::MAX_CAPACITY;
use crate::error::{PointFrame, Quantity, SolveError};
use crate::noise::NoiseModel;
use crate::polar::PolarObservation;
use crate::pose::point_jacobian;

/// How the station saw a point.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum StationPoint {
    /// The raw polar observation; its covariance comes from the noise model.
    Polar(PolarObservation),
    /// A point already in the station frame (metres); its covariance comes from the noise model
    /// evaluated at the equivalent polar observation from the station origin.
    Cartesian(Vector3<f64>),
    /// A point with a caller-supplied 3×3 covariance (metres²), used as is (no prism/arm term added).
    WithCovariance {
        /// Station-frame position, metres.
        position: Vector3<f64>,
        /// Its covariance, metres².
        covariance: Matrix3<f64>,
    },
}

/// A point known in the robot base frame and the same point as the station measured it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PointPair {
    /// The point in the robot base frame B, metres.
    pub robot: Vector3<f64>,
    /// The same point measured in the station frame S.
    pub station: StationPoint,
}

impl PointPair {
    /// A pair from a robot-frame point and a polar observation.
    pub fn polar(robot: Vector3<f64>, obs: PolarObservation) -> Self {
        Self {
            robot,
            station: StationPoint::Polar(obs),
        }
    }

    /// A pair from a robot-frame point and a station-frame point.
    pub fn cartesian(robot: Vector3<f64>, station: Vector3<f64>) -> Self {
        Self {
            robot,
            station: StationPoint::Cartesian(station),
        }
    }
}

/// A validated point: positions and the effective covariance with its inverse.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prepared {
    pub(crate) robot: Vector3<f64>,
    pub(crate) station: Vector3<f64>,
    pub(crate) cov: Matrix3<f64>,
    pub(crate) weight: Matrix3<f64>,
}

/// The working set of validated points, at most `N`.
pub(crate) type PreparedSet<const N: usize> = heapless::Vec<Prepared, N>;

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn validate_polar(point: usize, obs: &PolarObservation) -> Result<(), SolveError> {
    let bad = |quantity| Err(SolveError::NotFinite { point, quantity });
    if !obs.hz.is_finite() {
        return bad(Quantity::Hz);
    }
    if !obs.v.is_finite() {
        return bad(Quantity::ZenithAngle);
    }
    if !obs.sd.is_finite() {
        return bad(Quantity::SlopeDistance);
    }
    if obs.sd <= 0.0 {
        return Err(SolveError::NonPositiveDistance { point });
    }
    if !(obs.v > 0.0 && obs.v < core::f64::consts::PI) {
        return Err(SolveError::ZenithOutOfRange { point });
    }
    Ok(())
}

fn prepare_one(index: usize, pair: &PointPair, noise: &NoiseModel) -> Result<Prepared, SolveError> {
    if !finite(&pair.robot) {
        return Err(SolveError::NotFinite {
            point: index,
            quantity: Quantity::RobotPoint,
        });
    }
    let (station, cov) = match pair.station {
        StationPoint::Polar(obs) => {
            validate_polar(index, &obs)?;
            (obs.to_cartesian(), noise.covariance(&obs))
        }
        StationPoint::Cartesian(p) => {
            if !finite(&p) {
                return Err(SolveError::NotFinite {
                    point: index,
                    quantity: Quantity::StationPoint,
                });
            }
            let obs = PolarObservation::from_cartesian(&p)
                .ok_or(SolveError::NonPositiveDistance { point: index })?;
            validate_polar(index, &obs)?;
            (p, noise.covariance(&obs))
        }
        StationPoint::WithCovariance {
            position,
            covariance,
        } => {
            if !finite(&position) {
                return Err(SolveError::NotFinite {
                    point: index,
                    quantity: Quantity::StationPoint,
                });
            }
            if !covariance.iter().all(|x| x.is_finite()) {
                return Err(SolveError::NotFinite {
                    point: index,
                    quantity: Quantity::Covariance,
                });
            }
            let asymmetry = (covariance - covariance.transpose()).amax();
            if asymmetry > 1e-9 * covariance.amax() {
                return Err(SolveError::InvalidCovariance { point: index });
            }
            (position, covariance)
        }
    };
    let weight = cov
        .cholesky()
        .map(|c| c.inverse())
        .ok_or(SolveError::InvalidCovariance { point: index })?;
    Ok(Prepared {
        robot: pair.robot,
        station,
        cov,
        weight,
    })
}

/// Validates every point and computes its covariance into `set` (cleared first); checks counts
/// and duplicates. Written in place: a set returned by value is copied on the way out, which
/// firmware pays for in stack.
pub(crate) fn prepare_into<const N: usize>(
    points: &[PointPair],
    noise: &NoiseModel,
    duplicate_tolerance: f64,
    set: &mut PreparedSet<N>,
) -> Result<(), SolveError> {
    set.clear();
    noise.validate()?;
    if points.len() < 3 {
        return Err(SolveError::TooFewPoints {
            count: points.len(),
            required: 3,
        });
    }
    if points.len() > N {
        return Err(SolveError::TooManyPoints {
            count: points.len(),
            capacity: N,
        });
    }
    for (index, pair) in points.iter().enumerate() {
        let prepared = prepare_one(index, pair, noise)?;
        for (first, other) in set.iter().enumerate() {
            if (other.robot - prepared.robot).norm() < duplicate_tolerance {
                return Err(SolveError::DuplicatePoint {
                    first,
                    second: index,
                    frame: PointFrame::Robot,
                });
            }
            if (other.station - prepared.station).norm() < duplicate_tolerance {
                return Err(SolveError::DuplicatePoint {
                    first,
                    second: index,
                    frame: PointFrame::Station,
                });
            }
        }
        set.push(prepared).map_err(|_| SolveError::TooManyPoints {
            count: points.len(),
            capacity: N,
        })?;
    }
    Ok(())
}

/// Every point of a set of `n` active: a mask for the functions that take one. A set never
/// holds more than [`MAX_CAPACITY`], so the mask is exactly `n` long.
pub(crate) fn all_active(n: usize) -> &'static [bool] {
    const ALL: [bool; MAX_CAPACITY] = [true; MAX_CAPACITY];
    &ALL[..n.min(MAX_CAPACITY)]
}

/// Mean of the selected points' robot and station positions.
pub(crate) fn centroids(set: &[Prepared], active: &[bool]) -> (Vector3<f64>, Vector3<f64>, usize) {
    let (mut p, mut m, mut n) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    for (pt, _) in set.iter().zip(active).filter(|(_, a)| **a) {
        p += pt.robot;
        m += pt.station;
        n += 1;
    }
    if n > 0 {
        p /= n as f64;
        m /= n as f64;
    }
    (p, m, n)
}

/// The ratio λmin/λmax of the rotation block of the Fisher information (translation
/// marginalised out), evaluated at the measured station points. Zero for collinear points.
pub(crate) fn rotation_information_ratio(set: &[Prepared], active: &[bool]) -> f64 {
    let (_, m_bar, _) = centroids(set, active);
    let mut f = Matrix6::<f64>::zeros();
    for (pt, _) in set.iter().zip(active).filter(|(_, a)| **a) {
        let h = point_jacobian(&(pt.station - m_bar));
        f += h.transpose() * pt.weight * h;
    }
    let f_rr = f.fixed_view::<3, 3>(0, 0).into_owned();
    let f_rt = f.fixed_view::<3, 3>(0, 3).into_owned();
    let f_tt = f.fixed_view::<3, 3>(3, 3).into_owned();
    let Some(f_tt_inv) = f_tt.cholesky().map(|c| c.inverse()) else {
        return 0.0;
    };
    let schur = f_rr - f_rt * f_tt_inv * f_rt.transpose();
    let schur = (schur + schur.transpose()) * 0.5;
    let Some(eigen) = nalgebra::SymmetricEigen::try_new(schur, f64::EPSILON, 200) else {
        return 0.0;
    };
    let ev = eigen.eigenvalues;
    let max = ev.max();
    if !(max > 0.0) {
        return 0.0;
    }
    (ev.min() / max).max(0.0)
}
