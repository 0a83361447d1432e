//! Repairing an infeasible desired point (the paper's §4.3.2): search spheres of growing radius
//! around it, 10 cm at a time, each an equally spaced (Fibonacci) grid of candidates.
//!
//! Read literally the paper increments the radius before generating the first sphere, so the
//! first radius searched is 20 cm; it does so here. Each sphere has [`SPHERE_POINTS`] candidates.
//! The search stops with a typed error beyond [`MAX_RADIUS`] or twice the reach, whichever is
//! smaller.

use nalgebra::{Matrix6, Vector3};

use crate::plan::criterion::TargetCriterion;
use crate::plan::site::{PlanError, RejectionCounts, Site};
use crate::plan::target_optimal::{MIN_SEPARATION, fibonacci_direction};

/// Candidates per search sphere.
pub const SPHERE_POINTS: usize = 64;
/// Radius increment of the search, metres.
pub const RADIUS_STEP: f64 = 0.1;
/// Largest search radius, metres.
pub const MAX_RADIUS: f64 = 3.0;

fn far_enough(p: &Vector3<f64>, others: &[Vector3<f64>]) -> bool {
    others.iter().all(|q| (p - q).norm() >= MIN_SEPARATION)
}

fn radii(site: &Site<'_>) -> impl Iterator<Item = f64> {
    let bound = MAX_RADIUS.min(2.0 * site.workspace.r);
    (2..)
        .map(|k| k as f64 * RADIUS_STEP)
        .take_while(move |r| *r <= bound + 1e-9)
}

/// The paper's search: the first feasible candidate wins. `others` are the points already
/// placed (a candidate must keep [`MIN_SEPARATION`] from them); `index` names the point in errors.
pub fn first_feasible(
    site: &Site<'_>,
    desired: &Vector3<f64>,
    others: &[Vector3<f64>],
    index: usize,
    counts: &mut RejectionCounts,
) -> Result<Vector3<f64>, PlanError> {
    let outcome = site.check(desired);
    counts.record(outcome);
    if outcome.is_ok() && far_enough(desired, others) {
        return Ok(*desired);
    }
    let mut last = 0.0;
    for radius in radii(site) {
        last = radius;
        for k in 0..SPHERE_POINTS {
            let p = desired + fibonacci_direction(k, SPHERE_POINTS) * radius;
            let outcome = site.check(&p);
            counts.record(outcome);
            if outcome.is_ok() && far_enough(&p, others) {
                return Ok(p);
            }
        }
    }
    Err(PlanError::NoFeasiblePoint {
        point: index,
        radius: last,
    })
}

/// The scored search: on the first sphere that has feasible candidates and the next one, take the
/// candidate that is best under the target-optimal criterion together with `others`.
pub(crate) fn best_feasible(
    site: &Site<'_>,
    crit: &TargetCriterion,
    desired: &Vector3<f64>,
    others: &[Vector3<f64>],
    index: usize,
    counts: &mut RejectionCounts,
) -> Result<Vector3<f64>, PlanError> {
    let base = others
        .iter()
        .try_fold(Matrix6::zeros(), |f, p| Some(f + crit.information(p)?));
    let base = base.ok_or(PlanError::Degenerate)?;
    let score = |p: &Vector3<f64>| {
        crit.information(p)
            .map(|add| crit.value(&(base + add), others.len() < 2))
    };
    let outcome = site.check(desired);
    counts.record(outcome);
    let mut best: Option<(f64, Vector3<f64>)> = None;
    if outcome.is_ok() && far_enough(desired, others) {
        best = score(desired).map(|s| (s, *desired));
    }
    let mut shells_after_first = 0;
    let mut last = 0.0;
    for radius in radii(site) {
        if best.is_some() {
            if shells_after_first >= 1 {
                break;
            }
            shells_after_first += 1;
        }
        last = radius;
        for k in 0..SPHERE_POINTS {
            let p = desired + fibonacci_direction(k, SPHERE_POINTS) * radius;
            let outcome = site.check(&p);
            counts.record(outcome);
            if outcome.is_err() || !far_enough(&p, others) {
                continue;
            }
            if let Some(s) = score(&p)
                && best.is_none_or(|(b, _)| s < b)
            {
                best = Some((s, p));
            }
        }
    }
    best.map(|(_, p)| p).ok_or(PlanError::NoFeasiblePoint {
        point: index,
        radius: last,
    })
}
