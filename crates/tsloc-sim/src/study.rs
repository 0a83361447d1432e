//! Seeded Monte Carlo studies of the estimators: accuracy against the Cramér–Rao bound,
//! covariance honesty (NEES), and blunder identification.

use tsloc_solver::nalgebra::{Vector3, Vector6};
use tsloc_solver::so3::log;
use tsloc_solver::{
    Base, Method, NoiseModel, PointPair, Pose, SolveError, SolverConfig, Station, cramer_rao_bound,
    solve,
};

use crate::geometry::robot_pose;
use crate::measure::observe;
use crate::rng::SimRng;

/// One static registration set-up: a point design seen from the station, and task targets.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Human-readable label.
    pub label: String,
    /// Robot-frame points the prism is measured at.
    pub design: Vec<Vector3<f64>>,
    /// Horizontal distance station → robot base, metres.
    pub distance: f64,
    /// Angle of the robot x axis to the line of sight, radians.
    pub psi: f64,
    /// The measurement noise (also the solver's model: the model is right).
    pub noise: NoiseModel,
    /// Robot-frame targets the error is evaluated at.
    pub targets: Vec<Vector3<f64>>,
}

impl Scenario {
    /// The true base pose; the bearing is fixed (it does not matter for a levelled station).
    pub fn truth(&self) -> Pose<Base, Station> {
        robot_pose(self.distance, 0.3, self.psi)
    }

    /// Simulates one set of measurements; `blunder` adds a gross error to point `index`.
    pub fn measure(
        &self,
        rng: &mut SimRng,
        blunder: Option<(usize, Vector3<f64>)>,
    ) -> Vec<PointPair> {
        let truth = self.truth();
        self.design
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let mut y = truth.transform_point(p);
                if let Some((_, offset)) = blunder.filter(|(index, _)| *index == i) {
                    y += offset;
                }
                observe(&y, &self.noise, rng).map(|obs| PointPair::polar(*p, obs))
            })
            .collect()
    }
}

/// Accuracy of one method over the trials of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct AccuracyResult {
    /// The method.
    pub method: Method,
    /// Trials that produced a pose.
    pub solved: usize,
    /// Trials refused with an error.
    pub failed: usize,
    /// RMS horizontal error over all targets and trials, metres.
    pub target_rms_h: f64,
    /// √CRLB of the same quantity (mean over targets of the bound's horizontal variance), metres.
    pub target_crlb_h: f64,
    /// `target_rms_h / target_crlb_h` (1.00 is statistically optimal).
    pub efficiency: f64,
    /// Mean NEES `eᵀ Ĉ⁻¹ e` of the 6-D pose error with the method's own covariance (6 is honest).
    pub nees_mean: f64,
    /// RMS yaw error, radians.
    pub yaw_rms: f64,
    /// √CRLB of yaw, radians.
    pub yaw_crlb: f64,
    /// RMS horizontal error of the base origin, metres.
    pub base_rms_h: f64,
}

fn pose_error(estimate: &Pose<Base, Station>, truth: &Pose<Base, Station>) -> Vector6<f64> {
    let d_theta = log(&(estimate.rotation() * truth.rotation().inverse()));
    let d_t = estimate.translation() - truth.translation();
    Vector6::new(d_theta.x, d_theta.y, d_theta.z, d_t.x, d_t.y, d_t.z)
}

fn horizontal_sq(v: &Vector3<f64>) -> f64 {
    v.x * v.x + v.y * v.y
}

