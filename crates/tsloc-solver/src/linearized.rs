//! Linearised (first-order) covariance of any estimator, by central finite differences of the
//! estimate with respect to each measured coordinate: `C = Σᵢ Jᵢ Σᵢ Jᵢᵀ`.
//!
//! Used for the baselines, whose estimates are not maximum likelihood: their honest covariance
//! is the propagated measurement noise, not the inverse Fisher information.

use nalgebra::{Matrix6, Rotation3, SMatrix, Vector3, Vector6};

use crate::error::SolveError;
use crate::observation::{Prepared, PreparedSet};
use crate::so3::log;

/// Perturbation of a station coordinate, metres.
const STEP: f64 = 1e-5;

fn tangent(
    base: &(Rotation3<f64>, Vector3<f64>),
    other: &(Rotation3<f64>, Vector3<f64>),
) -> Vector6<f64> {
    let d_theta = log(&(other.0 * base.0.inverse()));
    let d_t = other.1 - base.1;
    Vector6::new(d_theta.x, d_theta.y, d_theta.z, d_t.x, d_t.y, d_t.z)
}

/// The covariance of `estimator` at `solution` for the measurement covariances in `set`.
pub(crate) fn linearized_covariance<F, const N: usize>(
    set: &PreparedSet<N>,
    solution: &(Rotation3<f64>, Vector3<f64>),
    mut estimator: F,
) -> Result<Matrix6<f64>, SolveError>
where
    F: FnMut(&[Prepared]) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError>,
{
    let mut covariance = Matrix6::zeros();
    let mut work = set.clone();
    for (i, pt) in set.iter().enumerate() {
        let mut jacobian = SMatrix::<f64, 6, 3>::zeros();
        for axis in 0..3 {
            let mut column = Vector6::zeros();
            for sign in [1.0, -1.0] {
                if let Some(w) = work.get_mut(i) {
                    w.station[axis] = pt.station[axis] + sign * STEP;
                }
                let perturbed = estimator(&work)?;
                column += tangent(solution, &perturbed) * sign;
            }
            if let Some(w) = work.get_mut(i) {
                w.station[axis] = pt.station[axis];
            }
            jacobian.set_column(axis, &(column / (2.0 * STEP)));
        }
        covariance += jacobian * pt.cov * jacobian.transpose();
    }
    Ok(covariance)
}
