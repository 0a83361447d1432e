//! One least-squares adjustment of a whole session's measurements (feature `network`, which
//! needs `alloc`): every station setup, every robot stop, every tie point and every arm
//! configuration's shared error are unknowns; every polar measurement is an observation.
//!
//! Model, all in the site frame W of the first setup (the datum, fixed):
//!
//! ```text
//! x  = Q_k (p + e_c) + b_k        a robot point p (base frame) at stop k, arm configuration c
//! x  = z_m                        tie point m
//! x  = given                      a control point
//! y  = R_sᵀ (x − t_s)             what setup s measures (its frame), covariance Σ from the noise
//!                                 model at the measured polar observation
//! e_c ~ N(0, σ_c² I)              the configuration's error, shared by every setup that sees it
//! ```
//!
//! A levelled setup (the instrument's dual-axis compensator on) has 4 unknowns, position and
//! azimuth; a free one 6. A stop has 6, a tie point 3, a configuration 3. Gauss–Newton from the
//! caller's approximate values (as every adjustment program takes them) with left
//! perturbations on SO(3); the a-priori covariance is the inverse of the normal matrix; the
//! global χ² test and Baarda's local tests with data snooping follow the registration's.

extern crate alloc;

pub mod ties;

use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Rotation3, SMatrix, Vector3};

use crate::frames::{Base, Site, Station};
use crate::noise::NoiseModel;
use crate::polar::PolarObservation;
use crate::pose::{Pose, PoseWithCovariance};
use crate::registration::{Fit, LocalTest, local_test};
use crate::so3::{exp, skew};
use crate::stats::chi2_sf;

/// What a measurement was aimed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NetworkTarget {
    /// A point known in the base frame of robot stop `stop`, the arm in `configuration` (an
    /// index into the configurations, or `None` for no shared error).
    Robot {
        /// The stop.
        stop: usize,
        /// The arm configuration whose error the point shares.
        configuration: Option<usize>,
        /// The point in the base frame, metres.
        point: Vector3<f64>,
    },
    /// Tie point `0`.
    Tie(usize),
    /// A control point with known site coordinates, metres.
    Control(Vector3<f64>),
}

/// One polar measurement of the session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkObservation {
    /// The setup it was measured from.
    pub setup: usize,
    /// What it was aimed at.
    pub target: NetworkTarget,
    /// Hz, V, slope distance.
    pub polar: PolarObservation,
    /// 1σ of the target's own error per axis (prism centring, arm repeatability, tape), metres.
    pub target_sigma: f64,
}

/// A station setup's approximate pose and whether it was levelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetupApproximation {
    /// Station frame → site frame.
    pub pose: Pose<Station, Site>,
    /// Levelled by the compensator: only position and azimuth are unknown.
    pub levelled: bool,
}

/// Everything the adjustment takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// The setups; the first is the datum and is not adjusted.
    pub setups: Vec<SetupApproximation>,
    /// Approximate base poses of the robot stops.
    pub stops: Vec<Pose<Base, Site>>,
    /// Approximate tie point positions in the site frame.
    pub ties: Vec<Vector3<f64>>,
    /// How many arm configurations share an error.
    pub configurations: usize,
    /// The measurements.
    pub observations: Vec<NetworkObservation>,
}

/// How to adjust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkConfig {
    /// The instrument (its `point_sigma` is not used: each observation gives its own).
    pub noise: NoiseModel,
    /// 1σ per axis of an arm configuration's shared error, metres.
    pub configuration_sigma: f64,
    /// Significance of the global test.
    pub alpha_global: f64,
    /// Significance of each local test.
    pub alpha_local: f64,
    /// Remove the most significant observation while the global test fails.
    pub reject_blunders: bool,
    /// Gauss–Newton iterations at most.
    pub max_iterations: u32,
}

impl NetworkConfig {
    /// Defaults around an instrument: α 0.01 global, 0.001 local, blunders rejected.
    pub const fn new(noise: NoiseModel, configuration_sigma: f64) -> Self {
        Self {
            noise,
            configuration_sigma,
            alpha_global: 0.01,
            alpha_local: 0.001,
            reject_blunders: true,
            max_iterations: 50,
        }
    }
}

/// Why the network could not be adjusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum NetworkError {
    /// An observation names a setup, stop, tie or configuration that does not exist.
    UnknownIndex {
        /// The observation.
        observation: usize,
    },
    /// A measurement or approximation is not finite, or a distance or zenith angle is out of
    /// range.
    BadInput {
        /// The observation (or `usize::MAX` for an approximation or the configuration).
        observation: usize,
    },
    /// The normal matrix is singular: something is not determined (a setup without ties or a
    /// shared stop, a stop with fewer than three points, …).
    Singular,
    /// Gauss–Newton did not converge.
    NotConverged,
}

