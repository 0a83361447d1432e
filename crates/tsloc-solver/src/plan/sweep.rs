//! Sweep planning: the waypoints a tracking sweep runs through, chosen for what the path tells
//! about the pose and the time offset — the predicted horizontal error at the task's targets
//! of the kinematic fit of its samples ([`KinematicPrediction`]), not of the points alone.
//!
//! The path: straight lines between the waypoints, each a trapezoidal speed profile from rest
//! to rest at the design's speed and acceleration, sampled by the station at its rate; the
//! samples of one line share the arm's error of that move. Every line must keep, at points no
//! more than [`PATH_STEP`] apart, every criterion of a static point (above the ground, in front,
//! in reach, clear of the obstacles, the arm clear, the line of sight) and the station's LOCK
//! range (a locked prism nearer than LOCK's minimum range is let go), and keep clear of the
//! base's vertical axis (the column). The waypoints are toured around the base's axis, from one
//! side of the widest gap between their azimuths to the other, starting at the end nearer the
//! arm.
//!
//! Deterministic: the static planner's candidate grid beyond the LOCK range; a greedy start
//! on the static criterion; then an exchange of one waypoint at a time against every candidate,
//! each trial toured and predicted — a set with blocked lines gives way to one with fewer —
//! until no exchange lowers the predicted error (with a time budget, a tour over it gives way
//! to a shorter one, and only tours within it are predicted), at most [`EXCHANGE_PASSES`] passes and
//! [`SAMPLE_BUDGET`] predicted samples in all (a bound on the work, not on the time: the same
//! input gives the same plan). The prediction assumes the instrument levelled where the site
//! puts it, facing the robot's axes (a yaw changes no horizontal error), and ignores the time
//! the arm rests at the waypoints. The end-effector's box is checked against the obstacles
//! along the whole of each line; the arm's clearance and the line of sight at the checked
//! points.

use nalgebra::{Matrix6, Rotation3, Vector3};

use crate::frames::{Base, Station};
use crate::kinematic::{KinematicConfig, KinematicPrediction, TrackSample};
use crate::plan::criterion::TargetCriterion;
use crate::plan::geometry::Aabb;
use crate::plan::paper_design::PlanPoints;
use crate::plan::site::{
    MAX_LINE_SAMPLES, MAX_PLAN_POINTS, PlanError, PlanField, RejectionCounts, Site,
};
use crate::plan::target_optimal::{candidate_grid, greedy, separated};
use crate::plan::{MAX_TARGETS, PredictedTarget, predicted_at};
use crate::pose::Pose;

/// The farthest apart two checked points of a line are, metres.
pub const PATH_STEP: f64 = 0.05;

/// Exchange passes at most.
pub const EXCHANGE_PASSES: u32 = 6;

/// Station samples the exchange predicts in all at most (about 1 µs each in a release build);
/// the plan is the best found within them.
pub const SAMPLE_BUDGET: usize = 3_000_000;

/// How a sweep is made and fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepDesign {
    /// The waypoints (3 to [`MAX_PLAN_POINTS`]): the first is locked onto, the others swept to
    /// in straight lines.
    pub waypoints: usize,
    /// The prism's cruise speed along a line, m/s.
    pub speed: f64,
    /// Its acceleration and deceleration, m/s².
    pub acceleration: f64,
    /// The station's tracking rate, Hz.
    pub rate_hz: f64,
    /// The nearest to the station a line may come, metres (LOCK's minimum range to the prism,
    /// with a margin for the approximate station); 0 for none.
    pub min_range: f64,
    /// The horizontal distance from the base's vertical axis every line keeps, metres.
    pub column_radius: f64,
    /// The most time the lines may take in motion, seconds (the rests at the waypoints and the
    /// lock-on not counted); `None` for no limit. Within it the planner still seeks the
    /// smallest predicted error.
    pub time_budget_s: Option<f64>,
    /// The kinematic fit the samples will have: the tracking programme's noise, the errors a
    /// line's samples share, the timing term, the priors.
    pub kinematic: KinematicConfig,
}

