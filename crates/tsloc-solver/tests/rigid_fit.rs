//! `rigid_fit`, the closed-form global minimiser of the arbitrary-point objective: exact
//! recovery in any unit, the least-squares optimum under noise, never a reflection, refusals.

use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::{SolveError, rigid_fit};

fn pose() -> (Rotation3<f64>, Vector3<f64>) {
    (
        Rotation3::from_euler_angles(0.01, -0.02, 2.3),
        Vector3::new(5.2, -3.1, 0.4),
    )
}

fn robot_points() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(0.4, -1.1, 0.3),
        Vector3::new(2.0, 0.2, 1.1),
        Vector3::new(-0.5, 1.8, 0.9),
        Vector3::new(1.2, 1.0, 2.0),
        Vector3::new(0.1, -2.2, 1.5),
    ]
}

#[test]
fn exact_points_give_the_pose_back_in_metres_and_in_millimetres() {
    let (r, t) = pose();
    let robot = robot_points();
    for unit in [1.0, 1000.0] {
        let p: Vec<Vector3<f64>> = robot.iter().map(|p| p * unit).collect();
        let m: Vec<Vector3<f64>> = robot.iter().map(|p| (r * p + t) * unit).collect();
        let (re, te) = rigid_fit(&p, &m).unwrap();
        assert!((re.matrix() - r.matrix()).norm() < 1e-12, "unit {unit}");
        assert!((te - t * unit).norm() < 1e-9 * unit, "unit {unit}");
    }
}

#[test]
fn under_noise_no_nearby_rigid_motion_fits_better() {
    let (r, t) = pose();
    let robot = robot_points();
    let noise = [
        [0.003, -0.001, 0.002],
        [-0.002, 0.004, 0.0],
        [0.001, 0.001, -0.003],
        [0.0, -0.002, 0.001],
        [-0.004, 0.0, 0.002],
    ];
    let m: Vec<Vector3<f64>> = robot
        .iter()
        .zip(noise)
        .map(|(p, n)| r * p + t + Vector3::from(n))
        .collect();
    let cost = |r: &Rotation3<f64>, t: &Vector3<f64>| -> f64 {
        robot
            .iter()
            .zip(&m)
            .map(|(p, q)| (r * p + t - q).norm_squared())
            .sum()
    };
    let (re, te) = rigid_fit(&robot, &m).unwrap();
    let best = cost(&re, &te);
    for k in 0..6 {
        for step in [-1e-4, 1e-4] {
            let mut d = [0.0; 6];
            d[k] = step;
            let rp = Rotation3::new(Vector3::new(d[0], d[1], d[2])) * re;
            let tp = te + Vector3::new(d[3], d[4], d[5]);
            assert!(cost(&rp, &tp) > best, "direction {k} {step}");
        }
    }
}

#[test]
fn a_mirrored_set_still_gives_a_rotation() {
    let robot = robot_points();
    let m: Vec<Vector3<f64>> = robot.iter().map(|p| Vector3::new(p.x, p.y, -p.z)).collect();
    let (re, _) = rigid_fit(&robot, &m).unwrap();
    assert!((re.matrix().determinant() - 1.0).abs() < 1e-12);
}

#[test]
fn too_few_unpaired_non_finite_and_collinear_points_are_refused() {
    let robot = robot_points();
    assert!(matches!(
        rigid_fit(&robot[..2], &robot[..2]),
        Err(SolveError::TooFewPoints { count: 2, .. })
    ));
    assert!(matches!(
        rigid_fit(&robot, &robot[..4]),
        Err(SolveError::TooFewPoints { .. })
    ));
    let mut bad = robot.clone();
    bad[3].y = f64::NAN;
    assert!(matches!(
        rigid_fit(&robot, &bad),
        Err(SolveError::NotFinite { point: 3, .. })
    ));
    let line: Vec<Vector3<f64>> = (0..4)
        .map(|i| Vector3::new(f64::from(i), 0.0, 0.0))
        .collect();
    assert!(matches!(
        rigid_fit(&line, &line),
        Err(SolveError::Degenerate { .. })
    ));
}
