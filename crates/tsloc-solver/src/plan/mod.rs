//! Measurement-point planning: where to put the prism so that the pose is good where it is
//! needed. The paper's point selection (Eq. 9–11) and obstacle search as baselines, and a
//! line-of-sight-aware, target-optimal design under the instrument's polar noise model.
//!
//! No allocation: fixed capacities ([`MAX_PLAN_POINTS`], [`MAX_TARGETS`], [`MAX_OBSTACLES`]);
//! the candidate grid lives on the stack (about 15 KB).

mod criterion;
mod geometry;
mod paper_design;
mod search;
mod site;
mod sweep;
mod target_optimal;

use nalgebra::{Matrix6, Vector3};

use criterion::TargetCriterion;
pub use geometry::{Aabb, Workspace};
pub use paper_design::{PlanPoints, paper_design, paper_objective};
pub use search::{MAX_RADIUS, RADIUS_STEP, SPHERE_POINTS, first_feasible};
pub use site::MAX_LINE_SAMPLES;
pub use site::{
    Criterion, MAX_OBSTACLES, MAX_PLAN_POINTS, MAX_TARGETS, PlanError, PlanField, RejectionCounts,
    Site,
};
pub use sweep::{
    EXCHANGE_PASSES, PATH_STEP, PathBlock, SAMPLE_BUDGET, SweepDesign, SweepPlan, around_the_base,
    distance_from_axis, evaluate_sweep, first_blocked_line, line_block, plan_sweep,
    sweep_line_block, sweep_lines,
};
pub use target_optimal::MIN_SEPARATION;

/// How to choose the points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum PlanMethod {
    /// Minimise the predicted horizontal error at the targets over the feasible positions.
    #[default]
    TargetOptimal,
    /// The paper: the Eq. 9–11 optimum, each infeasible point moved by its sphere search
    /// (first feasible candidate wins).
    Paper,
    /// The Eq. 9–11 optimum, each infeasible point moved to the candidate of its sphere search
    /// that is best under the target-optimal criterion.
    PaperScored,
}

impl PlanMethod {
    /// Stable kebab-case name.
    pub const fn name(self) -> &'static str {
        match self {
            PlanMethod::TargetOptimal => "target-optimal",
            PlanMethod::Paper => "paper",
            PlanMethod::PaperScored => "paper-scored",
        }
    }

    /// The method with this name.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            PlanMethod::TargetOptimal,
            PlanMethod::Paper,
            PlanMethod::PaperScored,
        ]
        .into_iter()
        .find(|m| m.name() == name)
    }
}

/// The predicted error at one target.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PredictedTarget {
    /// The target, robot frame, metres.
    pub target: Vector3<f64>,
    /// Predicted horizontal 1σ, `√(Σxx + Σyy)`, metres.
    pub horizontal_sigma: f64,
}

/// A plan: the points, what they are predicted to give, and what was rejected on the way.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Plan {
    /// The method used.
    pub method: PlanMethod,
    /// Prism positions, robot frame, metres, in measuring order.
    pub points: PlanPoints,
    /// The predicted error at each target.
    pub predicted: heapless::Vec<PredictedTarget, MAX_TARGETS>,
    /// RMS over the targets of the predicted horizontal 1σ, metres.
    pub rms_horizontal_sigma: f64,
    /// The predicted pose covariance (Cramér–Rao bound of the design) in a station frame aligned
    /// with the robot's axes.
    pub covariance: Matrix6<f64>,
    /// Candidates examined and rejected, by criterion.
    pub rejections: RejectionCounts,
}

/// Plans `n` measurement points for `site`.
pub fn plan(site: &Site<'_>, method: PlanMethod, n: usize) -> Result<Plan, PlanError> {
    site.validate()?;
    if !(3..=MAX_PLAN_POINTS).contains(&n) {
        return Err(PlanError::ImpossibleCount { n });
    }
    let crit = TargetCriterion::new(site.station, site.noise, site.targets);
    let mut rejections = RejectionCounts::default();
    let points = match method {
        PlanMethod::TargetOptimal => {
            target_optimal::target_optimal(site, &crit, n, &mut rejections)?
        }
        PlanMethod::Paper | PlanMethod::PaperScored => {
            let desired = paper_design(&site.workspace, n);
            let mut placed = PlanPoints::new();
            for (i, d) in desired.iter().enumerate() {
                let p = if method == PlanMethod::Paper {
                    first_feasible(site, d, &placed, i, &mut rejections)?
                } else {
                    search::best_feasible(site, &crit, d, &placed, i, &mut rejections)?
                };
                placed
                    .push(p)
                    .map_err(|_| PlanError::ImpossibleCount { n })?;
            }
            placed
        }
    };
    evaluate(site, &crit, method, points, rejections)
}

/// Predicts what a given set of points will give at the site's targets.
pub fn evaluate_points(site: &Site<'_>, points: &[Vector3<f64>]) -> Result<Plan, PlanError> {
    site.validate()?;
    let crit = TargetCriterion::new(site.station, site.noise, site.targets);
    let mut owned = PlanPoints::new();
    for p in points {
        owned
            .push(*p)
            .map_err(|_| PlanError::ImpossibleCount { n: points.len() })?;
    }
    evaluate(
        site,
        &crit,
        PlanMethod::Paper,
        owned,
        RejectionCounts::default(),
    )
}

/// The predicted horizontal 1σ at each of `targets` of a pose covariance (in the station frame
/// aligned with the robot's axes), and their RMS.
pub(crate) fn predicted_at(
    covariance: &Matrix6<f64>,
    targets: &[Vector3<f64>],
) -> (heapless::Vec<PredictedTarget, MAX_TARGETS>, f64) {
    let mut predicted = heapless::Vec::new();
    let mut sum_sq = 0.0;
    for q in targets {
        let horizontal_sigma = TargetCriterion::horizontal_sigma(covariance, q);
        sum_sq += horizontal_sigma * horizontal_sigma;
        let _ = predicted.push(PredictedTarget {
            target: *q,
            horizontal_sigma,
        });
    }
    (predicted, libm::sqrt(sum_sq / targets.len().max(1) as f64))
}

fn evaluate(
    site: &Site<'_>,
    crit: &TargetCriterion,
    method: PlanMethod,
    points: PlanPoints,
    rejections: RejectionCounts,
) -> Result<Plan, PlanError> {
    let info = points
        .iter()
        .try_fold(Matrix6::zeros(), |f, p| Some(f + crit.information(p)?));
    let covariance = info
        .and_then(|f| TargetCriterion::covariance(&f))
        .ok_or(PlanError::Degenerate)?;
    let (predicted, rms_horizontal_sigma) = predicted_at(&covariance, site.targets);
    Ok(Plan {
        method,
        points,
        predicted,
        rms_horizontal_sigma,
        covariance,
        rejections,
    })
}