impl SweepDesign {
    /// Names the first input out of range.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field| Err(PlanError::Invalid { field, index: None });
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        // Two waypoints make one straight line: the rotation about it is not seen.
        if !(3..=MAX_PLAN_POINTS).contains(&self.waypoints) {
            return Err(PlanError::ImpossibleCount { n: self.waypoints });
        }
        for (ok, field) in [
            (positive(self.speed), PlanField::SweepSpeed),
            (positive(self.acceleration), PlanField::SweepAcceleration),
            (positive(self.rate_hz), PlanField::SweepRate),
            (non_negative(self.min_range), PlanField::LockMinRange),
            (non_negative(self.column_radius), PlanField::ColumnRadius),
            (
                self.time_budget_s.is_none_or(positive),
                PlanField::SweepTimeBudget,
            ),
        ] {
            if !ok {
                return bad(field);
            }
        }
        let probe = KinematicPrediction::new(Pose::identity(), Vector3::zeros(), &self.kinematic);
        if probe.is_err() {
            return bad(PlanField::Kinematic);
        }
        Ok(())
    }
}

/// A planned sweep and what it is predicted to give.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    /// The waypoints, robot frame, metres, in the order swept.
    pub waypoints: PlanPoints,
    /// The predicted error at each target.
    pub predicted: heapless::Vec<PredictedTarget, MAX_TARGETS>,
    /// RMS over the targets of the predicted horizontal 1σ, metres.
    pub rms_horizontal_sigma: f64,
    /// The predicted pose covariance in a station frame aligned with the robot's axes.
    pub covariance: Matrix6<f64>,
    /// The time offset's predicted 1σ, seconds (0 when it is not estimated).
    pub time_offset_sigma: f64,
    /// The angle–distance lag's predicted 1σ, seconds (0 when it is not modelled).
    pub angle_lag_sigma: f64,
    /// The station samples the lines are predicted to give.
    pub samples: usize,
    /// The time the lines take in motion, seconds.
    pub duration_s: f64,
    /// The nearest the path comes to the station, metres.
    pub nearest_range: f64,
    /// Candidates examined and rejected by the static criteria (the LOCK range's are not
    /// counted).
    pub rejections: RejectionCounts,
}

/// A straight line's trapezoidal speed profile from rest to rest.
#[derive(Debug, Clone, Copy)]
struct Profile {
    length: f64,
    /// The peak speed (the cruise speed, or less on a line too short to reach it).
    peak: f64,
    acceleration: f64,
    /// The time spent accelerating (and decelerating).
    ramp: f64,
    duration: f64,
}

impl Profile {
    fn new(length: f64, speed: f64, acceleration: f64) -> Self {
        let peak = libm::fmin(speed, libm::sqrt(length * acceleration));
        let ramp = peak / acceleration;
        let cruise = (length - peak * ramp) / peak;
        Self {
            length,
            peak,
            acceleration,
            ramp,
            duration: 2.0 * ramp + libm::fmax(cruise, 0.0),
        }
    }

    /// The distance along the line and the speed `t` seconds after the start.
    fn at(&self, t: f64) -> (f64, f64) {
        let (a, ramp) = (self.acceleration, self.ramp);
        if t <= ramp {
            (0.5 * a * t * t, a * t)
        } else if t < self.duration - ramp {
            (0.5 * self.peak * ramp + self.peak * (t - ramp), self.peak)
        } else {
            let left = (self.duration - t).max(0.0);
            (self.length - 0.5 * a * left * left, a * left)
        }
    }
}

/// The horizontal distance from the base's vertical axis to the segment `a`–`b`, metres.
pub fn distance_from_axis(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let (a, d) = (a.xy(), (b - a).xy());
    let t = if d.norm_squared() > 0.0 {
        (-a.dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + t * d).norm()
}

/// What a sweep's straight line would pass through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathBlock {
    /// The base's column: the line comes this close to the base's vertical axis, m, closer
    /// than allowed.
    Column {
        /// Its closest horizontal distance from the axis, m.
        closest_m: f64,
        /// The distance it must keep, m.
        min_m: f64,
    },
    /// The obstacle of this index.
    Obstacle(usize),
}

/// The straight lines of a sweep from `arm` (where the arm holds the prism before it, when
/// known) through `waypoints`, numbered: 0 the arm's move to the first waypoint, then 1, 2, …
/// between the waypoints in order.
pub fn sweep_lines<'w>(
    arm: Option<Vector3<f64>>,
    waypoints: &'w [Vector3<f64>],
) -> impl Iterator<Item = (usize, Vector3<f64>, Vector3<f64>)> + 'w {
    let first = arm
        .into_iter()
        .zip(waypoints.first().copied())
        .map(|(a, b)| (0, a, b));
    let between = (1..)
        .zip(waypoints.windows(2))
        .map(|(i, w)| (i, w[0], w[1]));
    first.chain(between)
}