impl core::fmt::Display for NetworkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NetworkError::UnknownIndex { observation } => {
                write!(
                    f,
                    "observation {observation} names something that is not in the network"
                )
            }
            NetworkError::BadInput { observation } if *observation == usize::MAX => {
                write!(
                    f,
                    "an approximation or the configuration is not finite or out of range"
                )
            }
            NetworkError::BadInput { observation } => write!(
                f,
                "observation {observation}: not finite, or distance or zenith angle out of range"
            ),
            NetworkError::Singular => write!(
                f,
                "the network is not determined (a setup without ties or a shared stop, a stop with fewer than three points)"
            ),
            NetworkError::NotConverged => write!(f, "the adjustment did not converge"),
        }
    }
}

impl core::error::Error for NetworkError {}

/// One observation's residual (station frame of its setup) and local test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkResidual {
    /// Measured minus adjusted, metres.
    pub residual: Vector3<f64>,
    /// Its local test (for a rejected observation, as a prediction).
    pub local_test: Option<LocalTest>,
    /// Removed as a blunder.
    pub rejected: bool,
}

/// The adjusted network.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkAdjustment {
    /// Every setup with its covariance (the first, the datum, has none).
    pub setups: Vec<PoseWithCovariance<Station, Site>>,
    /// Every robot stop's base pose with its covariance.
    pub stops: Vec<PoseWithCovariance<Base, Site>>,
    /// Every tie point with its covariance.
    pub ties: Vec<(Vector3<f64>, Matrix3<f64>)>,
    /// Every arm configuration's estimated error.
    pub configurations: Vec<Vector3<f64>>,
    /// The global test over the observations used (and the configuration priors).
    pub fit: Fit,
    /// One per observation, in input order.
    pub residuals: Vec<NetworkResidual>,
    /// Gauss–Newton iterations, all rounds of data snooping together.
    pub iterations: u32,
}

impl NetworkAdjustment {
    /// A target `q` in the base frame of stop `stop`, in the site frame with its covariance
    /// (the predicted error at the task's targets).
    pub fn target(&self, stop: usize, q: &Vector3<f64>) -> Option<(Vector3<f64>, Matrix3<f64>)> {
        self.stops.get(stop).map(|pose| pose.transform_point(q))
    }
}

/// Where each block of unknowns starts in the parameter vector (`None`: not adjusted).
struct Layout {
    setups: Vec<Option<(usize, bool)>>,
    stops: usize,
    ties: usize,
    configurations: usize,
    size: usize,
}

impl Layout {
    fn new(network: &Network) -> Self {
        let mut at = 0;
        let setups = network
            .setups
            .iter()
            .enumerate()
            .map(|(s, setup)| {
                (s > 0).then(|| {
                    let start = at;
                    at += if setup.levelled { 4 } else { 6 };
                    (start, setup.levelled)
                })
            })
            .collect();
        let stops = at;
        at += 6 * network.stops.len();
        let ties = at;
        at += 3 * network.ties.len();
        let configurations = at;
        at += 3 * network.configurations;
        Self {
            setups,
            stops,
            ties,
            configurations,
            size: at,
        }
    }
}

/// The current estimate.
#[derive(Clone)]
struct State {
    setups: Vec<(Rotation3<f64>, Vector3<f64>)>,
    stops: Vec<(Rotation3<f64>, Vector3<f64>)>,
    ties: Vec<Vector3<f64>>,
    configurations: Vec<Vector3<f64>>,
}

