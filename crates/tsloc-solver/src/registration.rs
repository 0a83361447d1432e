//! The solver's entry point: validate, check the geometry, estimate, test, report.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{Parameter, SolveError};
use crate::frames::{Base, Station};
use crate::kabsch::weighted_kabsch;
use crate::linearized::linearized_covariance;
use crate::ml::{MlFit, refine, residual_covariance};
use crate::noise::NoiseModel;
use crate::observation::{
    PointPair, Prepared, PreparedSet, all_active, prepare_into, rotation_information_ratio,
};
use crate::paper;
use crate::pose::{Pose, PoseWithCovariance};
use crate::stats::chi2_sf;
use crate::sum_of_norms::{sum_of_norms, sum_of_norms_from};
use crate::{MAX_CAPACITY, MAX_POINTS};

/// The estimators tsloc offers; the paper's methods are kept as baselines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Method {
    /// Maximum likelihood: weighted Kabsch, then Gauss–Newton on SE(3) with each point's full
    /// covariance, χ² global and Baarda local tests with automatic blunder rejection.
    #[default]
    Ml,
    /// Weighted closed-form Kabsch/Umeyama (scalar weights 1/tr Σᵢ), reflection-safe.
    Kabsch,
    /// The paper's three-point construction, Eq. 1–6 literally (axes not re-orthogonalised).
    ThreePoint,
    /// The paper's three-point construction with Gram–Schmidt re-orthogonalisation.
    ThreePointGramSchmidt,
    /// The paper's arbitrary-point method as its authors' code solves it: Σ‖rᵢ‖² under Eq. 8's
    /// constraints, from four initial guesses.
    PaperLeastSquares,
    /// The paper's Eq. 7 as printed: Σ‖rᵢ‖ over rigid motions (Eq. 8's constraints), by
    /// iteratively reweighted Kabsch from the least-squares solution.
    SumOfNorms,
}

impl Method {
    /// Every method, in a stable order.
    pub const ALL: [Method; 6] = [
        Method::Ml,
        Method::Kabsch,
        Method::ThreePoint,
        Method::ThreePointGramSchmidt,
        Method::PaperLeastSquares,
        Method::SumOfNorms,
    ];

    /// The method's stable kebab-case name (as used in JSON).
    pub const fn name(self) -> &'static str {
        match self {
            Method::Ml => "ml",
            Method::Kabsch => "kabsch",
            Method::ThreePoint => "three-point",
            Method::ThreePointGramSchmidt => "three-point-gs",
            Method::PaperLeastSquares => "paper-lsq",
            Method::SumOfNorms => "sum-of-norms",
        }
    }

    /// The method with this name, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Solver settings: the noise model, the test levels and the safety thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverConfig {
    /// The stochastic model of every point.
    pub noise: NoiseModel,
    /// Significance level of the global χ² test (default 0.01).
    pub alpha_global: f64,
    /// Significance level of each local (Baarda) test (default 0.001).
    pub alpha_local: f64,
    /// Remove points that fail the local test while the global test fails (ML only).
    pub reject_blunders: bool,
    /// Refuse the solve when λmin/λmax of the rotation information is below this (default 1e-4).
    pub min_rotation_information_ratio: f64,
    /// Two points closer than this (metres) in either frame are duplicates (default 1 mm).
    pub duplicate_tolerance: f64,
    /// Gauss–Newton iteration limit.
    pub max_iterations: u32,
}

impl SolverConfig {
    /// Defaults around a noise model.
    pub const fn new(noise: NoiseModel) -> Self {
        Self {
            noise,
            alpha_global: 0.01,
            alpha_local: 0.001,
            reject_blunders: true,
            min_rotation_information_ratio: 1e-4,
            duplicate_tolerance: 1e-3,
            max_iterations: 50,
        }
    }