/// What blocks the line `a`–`b`: the first of `obstacles` that a box of half extents `tool`
/// centred on the line meets anywhere along it (exactly: the line against each obstacle grown
/// by the box), else, when `column_radius` is given, the column when the line comes nearer the
/// base's vertical axis.
pub fn line_block(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    obstacles: &[Aabb],
    tool: &Vector3<f64>,
    column_radius: Option<f64>,
) -> Option<PathBlock> {
    let grown = |o: &Aabb| Aabb::new(o.min - tool, o.max + tool);
    if let Some(i) = obstacles
        .iter()
        .position(|o| grown(o).intersects_segment(a, b))
    {
        return Some(PathBlock::Obstacle(i));
    }
    let min_m = column_radius?;
    let closest_m = distance_from_axis(a, b);
    (closest_m < min_m).then_some(PathBlock::Column { closest_m, min_m })
}

/// What blocks line `line` ([`sweep_lines`]'s number) from `a` to `b` ([`line_block`]): a line
/// between waypoints with the tool's box `tool` and the column's `column_radius`; the arm's
/// move (line 0) for the prism alone and without the column (an arm at rest above the base may
/// leave it).
pub fn sweep_line_block(
    line: usize,
    (a, b): (&Vector3<f64>, &Vector3<f64>),
    obstacles: &[Aabb],
    tool: &Vector3<f64>,
    column_radius: f64,
) -> Option<PathBlock> {
    if line == 0 {
        line_block(a, b, obstacles, &Vector3::zeros(), None)
    } else {
        line_block(a, b, obstacles, tool, Some(column_radius))
    }
}

/// The first blocked line of the sweep from `arm` through `waypoints` ([`sweep_lines`]'s
/// numbers) and what blocks it ([`sweep_line_block`]).
pub fn first_blocked_line(
    arm: Option<Vector3<f64>>,
    waypoints: &[Vector3<f64>],
    obstacles: &[Aabb],
    tool: &Vector3<f64>,
    column_radius: f64,
) -> Option<(usize, PathBlock)> {
    sweep_lines(arm, waypoints).find_map(|(line, a, b)| {
        sweep_line_block(line, (&a, &b), obstacles, tool, column_radius).map(|what| (line, what))
    })
}

/// `points` toured around the base's vertical axis: in azimuth order, from one side of the
/// widest gap between neighbouring azimuths to the other (no line spans that gap, where a
/// chord passes nearest the column), in the direction that starts nearer the arm. At most
/// [`MAX_PLAN_POINTS`] of them (the planner's capacity): any beyond are left out.
pub fn around_the_base(points: &[Vector3<f64>], arm: Option<Vector3<f64>>) -> PlanPoints {
    let mut sorted: PlanPoints = points.iter().copied().take(MAX_PLAN_POINTS).collect();
    let azimuth = |p: &Vector3<f64>| libm::atan2(p.y, p.x);
    sorted.sort_unstable_by(|a, b| azimuth(a).total_cmp(&azimuth(b)));
    let n = sorted.len();
    if n < 2 {
        return sorted;
    }
    let gap = |i: usize| {
        let (a, b) = (azimuth(&sorted[i]), azimuth(&sorted[(i + 1) % n]));
        let tau = core::f64::consts::TAU;
        let d = libm::fmod(b - a, tau);
        if d < 0.0 { d + tau } else { d }
    };
    // The widest gap is between `widest` and the one after it.
    let widest = (0..n)
        .max_by(|&i, &j| gap(i).total_cmp(&gap(j)))
        .unwrap_or(0);
    let forward: PlanPoints = (1..=n).map(|k| sorted[(widest + k) % n]).collect();
    let nearer_backward = arm.is_some_and(|at| {
        let first = |p: Option<&Vector3<f64>>| p.map_or(f64::INFINITY, |p| (p - at).norm());
        first(forward.last()) < first(forward.first())
    });
    if nearer_backward {
        forward.iter().rev().copied().collect()
    } else {
        forward
    }
}