/// Runs `trials` seeded trials of `scenario` for each method (the same measurements for all).
pub fn accuracy(
    scenario: &Scenario,
    methods: &[Method],
    config: &SolverConfig,
    trials: usize,
    seed: u64,
) -> Result<Vec<AccuracyResult>, SolveError> {
    let truth = scenario.truth();
    let crlb = cramer_rao_bound(&truth, &scenario.design, &scenario.noise)?;
    let target_crlb_sq = scenario
        .targets
        .iter()
        .map(|q| {
            let (_, c) = crlb.transform_point(q);
            c[(0, 0)] + c[(1, 1)]
        })
        .sum::<f64>()
        / scenario.targets.len().max(1) as f64;
    #[derive(Default, Clone, Copy)]
    struct Sums {
        solved: usize,
        failed: usize,
        target_sq: f64,
        nees: f64,
        nees_count: usize,
        yaw_sq: f64,
        base_sq: f64,
    }
    let mut sums = vec![Sums::default(); methods.len()];
    let mut rng = SimRng::new(seed);
    for _ in 0..trials {
        let pairs = scenario.measure(&mut rng, None);
        for (method, s) in methods.iter().zip(sums.iter_mut()) {
            let Ok(result) = solve(&pairs, *method, config) else {
                s.failed += 1;
                continue;
            };
            s.solved += 1;
            let e = pose_error(&result.pose.pose, &truth);
            if let Some(info) = result.pose.covariance.try_inverse() {
                s.nees += (e.transpose() * info * e)[0];
                s.nees_count += 1;
            }
            s.yaw_sq += e[2] * e[2];
            s.base_sq += e[3] * e[3] + e[4] * e[4];
            for q in &scenario.targets {
                let (y, _) = result.target(q);
                s.target_sq += horizontal_sq(&(y - truth.transform_point(q)));
            }
        }
    }
    let n_targets = scenario.targets.len().max(1) as f64;
    Ok(methods
        .iter()
        .zip(sums)
        .map(|(method, s)| {
            let n = s.solved.max(1) as f64;
            let target_rms_h = (s.target_sq / (n * n_targets)).sqrt();
            let target_crlb_h = target_crlb_sq.sqrt();
            AccuracyResult {
                method: *method,
                solved: s.solved,
                failed: s.failed,
                target_rms_h,
                target_crlb_h,
                efficiency: target_rms_h / target_crlb_h,
                nees_mean: s.nees / s.nees_count.max(1) as f64,
                yaw_rms: (s.yaw_sq / n).sqrt(),
                yaw_crlb: crlb.covariance[(2, 2)].sqrt(),
                base_rms_h: (s.base_sq / n).sqrt(),
            }
        })
        .collect())
}

/// Outcome of a blunder study.
#[derive(Debug, Clone, PartialEq)]
pub struct BlunderResult {
    /// Trials run.
    pub trials: usize,
    /// Trials where exactly the blundered point was rejected.
    pub identified: usize,
    /// Trials where the blunder stayed in but the global test flagged the fit.
    pub flagged_only: usize,
    /// Trials that rejected a wrong point (alone or with the right one).
    pub wrong_rejections: usize,
    /// RMS horizontal target error after rejection, metres.
    pub target_rms_h: f64,
    /// The same error for each comparison method run on the same measurements, metres.
    pub baselines: Vec<(Method, f64)>,
}

/// Each trial puts a gross error of `magnitude` metres in a random direction on a random point;
/// ML with data snooping is scored, and `baselines` are run on the same measurements.
pub fn blunder(
    scenario: &Scenario,
    config: &SolverConfig,
    magnitude: f64,
    baselines: &[Method],
    trials: usize,
    seed: u64,
) -> BlunderResult {
    let truth = scenario.truth();
    let mut rng = SimRng::new(seed);
    let (mut identified, mut flagged_only, mut wrong, mut target_sq, mut solved) =
        (0, 0, 0, 0.0, 0usize);
    let mut baseline_sums = vec![(0.0, 0usize); baselines.len()];
    let target_error_sq = |result: &tsloc_solver::Registration| -> f64 {
        let error =
            |q: &Vector3<f64>| horizontal_sq(&(result.target(q).0 - truth.transform_point(q)));
        scenario.targets.iter().map(error).sum()
    };
    for _ in 0..trials {
        let index = rng.below(scenario.design.len());
        let [x, y, z] = rng.unit_vector();
        let pairs = scenario.measure(&mut rng, Some((index, Vector3::new(x, y, z) * magnitude)));
        for (method, (sum, n)) in baselines.iter().zip(baseline_sums.iter_mut()) {
            if let Ok(result) = solve(&pairs, *method, config) {
                *sum += target_error_sq(&result);
                *n += 1;
            }
        }
        let Ok(result) = solve(&pairs, Method::Ml, config) else {
            continue;
        };
        solved += 1;
        let rejected: Vec<usize> = result.rejected().collect();
        if rejected == [index] {
            identified += 1;
        } else if rejected.iter().any(|r| *r != index) {
            wrong += 1;
        } else if !result.fit.passed {
            flagged_only += 1;
        }
        target_sq += target_error_sq(&result);
    }
    let n_targets = scenario.targets.len().max(1);
    BlunderResult {
        trials,
        identified,
        flagged_only,
        wrong_rejections: wrong,
        target_rms_h: (target_sq / (solved.max(1) * n_targets) as f64).sqrt(),
        baselines: baselines
            .iter()
            .zip(baseline_sums)
            .map(|(m, (sum, n))| (*m, (sum / (n.max(1) * n_targets) as f64).sqrt()))
            .collect(),
    }
}
