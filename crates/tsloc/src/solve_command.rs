//! `tsloc solve`: registration problems in (one JSON object or JSON Lines), one JSON line per
//! problem out, in input order; errors are per problem and never stop the others.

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

/// Splits the input into problems: the whole input when it is exactly one JSON value (a
/// pretty-printed object), otherwise one problem per non-blank line (JSON Lines).
pub fn split_problems(input: &[u8]) -> Vec<(usize, &[u8])> {
    let mut stream =
        serde_json::Deserializer::from_slice(input).into_iter::<serde::de::IgnoredAny>();
    let single = matches!(stream.next(), Some(Ok(_))) && stream.next().is_none();
    if single {
        return vec![(1, input)];
    }
    input
        .split(|b| *b == b'\n')
        .enumerate()
        .filter(|(_, line)| line.iter().any(|b| !b.is_ascii_whitespace()))
        .map(|(i, line)| (i + 1, line))
        .collect()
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
            let result =
                solve(&problem.points, problem.method, &problem.config).map_err(|e| ProblemError {
                    kind: e.kind(),
                    message: e.to_string(),
                });
            Outcome {
                line,
                problem: Some(problem),
                result,
            }
        }
    }
}

/// Solves every problem of the input, in order.
pub fn run_all(input: &[u8]) -> Vec<Outcome> {
    split_problems(input)
        .into_iter()
        .map(|(line, bytes)| run_problem(line, bytes))
        .collect()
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

/// Horizontal 1σ (√(Σxx + Σyy)) of a 3×3 covariance, metres.
pub fn horizontal_sigma(cov: &Matrix3<f64>) -> f64 {
    (cov[(0, 0)] + cov[(1, 1)]).max(0.0).sqrt()
}

/// The JSON object of one outcome, as documented in the README.
pub fn outcome_json(outcome: &Outcome) -> Value {
    let (problem, r) = match (&outcome.problem, &outcome.result) {
        (_, Err(e)) => {
            return json!({"ok": false, "line": outcome.line, "kind": e.kind,
                          "error": format!("line {}: {}", outcome.line, e.message)});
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
                   "horizontal_sigma_mm": horizontal_sigma(&cov) * 1e3})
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
