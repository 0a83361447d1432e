//! A localisation: plan, route, measure, solve, then the quality gate (χ² test and the predicted
//! error at the task's targets against a tolerance); blunders re-measured, a failed gate planning
//! more points.

use tsloc_robot::controller::RobotController;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{self, Aabb, PlanMethod, Workspace};
use tsloc_solver::{
    Base, Method, NoiseModel, Pose, PoseWithCovariance, Registration, SolverConfig, Station,
};
use tsloc_station::TotalStation;

use super::error::ProcedureError;
use super::measure::{MeasureSettings, measure_robot_points, sharpened_aim, vector};
use super::record::{Gate, Measured, Record, Sink};
use super::setup::register;

/// What `localize` plans for and checks.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizeSettings {
    /// The arm's reach.
    pub workspace: Workspace,
    /// The task's targets, base frame.
    pub targets: Vec<Vector3<f64>>,
    /// The structure, base frame.
    pub obstacles: Vec<Aabb>,
    /// End-effector half extents.
    pub end_effector: Option<Vector3<f64>>,
    /// How the points are chosen.
    pub plan_method: PlanMethod,
    /// How the pose is estimated.
    pub method: Method,
    /// Points in the first round.
    pub points: usize,
    /// Most points overall.
    pub max_points: usize,
    /// Largest predicted horizontal 1σ at any target, metres.
    pub tolerance: f64,
    /// Apply the quality gate (re-measure blunders, add points); off for the paper's method.
    pub gate: bool,
    /// Measure these points (base frame) in the first round instead of planning: the points
    /// of an earlier registration at the same stop, so that the arm's errors at those
    /// configurations are the same in both and cancel along a chain.
    pub reuse_points: Vec<Vector3<f64>>,
}

impl LocalizeSettings {
    /// What the planner plans for, the instrument where `aim` (station ← base) puts it.
    pub fn plan_site(&self, aim: &Pose<Base, Station>, noise: NoiseModel) -> plan::Site<'_> {
        plan::Site {
            workspace: self.workspace,
            station: aim.inverse().transform_point(&Vector3::zeros()),
            noise,
            targets: &self.targets,
            obstacles: &self.obstacles,
            end_effector: self.end_effector,
        }
    }

    /// The predicted horizontal 1σ at each target of `pose` and the quality gate on them, its
    /// χ² test `chi2_passed`.
    pub fn gate(
        &self,
        pose: &PoseWithCovariance<Base, Station>,
        chi2_passed: bool,
    ) -> (Vec<f64>, Gate) {
        let sigmas = target_sigmas(pose, &self.targets);
        let gate = Gate::of(chi2_passed, &sigmas, self.tolerance);
        (sigmas, gate)
    }
}