    fn validate(&self) -> Result<(), SolveError> {
        let bad = |parameter| Err(SolveError::InvalidParameter { parameter });
        let alpha_ok = |a: f64| a > 0.0 && a < 1.0;
        if !alpha_ok(self.alpha_global) || !alpha_ok(self.alpha_local) {
            return bad(Parameter::Alpha);
        }
        if !(self.min_rotation_information_ratio >= 0.0
            && self.min_rotation_information_ratio < 1.0)
        {
            return bad(Parameter::GeometryThreshold);
        }
        if !(self.duplicate_tolerance >= 0.0 && self.duplicate_tolerance.is_finite()) {
            return bad(Parameter::DuplicateTolerance);
        }
        self.noise.validate()
    }
}

/// A local (Baarda) test of one point: `T = rᵀ Q_rr⁻¹ r ~ χ²(dof)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LocalTest {
    /// The test statistic.
    pub statistic: f64,
    /// Its degrees of freedom (the rank of the residual covariance, ≤ 3).
    pub dof: u8,
    /// P(χ²(dof) > statistic).
    pub p_value: f64,
}

/// What the solver says about one input point.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PointReport {
    /// Station-frame residual `m − (R p + t)`, metres.
    pub residual: Vector3<f64>,
    /// The local test (ML only; for a rejected point, its test as a prediction).
    pub local_test: Option<LocalTest>,
    /// The point's redundancy number `tr(Q_rr Σ⁻¹)` (ML only; 0 for a rejected point).
    pub redundancy: Option<f64>,
    /// Whether the point was rejected as a blunder.
    pub rejected: bool,
}

/// The global test of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Fit {
    /// `Ω = Σ rᵢᵀ Σᵢ⁻¹ rᵢ` over the points used.
    pub chi2: f64,
    /// Degrees of freedom `3N − 6` of the points used.
    pub dof: u32,
    /// P(χ²(dof) > Ω).
    pub p_value: f64,
    /// Whether the global test passes at the configured level.
    pub passed: bool,
}

impl Fit {
    /// The global test of `chi2` over `points` points (3N − 6 degrees of freedom) at level
    /// `alpha`.
    fn of(chi2: f64, points: usize, alpha: f64) -> Self {
        let dof = (3 * points).saturating_sub(6) as u32;
        let p_value = chi2_sf(chi2, dof);
        Self {
            chi2,
            dof,
            p_value,
            passed: p_value >= alpha,
        }
    }

    /// The a-posteriori variance factor `s₀² = Ω / dof`.
    pub fn variance_factor(&self) -> f64 {
        self.chi2 / self.dof as f64
    }

    /// `s₀ = √(Ω / dof)`: 1 when the noise model is right.
    pub fn sigma0(&self) -> f64 {
        libm::sqrt(self.variance_factor())
    }
}

/// A registration: the base pose in the station frame with everything known about its quality.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Registration<const N: usize = MAX_POINTS> {
    /// The method that produced it.
    pub method: Method,
    /// `p_station = R p_robot + t` with its 6×6 covariance over (δθ, δt). For the baselines the
    /// covariance is the linearised propagation of the measurement noise through the method.
    pub pose: PoseWithCovariance<Base, Station>,
    /// For [`Method::ThreePoint`]: the literal Eq. 4 axes, which are not orthonormal with noisy
    /// data; `pose` then holds their nearest rotation. Targets map through these axes.
    pub paper_axes: Option<Matrix3<f64>>,
    /// The global test.
    pub fit: Fit,
    /// One report per input point, in input order.
    pub points: heapless::Vec<PointReport, N>,
    /// Iterations of the iterative part (0 for closed forms).
    pub iterations: u32,
}

