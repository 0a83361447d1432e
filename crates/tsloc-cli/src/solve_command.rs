//! `tsloc solve`: registration problems in (one JSON object or JSON Lines), one JSON line per
//! problem out, in input order; errors are per problem and never stop the others.

use serde_json::{Value, json};
use tsloc_solver::nalgebra::{Matrix3, Matrix6, Vector3};
use tsloc_solver::{Registration, solve};

use tsloc::problem::{Problem, ProblemError};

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

/// Refuses a registration whose mapping of a target is not finite (a target so far away that
/// its station coordinates or covariance overflow): a number that cannot be computed is an
/// error, never a `null` in a result marked ok.
fn finite_targets(problem: &Problem, r: Registration) -> Result<Registration, ProblemError> {
    for (i, q) in problem.targets.iter().enumerate() {
        let (y, cov) = r.target(q);
        if !(y.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())) {
            return Err(ProblemError {
                kind: "numerical",
                message: format!(
                    "targets[{i}]: its station coordinates or covariance cannot be computed (not finite)"
                ),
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
                    kind: e.kind(),
                    message: e.to_string(),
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

/// Longest problem read, bytes: a single JSON object, or one line of JSON Lines (a problem
/// holds at most 32 points and 1 024 targets, well under this).
pub const MAX_PROBLEM_BYTES: usize = 1 << 20;

/// Solves the problems of `input` as they are read and hands each outcome to `emit`, in
/// order; memory stays bounded whatever the input's length. An input of at most
/// [`MAX_PROBLEM_BYTES`] is split as [`split_problems`] does (one object or JSON Lines); a longer
/// one must be JSON Lines, and a line longer than [`MAX_PROBLEM_BYTES`] is an error outcome for
/// that line (its bytes are skipped, not kept). Returns the number of problems and of failures.
pub fn solve_stream(
    input: impl std::io::BufRead,
    mut emit: impl FnMut(&Outcome) -> std::io::Result<()>,
) -> std::io::Result<(usize, usize)> {
    use std::io::{BufRead as _, Read as _};
    let mut input = input;
    let mut head = Vec::new();
    (&mut input)
        .take(MAX_PROBLEM_BYTES as u64 + 1)
        .read_to_end(&mut head)?;
    let mut counts = (0, 0);
    let mut deliver = |outcome: Outcome| {
        counts.0 += 1;
        counts.1 += usize::from(outcome.result.is_err());
        emit(&outcome)
    };
    if head.len() <= MAX_PROBLEM_BYTES {
        for (line, bytes) in split_problems(&head) {
            deliver(run_problem(line, bytes))?;
        }
        return Ok(counts);
    }
    let mut reader = std::io::Cursor::new(head).chain(input);
    let mut line = 0usize;
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let n = (&mut reader)
            .take(MAX_PROBLEM_BYTES as u64 + 1)
            .read_until(b'\n', &mut buf)?;
        if n == 0 {
            return Ok(counts);
        }
        line += 1;
        if buf.len() > MAX_PROBLEM_BYTES && buf.last() != Some(&b'\n') {
            // Skip the rest of the overlong line without keeping it.
            let mut skipped = Vec::new();
            loop {
                skipped.clear();
                let m = (&mut reader)
                    .take(64 * 1024)
                    .read_until(b'\n', &mut skipped)?;
                if m == 0 || skipped.last() == Some(&b'\n') {
                    break;
                }
            }
            deliver(Outcome {
                line,
                problem: None,
                result: Err(ProblemError::invalid(format!(
                    "longer than the {MAX_PROBLEM_BYTES} bytes a problem may have"
                ))),
            })?;
            continue;
        }
        if buf.iter().any(|b| !b.is_ascii_whitespace()) {
            deliver(run_problem(line, &buf))?;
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
