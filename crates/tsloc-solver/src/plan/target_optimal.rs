//! Target-optimal design: choose the N feasible prism positions that minimise the predicted
//! horizontal error at the task's targets.
//!
//! Deterministic: a grid of candidates on three shells of the reach sphere (Fibonacci lattices),
//! each checked against every criterion; a greedy start; Fedorov-style exchange of one point at
//! a time against every feasible candidate until nothing improves; then a pattern search that
//! moves each point off the grid while it stays feasible.

use nalgebra::{Matrix6, Vector3};

use crate::plan::criterion::TargetCriterion;
use crate::plan::paper_design::PlanPoints;
use crate::plan::site::{PlanError, RejectionCounts, Site};

/// Capacity of the candidate grid.
const CANDIDATES: usize = 640;
/// Shells of the grid: fraction of the reach radius and lattice size on the full sphere.
const SHELLS: [(f64, usize); 3] = [(1.0, 420), (0.75, 260), (0.5, 140)];
/// Closest two planned points may be, metres.
pub const MIN_SEPARATION: f64 = 0.05;
const EXCHANGE_PASSES: u32 = 12;
const STEPS: [f64; 6] = [0.32, 0.16, 0.08, 0.04, 0.02, 0.01];

/// The golden angle, radians.
const GOLDEN_ANGLE: f64 = 2.399_963_229_728_653;

/// The `k`-th of `count` near-uniform directions on the unit sphere.
pub(crate) fn fibonacci_direction(k: usize, count: usize) -> Vector3<f64> {
    let z = 1.0 - 2.0 * (k as f64 + 0.5) / count.max(1) as f64;
    let radius = libm::sqrt((1.0 - z * z).max(0.0));
    let phi = k as f64 * GOLDEN_ANGLE;
    Vector3::new(radius * libm::cos(phi), radius * libm::sin(phi), z)
}

pub(crate) fn separated(p: &Vector3<f64>, chosen: &[Vector3<f64>], skip: Option<usize>) -> bool {
    chosen
        .iter()
        .enumerate()
        .all(|(j, q)| Some(j) == skip || (p - q).norm() >= MIN_SEPARATION)
}

fn total_information(crit: &TargetCriterion, points: &[Vector3<f64>]) -> Option<Matrix6<f64>> {
    points
        .iter()
        .try_fold(Matrix6::zeros(), |f, p| Some(f + crit.information(p)?))
}

/// The candidate grid: the shells' lattice points that pass every criterion and `keep`;
/// `counts` receives the criteria's rejections.
pub(crate) fn candidate_grid(
    site: &Site<'_>,
    counts: &mut RejectionCounts,
    keep: impl Fn(&Vector3<f64>) -> bool,
) -> Candidates {
    let w = &site.workspace;
    let mut candidates = Candidates::new();
    for (fraction, count) in SHELLS {
        let radius = w.r * fraction - 1e-3;
        for k in 0..count {
            let p = w.centre() + fibonacci_direction(k, count) * radius;
            let outcome = site.check(&p);
            counts.record(outcome);
            if outcome.is_ok() && keep(&p) {
                let _ = candidates.push(p);
            }
        }
    }
    candidates
}

/// The grid's feasible candidates.
pub(crate) type Candidates = heapless::Vec<Vector3<f64>, CANDIDATES>;

/// `n` of `candidates` chosen one at a time, each the one that lowers the criterion most (with
/// a ridge: fewer than three points leave F singular), and their total information.
pub(crate) fn greedy(
    crit: &TargetCriterion,
    candidates: &[Vector3<f64>],
    n: usize,
) -> Result<(PlanPoints, Matrix6<f64>), PlanError> {
    let not_enough = |have: usize| PlanError::NoFeasiblePoint {
        point: have,
        radius: 0.0,
    };
    if candidates.len() < n {
        return Err(not_enough(candidates.len()));
    }
    let mut chosen = PlanPoints::new();
    let mut info = Matrix6::zeros();
    for _ in 0..n {
        let mut best: Option<(f64, Vector3<f64>, Matrix6<f64>)> = None;
        for c in candidates.iter().filter(|c| separated(c, &chosen, None)) {
            let Some(add) = crit.information(c) else {
                continue;
            };
            let value = crit.value(&(info + add), true);
            if best.as_ref().is_none_or(|(b, _, _)| value < *b) {
                best = Some((value, *c, add));
            }
        }
        let (_, p, add) = best.ok_or(not_enough(chosen.len()))?;
        info += add;
        chosen.push(p).map_err(|_| not_enough(chosen.len()))?;
    }
    Ok((chosen, info))
}

/// Plans `n` points; `counts` receives the candidate rejections.
pub(crate) fn target_optimal(
    site: &Site<'_>,
    crit: &TargetCriterion,
    n: usize,
    counts: &mut RejectionCounts,
) -> Result<PlanPoints, PlanError> {
    let candidates = candidate_grid(site, counts, |_| true);
    let (mut chosen, mut info) = greedy(crit, &candidates, n)?;
    // Exchange.
    let mut current = crit.value(&info, false);
    for _ in 0..EXCHANGE_PASSES {
        let mut improved = false;
        for i in 0..chosen.len() {
            let Some(own) = chosen.get(i).and_then(|p| crit.information(p)) else {
                continue;
            };
            let without = info - own;
            let mut best: Option<(f64, Vector3<f64>, Matrix6<f64>)> = None;
            for c in candidates.iter().filter(|c| separated(c, &chosen, Some(i))) {
                let Some(add) = crit.information(c) else {
                    continue;
                };
                let value = crit.value(&(without + add), false);
                if value < current * (1.0 - 1e-9)
                    && best.as_ref().is_none_or(|(b, _, _)| value < *b)
                {
                    best = Some((value, *c, add));
                }
            }
            if let (Some((value, p, add)), Some(slot)) = (best, chosen.get_mut(i)) {
                *slot = p;
                info = without + add;
                current = value;
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    refine(site, crit, &mut chosen)?;
    Ok(chosen)
}

/// Pattern search: move each point along ±x, ±y, ±z (projected into the workspace) while the
/// criterion improves and the point stays feasible, with shrinking steps.
pub(crate) fn refine(
    site: &Site<'_>,
    crit: &TargetCriterion,
    chosen: &mut PlanPoints,
) -> Result<(), PlanError> {
    let mut info = total_information(crit, chosen).ok_or(PlanError::Degenerate)?;
    let mut current = crit.value(&info, false);
    if !current.is_finite() {
        return Err(PlanError::Degenerate);
    }
    let directions = [
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    for step in STEPS {
        for i in 0..chosen.len() {
            let mut moved = true;
            let mut moves = 0;
            while moved && moves < 50 {
                moved = false;
                moves += 1;
                let Some(p) = chosen.get(i).copied() else {
                    break;
                };
                let Some(own) = crit.information(&p) else {
                    break;
                };
                for d in &directions {
                    let q = site.workspace.project(&(p + d * step));
                    if site.check(&q).is_err() || !separated(&q, chosen, Some(i)) {
                        continue;
                    }
                    let Some(add) = crit.information(&q) else {
                        continue;
                    };
                    let trial = info - own + add;
                    let value = crit.value(&trial, false);
                    if value < current * (1.0 - 1e-12) {
                        if let Some(slot) = chosen.get_mut(i) {
                            *slot = q;
                        }
                        info = trial;
                        current = value;
                        moved = true;
                        break;
                    }
                }
            }
        }
    }
    Ok(())
}