impl<const N: usize> Registration<N> {
    /// Indices of the points rejected as blunders.
    pub fn rejected(&self) -> impl Iterator<Item = usize> + '_ {
        self.points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.rejected)
            .map(|(i, _)| i)
    }

    /// Maps a robot-frame target into the station frame, with its 3×3 covariance.
    pub fn target(&self, q: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let (y, cov) = self.pose.transform_point(q);
        match self.paper_axes {
            Some(axes) => (axes * q + self.pose.pose.translation(), cov),
            None => (y, cov),
        }
    }

    /// Maps a station-frame point (covariance `y_cov`) into the robot frame: the paper's Eq. 5–6
    /// with covariance from the pose and the point.
    pub fn station_to_robot(
        &self,
        y: &Vector3<f64>,
        y_cov: &Matrix3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let (q, cov) = self.pose.inverse().transform_uncertain_point(y, y_cov);
        match self.paper_axes.and_then(|a| a.try_inverse()) {
            Some(inverse) => (inverse * (y - self.pose.pose.translation()), cov),
            None => (q, cov),
        }
    }
}

fn count(active: &[bool]) -> usize {
    active.iter().filter(|a| **a).count()
}

/// Registers the robot base in the station frame from at least three point pairs (at most
/// [`MAX_POINTS`]).
///
/// Never panics; degenerate or invalid input gives a typed [`SolveError`].
pub fn solve(
    points: &[PointPair],
    method: Method,
    config: &SolverConfig,
) -> Result<Registration, SolveError> {
    solve_with_capacity::<MAX_POINTS>(points, method, config)
}

/// [`solve`] with a capacity of `N` points (at most [`MAX_CAPACITY`]): the working set, the
/// blunder mask and the point reports are sized by it, so firmware that registers twelve
/// points does not carry the stack of thirty-two.
pub fn solve_with_capacity<const N: usize>(
    points: &[PointPair],
    method: Method,
    config: &SolverConfig,
) -> Result<Registration<N>, SolveError> {
    const { assert!(N <= MAX_CAPACITY, "the capacity is at most MAX_CAPACITY") };
    config.validate()?;
    let mut set = PreparedSet::<N>::new();
    prepare_into(points, &config.noise, config.duplicate_tolerance, &mut set)?;
    let mut active_storage = [true; N];
    let active = active_storage
        .get_mut(..set.len())
        .ok_or(SolveError::SingularSystem)?;
    let ratio = rotation_information_ratio(&set, active);
    if !(ratio >= config.min_rotation_information_ratio) {
        return Err(SolveError::Degenerate {
            ratio,
            threshold: config.min_rotation_information_ratio,
        });
    }
    match method {
        Method::Ml => solve_ml(&set, active, config),
        _ => solve_baseline(&set, method, config),
    }
}

/// Local test with the inverse of the residual covariance, or its pseudo-inverse (rank < 3)
/// when the point has little redundancy.
pub(crate) fn local_test(residual: &Vector3<f64>, q_rr: &Matrix3<f64>) -> Option<LocalTest> {
    let sym = (q_rr + q_rr.transpose()) * 0.5;
    if let Some(chol) = sym.cholesky() {
        // Full rank when the pivots are well away from zero; otherwise fall through.
        let l = chol.l_dirty();
        let pivots = Vector3::new(l[(0, 0)], l[(1, 1)], l[(2, 2)]);
        if pivots.min() * pivots.min() > 1e-9 * pivots.max() * pivots.max() {
            let statistic = residual.dot(&chol.solve(residual));
            return Some(LocalTest {
                statistic,
                dof: 3,
                p_value: chi2_sf(statistic, 3),
            });
        }
    }
    let eigen = nalgebra::SymmetricEigen::try_new(sym, f64::EPSILON, 200)?;
    let max = eigen.eigenvalues.max();
    if !(max > 0.0) {
        return None;
    }
    let (mut statistic, mut dof) = (0.0, 0u8);
    for k in 0..3 {
        let lambda = eigen.eigenvalues[k];
        if lambda > max * 1e-9 {
            let projection = eigen.eigenvectors.column(k).dot(residual);
            statistic += projection * projection / lambda;
            dof += 1;
        }
    }
    Some(LocalTest {
        statistic,
        dof,
        p_value: chi2_sf(statistic, u32::from(dof)),
    })
}

