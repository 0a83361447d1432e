//! `tsloc._native`: the Rust side of the `tsloc` Python package. Problems, plans and GSI files go
//! through the same parsers and JSON schemas as `tsloc solve`, `tsloc plan --json` and
//! `tsloc gsi --json` (the strings cross the boundary as JSON; `tsloc/__init__.py` turns them
//! into dicts); the drop-in for compas_mobile_robot_reloc takes coordinate lists directly.
//! Nothing panics across the boundary: every refusal is a `ValueError` subclass.

use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use serde_json::{Value, json};
use tsloc::outcome::{Outcome, outcome_json};
use tsloc::problem::{Problem, ProblemError};
use tsloc_solver::nalgebra::{Matrix3, Rotation3, Vector3};
use tsloc_solver::{InstrumentModel, Method, NoiseModel, PointPair, SolverConfig, StationPoint};

create_exception!(
    _native,
    SolveError,
    PyValueError,
    "A registration the solver refused; `kind`, `field` and `point` say why and where."
);

/// Largest GSI file read, bytes (as `tsloc gsi`).
const MAX_GSI_BYTES: u64 = 32 * 1024 * 1024;

/// One problem (a JSON object, the `tsloc solve` schema) solved: the result or the error
/// object, as JSON.
#[pyfunction]
fn solve_json(problem: &str) -> String {
    outcome_json(&tsloc::outcome::run_problem(1, problem.as_bytes())).to_string()
}

/// One planning site file (the `tsloc plan` schema) planned: the plan or the error object, as
/// JSON.
#[pyfunction]
fn plan_json(site: &str) -> String {
    match tsloc::plan_file::SiteFile::from_json(site.as_bytes())
        .and_then(|file| tsloc::plan_file::run_plan(&file))
    {
        Ok(outcome) => tsloc::plan_file::plan_json(&outcome).to_string(),
        Err(e) => error_json(&e).to_string(),
    }
}

/// The error object of a refused problem or plan.
fn error_json(e: &ProblemError) -> Value {
    json!({"ok": false, "kind": e.kind, "error": e.message, "field": e.field, "point": e.point})
}

/// Every block of a GSI file, as the `tsloc gsi --json` records (a JSON array).
#[pyfunction]
fn read_gsi_json(path: &str) -> PyResult<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| PyOSError::new_err(format!("{path}: {e}")))?;
    let mut data = Vec::new();
    file.take(MAX_GSI_BYTES + 1)
        .read_to_end(&mut data)
        .map_err(|e| PyOSError::new_err(format!("{path}: {e}")))?;
    if data.len() as u64 > MAX_GSI_BYTES {
        return Err(PyValueError::new_err(format!(
            "{path}: larger than the {MAX_GSI_BYTES} bytes a GSI file may have"
        )));
    }
    let records: Vec<Value> = tsloc_station::gsi::blocks(&data)
        .map(|b| tsloc::gsi_json::block_json(&b))
        .collect();
    Ok(Value::Array(records).to_string())
}

fn vectors(name: &str, points: &[[f64; 3]]) -> PyResult<Vec<Vector3<f64>>> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v = Vector3::from(*p);
            if v.iter().all(|x| x.is_finite()) {
                Ok(v)
            } else {
                Err(PyValueError::new_err(format!("{name}[{i}]: not finite")))
            }
        })
        .collect()
}

/// The RCS and WCS points of a fit, checked to pair up and to be finite.
#[allow(clippy::type_complexity)]
fn pairs(rcs: &[[f64; 3]], wcs: &[[f64; 3]]) -> PyResult<(Vec<Vector3<f64>>, Vec<Vector3<f64>>)> {
    if rcs.len() != wcs.len() {
        return Err(PyValueError::new_err(format!(
            "{} RCS points but {} WCS points: they must pair up",
            rcs.len(),
            wcs.len()
        )));
    }
    Ok((vectors("rcs_coords", rcs)?, vectors("wcs_coords", wcs)?))
}

