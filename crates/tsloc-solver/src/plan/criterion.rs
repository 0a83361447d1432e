//! The target-optimal design criterion: the mean horizontal variance the pose's uncertainty
//! puts on the task's targets, `J = mean_q tr(P_h H_q F⁻¹ H_qᵀ P_hᵀ) = tr(F⁻¹ M)`.
//!
//! Everything is evaluated in a station frame aligned with the robot's axes (levelled, so the
//! yaw between them changes no variance and no horizontal error): a point `p` is seen at
//! `p − s` from the station at `s`.

use nalgebra::{Matrix6, Vector3};

use crate::noise::NoiseModel;
use crate::polar::PolarObservation;
use crate::pose::point_jacobian;

/// Precomputed target weighting `M = mean_q H_qᵀ P_hᵀ P_h H_q` and the station position.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TargetCriterion {
    station: Vector3<f64>,
    noise: NoiseModel,
    weighting: Matrix6<f64>,
}

/// Information added by a ridge when fewer than three points are chosen (1 rad, 1 m prior).
const RIDGE: f64 = 1.0;

impl TargetCriterion {
    pub(crate) fn new(station: Vector3<f64>, noise: NoiseModel, targets: &[Vector3<f64>]) -> Self {
        let mut weighting = Matrix6::zeros();
        for q in targets {
            let h = point_jacobian(q);
            let horizontal = h.fixed_rows::<2>(0).into_owned();
            weighting += horizontal.transpose() * horizontal;
        }
        weighting /= targets.len().max(1) as f64;
        Self {
            station,
            noise,
            weighting,
        }
    }

    /// The Fisher information one prism position adds, or `None` at the station itself.
    pub(crate) fn information(&self, p: &Vector3<f64>) -> Option<Matrix6<f64>> {
        let obs = PolarObservation::from_cartesian(&(p - self.station))?;
        let weight = self.noise.covariance(&obs).cholesky()?.inverse();
        let h = point_jacobian(p);
        Some(h.transpose() * weight * h)
    }

    /// The pose covariance `F⁻¹`, or `None` when `F` is singular.
    pub(crate) fn covariance(information: &Matrix6<f64>) -> Option<Matrix6<f64>> {
        Some(information.cholesky()?.inverse())
    }

    /// `J` for a total information `F` (m²); `ridge` regularises sets of fewer than 3 points.
    pub(crate) fn value(&self, information: &Matrix6<f64>, ridge: bool) -> f64 {
        let f = if ridge {
            information + Matrix6::identity() * RIDGE
        } else {
            *information
        };
        match Self::covariance(&f) {
            Some(c) => self.of_covariance(&c),
            None => f64::INFINITY,
        }
    }

    /// `J` for a pose covariance `C` (m²): `tr(C M)`.
    pub(crate) fn of_covariance(&self, covariance: &Matrix6<f64>) -> f64 {
        (covariance * self.weighting).trace()
    }

    /// Horizontal 1σ at robot-frame target `q` for pose covariance `c`, metres.
    pub(crate) fn horizontal_sigma(c: &Matrix6<f64>, q: &Vector3<f64>) -> f64 {
        let h = point_jacobian(q);
        crate::pose::horizontal_sigma(&(h * c * h.transpose()))
    }
}
