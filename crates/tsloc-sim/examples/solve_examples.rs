//! Writes the example inputs of `tsloc solve` (examples/solve/) from seeded simulations:
//! `cargo run -p tsloc-sim --example solve_examples -- examples/solve`.

use serde_json::{Value, json};
use tsloc_sim::SimRng;
use tsloc_sim::geometry::{
    PAPER_DESIGN_4, PAPER_DESIGN_6, PAPER_L_LAYOUT, points, robot_pose, target_ring,
};
use tsloc_sim::measure::observe;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{InstrumentModel, NoiseModel};

/// One example problem to simulate.
struct Example<'a> {
    design: &'a [[f64; 3]],
    psi_deg: f64,
    method: &'a str,
    /// The instrument as written in the file, and as simulated.
    instrument: (Value, InstrumentModel),
    /// A 15 mm gross error on this point.
    blunder: Option<usize>,
    /// Give station coordinates instead of polar observations.
    cartesian: bool,
    seed: u64,
}

fn problem(e: Example<'_>) -> Value {
    let Example {
        design,
        psi_deg,
        method,
        instrument: (instrument, model),
        blunder,
        cartesian,
        seed,
    } = e;
    let noise = NoiseModel::new(model, 0.5e-3);
    let pose = robot_pose(10.0, 0.3, psi_deg.to_radians());
    let mut rng = SimRng::new(seed);
    let pts: Vec<Value> = points(design)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut y = pose.transform_point(p);
            if blunder == Some(i) {
                y += Vector3::new(0.009, -0.010, 0.006); // 15 mm: the neighbour's prism
            }
            let obs = observe(&y, &noise, &mut rng).expect("point away from the station");
            let robot = [p.x, p.y, p.z];
            if cartesian {
                let m = obs.to_cartesian();
                json!({"robot": robot, "station": [m.x, m.y, m.z]})
            } else {
                json!({"robot": robot, "polar": {"hz": obs.hz, "v": obs.v, "sd": obs.sd}})
            }
        })
        .collect();
    let targets: Vec<[f64; 3]> = target_ring(20.0, 4, 1.0)
        .iter()
        .map(|q| [q.x, q.y, q.z])
        .collect();
    json!({"instrument": instrument, "point_sigma_mm": 0.5, "method": method, "points": pts, "targets": targets})
}

fn main() -> std::io::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "examples/solve".into());
    let pos = || (json!("pos150"), InstrumentModel::POS150);
    let ts16 = || {
        let spec =
            json!({"angle_sigma_arcsec": 1.0, "distance_sigma_mm": 1.0, "distance_sigma_ppm": 1.5});
        (spec, InstrumentModel::TS16)
    };
    let base = |design, psi_deg, method, seed| Example {
        design,
        psi_deg,
        method,
        instrument: pos(),
        blunder: None,
        cartesian: false,
        seed,
    };
    let single = problem(base(&PAPER_DESIGN_4, 180.0, "ml", 1));
    std::fs::write(
        format!("{dir}/paper-design-facing.json"),
        serde_json::to_string_pretty(&single)? + "\n",
    )?;
    let lines = [
        problem(base(&PAPER_DESIGN_4, 90.0, "ml", 2)),
        problem(Example {
            blunder: Some(3),
            ..base(&PAPER_DESIGN_6, 90.0, "ml", 3)
        }),
        problem(Example {
            blunder: Some(3),
            ..base(&PAPER_DESIGN_6, 90.0, "sum-of-norms", 3)
        }),
        problem(base(&PAPER_L_LAYOUT, 90.0, "three-point", 4)),
        problem(base(&PAPER_L_LAYOUT, 90.0, "three-point-gs", 4)),
        problem(Example {
            instrument: ts16(),
            cartesian: true,
            ..base(&PAPER_DESIGN_4, 180.0, "paper-lsq", 5)
        }),
        problem(Example {
            instrument: ts16(),
            cartesian: true,
            ..base(&PAPER_DESIGN_4, 180.0, "kabsch", 5)
        }),
    ];
    let body: String = lines.iter().map(|v| v.to_string() + "\n").collect();
    std::fs::write(format!("{dir}/batch.jsonl"), body)?;
    Ok(())
}
