//! The planning site file (`tsloc plan`): parsed into the planner's types, planned, and the
//! plan as JSON — the schema the command line and the Python bindings share.

use serde::Deserialize;
use serde_json::{Value, json};
use tsloc_solver::NoiseModel;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{
    Aabb, Criterion, Plan, PlanError, PlanMethod, PredictedTarget, Site, SweepDesign, SweepPlan,
    Workspace, around_the_base, evaluate_sweep, plan, plan_sweep,
};

use crate::choice::tracking_of;
use crate::problem::{ProblemError, parse_instrument, parse_json};
use crate::site::LocalizeSection;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WorkspaceInput {
    h: Option<f64>,
    r: Option<f64>,
    z_min: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxInput {
    min: [f64; 3],
    max: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EndEffectorInput {
    half_extents: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SiteInput {
    workspace: Option<WorkspaceInput>,
    station: [f64; 3],
    instrument: Value,
    point_sigma_mm: Option<f64>,
    n: Option<usize>,
    method: Option<String>,
    targets: Vec<[f64; 3]>,
    obstacles: Option<Vec<BoxInput>>,
    end_effector: Option<EndEffectorInput>,
    localize: Option<LocalizeSection>,
    arm: Option<[f64; 3]>,
}

/// A parsed site file.
#[derive(Debug, Clone)]
pub struct SiteFile {
    /// The arm's reach.
    pub workspace: Workspace,
    /// Approximate station position, robot frame.
    pub station: Vector3<f64>,
    /// Noise model.
    pub noise: NoiseModel,
    /// Points to plan.
    pub n: usize,
    /// Planning method.
    pub method: PlanMethod,
    /// Task targets, robot frame.
    pub targets: Vec<Vector3<f64>>,
    /// Structure boxes, robot frame.
    pub obstacles: Vec<Aabb>,
    /// End-effector half extents.
    pub end_effector: Option<Vector3<f64>>,
    /// A tracking sweep to plan as well: the site file's `[localize]` keys (`sweep_speed` and
    /// `sweep_acceleration` given: a plan file has no robot to take them from; `mode` and
    /// `readings_at_rest` play no part in a plan).
    pub localize: Option<LocalizeSection>,
    /// Where the arm holds the prism before the sweep, robot frame (the tour starts at the
    /// end nearer it).
    pub arm: Option<Vector3<f64>>,
}

impl SiteFile {
    /// Parses a site file (JSON); errors name the field.
    pub fn from_json(bytes: &[u8]) -> Result<Self, ProblemError> {
        let input: SiteInput = parse_json(bytes)?;
        let defaults = Workspace::default();
        let workspace = match input.workspace {
            None => defaults,
            Some(w) => Workspace {
                h: w.h.unwrap_or(defaults.h),
                r: w.r.unwrap_or(defaults.r),
                z_min: w.z_min.unwrap_or(defaults.z_min),
            },
        };
        let method = match input.method.as_deref() {
            None => PlanMethod::TargetOptimal,
            Some(name) => PlanMethod::from_name(name).ok_or_else(|| {
                ProblemError::in_field(
                    "method",
                    format!(
                        "unknown {name:?} (expected \"target-optimal\", \"paper\" or \"paper-scored\")"
                    ),
                )
            })?,
        };
        if input.arm.is_some() && input.localize.is_none() {
            return Err(ProblemError::in_field(
                "arm",
                "is where the arm holds the prism before a sweep: give localize too",
            ));
        }
        if let Some(l) = &input.localize
            && !(3..=tsloc_solver::plan::MAX_PLAN_POINTS).contains(&l.sweep_points)
        {
            return Err(ProblemError::in_field(
                "localize.sweep_points",
                format!(
                    "{} waypoints cannot be swept (3 to {})",
                    l.sweep_points,
                    tsloc_solver::plan::MAX_PLAN_POINTS
                ),
            ));
        }
        if let Some(l) = &input.localize
            && l.line_sigma_mm.is_none()
            && input.point_sigma_mm.is_none()
        {
            // A sweep's lines share the arm's error: taken as 0, a line's samples would count
            // as independent points.
            return Err(ProblemError::in_field(
                "localize.line_sigma_mm",
                "required for a sweep when point_sigma_mm is not given",
            ));
        }
        let point_sigma_mm = input.point_sigma_mm.unwrap_or(0.0);
        Ok(Self {
            workspace,
            station: Vector3::from(input.station),
            noise: NoiseModel::new(parse_instrument(input.instrument)?, point_sigma_mm * 1e-3),
            n: input.n.unwrap_or(4),
            method,
            targets: input.targets.into_iter().map(Vector3::from).collect(),
            obstacles: input
                .obstacles
                .unwrap_or_default()
                .into_iter()
                .map(|b| Aabb::new(Vector3::from(b.min), Vector3::from(b.max)))
                .collect(),
            end_effector: input.end_effector.map(|e| Vector3::from(e.half_extents)),
            localize: input.localize,
            arm: input.arm.map(Vector3::from),
        })
    }

    /// The sweep planner's design from `localize` (`None` when the file plans no sweep).
    pub fn sweep_design(&self) -> Result<Option<SweepDesign>, ProblemError> {
        let Some(l) = self.localize else {
            return Ok(None);
        };
        let required = |value: Option<f64>, field: &str| {
            value.ok_or_else(|| {
                ProblemError::in_field(
                    field,
                    "required for a sweep in a plan file (there is no robot to take it from)",
                )
            })
        };
        let speed = required(l.sweep_speed, "localize.sweep_speed")?;
        let acceleration = required(l.sweep_acceleration, "localize.sweep_acceleration")?;
        let tracking = tracking_of(self.noise.instrument);
        let kinematic = l.kinematic(tracking, self.noise.point_sigma * 1e3);
        Ok(Some(l.sweep_design(speed, acceleration, kinematic)))
    }

    /// The solver's view of the site.
    pub fn site(&self) -> Site<'_> {
        Site {
            workspace: self.workspace,
            station: self.station,
            noise: self.noise,
            targets: &self.targets,
            obstacles: &self.obstacles,
            end_effector: self.end_effector,
        }
    }
}

/// The plan and, for comparison, the paper's plan on the same site (when it can be made).
#[derive(Debug, Clone)]
pub struct PlanOutcome {
    /// The plan asked for.
    pub plan: Plan,
    /// The paper's method on the same site.
    pub paper: Option<Plan>,
    /// The tracking sweep, when the file asks for one.
    pub sweep: Option<SweepOutcome>,
}

/// A planned sweep and, for comparison, a target-optimal static plan of as many points swept
/// in the same tour.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// The sweep planned for its path.
    pub plan: SweepPlan,
    /// The target-optimal static plan of as many points (not necessarily the file's plan:
    /// its `n` and `method` are its own) swept around the base (whatever time it takes), or why
    /// that is no sweep.
    pub static_points_swept: Result<SweepPlan, PlanError>,
    /// The time budget the sweep was planned within, s (`localize.sweep_time_budget_s`).
    pub time_budget_s: Option<f64>,
}

/// Plans a parsed site.
pub fn run_plan(file: &SiteFile) -> Result<PlanOutcome, ProblemError> {
    let site = file.site();
    let plan_of =
        |method| plan(&site, method, file.n).map_err(|e| ProblemError::new("plan", e.to_string()));
    let result = plan_of(file.method)?;
    let paper = if file.method == PlanMethod::Paper {
        None
    } else {
        plan_of(PlanMethod::Paper).ok()
    };
    let sweep = match file.sweep_design()? {
        None => None,
        Some(design) => {
            let planned = plan_sweep(&site, &design, file.arm)
                .map_err(|e| ProblemError::new("plan", format!("the sweep: {e}")))?;
            // The static plan of as many points as the sweep has (the file's own plan where it
            // is that one), swept in the same tour whatever time it takes.
            let same = file.method == PlanMethod::TargetOptimal && file.n == design.waypoints;
            let static_points = if same {
                Ok(result.clone())
            } else {
                plan(&site, PlanMethod::TargetOptimal, design.waypoints)
            };
            let static_points_swept = static_points.and_then(|points| {
                let toured = around_the_base(&points.points, file.arm);
                let unbounded = SweepDesign {
                    time_budget_s: None,
                    ..design
                };
                evaluate_sweep(&site, &unbounded, &toured, file.arm)
            });
            Some(SweepOutcome {
                plan: planned,
                static_points_swept,
                time_budget_s: design.time_budget_s,
            })
        }
    };
    Ok(PlanOutcome {
        plan: result,
        paper,
        sweep,
    })
}

fn rejections_json(plan: &Plan) -> Value {
    let mut map = serde_json::Map::new();
    map.insert("examined".into(), json!(plan.rejections.examined));
    for c in Criterion::ALL {
        map.insert(c.name().into(), json!(plan.rejections.by(c)));
    }
    Value::Object(map)
}

/// The JSON report.
pub fn plan_json(outcome: &PlanOutcome) -> Value {
    let p = &outcome.plan;
    json!({
        "ok": true,
        "method": p.method.name(),
        "points": p.points.iter().map(|q| [q.x, q.y, q.z]).collect::<Vec<_>>(),
        "predicted": predicted_json(&p.predicted),
        "rms_horizontal_sigma_mm": p.rms_horizontal_sigma * 1e3,
        "paper_rms_horizontal_sigma_mm": outcome.paper.as_ref().map(|q| q.rms_horizontal_sigma * 1e3),
        "rejected": rejections_json(p),
        "sweep": outcome.sweep.as_ref().map(sweep_json),
    })
}

/// Each target with its predicted horizontal 1σ, as JSON.
fn predicted_json(predicted: &[PredictedTarget]) -> Vec<Value> {
    predicted
        .iter()
        .map(|t| {
            json!({
                "target": [t.target.x, t.target.y, t.target.z],
                "horizontal_sigma_mm": t.horizontal_sigma * 1e3,
            })
        })
        .collect()
}

/// A planned sweep as JSON.
fn sweep_json(outcome: &SweepOutcome) -> Value {
    let p = &outcome.plan;
    json!({
        "waypoints": p.waypoints.iter().map(|q| [q.x, q.y, q.z]).collect::<Vec<_>>(),
        "predicted": predicted_json(&p.predicted),
        "rms_horizontal_sigma_mm": p.rms_horizontal_sigma * 1e3,
        "time_offset_sigma_ms": p.time_offset_sigma * 1e3,
        "angle_lag_sigma_ms": (p.angle_lag_sigma > 0.0).then_some(p.angle_lag_sigma * 1e3),
        "samples": p.samples,
        "duration_s": p.duration_s,
        "nearest_range_m": p.nearest_range,
        "static_points_swept_rms_horizontal_sigma_mm": outcome
            .static_points_swept
            .as_ref()
            .ok()
            .map(|q| q.rms_horizontal_sigma * 1e3),
        "static_points_swept_duration_s": outcome
            .static_points_swept
            .as_ref()
            .ok()
            .map(|q| q.duration_s),
        "time_budget_s": outcome.time_budget_s,
        "static_points_swept_refused": outcome
            .static_points_swept
            .as_ref()
            .err()
            .map(ToString::to_string),
    })
}