fn residuals_fit<const N: usize>(
    set: &[Prepared],
    active: &[bool],
    map: impl Fn(&Vector3<f64>) -> Vector3<f64>,
    alpha: f64,
) -> (Fit, heapless::Vec<PointReport, N>) {
    let mut chi2 = 0.0;
    let mut reports = heapless::Vec::new();
    for (pt, is_active) in set.iter().zip(active) {
        let residual = pt.station - map(&pt.robot);
        if *is_active {
            chi2 += (residual.transpose() * pt.weight * residual)[0];
        }
        // Capacity N, the same bound as `set`: push cannot fail.
        let _ = reports.push(PointReport {
            residual,
            local_test: None,
            redundancy: None,
            rejected: !is_active,
        });
    }
    (Fit::of(chi2, count(active), alpha), reports)
}

/// One point's residual, local test and redundancy under an ML fit.
fn ml_point_report(pt: &Prepared, is_active: bool, fit: &MlFit) -> PointReport {
    let residual = pt.station - (fit.rotation * pt.robot + fit.translation);
    let q_rr = residual_covariance(pt, &fit.rotation, &fit.covariance, is_active);
    PointReport {
        residual,
        local_test: local_test(&residual, &q_rr),
        redundancy: Some(if is_active {
            (q_rr * pt.weight).trace()
        } else {
            0.0
        }),
        rejected: !is_active,
    }
}

/// The registration of an ML fit, its reports written in place (no copies of the point
/// reports on the way: they are the largest part of the stack an embedded solve uses).
#[inline(never)]
fn ml_statistics<const N: usize>(
    set: &[Prepared],
    active: &[bool],
    fit: &MlFit,
    global: Fit,
    iterations: u32,
) -> Registration<N> {
    let mut registration = Registration {
        method: Method::Ml,
        pose: PoseWithCovariance::new(Pose::new(fit.rotation, fit.translation), fit.covariance),
        paper_axes: None,
        fit: global,
        points: heapless::Vec::new(),
        iterations,
    };
    for (pt, is_active) in set.iter().zip(active) {
        // Capacity N, the same bound as `set`: push cannot fail.
        let _ = registration
            .points
            .push(ml_point_report(pt, *is_active, fit));
    }
    registration
}

/// The global test of an ML fit over the active points.
fn ml_global_test(set: &[Prepared], active: &[bool], fit: &MlFit, alpha: f64) -> Fit {
    let chi2: f64 = set
        .iter()
        .zip(active)
        .filter(|(_, a)| **a)
        .map(|(pt, _)| {
            let r = pt.station - (fit.rotation * pt.robot + fit.translation);
            (r.transpose() * pt.weight * r)[0]
        })
        .sum();
    Fit::of(chi2, count(active), alpha)
}

