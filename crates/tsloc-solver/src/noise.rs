//! The stochastic model: a polar instrument model plus an isotropic prism/arm term.
//!
//! `Σᵢ = σ_sd² u uᵀ + (sd·sinV·σ_Hz)² e_H e_Hᵀ + (sd·σ_V)² e_V e_Vᵀ + σ_point² I`,
//! with `σ_sd = a + b·10⁻⁶·sd` (the data sheet's "a mm + b ppm").

use nalgebra::Matrix3;

use crate::error::{Parameter, SolveError};
use crate::polar::PolarObservation;

/// One arc second in radians.
pub const ARCSEC: f64 = core::f64::consts::PI / (180.0 * 3600.0);

/// A total station's precision (1σ) for angles and distances.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct InstrumentModel {
    /// Standard deviation of Hz and V, radians.
    pub angle_sigma: f64,
    /// Constant part of the distance standard deviation, metres.
    pub distance_sigma_constant: f64,
    /// Distance-proportional part of the distance standard deviation, parts per million.
    pub distance_sigma_ppm: f64,
}

impl InstrumentModel {
    /// Hilti POS 150, the paper's instrument: 5", 2 mm + 2 ppm.
    pub const POS150: Self = Self::from_datasheet(5.0, 2.0, 2.0);
    /// Leica TS16 1": 1", 1 mm + 1.5 ppm.
    pub const TS16: Self = Self::from_datasheet(1.0, 1.0, 1.5);

    /// A model from data-sheet units: arc seconds, millimetres and ppm.
    pub const fn from_datasheet(angle_arcsec: f64, distance_mm: f64, distance_ppm: f64) -> Self {
        Self {
            angle_sigma: angle_arcsec * ARCSEC,
            distance_sigma_constant: distance_mm * 1e-3,
            distance_sigma_ppm: distance_ppm,
        }
    }

    /// Standard deviation of a slope distance `sd` (metres).
    pub fn distance_sigma(&self, sd: f64) -> f64 {
        self.distance_sigma_constant + self.distance_sigma_ppm * 1e-6 * sd
    }

    /// The 3×3 covariance of the station-frame point seen by `obs`.
    pub fn covariance(&self, obs: &PolarObservation) -> Matrix3<f64> {
        let (u, e_h, e_v) = obs.unit_vectors();
        let s_sd = self.distance_sigma(obs.sd);
        let s_h = obs.sd * libm::sin(obs.v) * self.angle_sigma;
        let s_v = obs.sd * self.angle_sigma;
        u * u.transpose() * (s_sd * s_sd)
            + e_h * e_h.transpose() * (s_h * s_h)
            + e_v * e_v.transpose() * (s_v * s_v)
    }

    /// Checks that every parameter is finite and not negative, and the angle σ positive.
    pub fn validate(&self) -> Result<(), SolveError> {
        check(self.angle_sigma, Parameter::AngleSigma, false)?;
        check(
            self.distance_sigma_constant,
            Parameter::DistanceSigmaConstant,
            false,
        )?;
        check(self.distance_sigma_ppm, Parameter::DistanceSigmaPpm, true)
    }
}

fn check(value: f64, parameter: Parameter, zero_ok: bool) -> Result<(), SolveError> {
    let ok = value.is_finite() && if zero_ok { value >= 0.0 } else { value > 0.0 };
    if ok {
        Ok(())
    } else {
        Err(SolveError::InvalidParameter { parameter })
    }
}

/// The full per-point model: the instrument plus an isotropic prism/arm error.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct NoiseModel {
    /// The total station.
    pub instrument: InstrumentModel,
    /// Isotropic 1σ of the prism centring and arm positioning, metres (per axis).
    pub point_sigma: f64,
}

impl NoiseModel {
    /// A model from an instrument and a prism/arm σ in metres.
    pub const fn new(instrument: InstrumentModel, point_sigma: f64) -> Self {
        Self {
            instrument,
            point_sigma,
        }
    }

    /// The effective covariance of a point observed as `obs`.
    pub fn covariance(&self, obs: &PolarObservation) -> Matrix3<f64> {
        self.instrument.covariance(obs)
            + Matrix3::identity() * (self.point_sigma * self.point_sigma)
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), SolveError> {
        self.instrument.validate()?;
        check(self.point_sigma, Parameter::PointSigma, true)
    }
}
