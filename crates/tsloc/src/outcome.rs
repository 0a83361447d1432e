//! One registration problem solved, and its result as JSON: the schema `tsloc solve` writes
//! and the Python bindings return.

use serde_json::{Value, json};
use tsloc_solver::nalgebra::{Matrix3, Matrix6, Vector3};
use tsloc_solver::{Registration, solve};

use crate::problem::{Problem, ProblemError};

/// The outcome of one input problem.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// 1-based line of the problem in the input (1 for a single multi-line object).
    pub line: usize,
    /// The parsed problem, when parsing succeeded.
    pub problem: Option<Problem>,
    /// The registration, or why there is none.
    pub result: Result<Registration, ProblemError>,
}

/// Refuses a registration whose mapping of a target is not finite (a target so far away that
/// its station coordinates or covariance overflow): a number that cannot be computed is an
/// error, never a `null` in a result marked ok.
fn finite_targets(problem: &Problem, r: Registration) -> Result<Registration, ProblemError> {
    for (i, q) in problem.targets.iter().enumerate() {
        let (y, cov) = r.target(q);
        if !(y.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())) {
            return Err(ProblemError {
                field: Some(format!("targets[{i}]")),
                ..ProblemError::new(
                    "numerical",
                    format!(
                        "targets[{i}]: its station coordinates or covariance cannot be computed (not finite)"
                    ),
                )
            });
        }
    }
    Ok(r)
}

/// Parses and solves one problem.
pub fn run_problem(line: usize, bytes: &[u8]) -> Outcome {
    match Problem::from_json(bytes) {
        Err(e) => Outcome {
            line,
            problem: None,
            result: Err(e),
        },
        Ok(problem) => {
            let result = solve(&problem.points, problem.method, &problem.config)
                .map_err(|e| ProblemError {
                    point: e.point(),
                    field: e.point().map(|i| format!("points[{i}]")),
                    ..ProblemError::new(e.kind(), e.to_string())
                })
                .and_then(|r| finite_targets(&problem, r));
            Outcome {
                line,
                problem: Some(problem),
                result,
            }
        }
    }
}

fn rows3(m: &Matrix3<f64>) -> Value {
    json!(
        (0..3)
            .map(|i| (0..3).map(|j| m[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

fn rows6(m: &Matrix6<f64>) -> Value {
    json!(
        (0..6)
            .map(|i| (0..6).map(|j| m[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

/// The JSON object of one outcome, as documented in the README.
pub fn outcome_json(outcome: &Outcome) -> Value {
    let (problem, r) = match (&outcome.problem, &outcome.result) {
        (_, Err(e)) => {
            return json!({"ok": false, "line": outcome.line, "kind": e.kind,
                          "error": format!("line {}: {}", outcome.line, e.message),
                          "field": e.field, "point": e.point});
        }
        (Some(p), Ok(r)) => (p, r),
        (None, Ok(_)) => {
            return json!({"ok": false, "line": outcome.line, "kind": "internal", "error": "no problem"});
        }
    };
    let rotation = r
        .paper_axes
        .unwrap_or_else(|| r.pose.pose.rotation().into_inner());
    let targets: Vec<Value> = problem
        .targets
        .iter()
        .map(|q| {
            let (y, cov) = r.target(q);
            json!({"robot": vec3(q), "station": vec3(&y), "covariance": rows3(&cov),
                   "horizontal_sigma_mm": tsloc_solver::horizontal_sigma(&cov) * 1e3})
        })
        .collect();
    let local_tests: Vec<Value> = r
        .points
        .iter()
        .map(|p| match p.local_test {
            Some(t) => json!({"statistic": t.statistic, "dof": t.dof, "p_value": t.p_value}),
            None => Value::Null,
        })
        .collect();
    json!({
        "ok": true,
        "method": r.method.name(),
        "rotation": rows3(&rotation),
        "translation": vec3(r.pose.pose.translation()),
        "covariance": rows6(&r.pose.covariance),
        "sigma0": r.fit.sigma0(),
        "variance_factor": r.fit.variance_factor(),
        "chi2": r.fit.chi2,
        "dof": r.fit.dof,
        "p_value": r.fit.p_value,
        "global_test_passed": r.fit.passed,
        "residuals": r.points.iter().map(|p| vec3(&p.residual)).collect::<Vec<_>>(),
        "local_tests": local_tests,
        "rejected": r.rejected().collect::<Vec<_>>(),
        "iterations": r.iterations,
        "targets": targets,
    })
}