/// The level station where `site` puts it, facing the robot's axes: the base → station pose.
fn aligned_station(site: &Site<'_>) -> Pose<Base, Station> {
    Pose::new(Rotation3::identity(), -site.station)
}

/// Why a tour is not a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Infeasible {
    /// This many of its lines (the arm's move to the first waypoint included) are blocked.
    Blocked(usize),
    /// Its lines are clear and take this long in motion, seconds, more than the budget.
    OverBudget { duration_s: f64, budget_s: f64 },
    /// A line would give more samples than the prediction holds.
    TooLong { line: usize, samples: usize },
    /// The path cannot show the pose and δ.
    Unobservable,
}

impl Infeasible {
    /// The planner's error for it.
    fn error(self) -> PlanError {
        match self {
            Infeasible::Blocked(_) => PlanError::NoFeasibleSweep,
            Infeasible::OverBudget {
                duration_s,
                budget_s,
            } => PlanError::SweepOverBudget {
                duration_s,
                budget_s,
            },
            Infeasible::TooLong { line, samples } => PlanError::SweepTooLong { line, samples },
            Infeasible::Unobservable => PlanError::Degenerate,
        }
    }
}

/// One planning problem: the site, the sweep's design and the static criterion at the targets.
struct Planner<'s, 'a> {
    site: &'s Site<'a>,
    design: &'s SweepDesign,
    crit: TargetCriterion,
}

impl<'s, 'a> Planner<'s, 'a> {
    /// The problem, its inputs checked.
    fn new(site: &'s Site<'a>, design: &'s SweepDesign) -> Result<Self, PlanError> {
        site.validate()?;
        design.validate()?;
        Ok(Self {
            site,
            design,
            crit: TargetCriterion::new(site.station, site.noise, site.targets),
        })
    }

