//! Planning: the paper's Eq. 9–11 optimum, the target-optimal design against it over eight
//! headings, feasibility of every planned point under random obstacles, determinism, refusals.

use proptest::prelude::*;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{
    Aabb, Criterion, PlanError, PlanField, PlanMethod, Site, Workspace, evaluate_points,
    paper_design, paper_objective, plan,
};
use tsloc_solver::{InstrumentModel, NoiseModel};

fn ring(radius: f64, count: usize) -> Vec<Vector3<f64>> {
    (0..count)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / count as f64;
            Vector3::new(radius * a.cos(), radius * a.sin(), 1.0)
        })
        .collect()
}

/// The station 10 m from the base at `heading` (0 = straight ahead along +x), trunnion 1.5 m up.
fn station(heading_deg: f64) -> Vector3<f64> {
    let a = heading_deg.to_radians();
    Vector3::new(10.0 * a.cos(), 10.0 * a.sin(), 1.5)
}

fn site<'a>(
    station: Vector3<f64>,
    point_sigma: f64,
    targets: &'a [Vector3<f64>],
    obstacles: &'a [Aabb],
) -> Site<'a> {
    Site {
        workspace: Workspace::default(),
        station,
        noise: NoiseModel::new(InstrumentModel::POS150, point_sigma),
        targets,
        obstacles,
        end_effector: Some(Vector3::new(0.1, 0.1, 0.15)),
    }
}

#[test]
fn paper_optimum_has_the_properties_the_reference_describes() {
    let w = Workspace::default();
    let pts = paper_design(&w, 4);
    assert_eq!(pts.len(), 4);
    let value = paper_objective(&pts);
    // Reference Appendix B: 134.92 for N = 4 (its optimum is flat along the sphere).
    assert!(value > 134.5 && value < 135.5, "objective {value}");
    for p in &pts {
        assert!(
            ((p - w.centre()).norm() - w.r).abs() < 2e-3,
            "on the reach sphere: {p}"
        );
        assert!(p.x < 0.3, "near the y–z plane: {p}");
        assert!(p.x > 0.0 && p.z > w.z_min);
    }
    // Eq. 10 = (N + 1)·tr S + N·‖P̄‖².
    let mean: Vector3<f64> = pts.iter().sum::<Vector3<f64>>() / 4.0;
    let tr_s: f64 = pts.iter().map(|p| (p - mean).norm_squared()).sum();
    assert!((value - (5.0 * tr_s + 4.0 * mean.norm_squared())).abs() < 1e-9);
    assert!(paper_objective(&paper_design(&w, 6)) > 279.0);
}

#[test]
fn target_optimal_beats_the_paper_facing_the_instrument_and_is_never_worse() {
    let targets = ring(30.0, 16);
    let mut ratios = Vec::new();
    for k in 0..8 {
        let heading = 45.0 * k as f64;
        let s = site(station(heading), 0.0, &targets, &[]);
        let optimal = plan(&s, PlanMethod::TargetOptimal, 4).unwrap();
        let paper = plan(&s, PlanMethod::Paper, 4).unwrap();
        let ratio = paper.rms_horizontal_sigma / optimal.rms_horizontal_sigma;
        println!(
            "heading {heading}: paper {:.2} mm, target-optimal {:.2} mm, ratio {ratio:.2}",
            paper.rms_horizontal_sigma * 1e3,
            optimal.rms_horizontal_sigma * 1e3
        );
        assert!(
            ratio >= 1.0,
            "heading {heading}: target-optimal worse ({ratio})"
        );
        ratios.push(ratio);
    }
    assert!(
        ratios[0] >= 3.0,
        "x axis at the instrument: only {:.2}x better",
        ratios[0]
    );
}

#[test]
fn criterion_indices_follow_the_check_order() {
    for (i, c) in Criterion::ALL.iter().enumerate() {
        assert_eq!(c.index(), i, "{c:?}");
    }
}

#[test]
fn same_input_same_output() {
    let targets = ring(20.0, 8);
    let obstacles = [Aabb::new(
        Vector3::new(1.0, -0.5, 0.0),
        Vector3::new(1.6, 0.5, 1.4),
    )];
    let s = site(station(20.0), 0.5e-3, &targets, &obstacles);
    for method in [
        PlanMethod::TargetOptimal,
        PlanMethod::Paper,
        PlanMethod::PaperScored,
    ] {
        assert_eq!(plan(&s, method, 5).unwrap(), plan(&s, method, 5).unwrap());
    }
}

#[test]
fn a_wall_between_robot_and_station_is_respected_and_counted() {
    let targets = ring(20.0, 8);
    // A wall 1.4 m high across the front of the robot at x = 1.8 m, and a column.
    let obstacles = [
        Aabb::new(Vector3::new(1.8, -3.0, 0.0), Vector3::new(2.0, 3.0, 1.4)),
        Aabb::new(Vector3::new(0.3, 1.0, 0.0), Vector3::new(0.7, 1.4, 3.0)),
    ];
    let s = site(station(0.0), 0.5e-3, &targets, &obstacles);
    for method in [
        PlanMethod::TargetOptimal,
        PlanMethod::Paper,
        PlanMethod::PaperScored,
    ] {
        let p = plan(&s, method, 4).unwrap();
        for q in &p.points {
            assert_eq!(s.check(q), Ok(()), "{method:?}: {q}");
        }
        assert!(p.rejections.examined > 0);
        assert!(
            p.rejections.by(Criterion::LineOfSight) + p.rejections.by(Criterion::NoCollision) > 0
                || method != PlanMethod::TargetOptimal
        );
        assert_eq!(p.predicted.len(), targets.len());
    }
}