/// The active point whose local test is most significant, with its p-value.
fn ml_worst_point(set: &[Prepared], active: &[bool], fit: &MlFit) -> Option<(usize, f64)> {
    set.iter()
        .zip(active)
        .enumerate()
        .filter(|(_, (_, a))| **a)
        .filter_map(|(i, (pt, _))| {
            ml_point_report(pt, true, fit)
                .local_test
                .map(|t| (i, t.p_value))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// ML with data snooping: while the global test fails, remove the point whose local test is
/// most significant (if it is significant), keeping at least three points and a sound geometry.
/// The registration with its reports is built once, for the final set of points.
fn solve_ml<const N: usize>(
    set: &PreparedSet<N>,
    active: &mut [bool],
    config: &SolverConfig,
) -> Result<Registration<N>, SolveError> {
    let mut iterations = 0;
    loop {
        let (r0, t0) = weighted_kabsch(set, active)?;
        let fit = refine(set, active, r0, t0, config.max_iterations)?;
        iterations += fit.iterations;
        // Every return below is for the points the global test was made over.
        let global = ml_global_test(set, active, &fit, config.alpha_global);
        let done = |active: &[bool]| Ok(ml_statistics(set, active, &fit, global, iterations));
        if global.passed || !config.reject_blunders || count(active) <= 3 {
            return done(active);
        }
        let Some((index, p_value)) = ml_worst_point(set, active, &fit) else {
            return done(active);
        };
        if p_value >= config.alpha_local {
            return done(active);
        }
        let Some(slot) = active.get_mut(index) else {
            return done(active);
        };
        *slot = false;
        if rotation_information_ratio(set, active) < config.min_rotation_information_ratio {
            if let Some(slot) = active.get_mut(index) {
                *slot = true;
            }
            return done(active);
        }
    }
}

/// The baselines: kept out of line so that their working copies do not enlarge the frame of an
/// ML solve (firmware stack).
#[inline(never)]
fn solve_baseline<const N: usize>(
    set: &PreparedSet<N>,
    method: Method,
    config: &SolverConfig,
) -> Result<Registration<N>, SolveError> {
    let active = all_active(set.len());
    let mut paper_axes = None;
    let mut iterations = 0;
    let solution: (Rotation3<f64>, Vector3<f64>) = match method {
        Method::Kabsch => weighted_kabsch(set, active)?,
        Method::ThreePoint => {
            let frame = paper::three_point_literal(set)?;
            paper_axes = Some(frame.axes);
            frame.nearest_pose()?
        }
        Method::ThreePointGramSchmidt => paper::three_point_gram_schmidt(set)?,
        Method::PaperLeastSquares => {
            let (r, t, n) = paper::arbitrary_points(set)?;
            iterations = n;
            (r, t)
        }
        Method::SumOfNorms => {
            let (r, t, n) = sum_of_norms(set)?;
            iterations = n;
            (r, t)
        }
        Method::Ml => return Err(SolveError::SingularSystem),
    };
    let covariance = linearized_covariance(set, &solution, |s| match method {
        Method::Kabsch => weighted_kabsch(s, active),
        Method::ThreePoint => paper::three_point_literal(s)?.nearest_pose(),
        Method::ThreePointGramSchmidt => paper::three_point_gram_schmidt(s),
        Method::SumOfNorms => sum_of_norms_from(s, solution).map(|(r, t, _)| (r, t)),
        _ => paper::arbitrary_points_from(s, &solution.0, &solution.1),
    })?;
    let pose = Pose::new(solution.0, solution.1);
    let map = |p: &Vector3<f64>| match paper_axes {
        Some(axes) => axes * p + solution.1,
        None => pose.transform_point(p),
    };
    let (fit, points) = residuals_fit(set, active, map, config.alpha_global);
    Ok(Registration {
        method,
        pose: PoseWithCovariance::new(pose, covariance),
        paper_axes,
        fit,
        points,
        iterations,
    })
}

/// The residual in millimetres, the local test and whether the point was rejected.
#[cfg(feature = "defmt")]
impl defmt::Format for PointReport {
    fn format(&self, f: defmt::Formatter<'_>) {
        let r = self.residual * 1e3;
        defmt::write!(
            f,
            "PointReport {{ residual_mm: [{}, {}, {}], local_test: {}, rejected: {} }}",
            r.x,
            r.y,
            r.z,
            self.local_test,
            self.rejected
        );
    }
}

/// A registration summary for a firmware log: method, pose, 1σ of the translation in
/// millimetres, the global test, the points rejected and the iterations.
#[cfg(feature = "defmt")]
impl<const N: usize> defmt::Format for Registration<N> {
    fn format(&self, f: defmt::Formatter<'_>) {
        let c = self.pose.covariance;
        let sigma_mm = |i: usize| libm::sqrt(c[(i, i)].max(0.0)) * 1e3;
        let rejected = self.points.iter().filter(|p| p.rejected).count();
        defmt::write!(
            f,
            "Registration {{ method: {}, pose: {}, sigma_t_mm: [{}, {}, {}], fit: {}, points: {}, rejected: {}, iterations: {} }}",
            self.method,
            self.pose.pose,
            sigma_mm(3),
            sigma_mm(4),
            sigma_mm(5),
            self.fit,
            self.points.len(),
            rejected,
            self.iterations
        );
    }
}
