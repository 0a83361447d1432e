//! The paper's point selection (Eq. 9–11): maximise `Σ‖Pᵢ‖² + Σ_{i<j}‖Pᵢ − Pⱼ‖²` inside the
//! workspace, by projected gradient ascent from several deterministic starts.

use nalgebra::Vector3;

use crate::plan::geometry::Workspace;
use crate::plan::site::MAX_PLAN_POINTS;

/// Points of a plan (fixed capacity).
pub type PlanPoints = heapless::Vec<Vector3<f64>, MAX_PLAN_POINTS>;

const STARTS: u64 = 24;
const ITERATIONS: u32 = 400;

/// Eq. 10.
pub fn paper_objective(points: &[Vector3<f64>]) -> f64 {
    let own: f64 = points.iter().map(|p| p.norm_squared()).sum();
    let mut pairs = 0.0;
    for (i, p) in points.iter().enumerate() {
        for q in points.iter().skip(i + 1) {
            pairs += (p - q).norm_squared();
        }
    }
    own + pairs
}

/// A small deterministic generator for the starts (SplitMix64).
fn next_unit(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The optimum of Eq. 9–11 for `n` points (n ≤ [`MAX_PLAN_POINTS`]; more are truncated).
/// The same input always gives the same points.
pub fn paper_design(workspace: &Workspace, n: usize) -> PlanPoints {
    let n = n.min(MAX_PLAN_POINTS);
    let mut best = PlanPoints::new();
    let mut best_value = f64::NEG_INFINITY;
    for start in 0..STARTS {
        let mut state = start.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ n as u64;
        let mut pts = PlanPoints::new();
        for _ in 0..n {
            let azimuth = core::f64::consts::PI * (next_unit(&mut state) - 0.5);
            let elevation = core::f64::consts::PI * (next_unit(&mut state) - 0.5);
            let dir = Vector3::new(
                libm::cos(elevation) * libm::cos(azimuth),
                libm::cos(elevation) * libm::sin(azimuth),
                libm::sin(elevation),
            );
            let _ = pts.push(workspace.project(&(workspace.centre() + dir * workspace.r)));
        }
        let step = 0.02 / (n as f64);
        for _ in 0..ITERATIONS {
            let sum: Vector3<f64> = pts.iter().sum();
            let nf = n as f64;
            let mut next = PlanPoints::new();
            for p in &pts {
                // ∂/∂Pᵢ: 2Pᵢ + 2Σ_{j≠i}(Pᵢ − Pⱼ) = 2(n + 1)Pᵢ − 2ΣP.
                let grad = p * (2.0 * (nf + 1.0)) - sum * 2.0;
                let _ = next.push(workspace.project(&(p + grad * step)));
            }
            pts = next;
        }
        let value = paper_objective(&pts);
        if value > best_value {
            best_value = value;
            best = pts;
        }
    }
    best
}