/// One observation, linearised: residual, weight and its nonzero Jacobian blocks.
struct Linearised {
    residual: Vector3<f64>,
    weight: Matrix3<f64>,
    covariance: Matrix3<f64>,
    blocks: [(usize, SMatrix<f64, 3, 6>, usize); 3],
    count: usize,
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn check(network: &Network, config: &NetworkConfig) -> Result<(), NetworkError> {
    let bad = NetworkError::BadInput {
        observation: usize::MAX,
    };
    if config.noise.instrument.validate().is_err()
        || !(config.configuration_sigma > 0.0 && config.configuration_sigma.is_finite())
        || network.setups.is_empty()
    {
        return Err(bad);
    }
    let poses_ok = network.setups.iter().all(|s| {
        finite(s.pose.translation()) && s.pose.rotation().matrix().iter().all(|x| x.is_finite())
    }) && network.stops.iter().all(|p| finite(p.translation()))
        && network.ties.iter().all(finite);
    if !poses_ok {
        return Err(bad);
    }
    for (i, o) in network.observations.iter().enumerate() {
        let unknown = NetworkError::UnknownIndex { observation: i };
        if o.setup >= network.setups.len() {
            return Err(unknown);
        }
        match o.target {
            NetworkTarget::Robot {
                stop,
                configuration,
                point,
            } => {
                if stop >= network.stops.len()
                    || configuration.is_some_and(|c| c >= network.configurations)
                {
                    return Err(unknown);
                }
                if !finite(&point) {
                    return Err(NetworkError::BadInput { observation: i });
                }
            }
            NetworkTarget::Tie(m) if m >= network.ties.len() => return Err(unknown),
            NetworkTarget::Control(x) if !finite(&x) => {
                return Err(NetworkError::BadInput { observation: i });
            }
            _ => {}
        }
        let p = o.polar;
        let polar_ok = p.hz.is_finite()
            && p.sd.is_finite()
            && p.sd > 0.0
            && p.v > 0.0
            && p.v < core::f64::consts::PI
            && o.target_sigma.is_finite()
            && o.target_sigma >= 0.0;
        if !polar_ok {
            return Err(NetworkError::BadInput { observation: i });
        }
    }
    Ok(())
}

fn linearise(
    o: &NetworkObservation,
    state: &State,
    layout: &Layout,
    noise: &NoiseModel,
) -> Option<Linearised> {
    let (r_s, t_s) = *state.setups.get(o.setup)?;
    let (x, stop_part, tie_part, config_part) = match o.target {
        NetworkTarget::Robot {
            stop,
            configuration,
            point,
        } => {
            let (q, b) = *state.stops.get(stop)?;
            let e = configuration
                .and_then(|c| state.configurations.get(c))
                .copied()
                .unwrap_or_else(Vector3::zeros);
            let rotated = q * (point + e);
            (
                rotated + b,
                Some((stop, rotated)),
                None,
                configuration.map(|c| (c, *q.matrix())),
            )
        }
        NetworkTarget::Tie(m) => (*state.ties.get(m)?, None, Some(m), None),
        NetworkTarget::Control(x) => (x, None, None, None),
    };
    let rt = r_s.matrix().transpose();
    let predicted = rt * (x - t_s);
    let covariance = noise.instrument.covariance(&o.polar)
        + Matrix3::identity() * (o.target_sigma * o.target_sigma);
    let weight = covariance.try_inverse()?;
    let mut blocks = [(0usize, SMatrix::<f64, 3, 6>::zeros(), 0usize); 3];
    let mut count = 0;
    if let Some((start, levelled)) = layout.setups.get(o.setup).copied().flatten() {
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        let d_rot = rt * skew(&(x - t_s));
        if levelled {
            // Only the rotation about the vertical (third column of the rotation block).
            h.fixed_view_mut::<3, 1>(0, 0).copy_from(&d_rot.column(2));
            h.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-rt));
            blocks[count] = (start, h, 4);
        } else {
            h.fixed_view_mut::<3, 3>(0, 0).copy_from(&d_rot);
            h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rt));
            blocks[count] = (start, h, 6);
        }
        count += 1;
    }
    if let Some((stop, rotated)) = stop_part {
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-rt * skew(&rotated)));
        h.fixed_view_mut::<3, 3>(0, 3).copy_from(&rt);
        blocks[count] = (layout.stops + 6 * stop, h, 6);
        count += 1;
    }
    if let Some(m) = tie_part {
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        blocks[count] = (layout.ties + 3 * m, h, 3);
        count += 1;
    }
    if let Some((c, q)) = config_part {
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rt * q));
        if let Some(slot) = blocks.get_mut(count) {
            *slot = (layout.configurations + 3 * c, h, 3);
            count += 1;
        }
    }
    Some(Linearised {
        residual: o.polar.to_cartesian() - predicted,
        weight,
        covariance,
        blocks,
        count,
    })
}

impl Linearised {
    /// Its nonzero Jacobian blocks: where each starts and the block (3 × width, the rest of the
    /// 3 × 6 storage unused).
    fn blocks(&self) -> impl Iterator<Item = (usize, nalgebra::SMatrixView<'_, f64, 3, 6>, usize)> {
        self.blocks
            .iter()
            .take(self.count)
            .map(|(start, h, width)| (*start, h.fixed_view::<3, 6>(0, 0), *width))
    }

