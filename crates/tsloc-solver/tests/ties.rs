//! Tie planning: which candidates qualify (range, acceptance angle, line of sight, clear of the
//! robot and of other targets), which set the planner takes, and its predicted error.

use tsloc_solver::horizontal_sigma;
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::network::ties::{TieCandidate, TieKind, TiePlanError, TiePlanning, plan_ties};
use tsloc_solver::plan::{Aabb, Workspace};
use tsloc_solver::{Base, InstrumentModel, NoiseModel, Pose, Site, Station};

fn setup(x: f64, y: f64, yaw_deg: f64) -> Pose<Station, Site> {
    Pose::new(
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
        Vector3::new(x, y, 1.5),
    )
}

fn stop(x: f64) -> Pose<Base, Site> {
    Pose::new(
        Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        Vector3::new(x, 0.0, 0.0),
    )
}

fn mini(x: f64, y: f64) -> TieCandidate {
    TieCandidate {
        position: Vector3::new(x, y, 1.4),
        kind: TieKind::MiniPrism,
        facing: Vector3::z(),
    }
}

const WORKSPACE: Workspace = Workspace {
    h: 1.0,
    r: 2.55,
    z_min: 0.05,
};

#[test]
fn a_candidate_is_measurable_only_in_range_within_its_angle_and_in_sight() {
    let from = Vector3::new(0.0, 0.0, 1.5);
    let tape = |p: Vector3<f64>, facing: Vector3<f64>| TieCandidate {
        position: p,
        kind: TieKind::Tape,
        facing,
    };
    // Tape: 45 m, 45°.
    assert!(tape(Vector3::new(0.0, 44.0, 1.5), -Vector3::y()).measurable_from(&from, &[]));
    assert!(!tape(Vector3::new(0.0, 46.0, 1.5), -Vector3::y()).measurable_from(&from, &[]));
    let oblique = Vector3::new(
        -(50f64.to_radians().sin()),
        -(50f64.to_radians().cos()),
        0.0,
    );
    assert!(!tape(Vector3::new(0.0, 20.0, 1.5), oblique).measurable_from(&from, &[]));
    let within = Vector3::new(
        -(40f64.to_radians().sin()),
        -(40f64.to_radians().cos()),
        0.0,
    );
    assert!(tape(Vector3::new(0.0, 20.0, 1.5), within).measurable_from(&from, &[]));
    // A mini prism on a tripod is turned to every setup, and has 500 m; a wall hides it.
    assert!(mini(0.0, -400.0).measurable_from(&from, &[]));
    let wall = Aabb::new(
        Vector3::new(-5.0, -10.5, 0.0),
        Vector3::new(5.0, -10.0, 4.0),
    );
    assert!(!mini(0.0, -20.0).measurable_from(&from, &[wall]));
}

fn planning<'a>(
    setups: &'a [Pose<Station, Site>],
    stops: &'a [Pose<Base, Site>],
    candidates: &'a [TieCandidate],
    obstacles: &'a [Aabb],
    per_pair: usize,
) -> TiePlanning<'a> {
    TiePlanning {
        setups,
        stops,
        workspace: WORKSPACE,
        target: Vector3::new(1.5, 0.0, 1.0),
        candidates,
        obstacles,
        keep_clear: &[],
        per_pair,
        clearance: 10f64.to_radians(),
        noise: NoiseModel::new(InstrumentModel::POS150, 0.0),
    }
}

#[test]
fn the_planner_takes_the_widest_pair_in_sight_and_keeps_clear_of_the_robot() {
    // Two setups 4 m apart behind a robot that steps along +x; candidates behind the setups.
    let setups = [setup(-3.0, -6.0, 30.0), setup(1.0, -6.0, 200.0)];
    let stops = [stop(0.0), stop(4.0)];
    let candidates = [
        mini(-1.0, -12.0),
        mini(0.0, -12.0),
        mini(-15.0, -12.0),
        mini(15.0, -12.0),
        // Hidden by the wall below, and best placed if it were not.
        mini(-25.0, -20.0),
        // In the robot's direction from both setups (within its reach sphere).
        mini(0.0, 3.0),
    ];
    let wall = [Aabb::new(
        Vector3::new(-30.0, -19.0, 0.0),
        Vector3::new(-20.0, -18.5, 4.0),
    )];
    let plan = plan_ties(&planning(&setups, &stops, &candidates, &wall, 2)).unwrap();
    assert_eq!(plan.pairs, vec![vec![0, 1]]);
    let mut chosen = plan.ties.clone();
    chosen.sort_unstable();
    assert_eq!(chosen, vec![2, 3], "the widest pair in sight");
    let narrow = plan_ties(&planning(&setups, &stops, &candidates[..2], &wall, 2)).unwrap();
    assert!(
        plan.pair_sigma[0] < 0.5 * narrow.pair_sigma[0],
        "{} vs {}",
        plan.pair_sigma[0],
        narrow.pair_sigma[0]
    );
    // A third tie lowers the predicted error further.
    let three = plan_ties(&planning(&setups, &stops, &candidates, &wall, 3)).unwrap();
    assert_eq!(three.ties.len(), 3);
    assert!(three.pair_sigma[0] < plan.pair_sigma[0]);
    assert!(!three.ties.contains(&4) && !three.ties.contains(&5));
    // Only the robot-side candidate and the hidden one: nothing to plan with.
    assert_eq!(
        plan_ties(&planning(&setups, &stops, &candidates[4..], &wall, 2)),
        Err(TiePlanError::TooFewVisible {
            pair: 0,
            visible: 0
        })
    );
}

#[test]
fn a_tie_the_next_pair_can_share_is_reused() {
    // Three setups along the robot's path; the far candidates are seen from all three.
    let setups = [
        setup(-3.0, -6.0, 0.0),
        setup(1.0, -6.0, 90.0),
        setup(5.0, -6.0, 180.0),
    ];
    let stops = [stop(0.0), stop(4.0), stop(8.0)];
    let candidates = [
        mini(-20.0, -12.0),
        mini(25.0, -12.0),
        mini(2.0, -14.0),
        mini(4.0, -14.0),
    ];
    let plan = plan_ties(&planning(&setups, &stops, &candidates, &[], 2)).unwrap();
    assert_eq!(plan.pairs.len(), 2);
    assert_eq!(plan.ties.len(), 2, "{plan:?}");
    assert!(plan.pair_sigma.iter().all(|s| s.is_finite() && *s > 0.0));
    // The predicted error is an honest horizontal 1σ.
    let c = tsloc_solver::nalgebra::Matrix3::from_diagonal(&Vector3::new(9.0, 16.0, 100.0));
    assert!((horizontal_sigma(&c) - 5.0).abs() < 1e-12);
}