/// The order to measure `points` in: the first `spread` of them spread out (the plan's first,
/// then each time the one farthest from those chosen, so that the first three points fix the
/// aim well), the rest a nearest-neighbour tour from the last chosen (or from `from`, where
/// the arm is, when none need spreading), so the arm does not cross its reach between
/// neighbouring points.
pub fn route(
    points: &[Vector3<f64>],
    from: Option<Vector3<f64>>,
    spread: usize,
) -> Vec<Vector3<f64>> {
    let mut left: Vec<Vector3<f64>> = points.to_vec();
    let mut order: Vec<Vector3<f64>> = Vec::with_capacity(points.len());
    let distance_to = |p: &Vector3<f64>, set: &[Vector3<f64>]| {
        set.iter()
            .map(|q| (p - q).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let take = |left: &mut Vec<Vector3<f64>>, best: Option<usize>| best.map(|i| left.remove(i));
    while order.len() < spread.min(points.len()) {
        let best = if order.is_empty() {
            Some(0)
        } else {
            (0..left.len()).max_by(|&a, &b| {
                distance_to(&left[a], &order).total_cmp(&distance_to(&left[b], &order))
            })
        };
        order.extend(take(&mut left, best));
    }
    let mut at = order.last().copied().or(from);
    while !left.is_empty() {
        let best = match at {
            Some(here) => (0..left.len())
                .min_by(|&a, &b| (left[a] - here).norm().total_cmp(&(left[b] - here).norm())),
            None => Some(0),
        };
        at = take(&mut left, best);
        order.extend(at);
    }
    order
}

/// The result of `localize`.
#[derive(Debug, Clone)]
pub struct Localization {
    /// The registration (station ← base).
    pub registration: Registration,
    /// Every point used, in measuring order.
    pub measured: Vec<Measured>,
    /// The predicted horizontal 1σ at each target, metres.
    pub target_sigmas: Vec<f64>,
    /// The gate.
    pub gate: Gate,
    /// Planning rounds.
    pub rounds: usize,
}

/// Predicted horizontal 1σ at each target (station frame, levelled), metres.
pub fn target_sigmas(
    pose: &PoseWithCovariance<Base, Station>,
    targets: &[Vector3<f64>],
) -> Vec<f64> {
    targets
        .iter()
        .map(|q| {
            let (_, c) = pose.transform_point(q);
            tsloc_solver::horizontal_sigma(&c)
        })
        .collect()
}

/// Plans points for the robot seen from an instrument at `guess`, measures them (skipping any
/// already in `done`), solves, and applies the quality gate: rejected points are measured again
/// once, and a failed gate plans two more points per round up to the maximum.
#[allow(clippy::too_many_arguments)]
pub fn localize<S: TotalStation + Send, R: RobotController>(
    station: &mut S,
    robot: &mut R,
    guess: &Pose<Base, Station>,
    settings: &LocalizeSettings,
    config: &SolverConfig,
    measure: &MeasureSettings,
    done: &[Measured],
    sink: &mut dyn Sink,
) -> Result<Localization, ProcedureError> {
    let mut measured: Vec<Measured> = done.to_vec();
    // A resumed session plans its first round as the interrupted one did (from the guess),
    // so it goes on with the same points, but aims from what its journal holds, however few
    // points that is; the total stays within the maximum.
    let mut aim = sharpened_aim(guess, done, config.noise);
    let mut n = settings
        .points
        .max(done.len())
        .min(settings.max_points.max(settings.points));
    let mut rounds = 0;
    let mut remeasured = false;
    loop {
        rounds += 1;
        let plan_from = if rounds == 1 { guess } else { &aim };
        let site = settings.plan_site(plan_from, config.noise);
        let planned: Vec<Vector3<f64>> = if rounds == 1 && !settings.reuse_points.is_empty() {
            settings.reuse_points.clone()
        } else {
            plan::plan(&site, settings.plan_method, n)
                .map_err(ProcedureError::Plan)?
                .points
                .to_vec()
        };
        // Points within the planner's 5 cm spacing of one already measured are not repeated,
        // and a round adds no more than brings the total to n: the farthest from those
        // measured first.
        let mut new: Vec<Vector3<f64>> = planned
            .iter()
            .filter(|p| {
                !measured
                    .iter()
                    .any(|m| (vector(&m.commanded) - *p).norm() < 0.05)
            })
            .copied()
            .collect();
        let distance_to_measured = |p: &Vector3<f64>| {
            measured
                .iter()
                .map(|m| (vector(&m.commanded) - p).norm())
                .fold(f64::INFINITY, f64::min)
        };
        new.sort_by(|a, b| distance_to_measured(b).total_cmp(&distance_to_measured(a)));
        if rounds == 1 && !settings.reuse_points.is_empty() {
            n = n.max(new.len());
        } else {
            let room = settings.max_points.saturating_sub(measured.len());
            new.truncate(
                n.saturating_sub(measured.len())
                    .max(if measured.is_empty() { n } else { 1 })
                    .min(room),
            );
        }
        let new = route(
            &new,
            measured.last().map(|m| vector(&m.commanded)),
            3usize.saturating_sub(measured.len()),
        );
        sink.record(Record::Planned {
            round: rounds,
            remeasure: false,
            points: new.iter().map(|p| [p.x, p.y, p.z]).collect(),
        })?;
        measured.extend(measure_robot_points(
            station,
            robot,
            &new,
            &aim,
            config.noise,
            measure,
            sink,
        )?);
        let mut reg = register(&measured, settings.method, config, sink)?;
        let rejected: Vec<usize> = reg.rejected().collect();
        if settings.gate && !rejected.is_empty() && !remeasured {
            // A wrong lock or a bumped prism: measure those points again, once.
            remeasured = true;
            let again: Vec<Vector3<f64>> = rejected
                .iter()
                .map(|&i| vector(&measured[i].commanded))
                .collect();
            let keep: Vec<Measured> = measured
                .iter()
                .enumerate()
                .filter(|(i, _)| !rejected.contains(i))
                .map(|(_, m)| *m)
                .collect();
            measured = keep;
            sink.record(Record::Planned {
                round: rounds,
                remeasure: true,
                points: again.iter().map(|p| [p.x, p.y, p.z]).collect(),
            })?;
            measured.extend(measure_robot_points(
                station,
                robot,
                &again,
                &reg.pose.pose,
                config.noise,
                measure,
                sink,
            )?);
            reg = register(&measured, settings.method, config, sink)?;
        }
        let (sigmas, gate) = settings.gate(&reg.pose, reg.fit.passed);
        sink.record(Record::Gate(gate.clone()))?;
        if !settings.gate || gate.passed || n >= settings.max_points {
            return Ok(Localization {
                registration: reg,
                measured,
                target_sigmas: sigmas,
                gate,
                rounds,
            });
        }
        n = (n + 2).min(settings.max_points);
        aim = reg.pose.pose;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(from: Vector3<f64>, points: &[Vector3<f64>]) -> f64 {
        let mut at = from;
        points
            .iter()
            .map(|p| {
                let d = (p - at).norm();
                at = *p;
                d
            })
            .sum()
    }

    #[test]
    fn the_route_spreads_the_first_points_then_tours_the_rest() {
        // Two clusters 5 m apart, alternating as a planner may give them.
        let left = |i: f64| Vector3::new(0.1 * i, 2.5, 1.0);
        let right = |i: f64| Vector3::new(0.1 * i, -2.5, 1.0);
        let plan: Vec<Vector3<f64>> = (0..4)
            .flat_map(|i| [left(f64::from(i)), right(f64::from(i))])
            .collect();
        let start = Vector3::new(1.2, 0.0, 1.5);
        let routed = route(&plan, None, 3);
        // The same points, each once.
        assert_eq!(routed.len(), plan.len());
        assert!(plan.iter().all(|p| routed.contains(p)));
        // The first is the plan's first, the second the farthest from it.
        assert_eq!(routed[0], plan[0]);
        assert!((routed[1] - routed[0]).norm() > 5.0);
        // The cluster crossings drop from seven to at most three.
        let crossings =
            |r: &[Vector3<f64>]| r.windows(2).filter(|w| (w[0] - w[1]).norm() > 4.0).count();
        assert_eq!(crossings(&plan), 7);
        assert!(crossings(&routed) <= 3, "{routed:?}");
        assert!(path(start, &routed) < 0.5 * path(start, &plan));
        // With the aim fixed already, a nearest-neighbour tour from where the arm is.
        let toured = route(&plan, Some(right(3.0)), 0);
        assert_eq!(toured[0], right(3.0));
        assert_eq!(crossings(&toured), 1);
    }
}
