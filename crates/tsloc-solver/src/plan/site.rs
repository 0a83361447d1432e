//! The planning problem — workspace, approximate station, noise, targets, obstacles — its
//! validation, and the feasibility criteria every measurement point must meet.

use core::fmt;

use nalgebra::Vector3;

use crate::noise::NoiseModel;
use crate::plan::geometry::{Aabb, Workspace};

/// Most targets a plan evaluates.
pub const MAX_TARGETS: usize = 64;
/// Most obstacle boxes a plan considers.
pub const MAX_OBSTACLES: usize = 1024;
/// Most points a plan chooses.
pub const MAX_PLAN_POINTS: usize = 16;
/// Station samples one line of a sweep may have in its prediction (its memory is on the
/// stack: about 130 bytes a sample).
pub const MAX_LINE_SAMPLES: usize = 1024;

/// One feasibility criterion of a measurement point (the paper's five plus line of sight).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Criterion {
    /// z > z_min: above the ground.
    AboveGround,
    /// x > 0: in front of the robot.
    InFront,
    /// Inside the reach sphere.
    InReach,
    /// The end-effector box does not touch any obstacle.
    NoCollision,
    /// No obstacle between the arm base (0, 0, h) and the point.
    ArmClear,
    /// No obstacle between the prism and the total station.
    LineOfSight,
}

impl Criterion {
    /// Every criterion, in the order they are checked.
    pub const ALL: [Criterion; 6] = [
        Criterion::AboveGround,
        Criterion::InFront,
        Criterion::InReach,
        Criterion::NoCollision,
        Criterion::ArmClear,
        Criterion::LineOfSight,
    ];

    /// Its position in [`Criterion::ALL`] (the declaration order).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Stable kebab-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Criterion::AboveGround => "above-ground",
            Criterion::InFront => "in-front",
            Criterion::InReach => "in-reach",
            Criterion::NoCollision => "no-collision",
            Criterion::ArmClear => "arm-clear",
            Criterion::LineOfSight => "line-of-sight",
        }
    }
}

/// How many candidates each criterion rejected (each candidate counts for the first it fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RejectionCounts {
    /// Candidates examined.
    pub examined: u32,
    /// Rejections, indexed like [`Criterion::ALL`].
    pub rejected: [u32; 6],
}

impl RejectionCounts {
    /// Rejections by one criterion.
    pub fn by(&self, criterion: Criterion) -> u32 {
        self.rejected.get(criterion.index()).copied().unwrap_or(0)
    }

    pub(crate) fn record(&mut self, outcome: Result<(), Criterion>) {
        self.examined = self.examined.saturating_add(1);
        if let Err(c) = outcome
            && let Some(slot) = self.rejected.get_mut(c.index())
        {
            *slot = slot.saturating_add(1);
        }
    }
}

/// Which input of a planning problem was bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum PlanField {
    /// `workspace.h`.
    WorkspaceH,
    /// `workspace.r`.
    WorkspaceR,
    /// `workspace.z_min`.
    WorkspaceZMin,
    /// `station`.
    Station,
    /// `targets[i]`.
    Target,
    /// `obstacles[i]`.
    Obstacle,
    /// `end_effector.half_extents`.
    EndEffector,
    /// `n`.
    Count,
    /// The noise model.
    Noise,
    /// A sweep's speed.
    SweepSpeed,
    /// A sweep's acceleration.
    SweepAcceleration,
    /// The station's tracking rate.
    SweepRate,
    /// The nearest a sweep may come to the station (LOCK's minimum range).
    LockMinRange,
    /// The clearance a sweep keeps from the base's vertical axis.
    ColumnRadius,
    /// The most time a sweep's lines may take in motion.
    SweepTimeBudget,
    /// The kinematic fit's model (its noise, sigmas and test level).
    Kinematic,
}

