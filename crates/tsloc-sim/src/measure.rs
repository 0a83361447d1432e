//! Simulated measurement of prism points by a total station: isotropic prism/arm error on the
//! true point, then independent Gaussian errors on Hz, V and slope distance.

use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{NoiseModel, PolarObservation};

use crate::rng::SimRng;

/// Measures the station-frame point `truth` under `noise`; `None` if it is at the origin.
pub fn observe(
    truth: &Vector3<f64>,
    noise: &NoiseModel,
    rng: &mut SimRng,
) -> Option<PolarObservation> {
    let offset = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise.point_sigma;
    let exact = PolarObservation::from_cartesian(&(truth + offset))?;
    let instrument = &noise.instrument;
    Some(PolarObservation::new(
        exact.hz + rng.normal() * instrument.angle_sigma,
        exact.v + rng.normal() * instrument.angle_sigma,
        exact.sd + rng.normal() * instrument.distance_sigma(exact.sd),
    ))
}