    /// `J C Jᵀ` for a covariance `c` of all the unknowns, over the nonzero blocks only.
    fn propagate(&self, c: &DMatrix<f64>) -> Matrix3<f64> {
        let mut out = Matrix3::zeros();
        for (a, ha, wa) in self.blocks() {
            for (b, hb, wb) in self.blocks() {
                let c_ab = SMatrix::<f64, 6, 6>::from_fn(|r, k| {
                    if r < wa && k < wb {
                        c[(a + r, b + k)]
                    } else {
                        0.0
                    }
                });
                out += ha * c_ab * hb.transpose();
            }
        }
        out
    }
}

/// Normal equations over the active observations and the configuration priors; χ².
fn normal_equations(
    network: &Network,
    state: &State,
    layout: &Layout,
    config: &NetworkConfig,
    active: &[bool],
) -> Option<(DMatrix<f64>, DVector<f64>, f64)> {
    let n = layout.size;
    let mut normal = DMatrix::zeros(n, n);
    let mut gradient = DVector::zeros(n);
    let mut chi2 = 0.0;
    for (o, _) in network.observations.iter().zip(active).filter(|(_, a)| **a) {
        let l = linearise(o, state, layout, &config.noise)?;
        // Block by block: an observation touches at most three blocks of unknowns.
        for (a, ha, wa) in l.blocks() {
            let ht_w = ha.transpose() * l.weight;
            let g = ht_w * l.residual;
            for r in 0..wa {
                gradient[a + r] += g[r];
            }
            for (b, hb, wb) in l.blocks() {
                let block = ht_w * hb;
                for r in 0..wa {
                    for k in 0..wb {
                        normal[(a + r, b + k)] += block[(r, k)];
                    }
                }
            }
        }
        chi2 += (l.residual.transpose() * l.weight * l.residual)[0];
    }
    let prior = 1.0 / (config.configuration_sigma * config.configuration_sigma);
    for (c, e) in state.configurations.iter().enumerate() {
        for k in 0..3 {
            let i = layout.configurations + 3 * c + k;
            normal[(i, i)] += prior;
            gradient[i] -= prior * e[k];
            chi2 += prior * e[k] * e[k];
        }
    }
    Some((normal, gradient, chi2))
}

fn apply(state: &mut State, layout: &Layout, delta: &DVector<f64>) {
    let v3 = |i: usize| Vector3::new(delta[i], delta[i + 1], delta[i + 2]);
    for (s, slot) in layout.setups.iter().enumerate() {
        let (Some((start, levelled)), Some(setup)) = (slot, state.setups.get_mut(s)) else {
            continue;
        };
        if *levelled {
            setup.0 = exp(&Vector3::new(0.0, 0.0, delta[*start])) * setup.0;
            setup.1 += v3(start + 1);
        } else {
            setup.0 = exp(&v3(*start)) * setup.0;
            setup.1 += v3(start + 3);
        }
    }
    for (k, stop) in state.stops.iter_mut().enumerate() {
        let start = layout.stops + 6 * k;
        stop.0 = exp(&v3(start)) * stop.0;
        stop.1 += v3(start + 3);
    }
    for (m, tie) in state.ties.iter_mut().enumerate() {
        *tie += v3(layout.ties + 3 * m);
    }
    for (c, e) in state.configurations.iter_mut().enumerate() {
        *e += v3(layout.configurations + 3 * c);
    }
}

/// Gauss–Newton to convergence; the normal matrix's inverse at the solution.
fn solve_once(
    network: &Network,
    mut state: State,
    layout: &Layout,
    config: &NetworkConfig,
    active: &[bool],
) -> Result<(State, DMatrix<f64>, f64, u32), NetworkError> {
    for iteration in 1..=config.max_iterations {
        let (normal, gradient, _) = normal_equations(network, &state, layout, config, active)
            .ok_or(NetworkError::Singular)?;
        let delta = normal
            .cholesky()
            .ok_or(NetworkError::Singular)?
            .solve(&gradient);
        if !delta.iter().all(|x| x.is_finite()) {
            return Err(NetworkError::Singular);
        }
        apply(&mut state, layout, &delta);
        if delta.amax() < 1e-11 {
            let (normal, _, chi2) = normal_equations(network, &state, layout, config, active)
                .ok_or(NetworkError::Singular)?;
            let covariance = normal.cholesky().ok_or(NetworkError::Singular)?.inverse();
            return Ok((state, covariance, chi2, iteration));
        }
    }
    Err(NetworkError::NotConverged)
}