#[test]
fn bad_input_names_the_field() {
    let targets = ring(20.0, 4);
    let good = site(station(0.0), 0.0, &targets, &[]);
    let mut s = good;
    s.station = Vector3::new(0.5, 0.0, 1.0);
    assert_eq!(
        plan(&s, PlanMethod::TargetOptimal, 4),
        Err(PlanError::StationInsideWorkspace)
    );
    let nan_targets = [Vector3::new(1.0, f64::NAN, 0.0)];
    let s = Site {
        targets: &nan_targets,
        ..good
    };
    assert_eq!(
        plan(&s, PlanMethod::TargetOptimal, 4),
        Err(PlanError::Invalid {
            field: PlanField::Target,
            index: Some(0)
        })
    );
    let s = Site {
        workspace: Workspace {
            r: 0.0,
            ..Workspace::default()
        },
        ..good
    };
    assert_eq!(
        plan(&s, PlanMethod::TargetOptimal, 4),
        Err(PlanError::Invalid {
            field: PlanField::WorkspaceR,
            index: None
        })
    );
    assert_eq!(
        plan(&good, PlanMethod::TargetOptimal, 2),
        Err(PlanError::ImpossibleCount { n: 2 })
    );
    assert_eq!(
        plan(&good, PlanMethod::TargetOptimal, 99),
        Err(PlanError::ImpossibleCount { n: 99 })
    );
    let bad_box = [Aabb::new(
        Vector3::new(1.0, 1.0, 1.0),
        Vector3::new(0.0, 2.0, 2.0),
    )];
    let s = Site {
        obstacles: &bad_box,
        ..good
    };
    assert_eq!(
        plan(&s, PlanMethod::Paper, 4),
        Err(PlanError::Invalid {
            field: PlanField::Obstacle,
            index: Some(0)
        })
    );
    // Everything blocked: a box around the whole workspace gives a typed error, not a hang.
    let bunker = [Aabb::new(
        Vector3::new(-5.0, -5.0, -1.0),
        Vector3::new(5.0, 5.0, 5.0),
    )];
    let s = Site {
        obstacles: &bunker,
        ..good
    };
    for method in [
        PlanMethod::TargetOptimal,
        PlanMethod::Paper,
        PlanMethod::PaperScored,
    ] {
        assert!(
            matches!(plan(&s, method, 4), Err(PlanError::NoFeasiblePoint { .. })),
            "{method:?}"
        );
    }
    assert_eq!(
        PlanError::Invalid {
            field: PlanField::Target,
            index: Some(3)
        }
        .to_string(),
        "targets[3]: not finite or out of range"
    );
}

#[test]
fn evaluation_of_the_reference_designs_matches_the_reference() {
    // Reference §8.3 (POS 150, D = 10 m, x axis at the instrument, no prism/arm error):
    // the paper's design gives ≈ 10.2 mm at 30 m, a target-optimal "T" ≈ 2.3 mm.
    let targets = ring(30.0, 16);
    let s = site(station(0.0), 0.0, &targets, &[]);
    let paper = [
        [0.01, 2.25, 2.20],
        [0.01, 2.41, 0.17],
        [0.11, -2.26, 2.18],
        [0.13, -2.48, 0.43],
    ];
    let tee = [
        [2.55, -0.02, 0.93],
        [2.54, -0.01, 1.17],
        [0.01, 2.54, 1.05],
        [0.00, -2.55, 0.95],
    ];
    let eval = |d: &[[f64; 3]]| {
        let pts: Vec<Vector3<f64>> = d.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect();
        evaluate_points(&s, &pts).unwrap().rms_horizontal_sigma * 1e3
    };
    let (p, t) = (eval(&paper), eval(&tee));
    println!("paper {p:.2} mm, tee {t:.2} mm");
    assert!((8.5..12.0).contains(&p), "{p}");
    assert!((1.8..2.8).contains(&t), "{t}");
    let ours = plan(&s, PlanMethod::TargetOptimal, 4)
        .unwrap()
        .rms_horizontal_sigma
        * 1e3;
    assert!(
        ours <= t * 1.02,
        "planner {ours:.2} mm vs the reference optimum {t:.2} mm"
    );
}

prop_compose! {
    fn any_box()(c in prop::array::uniform3(-4.0f64..4.0), h in prop::array::uniform3(0.05f64..1.0)) -> Aabb {
        let (c, h) = (Vector3::from(c), Vector3::from(h));
        Aabb::new(c - h, c + h)
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn every_planned_point_meets_every_criterion(obstacles in prop::collection::vec(any_box(), 0..12),
                                                heading in 0.0f64..360.0, n in 3usize..7, method in 0usize..3) {
        let targets = ring(20.0, 8);
        let s = site(station(heading), 0.5e-3, &targets, &obstacles);
        let method = [PlanMethod::TargetOptimal, PlanMethod::Paper, PlanMethod::PaperScored][method];
        match plan(&s, method, n) {
            Ok(p) => {
                prop_assert_eq!(p.points.len(), n);
                for q in &p.points {
                    prop_assert_eq!(s.check(q), Ok(()));
                }
                for (i, a) in p.points.iter().enumerate() {
                    for b in p.points.iter().skip(i + 1) {
                        prop_assert!((a - b).norm() >= 0.05 - 1e-12);
                    }
                }
            }
            Err(PlanError::NoFeasiblePoint { .. } | PlanError::StationInsideWorkspace | PlanError::Degenerate) => {}
            Err(e) => prop_assert!(false, "{}", e),
        }
    }
}
