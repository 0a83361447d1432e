//! Site geometry for studies: where the robot stands relative to the station, target rings,
//! and the reference point designs.

use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::{Base, Pose, Station};

/// Height of the station's trunnion axis above the floor the robot stands on, metres.
pub const STATION_HEIGHT: f64 = 1.5;

/// The robot base pose in the station frame for a base at horizontal distance `distance` (m)
/// in the station's Hz direction `bearing` (rad), with the robot's x axis at `psi` (rad) from
/// the line of sight: ψ = 90° side-on, ψ = 180° facing the instrument.
pub fn robot_pose(distance: f64, bearing: f64, psi: f64) -> Pose<Base, Station> {
    // Hz is clockwise from +y: the horizontal direction (sin Hz, cos Hz).
    let line_of_sight = Vector3::new(bearing.sin(), bearing.cos(), 0.0);
    let base = line_of_sight * distance - Vector3::z() * STATION_HEIGHT;
    // Heading of the line of sight, counter-clockwise from +x, then turned by ψ.
    let heading = line_of_sight.y.atan2(line_of_sight.x) + psi;
    Pose::new(
        Rotation3::from_axis_angle(&Vector3::z_axis(), heading),
        base,
    )
}

/// `count` robot-frame targets on a horizontal ring of radius `radius` around the base at
/// height `z`.
pub fn target_ring(radius: f64, count: usize, z: f64) -> Vec<Vector3<f64>> {
    (0..count)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / count as f64;
            Vector3::new(radius * a.cos(), radius * a.sin(), z)
        })
        .collect()
}

/// The paper's point-selection optimum (Eq. 9–11, h = 1 m, r = 2.55 m) for N = 4, as the
/// reference's Appendix B lists it.
pub const PAPER_DESIGN_4: [[f64; 3]; 4] = [
    [0.01, 2.25, 2.20],
    [0.01, 2.41, 0.17],
    [0.11, -2.26, 2.18],
    [0.13, -2.48, 0.43],
];

/// The paper's point-selection optimum for N = 6 (Appendix B).
pub const PAPER_DESIGN_6: [[f64; 3]; 6] = [
    [0.03, -1.52, 3.04],
    [0.21, -2.46, 0.35],
    [0.11, 2.38, 0.08],
    [0.03, -2.54, 0.80],
    [0.01, 2.46, 0.31],
    [0.00, 2.05, 2.51],
];

/// The paper's three-point L layout (§4.2) with d = 2.51 m: P1 = P2 + d·x̂, P2 the corner,
/// P3 = P2 + d·ŷ.
pub const PAPER_L_LAYOUT: [[f64; 3]; 3] =
    [[2.55, 0.01, 1.02], [0.04, 0.01, 1.02], [0.04, 2.52, 1.02]];

/// Converts a design table into vectors.
pub fn points(design: &[[f64; 3]]) -> Vec<Vector3<f64>> {
    design
        .iter()
        .map(|p| Vector3::new(p[0], p[1], p[2]))
        .collect()
}