fn refused(e: &tsloc_solver::SolveError) -> PyErr {
    SolveError::new_err((e.kind(), e.to_string(), e.point()))
}

/// The rigid least-squares fit of `wcs ≈ R·rcs + t` (unweighted, the global minimum of the
/// compas_mobile_robot_reloc objective): origin (t), x axis, y axis (the first two columns of
/// R) and the objective's value at the minimum.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn rigid_fit(
    rcs: Vec<[f64; 3]>,
    wcs: Vec<[f64; 3]>,
) -> PyResult<([f64; 3], [f64; 3], [f64; 3], f64)> {
    let (robot, station) = pairs(&rcs, &wcs)?;
    let (r, t) = tsloc_solver::rigid_fit(&robot, &station).map_err(|e| refused(&e))?;
    let cost = robot
        .iter()
        .zip(&station)
        .map(|(p, m)| (r * p + t - m).norm_squared())
        .sum();
    let m = r.matrix();
    Ok((
        [t.x, t.y, t.z],
        [m[(0, 0)], m[(1, 0)], m[(2, 0)]],
        [m[(0, 1)], m[(1, 1)], m[(2, 1)]],
        cost,
    ))
}

/// A frame from three points as COMPAS builds one (`Frame.from_points`): the first the origin,
/// x towards the second, the xy-plane through the third (Gram–Schmidt).
fn frame_from_points(p: &[Vector3<f64>; 3]) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    let x = (p[1] - p[0]).try_normalize(1e-300)?;
    let z = x.cross(&(p[2] - p[0])).try_normalize(1e-300)?;
    let y = z.cross(&x);
    Some((
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])),
        p[0],
    ))
}

/// The three-point method as compas_mobile_robot_reloc computes it: the transformation from
/// the frame of the three RCS points to the frame of the three WCS points, applied to the world
/// XY frame.
fn three_point(
    rcs: &[Vector3<f64>; 3],
    wcs: &[Vector3<f64>; 3],
) -> PyResult<(Rotation3<f64>, Vector3<f64>)> {
    let collinear = |which: &str| {
        SolveError::new_err((
            "degenerate",
            format!("the three {which} points are collinear or coincide: they define no frame"),
            None::<usize>,
        ))
    };
    let (r_rcs, o_rcs) = frame_from_points(rcs).ok_or_else(|| collinear("RCS"))?;
    let (r_wcs, o_wcs) = frame_from_points(wcs).ok_or_else(|| collinear("WCS"))?;
    let r = r_wcs * r_rcs.inverse();
    Ok((r, o_wcs - r * o_rcs))
}

fn three(name: &str, points: &[[f64; 3]]) -> PyResult<[Vector3<f64>; 3]> {
    let v = vectors(name, points)?;
    <[Vector3<f64>; 3]>::try_from(v).map_err(|v| {
        PyValueError::new_err(format!("{name}: exactly three points, got {}", v.len()))
    })
}

/// The three-point frame (origin, x axis, y axis).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn three_point_frame(
    rcs: Vec<[f64; 3]>,
    wcs: Vec<[f64; 3]>,
) -> PyResult<([f64; 3], [f64; 3], [f64; 3])> {
    let (r, t) = three_point(&three("rcs_coords", &rcs)?, &three("wcs_coords", &wcs)?)?;
    let m = r.matrix();
    Ok((
        [t.x, t.y, t.z],
        [m[(0, 0)], m[(1, 0)], m[(2, 0)]],
        [m[(0, 1)], m[(1, 1)], m[(2, 1)]],
    ))
}

