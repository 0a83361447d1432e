//! The paper's Eq. 7 as printed: minimise `Σ ‖mᵢ − (R pᵢ + t)‖` over rigid motions (Eq. 8's
//! constraints hold by construction).
//!
//! Globalised Newton on SE(3): from the unweighted Kabsch solution (the global optimum of the
//! squared objective), a few iteratively reweighted Kabsch steps — each minimises the quadratic
//! majoriser `Σ ‖rᵢ‖² / ‖rᵢ⁰‖` exactly, so the objective never increases — then Newton steps
//! with the exact Hessian of the norms and backtracking, which converge quadratically where
//! reweighting alone crawls. The norm is smoothed, `√(‖rᵢ‖² + ε²)` with ε = 10 µm, so that it is
//! differentiable where the optimum passes through a point: Eq. 7 to within N·ε.

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

use crate::error::SolveError;
use crate::kabsch::kabsch_with_weights;
use crate::observation::{Prepared, all_active};
use crate::pose::point_jacobian;
use crate::so3::exp;

const SMOOTHING: f64 = 1e-5;
const REWEIGHTING_STEPS: u32 = 10;
const MAX_NEWTON: u32 = 100;
const HALVINGS: u32 = 30;
/// Rotation (rad) and translation (m) steps below which the iteration has converged.
const STEP_ROTATION: f64 = 1e-12;
const STEP_TRANSLATION: f64 = 1e-11;

type PoseRt = (Rotation3<f64>, Vector3<f64>);

fn smoothed_norm(r: &Vector3<f64>) -> f64 {
    libm::sqrt(r.norm_squared() + SMOOTHING * SMOOTHING)
}

fn residual(pt: &Prepared, pose: &PoseRt) -> Vector3<f64> {
    pt.station - (pose.0 * pt.robot + pose.1)
}

fn objective(set: &[Prepared], pose: &PoseRt) -> f64 {
    set.iter()
        .map(|pt| smoothed_norm(&residual(pt, pose)))
        .sum()
}

fn reweighted(set: &[Prepared], pose: &PoseRt) -> Result<PoseRt, SolveError> {
    let active = all_active(set.len());
    kabsch_with_weights(set, active, |_, pt| {
        1.0 / smoothed_norm(&residual(pt, pose))
    })
}

/// The Newton step ξ = (δθ, δt) of the smoothed objective, or `None` if its Hessian is singular.
fn newton_direction(set: &[Prepared], pose: &PoseRt) -> Option<Vector6<f64>> {
    let mut hessian = Matrix6::zeros();
    let mut descent = Vector6::zeros();
    for pt in set {
        let r = residual(pt, pose);
        let s = smoothed_norm(&r);
        let h = point_jacobian(&(pose.0 * pt.robot));
        let curvature = (Matrix3::identity() - r * r.transpose() / (s * s)) / s;
        hessian += h.transpose() * curvature * h;
        descent += h.transpose() * (r / s);
    }
    let step = hessian.cholesky()?.solve(&descent);
    step.iter().all(|x| x.is_finite()).then_some(step)
}

fn apply(pose: &PoseRt, xi: &Vector6<f64>) -> PoseRt {
    let d_theta = Vector3::new(xi[0], xi[1], xi[2]);
    (
        exp(&d_theta) * pose.0,
        pose.1 + Vector3::new(xi[3], xi[4], xi[5]),
    )
}

fn small(xi: &Vector6<f64>) -> bool {
    Vector3::new(xi[0], xi[1], xi[2]).norm() < STEP_ROTATION
        && Vector3::new(xi[3], xi[4], xi[5]).norm() < STEP_TRANSLATION
}

/// Minimises Σ‖rᵢ‖ from `start`; returns the pose and the iterations used.
pub(crate) fn sum_of_norms_from(
    set: &[Prepared],
    start: PoseRt,
) -> Result<(Rotation3<f64>, Vector3<f64>, u32), SolveError> {
    let mut pose = start;
    for _ in 0..REWEIGHTING_STEPS {
        pose = reweighted(set, &pose)?;
    }
    let mut value = objective(set, &pose);
    for iteration in 1..=MAX_NEWTON {
        let Some(mut xi) = newton_direction(set, &pose) else {
            return Err(SolveError::SingularSystem);
        };
        let mut improved = false;
        for _ in 0..HALVINGS {
            let candidate = apply(&pose, &xi);
            let candidate_value = objective(set, &candidate);
            if candidate_value <= value {
                pose = candidate;
                value = candidate_value;
                improved = true;
                break;
            }
            xi *= 0.5;
        }
        if small(&xi) || !improved {
            // No descent left at rounding level: the minimum is reached.
            return Ok((pose.0, pose.1, REWEIGHTING_STEPS + iteration));
        }
    }
    Err(SolveError::NotConverged {
        iterations: REWEIGHTING_STEPS + MAX_NEWTON,
    })
}

/// Minimises Σ‖rᵢ‖ from the unweighted Kabsch solution.
pub(crate) fn sum_of_norms(
    set: &[Prepared],
) -> Result<(Rotation3<f64>, Vector3<f64>, u32), SolveError> {
    let active = all_active(set.len());
    let start = kabsch_with_weights(set, active, |_, _| 1.0)?;
    sum_of_norms_from(set, start)
}
