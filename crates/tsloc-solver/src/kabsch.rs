//! Weighted closed-form rigid registration (Kabsch/Umeyama with the reflection fix, centred).

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::SolveError;
use crate::observation::Prepared;
use crate::so3::nearest_rotation;

/// Minimises `Σ wᵢ ‖mᵢ − (R pᵢ + t)‖²` over rotations R and translations t for the active points,
/// with scalar weights `wᵢ = 1 / tr Σᵢ`. Never returns a reflection.
pub(crate) fn weighted_kabsch(
    set: &[Prepared],
    active: &[bool],
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    kabsch_with_weights(set, active, |_, pt| 1.0 / pt.cov.trace())
}

/// The same with caller-chosen scalar weights `weight(index, point)`.
pub(crate) fn kabsch_with_weights(
    set: &[Prepared],
    active: &[bool],
    weight: impl Fn(usize, &Prepared) -> f64,
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    fit(|| {
        set.iter()
            .zip(active)
            .enumerate()
            .filter(|(_, (_, a))| **a)
            .map(|(i, (pt, _))| (pt.robot, pt.station, weight(i, pt)))
    })
}

/// The weighted least-squares rigid motion of `(robot, station, weight)` triples (the iterator
/// is walked twice: centroids, then the cross-covariance).
fn fit<I: Iterator<Item = (Vector3<f64>, Vector3<f64>, f64)>>(
    points: impl Fn() -> I,
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    let mut total = 0.0;
    let (mut p_bar, mut m_bar) = (Vector3::zeros(), Vector3::zeros());
    for (p, m, w) in points() {
        total += w;
        p_bar += p * w;
        m_bar += m * w;
    }
    if !(total > 0.0) || !total.is_finite() {
        return Err(SolveError::SingularSystem);
    }
    p_bar /= total;
    m_bar /= total;
    let mut h = Matrix3::zeros();
    for (p, m, w) in points() {
        h += (m - m_bar) * (p - p_bar).transpose() * w;
    }
    let rotation = nearest_rotation(&h).ok_or(SolveError::SingularSystem)?;
    Ok((rotation, m_bar - rotation * p_bar))
}

/// Smallest ratio of the second to the largest principal moment of the robot points that
/// [`rigid_fit`] accepts: below it the points are collinear and the rotation about their line
/// is not determined.
pub const RIGID_FIT_MIN_SPREAD: f64 = 1e-10;

/// The rigid motion `station ≈ R·robot + t` that minimises `Σ ‖R pᵢ + t − mᵢ‖²`, unweighted:
/// the exact global minimiser of the paper's arbitrary-point objective (Eq. 7–8 as its authors
/// solve it, with `X`, `Y` orthonormal and `Z = X × Y`), in closed form and never a reflection.
/// Any length unit; no allocation. Refused: different lengths, fewer than 3 points, values that
/// are not finite, and collinear robot points.
pub fn rigid_fit(
    robot: &[Vector3<f64>],
    station: &[Vector3<f64>],
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    if robot.len() != station.len() || robot.len() < 3 {
        return Err(SolveError::TooFewPoints {
            count: robot.len().min(station.len()),
            required: 3,
        });
    }
    for (i, (p, m)) in robot.iter().zip(station).enumerate() {
        let quantity = if !p.iter().all(|x| x.is_finite()) {
            crate::error::Quantity::RobotPoint
        } else if !m.iter().all(|x| x.is_finite()) {
            crate::error::Quantity::StationPoint
        } else {
            continue;
        };
        return Err(SolveError::NotFinite { point: i, quantity });
    }
    let centroid = robot.iter().sum::<Vector3<f64>>() / robot.len() as f64;
    let spread: Matrix3<f64> = robot
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum();
    let mut moments = spread.symmetric_eigenvalues();
    moments
        .as_mut_slice()
        .sort_unstable_by(|a, b| b.total_cmp(a));
    let ratio = if moments[0] > 0.0 {
        moments[1] / moments[0]
    } else {
        0.0
    };
    if !(ratio >= RIGID_FIT_MIN_SPREAD) {
        return Err(SolveError::Degenerate {
            ratio,
            threshold: RIGID_FIT_MIN_SPREAD,
        });
    }
    fit(|| robot.iter().zip(station).map(|(p, m)| (*p, *m, 1.0)))
}
