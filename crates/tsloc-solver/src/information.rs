//! Fisher information and the Cramér–Rao bound of a design, before anything is measured.

use nalgebra::{Matrix6, Vector3};

use crate::error::SolveError;
use crate::frames::{Base, Station};
use crate::noise::NoiseModel;
use crate::polar::PolarObservation;
use crate::pose::{Pose, PoseWithCovariance, point_jacobian};

/// `F = Σᵢ Hᵢᵀ Σᵢ⁻¹ Hᵢ`, `Hᵢ = [−[R pᵢ]×, I]`, for robot-frame points `robot` seen from the
/// station through `pose`, with each point's covariance from `noise` at its true polar values.
pub fn fisher_information(
    pose: &Pose<Base, Station>,
    robot: &[Vector3<f64>],
    noise: &NoiseModel,
) -> Result<Matrix6<f64>, SolveError> {
    noise.validate()?;
    let mut f = Matrix6::zeros();
    for (point, p) in robot.iter().enumerate() {
        let y = pose.transform_point(p);
        let obs = PolarObservation::from_cartesian(&y)
            .ok_or(SolveError::NonPositiveDistance { point })?;
        let weight = noise
            .covariance(&obs)
            .cholesky()
            .map(|c| c.inverse())
            .ok_or(SolveError::InvalidCovariance { point })?;
        let h = point_jacobian(&(pose.rotation() * p));
        f += h.transpose() * weight * h;
    }
    Ok(f)
}

/// The Cramér–Rao bound `F⁻¹` of the design as a pose covariance, or
/// [`SolveError::Degenerate`] when `F` is singular.
pub fn cramer_rao_bound(
    pose: &Pose<Base, Station>,
    robot: &[Vector3<f64>],
    noise: &NoiseModel,
) -> Result<PoseWithCovariance<Base, Station>, SolveError> {
    let f = fisher_information(pose, robot, noise)?;
    let c = f
        .cholesky()
        .ok_or(SolveError::Degenerate {
            ratio: 0.0,
            threshold: 0.0,
        })?
        .inverse();
    Ok(PoseWithCovariance::new(*pose, c))
}