fn residual_reports(
    network: &Network,
    state: &State,
    layout: &Layout,
    config: &NetworkConfig,
    covariance: &DMatrix<f64>,
    active: &[bool],
) -> Vec<NetworkResidual> {
    network
        .observations
        .iter()
        .zip(active)
        .map(|(o, is_active)| {
            let Some(l) = linearise(o, state, layout, &config.noise) else {
                return NetworkResidual {
                    residual: Vector3::zeros(),
                    local_test: None,
                    rejected: !is_active,
                };
            };
            let propagated = l.propagate(covariance);
            let q_rr = if *is_active {
                l.covariance - propagated
            } else {
                l.covariance + propagated
            };
            NetworkResidual {
                residual: l.residual,
                local_test: local_test(&l.residual, &q_rr),
                rejected: !is_active,
            }
        })
        .collect()
}

fn block6(covariance: &DMatrix<f64>, start: usize) -> Matrix6<f64> {
    Matrix6::from_fn(|r, c| covariance[(start + r, start + c)])
}

/// Adjusts the network: the setups (the first fixed), stops, ties and configuration errors,
/// with data snooping while the global test fails.
pub fn adjust(
    network: &Network,
    config: &NetworkConfig,
) -> Result<NetworkAdjustment, NetworkError> {
    check(network, config)?;
    let layout = Layout::new(network);
    let initial = State {
        setups: network
            .setups
            .iter()
            .map(|s| (*s.pose.rotation(), *s.pose.translation()))
            .collect(),
        stops: network
            .stops
            .iter()
            .map(|p| (*p.rotation(), *p.translation()))
            .collect(),
        ties: network.ties.clone(),
        configurations: alloc::vec![Vector3::zeros(); network.configurations],
    };
    let mut active = alloc::vec![true; network.observations.len()];
    let mut iterations = 0;
    // The last adjustment that was determined: a removal that leaves the network undetermined
    // ends the snooping with it.
    let mut previous: Option<NetworkAdjustment> = None;
    loop {
        let (state, covariance, chi2, used) =
            match solve_once(network, initial.clone(), &layout, config, &active) {
                Ok(solved) => solved,
                Err(e) => return previous.ok_or(e),
            };
        iterations += used;
        let observed = 3 * active.iter().filter(|a| **a).count() + 3 * network.configurations;
        let dof = observed.saturating_sub(layout.size) as u32;
        let p_value = chi2_sf(chi2, dof);
        let fit = Fit {
            chi2,
            dof,
            p_value,
            passed: p_value >= config.alpha_global,
        };
        let residuals = residual_reports(network, &state, &layout, config, &covariance, &active);
        let worst = residuals
            .iter()
            .enumerate()
            .filter(|(i, _)| active.get(*i).copied().unwrap_or(false))
            .filter_map(|(i, r)| r.local_test.map(|t| (i, t.p_value)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let adjusted = assemble(&layout, state, &covariance, fit, residuals, iterations);
        let snoop = !fit.passed && config.reject_blunders && dof > 3;
        match worst {
            Some((index, p)) if snoop && p < config.alpha_local => {
                if let Some(slot) = active.get_mut(index) {
                    *slot = false;
                }
                previous = Some(adjusted);
            }
            _ => return Ok(adjusted),
        }
    }
}

fn assemble(
    layout: &Layout,
    state: State,
    covariance: &DMatrix<f64>,
    fit: Fit,
    residuals: Vec<NetworkResidual>,
    iterations: u32,
) -> NetworkAdjustment {
    let setups = state
        .setups
        .iter()
        .zip(&layout.setups)
        .map(|((r, t), slot)| {
            let c = match slot {
                Some((start, true)) => {
                    // (δα, δt) → (δθ = (0, 0, δα), δt).
                    let mut c6 = Matrix6::zeros();
                    for a in 0..4 {
                        for b in 0..4 {
                            let map = |i: usize| if i == 0 { 2 } else { i + 2 };
                            c6[(map(a), map(b))] = covariance[(start + a, start + b)];
                        }
                    }
                    c6
                }
                Some((start, false)) => block6(covariance, *start),
                None => Matrix6::zeros(),
            };
            PoseWithCovariance::new(Pose::new(*r, *t), c)
        })
        .collect();
    let stops = state
        .stops
        .iter()
        .enumerate()
        .map(|(k, (r, t))| {
            PoseWithCovariance::new(Pose::new(*r, *t), block6(covariance, layout.stops + 6 * k))
        })
        .collect();
    let ties = state
        .ties
        .iter()
        .enumerate()
        .map(|(m, z)| {
            let start = layout.ties + 3 * m;
            (
                *z,
                Matrix3::from_fn(|r, c| covariance[(start + r, start + c)]),
            )
        })
        .collect();
    NetworkAdjustment {
        setups,
        stops,
        ties,
        configurations: state.configurations,
        fit,
        residuals,
        iterations,
    }
}
