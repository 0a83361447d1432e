//! The example's registration: twelve points of an arm's reach seen from a station 9.4 m away,
//! with the POS150's noise drawn from a fixed-seed generator and one 20 mm blunder.

use libm::{cos, log, sin, sqrt};
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::{
    InstrumentModel, Method, NoiseModel, PointPair, PolarObservation, SolveError, SolverConfig,
    solve_with_capacity,
};

/// Points in the registration.
pub const POINTS: usize = 12;
/// The point given a blunder.
pub const BLUNDER: usize = 7;
/// The blunder, metres of slope distance.
const BLUNDER_M: f64 = 0.020;

/// The true base pose: a quarter turn and a bit about the vertical, 9.4 m out.
fn truth() -> (Rotation3<f64>, Vector3<f64>) {
    (
        Rotation3::from_axis_angle(&Vector3::z_axis(), 2.53),
        Vector3::new(-5.6, 7.5, -1.5),
    )
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants) with Box–Muller normals.
pub struct Normal(pub u64);

impl Normal {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    pub fn sample(&mut self, sigma: f64) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        sigma * sqrt(-2.0 * log(u)) * cos(core::f64::consts::TAU * v)
    }
}

/// The noise model of the solve: a Leica Nova-class POS150 (5″, 2 mm + 2 ppm), 0.5 mm arm.
pub fn solver_config() -> SolverConfig {
    SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, 0.5e-3))
}

/// The twelve measured pairs: a point of the arm's reach in the base frame, and its polar
/// observation with noise (and the blunder on [`BLUNDER`]).
pub fn measured_points() -> heapless::Vec<PointPair, POINTS> {
    let (rotation, translation) = truth();
    let mut noise = Normal(0x7510_c0de);
    let angle_sigma = 5.0 * tsloc_solver::ARCSEC;
    let mut pairs = heapless::Vec::new();
    for k in 0..POINTS {
        let azimuth = k as f64 * core::f64::consts::TAU / POINTS as f64;
        let reach = 0.45 + 0.25 * ((k % 3) as f64);
        let robot = Vector3::new(
            reach * cos(azimuth),
            reach * sin(azimuth),
            0.4 + 0.3 * ((k % 4) as f64),
        );
        let Some(exact) = PolarObservation::from_cartesian(&(rotation * robot + translation))
        else {
            continue;
        };
        let blunder = if k == BLUNDER { BLUNDER_M } else { 0.0 };
        let observed = PolarObservation::new(
            exact.hz + noise.sample(angle_sigma),
            exact.v + noise.sample(angle_sigma),
            exact.sd + noise.sample(2.0e-3) + blunder,
        );
        let _ = pairs.push(PointPair::polar(robot, observed));
    }
    pairs
}

/// What the solve gave, against the truth.
pub struct Report {
    /// Indices of the points rejected, as a bit set.
    pub rejected: u32,
    /// Distance of the estimated base origin from the true one, millimetres.
    pub error_mm: f64,
    /// The a-posteriori σ₀ of the final fit.
    pub sigma0: f64,
}

impl Report {
    /// The blunder and only it was rejected, and the base is within 5 mm of the truth.
    pub fn ok(&self) -> bool {
        self.rejected == 1 << BLUNDER && self.error_mm < 5.0
    }
}

/// The ML registration of `pairs`, compared with the truth.
#[inline(never)]
pub fn register(pairs: &[PointPair], config: &SolverConfig) -> Result<Report, SolveError> {
    let registration = solve_with_capacity::<POINTS>(pairs, Method::Ml, config)?;
    let (_, translation) = truth();
    let rejected = registration.rejected().fold(0u32, |set, i| set | 1 << i);
    Ok(Report {
        rejected,
        error_mm: (registration.pose.pose.translation() - translation).norm() * 1e3,
        sigma0: registration.fit.sigma0(),
    })
}