impl PlanField {
    /// The field's name in the site file.
    pub const fn name(self) -> &'static str {
        match self {
            PlanField::WorkspaceH => "workspace.h",
            PlanField::WorkspaceR => "workspace.r",
            PlanField::WorkspaceZMin => "workspace.z_min",
            PlanField::Station => "station",
            PlanField::Target => "targets",
            PlanField::Obstacle => "obstacles",
            PlanField::EndEffector => "end_effector.half_extents",
            PlanField::Count => "n",
            PlanField::Noise => "instrument / point_sigma_mm",
            PlanField::SweepSpeed => "localize.sweep_speed",
            PlanField::SweepAcceleration => "localize.sweep_acceleration",
            PlanField::SweepRate => "localize.rate_hz",
            PlanField::LockMinRange => "localize.lock_min_range_m",
            PlanField::ColumnRadius => "localize.column_radius_m",
            PlanField::SweepTimeBudget => "localize.sweep_time_budget_s",
            PlanField::Kinematic => "localize (the tracking fit's model)",
        }
    }
}

/// Why no plan could be made.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum PlanError {
    /// A field is not finite or out of its range; `index` for list fields.
    Invalid {
        /// The field.
        field: PlanField,
        /// Index within a list field.
        index: Option<usize>,
    },
    /// The approximate station lies inside the arm's reach sphere.
    StationInsideWorkspace,
    /// `n` is outside 3..=[`MAX_PLAN_POINTS`].
    ImpossibleCount {
        /// The requested number of points.
        n: usize,
    },
    /// A list is longer than its fixed capacity.
    TooMany {
        /// The field.
        field: PlanField,
        /// Its capacity.
        capacity: usize,
    },
    /// Fewer feasible points exist than requested (or, in a repair search, none within the
    /// search bound around point `point`).
    NoFeasiblePoint {
        /// The point that could not be placed.
        point: usize,
        /// Largest search radius tried, metres (0 for the candidate grid).
        radius: f64,
    },
    /// The chosen points leave the pose unobservable (singular information).
    Degenerate,
    /// No set of the feasible candidates gives a sweep whose every line keeps the criteria,
    /// the LOCK range and the column's clearance, and shows the pose and the time offset.
    NoFeasibleSweep,
    /// A sweep's line would give more station samples than the prediction holds.
    SweepTooLong {
        /// The line (1 from the first waypoint to the second).
        line: usize,
        /// Its samples.
        samples: usize,
    },
    /// The sweep (when planned, the shortest clear one found) takes longer in motion than the
    /// time budget.
    SweepOverBudget {
        /// The shortest of them, seconds.
        duration_s: f64,
        /// The budget, seconds.
        budget_s: f64,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PlanError::Invalid {
                field,
                index: Some(i),
            } => {
                write!(f, "{}[{i}]: not finite or out of range", field.name())
            }
            PlanError::Invalid { field, index: None } => {
                write!(f, "{}: not finite or out of range", field.name())
            }
            PlanError::StationInsideWorkspace => {
                write!(f, "station: lies inside the arm's reach sphere")
            }
            PlanError::ImpossibleCount { n } => {
                write!(
                    f,
                    "n: {n} points cannot be planned (3 to {MAX_PLAN_POINTS})"
                )
            }
            PlanError::TooMany { field, capacity } => {
                write!(f, "{}: more than {capacity} entries", field.name())
            }
            PlanError::NoFeasiblePoint { point, radius } if radius > 0.0 => write!(
                f,
                "no feasible position for point {point} within {radius:.2} m of the desired one"
            ),
            PlanError::NoFeasiblePoint { point, .. } => {
                write!(
                    f,
                    "only {point} feasible candidate position(s) exist in the workspace"
                )
            }
            PlanError::Degenerate => write!(f, "the feasible points leave the pose unobservable"),
            PlanError::NoFeasibleSweep => write!(
                f,
                "no sweep through the feasible points keeps every line clear (reach, obstacles, \
                 line of sight, LOCK's minimum range, the column) and shows the time offset"
            ),
            PlanError::SweepTooLong { line, samples } => write!(
                f,
                "the sweep's line {line} would give {samples} station samples, more than the \
                 prediction's {MAX_LINE_SAMPLES}: a faster sweep, a lower rate or nearer \
                 waypoints"
            ),
            PlanError::SweepOverBudget {
                duration_s,
                budget_s,
            } => write!(
                f,
                "{duration_s:.1} s in motion (when planned, the shortest clear sweep found), \
                 more than localize.sweep_time_budget_s = {budget_s:.1} s: a larger budget, a \
                 faster sweep or fewer waypoints"
            ),
        }
    }
}