    /// Whether every checked point of the line `a`–`b` keeps the static criteria and the range;
    /// the nearest range on it.
    fn points_feasible(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<f64> {
        let (site, design) = (self.site, self.design);
        let steps = libm::ceil((b - a).norm() / PATH_STEP).max(1.0) as usize;
        let mut nearest = f64::INFINITY;
        for k in 0..=steps {
            let p = a + (b - a) * (k as f64 / steps as f64);
            let range = (p - site.station).norm();
            if range < design.min_range || site.check(&p).is_err() {
                return None;
            }
            nearest = libm::fmin(nearest, range);
        }
        Some(nearest)
    }

    /// The time the lines through `waypoints` take in motion, seconds.
    fn duration(&self, waypoints: &[Vector3<f64>]) -> f64 {
        let design = self.design;
        waypoints
            .windows(2)
            .map(|pair| (pair[1] - pair[0]).norm())
            .filter(|length| *length > 0.0)
            .map(|length| Profile::new(length, design.speed, design.acceleration).duration)
            .sum()
    }

    /// The prediction of the sweep through `waypoints` in that order.
    fn predict(
        &self,
        waypoints: &[Vector3<f64>],
    ) -> Result<crate::kinematic::PredictedFit, Infeasible> {
        let (site, design) = (self.site, self.design);
        let centre = waypoints.iter().sum::<Vector3<f64>>() / waypoints.len().max(1) as f64;
        let mut prediction =
            KinematicPrediction::new(aligned_station(site), centre, &design.kinematic)
                .map_err(|_| Infeasible::Unobservable)?;
        let period = 1.0 / design.rate_hz;
        for (line, pair) in waypoints.windows(2).enumerate() {
            let (a, b) = (pair[0], pair[1]);
            let length = (b - a).norm();
            if !(length > 0.0) {
                continue;
            }
            let direction = (b - a) / length;
            let profile = Profile::new(length, design.speed, design.acceleration);
            // The station samples the line at its rate from the moment the arm leaves `a`.
            let count = libm::floor(profile.duration / period) as usize + 1;
            if count > MAX_LINE_SAMPLES {
                return Err(Infeasible::TooLong {
                    line: line + 1,
                    samples: count,
                });
            }
            let mut track: heapless::Vec<TrackSample, { MAX_LINE_SAMPLES + 1 }> =
                heapless::Vec::new();
            let mut times: heapless::Vec<f64, MAX_LINE_SAMPLES> = heapless::Vec::new();
            for k in 0..count {
                let t = k as f64 * period;
                let (s, v) = profile.at(t);
                let _ = times.push(t);
                let _ = track.push(TrackSample {
                    t,
                    position: a + direction * s,
                    velocity: direction * v,
                });
            }
            if track.last().is_some_and(|last| last.t < profile.duration) {
                let _ = track.push(TrackSample {
                    t: profile.duration,
                    position: b,
                    velocity: Vector3::zeros(),
                });
            }
            prediction
                .add_group::<MAX_LINE_SAMPLES>(&track, &times)
                .map_err(|_| Infeasible::Unobservable)?;
        }
        prediction.finish().map_err(|_| Infeasible::Unobservable)
    }

    /// How many lines of the sweep from `arm` through `waypoints` are blocked (as
    /// [`first_blocked_line`] tests them — the end-effector's box along all of each line, the
    /// column — and, between waypoints, by [`Self::points_feasible`]), and the nearest range of
    /// the others.
    fn blocked_lines(&self, waypoints: &[Vector3<f64>], arm: Option<Vector3<f64>>) -> (usize, f64) {
        let (site, design) = (self.site, self.design);
        let tool = site.end_effector.unwrap_or_else(Vector3::zeros);
        let mut blocked = 0;
        let mut nearest_range = f64::INFINITY;
        for (line, a, b) in sweep_lines(arm, waypoints) {
            let blocked_here =
                sweep_line_block(line, (&a, &b), site.obstacles, &tool, design.column_radius);
            // The arm's move has no checked points: it only needs to be clear.
            let nearest = if blocked_here.is_some() {
                None
            } else if line == 0 {
                Some(f64::INFINITY)
            } else {
                self.points_feasible(&a, &b)
            };
            match nearest {
                Some(nearest) => nearest_range = libm::fmin(nearest_range, nearest),
                None => blocked += 1,
            }
        }
        (blocked, nearest_range)
    }

    /// The criterion's value and the plan for the toured `waypoints`, or why they are no sweep.
    fn assess(&self, waypoints: &PlanPoints, arm: Option<Vector3<f64>>) -> Assessed {
        let (blocked, nearest_range) = self.blocked_lines(waypoints, arm);
        if blocked > 0 {
            return Err(Infeasible::Blocked(blocked));
        }
        let duration_s = self.duration(waypoints);
        if let Some(budget_s) = self.design.time_budget_s
            && !(duration_s <= budget_s)
        {
            return Err(Infeasible::OverBudget {
                duration_s,
                budget_s,
            });
        }
        let fit = self.predict(waypoints)?;
        let covariance = fit.pose.covariance;
        let (predicted, rms_horizontal_sigma) = predicted_at(&covariance, self.site.targets);
        let value = self.crit.of_covariance(&covariance);
        if !value.is_finite() {
            return Err(Infeasible::Unobservable);
        }
        Ok((
            value,
            SweepPlan {
                waypoints: waypoints.clone(),
                predicted,
                rms_horizontal_sigma,
                covariance,
                time_offset_sigma: fit.time_offset_sigma,
                angle_lag_sigma: fit.angle_lag_sigma,
                samples: fit.samples,
                duration_s,
                nearest_range,
                rejections: RejectionCounts::default(),
            },
        ))
    }

    /// `set` toured from `arm`, or the other way round when that scores better with lines
    /// blocked the first way (the arm's move to its start), assessed.
    fn tour_and_assess(&self, set: &PlanPoints, arm: Option<Vector3<f64>>) -> (Score, Assessed) {
        let toured = around_the_base(set, arm);
        let outcome = self.assess(&toured, arm);
        let score = Score::of(&outcome);
        if matches!(outcome, Err(Infeasible::Blocked(_))) && arm.is_some() {
            let reversed: PlanPoints = toured.iter().rev().copied().collect();
            let other = self.assess(&reversed, arm);
            let other_score = Score::of(&other);
            if other_score < score {
                return (other_score, other);
            }
        }
        (score, outcome)
    }
}

/// What the sweep through `waypoints`, in that order, from `arm` (where the arm holds the
/// prism before it, when known) is predicted to give at `site`'s targets; a path that breaks a
/// criterion, the range or the column's clearance is refused ([`PlanError::NoFeasibleSweep`]),
/// as are one longer in motion than the design's time budget ([`PlanError::SweepOverBudget`]),
/// one with a line too long to predict ([`PlanError::SweepTooLong`]) and one that cannot show
/// the pose and δ ([`PlanError::Degenerate`]).
pub fn evaluate_sweep(
    site: &Site<'_>,
    design: &SweepDesign,
    waypoints: &[Vector3<f64>],
    arm: Option<Vector3<f64>>,
) -> Result<SweepPlan, PlanError> {
    let planner = Planner::new(site, design)?;
    let owned: PlanPoints = waypoints.iter().copied().take(MAX_PLAN_POINTS).collect();
    if owned.len() != waypoints.len() || owned.len() < 2 {
        return Err(PlanError::ImpossibleCount { n: waypoints.len() });
    }
    planner
        .assess(&owned, arm)
        .map(|(_, plan)| plan)
        .map_err(Infeasible::error)
}

/// A tour's assessment: its criterion's value and plan, or why it is no sweep.
type Assessed = Result<(f64, SweepPlan), Infeasible>;

/// How good a trial is: a sweep by its predicted value, below any clear one over the time
/// budget, which rank by their time in motion, below any set with blocked lines, which rank by
/// how many; a set that is no sweep for another reason ranks last.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
enum Score {
    Sweep(f64),
    OverBudget(f64),
    Blocked(usize),
    Refused,
}

impl Score {
    /// The score of an assessment.
    fn of(outcome: &Assessed) -> Self {
        match outcome {
            Ok((value, _)) => Score::Sweep(*value),
            Err(Infeasible::OverBudget { duration_s, .. }) => Score::OverBudget(*duration_s),
            Err(Infeasible::Blocked(lines)) => Score::Blocked(*lines),
            Err(_) => Score::Refused,
        }
    }
}

/// Plans a sweep through `design.waypoints` points for `site`: the set whose tour (from
/// `arm`, where the arm holds the prism before the sweep, when known) is predicted to give the
/// smallest mean horizontal variance at the targets; see the module's documentation.
pub fn plan_sweep(
    site: &Site<'_>,
    design: &SweepDesign,
    arm: Option<Vector3<f64>>,
) -> Result<SweepPlan, PlanError> {
    let planner = Planner::new(site, design)?;
    let mut rejections = RejectionCounts::default();
    let candidates = candidate_grid(site, &mut rejections, |p| {
        (p - site.station).norm() >= design.min_range
    });
    let (mut chosen, _) = greedy(&planner.crit, &candidates, design.waypoints)?;
    let (mut score, mut outcome) = planner.tour_and_assess(&chosen, arm);
    // A line too long to predict, for the error when no trial is a sweep.
    let too_long = |o: &Assessed| match o {
        Err(e @ Infeasible::TooLong { .. }) => Some(*e),
        _ => None,
    };
    let mut long_line = too_long(&outcome);
    let mut predicted = 0usize;
    'passes: for _ in 0..EXCHANGE_PASSES {
        let mut improved = false;
        for i in 0..chosen.len() {
            let mut found: Option<(Score, Assessed, Vector3<f64>)> = None;
            let mut trial = chosen.clone();
            for c in candidates.iter().filter(|c| separated(c, &chosen, Some(i))) {
                if predicted > SAMPLE_BUDGET {
                    break 'passes;
                }
                if let Some(slot) = trial.get_mut(i) {
                    *slot = *c;
                }
                let (trial_score, trial_outcome) = planner.tour_and_assess(&trial, arm);
                if let Ok((_, plan)) = &trial_outcome {
                    predicted += plan.samples;
                }
                long_line = long_line.or(too_long(&trial_outcome));
                let to_beat = match (&found, score) {
                    (Some((found_score, _, _)), _) => *found_score,
                    (None, Score::Sweep(value)) => Score::Sweep(value * (1.0 - 1e-9)),
                    (None, other) => other,
                };
                if trial_score < to_beat {
                    found = Some((trial_score, trial_outcome, *c));
                }
            }
            if let (Some((new_score, new_outcome, c)), Some(slot)) = (found, chosen.get_mut(i)) {
                *slot = c;
                score = new_score;
                outcome = new_outcome;
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    match outcome {
        Ok((_, mut plan)) => {
            plan.rejections = rejections;
            Ok(plan)
        }
        Err(over @ Infeasible::OverBudget { .. }) => Err(over.error()),
        Err(_) => Err(long_line.map_or(PlanError::NoFeasibleSweep, Infeasible::error)),
    }
}
