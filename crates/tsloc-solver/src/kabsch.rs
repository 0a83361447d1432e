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
    let mut total = 0.0;
    let (mut p_bar, mut m_bar) = (Vector3::zeros(), Vector3::zeros());
    for (i, (pt, _)) in set.iter().zip(active).enumerate().filter(|(_, (_, a))| **a) {
        let w = weight(i, pt);
        total += w;
        p_bar += pt.robot * w;
        m_bar += pt.station * w;
    }
    if !(total > 0.0) || !total.is_finite() {
        return Err(SolveError::SingularSystem);
    }
    p_bar /= total;
    m_bar /= total;
    let mut h = Matrix3::zeros();
    for (i, (pt, _)) in set.iter().zip(active).enumerate().filter(|(_, (_, a))| **a) {
        let w = weight(i, pt);
        h += (pt.station - m_bar) * (pt.robot - p_bar).transpose() * w;
    }
    let rotation = nearest_rotation(&h).ok_or(SolveError::SingularSystem)?;
    Ok((rotation, m_bar - rotation * p_bar))
}
