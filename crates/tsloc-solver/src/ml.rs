//! Maximum-likelihood refinement: Gauss–Newton on SE(3) with each point's full covariance.
//!
//! Minimises `Ω = Σ rᵢᵀ Σᵢ⁻¹ rᵢ`, `rᵢ = mᵢ − (R pᵢ + t)`, in coordinates centred on the active
//! points (so that site coordinates of 10⁶ m do not spoil the normal equations).

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

use crate::error::SolveError;
use crate::observation::{Prepared, centroids};
use crate::pose::point_jacobian;
use crate::so3::{exp, skew};

/// Convergence: rotation step below this (radians)…
const STEP_ROTATION: f64 = 1e-12;
/// …and translation step below this (metres).
const STEP_TRANSLATION: f64 = 1e-10;

/// The refined pose with its a-priori covariance (F⁻¹) and the iterations used.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MlFit {
    pub(crate) rotation: Rotation3<f64>,
    pub(crate) translation: Vector3<f64>,
    pub(crate) covariance: Matrix6<f64>,
    pub(crate) iterations: u32,
}

fn normal_equations(
    set: &[Prepared],
    active: &[bool],
    p_bar: &Vector3<f64>,
    m_bar: &Vector3<f64>,
    rotation: &Rotation3<f64>,
    t_centred: &Vector3<f64>,
) -> (Matrix6<f64>, Vector6<f64>) {
    let mut f = Matrix6::zeros();
    let mut g = Vector6::zeros();
    for (pt, _) in set.iter().zip(active).filter(|(_, a)| **a) {
        let q = rotation * (pt.robot - p_bar);
        let r = (pt.station - m_bar) - q - t_centred;
        let h = point_jacobian(&q);
        let ht_w = h.transpose() * pt.weight;
        f += ht_w * h;
        g += ht_w * r;
    }
    (f, g)
}

/// Gauss–Newton from `(rotation, translation)` over the active points.
pub(crate) fn refine(
    set: &[Prepared],
    active: &[bool],
    mut rotation: Rotation3<f64>,
    translation: Vector3<f64>,
    max_iterations: u32,
) -> Result<MlFit, SolveError> {
    let (p_bar, m_bar, _) = centroids(set, active);
    let mut t_c = rotation * p_bar + translation - m_bar;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < max_iterations {
        iterations += 1;
        let (f, g) = normal_equations(set, active, &p_bar, &m_bar, &rotation, &t_c);
        let delta = f.cholesky().ok_or(SolveError::SingularSystem)?.solve(&g);
        if !delta.iter().all(|x| x.is_finite()) {
            return Err(SolveError::SingularSystem);
        }
        let d_theta = Vector3::new(delta[0], delta[1], delta[2]);
        let d_t = Vector3::new(delta[3], delta[4], delta[5]);
        rotation = exp(&d_theta) * rotation;
        t_c += d_t;
        if d_theta.norm() < STEP_ROTATION && d_t.norm() < STEP_TRANSLATION {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(SolveError::NotConverged { iterations });
    }
    rotation.renormalize();
    let (f, _) = normal_equations(set, active, &p_bar, &m_bar, &rotation, &t_c);
    let c_centred = f.cholesky().ok_or(SolveError::SingularSystem)?.inverse();
    // Back to uncentred: t = m̄ + t_c − R p̄, δt = δt_c + [R p̄]× δθ.
    let rp = rotation * p_bar;
    let mut j = Matrix6::identity();
    j.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&rp));
    Ok(MlFit {
        rotation,
        translation: m_bar + t_c - rp,
        covariance: j * c_centred * j.transpose(),
        iterations,
    })
}

/// Covariance of the residual of a point (3×3): `Σᵢ − Hᵢ C Hᵢᵀ` for a point in the fit,
/// `Σᵢ + Hᵢ C Hᵢᵀ` for a point left out of it (prediction).
pub(crate) fn residual_covariance(
    pt: &Prepared,
    rotation: &Rotation3<f64>,
    covariance: &Matrix6<f64>,
    in_fit: bool,
) -> Matrix3<f64> {
    let h = point_jacobian(&(rotation * pt.robot));
    let propagated = h * covariance * h.transpose();
    if in_fit {
        pt.cov - propagated
    } else {
        pt.cov + propagated
    }
}