impl core::error::Error for PlanError {}

/// Everything the planner knows about a setup, in the robot base frame.
#[derive(Debug, Clone, Copy)]
pub struct Site<'a> {
    /// The arm's reach.
    pub workspace: Workspace,
    /// Approximate position of the total station, metres.
    pub station: Vector3<f64>,
    /// Instrument and prism/arm model.
    pub noise: NoiseModel,
    /// The task's target points.
    pub targets: &'a [Vector3<f64>],
    /// The structure, as boxes.
    pub obstacles: &'a [Aabb],
    /// Half extents of the end-effector's bounding box (with the prism); `None` for a point.
    pub end_effector: Option<Vector3<f64>>,
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Site<'_> {
    /// Checks every input and names the first bad one.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field, index| Err(PlanError::Invalid { field, index });
        let w = &self.workspace;
        if !w.h.is_finite() {
            return bad(PlanField::WorkspaceH, None);
        }
        if !(w.r > 0.0 && w.r.is_finite()) {
            return bad(PlanField::WorkspaceR, None);
        }
        if !(w.z_min.is_finite() && w.z_min < w.h + w.r) {
            return bad(PlanField::WorkspaceZMin, None);
        }
        if self.noise.validate().is_err() {
            return bad(PlanField::Noise, None);
        }
        if !finite(&self.station) {
            return bad(PlanField::Station, None);
        }
        if (self.station - w.centre()).norm() <= w.r {
            return Err(PlanError::StationInsideWorkspace);
        }
        if self.targets.is_empty() {
            return bad(PlanField::Target, None);
        }
        if self.targets.len() > MAX_TARGETS {
            return Err(PlanError::TooMany {
                field: PlanField::Target,
                capacity: MAX_TARGETS,
            });
        }
        if let Some(i) = self.targets.iter().position(|t| !finite(t)) {
            return bad(PlanField::Target, Some(i));
        }
        if self.obstacles.len() > MAX_OBSTACLES {
            return Err(PlanError::TooMany {
                field: PlanField::Obstacle,
                capacity: MAX_OBSTACLES,
            });
        }
        if let Some(i) = self.obstacles.iter().position(|b| !b.is_valid()) {
            return bad(PlanField::Obstacle, Some(i));
        }
        if let Some(h) = self.end_effector
            && !(finite(&h) && h.iter().all(|x| *x >= 0.0))
        {
            return bad(PlanField::EndEffector, None);
        }
        Ok(())
    }

    /// The first criterion a prism position `p` fails, checked in [`Criterion::ALL`] order.
    pub fn check(&self, p: &Vector3<f64>) -> Result<(), Criterion> {
        let w = &self.workspace;
        if !(p.z > w.z_min) {
            return Err(Criterion::AboveGround);
        }
        if !(p.x > 0.0) {
            return Err(Criterion::InFront);
        }
        if !((p - w.centre()).norm() <= w.r) {
            return Err(Criterion::InReach);
        }
        let tool = Aabb::around(p, &self.end_effector.unwrap_or_else(Vector3::zeros));
        if self.obstacles.iter().any(|b| b.overlaps(&tool)) {
            return Err(Criterion::NoCollision);
        }
        let base = w.centre();
        if self
            .obstacles
            .iter()
            .any(|b| b.intersects_segment(&base, p))
        {
            return Err(Criterion::ArmClear);
        }
        if self
            .obstacles
            .iter()
            .any(|b| b.intersects_segment(p, &self.station))
        {
            return Err(Criterion::LineOfSight);
        }
        Ok(())
    }
}