/// The three-point frame's 6×6 covariance over (δθ, δt) (rad², unit²), for WCS coordinates
/// with `sigma` (1σ per axis, the coordinates' unit): the linearised propagation through the
/// construction (central differences), as tsloc reports it for the paper's methods.
#[pyfunction]
fn three_point_covariance(
    rcs: Vec<[f64; 3]>,
    wcs: Vec<[f64; 3]>,
    sigma: f64,
) -> PyResult<Vec<Vec<f64>>> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(PyValueError::new_err(format!(
            "sigma {sigma} must be a positive number"
        )));
    }
    let (rcs, wcs) = (three("rcs_coords", &rcs)?, three("wcs_coords", &wcs)?);
    let (r0, t0) = three_point(&rcs, &wcs)?;
    let scale = wcs.iter().map(|p| p.norm()).fold(1.0, f64::max);
    let h = 1e-6 * scale;
    let mut jacobian = [[0.0; 9]; 6];
    for k in 0..9 {
        let shifted = |d: f64| -> PyResult<[f64; 6]> {
            let mut w = wcs;
            w[k / 3][k % 3] += d;
            let (r, t) = three_point(&rcs, &w)?;
            let dtheta = (r * r0.inverse()).scaled_axis();
            let dt = t - t0;
            Ok([dtheta.x, dtheta.y, dtheta.z, dt.x, dt.y, dt.z])
        };
        let (plus, minus) = (shifted(h)?, shifted(-h)?);
        for i in 0..6 {
            jacobian[i][k] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    Ok((0..6)
        .map(|i| {
            (0..6)
                .map(|j| {
                    (0..9).map(|k| jacobian[i][k] * jacobian[j][k]).sum::<f64>() * sigma * sigma
                })
                .collect()
        })
        .collect())
}

/// The rigid fit with tsloc's maximum-likelihood solver (no blunder is removed: the estimate is
/// the least-squares one), WCS coordinates with `sigma` (1σ per axis, metres once scaled by
/// `unit_m`): the `tsloc solve` result object as JSON, lengths in metres.
#[pyfunction]
fn rigid_fit_with_covariance(
    rcs: Vec<[f64; 3]>,
    wcs: Vec<[f64; 3]>,
    sigma: f64,
    unit_m: f64,
) -> PyResult<String> {
    if !(unit_m.is_finite() && unit_m > 0.0) {
        return Err(PyValueError::new_err(format!(
            "unit_m {unit_m} must be a positive number"
        )));
    }
    let sigma_m = sigma * unit_m;
    if !(sigma_m.is_finite() && sigma_m > 0.0) {
        return Err(PyValueError::new_err(format!(
            "sigma {sigma} must be a positive number"
        )));
    }
    let (robot, station) = pairs(&rcs, &wcs)?;
    let points: Vec<PointPair> = robot
        .iter()
        .zip(&station)
        .map(|(p, m)| PointPair {
            robot: p * unit_m,
            station: StationPoint::WithCovariance {
                position: m * unit_m,
                covariance: Matrix3::identity() * sigma_m * sigma_m,
            },
        })
        .collect();
    // The given covariance is all the noise there is: no instrument term, no point term.
    let mut config = SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, 0.0));
    config.reject_blunders = false;
    let problem = Problem {
        method: Method::Ml,
        config,
        points,
        targets: Vec::new(),
    };
    let result = tsloc_solver::solve(&problem.points, problem.method, &problem.config)
        .map_err(|e| refused(&e))?;
    Ok(outcome_json(&Outcome {
        line: 1,
        problem: Some(problem),
        result: Ok(result),
    })
    .to_string())
}

/// The Rust side of the `tsloc` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SolveError", m.py().get_type::<SolveError>())?;
    m.add_function(wrap_pyfunction!(solve_json, m)?)?;
    m.add_function(wrap_pyfunction!(plan_json, m)?)?;
    m.add_function(wrap_pyfunction!(read_gsi_json, m)?)?;
    m.add_function(wrap_pyfunction!(rigid_fit, m)?)?;
    m.add_function(wrap_pyfunction!(three_point_frame, m)?)?;
    m.add_function(wrap_pyfunction!(three_point_covariance, m)?)?;
    m.add_function(wrap_pyfunction!(rigid_fit_with_covariance, m)?)?;
    Ok(())
}
