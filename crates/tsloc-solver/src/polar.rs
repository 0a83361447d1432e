//! Polar observations of a total station and their conversion to the station frame.
//!
//! Leica E/N/H convention: `x = sd·sinV·sinHz`, `y = sd·sinV·cosHz`, `z = sd·cosV`, with Hz
//! clockwise from +y seen from above and V the zenith angle.

use nalgebra::{Matrix3, Vector3};

/// One measurement of a total station: horizontal direction, zenith angle, slope distance.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PolarObservation {
    /// Horizontal direction Hz, radians, clockwise from the station's +y axis.
    pub hz: f64,
    /// Zenith angle V, radians (0 straight up, π/2 horizontal).
    pub v: f64,
    /// Slope distance, metres.
    pub sd: f64,
}

impl PolarObservation {
    /// An observation from Hz, V (radians) and slope distance (metres).
    pub const fn new(hz: f64, v: f64, sd: f64) -> Self {
        Self { hz, v, sd }
    }

    /// The observed point in the station frame.
    pub fn to_cartesian(&self) -> Vector3<f64> {
        let (sin_v, cos_v) = (libm::sin(self.v), libm::cos(self.v));
        let (sin_hz, cos_hz) = (libm::sin(self.hz), libm::cos(self.hz));
        Vector3::new(
            self.sd * sin_v * sin_hz,
            self.sd * sin_v * cos_hz,
            self.sd * cos_v,
        )
    }

    /// The observation that sees the station-frame point `p`, or `None` at the origin or for
    /// non-finite input. Hz is returned in [0, 2π).
    pub fn from_cartesian(p: &Vector3<f64>) -> Option<Self> {
        let sd = p.norm();
        if !sd.is_finite() || sd <= 0.0 {
            return None;
        }
        let horizontal = libm::hypot(p.x, p.y);
        let v = libm::atan2(horizontal, p.z);
        let mut hz = libm::atan2(p.x, p.y);
        if hz < 0.0 {
            hz += core::f64::consts::TAU;
        }
        Some(Self { hz, v, sd })
    }

    /// The Jacobian ∂(x, y, z)/∂(sd, Hz, V), columns in that order.
    pub fn jacobian(&self) -> Matrix3<f64> {
        let (u, e_h, e_v) = self.unit_vectors();
        let sin_v = libm::sin(self.v);
        Matrix3::from_columns(&[u, e_h * (self.sd * sin_v), e_v * self.sd])
    }

    /// The unit vectors along the line of sight, across it horizontally (direction of
    /// increasing Hz) and across it vertically (direction of increasing V).
    pub fn unit_vectors(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (sin_v, cos_v) = (libm::sin(self.v), libm::cos(self.v));
        let (sin_hz, cos_hz) = (libm::sin(self.hz), libm::cos(self.hz));
        (
            Vector3::new(sin_v * sin_hz, sin_v * cos_hz, cos_v),
            Vector3::new(cos_hz, -sin_hz, 0.0),
            Vector3::new(cos_v * sin_hz, cos_v * cos_hz, -sin_v),
        )
    }
}
