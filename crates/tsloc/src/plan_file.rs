//! The planning site file (`tsloc plan`): parsed into the planner's types, planned, and the
//! plan as JSON — the schema the command line and the Python bindings share.

use serde::Deserialize;
use serde_json::{Value, json};
use tsloc_solver::NoiseModel;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{Aabb, Criterion, Plan, PlanMethod, Site, Workspace, plan};

use crate::problem::{ProblemError, parse_instrument, parse_json};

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
        })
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
    Ok(PlanOutcome {
        plan: result,
        paper,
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
        "predicted": p.predicted.iter().map(|t| json!({
            "target": [t.target.x, t.target.y, t.target.z],
            "horizontal_sigma_mm": t.horizontal_sigma * 1e3,
        })).collect::<Vec<_>>(),
        "rms_horizontal_sigma_mm": p.rms_horizontal_sigma * 1e3,
        "paper_rms_horizontal_sigma_mm": outcome.paper.as_ref().map(|q| q.rms_horizontal_sigma * 1e3),
        "rejected": rejections_json(p),
    })
}
