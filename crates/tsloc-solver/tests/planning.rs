//! Planning: the paper's Eq. 9–11 optimum, the target-optimal design against it over eight
//! headings, feasibility of every planned point under random obstacles, determinism, refusals.

use proptest::prelude::*;
use tsloc_solver::kinematic::KinematicConfig;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{
    Aabb, Criterion, PATH_STEP, PathBlock, PlanError, PlanField, PlanMethod, Site, SweepDesign,
    Workspace, around_the_base, distance_from_axis, evaluate_points, evaluate_sweep,
    first_blocked_line, line_block, paper_design, paper_objective, plan, plan_sweep, sweep_lines,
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

/// A tracking sweep's design: 4 waypoints at 0.25 m/s, 10 Hz, LOCK's 5 m and 0.5 m for the
/// rough setup, a 0.25 m column, the tracking noise of a TS16-class programme.
fn sweep_design() -> SweepDesign {
    SweepDesign {
        waypoints: 4,
        speed: 0.25,
        acceleration: 0.5,
        rate_hz: 10.0,
        min_range: 5.5,
        column_radius: 0.25,
        time_budget_s: None,
        kinematic: KinematicConfig {
            noise: NoiseModel::new(InstrumentModel::from_datasheet(1.0, 3.0, 1.5), 0.0002),
            shared_sigma: 0.0003,
            ..KinematicConfig::default()
        },
    }
}

/// Every point of the sweep's path, `PATH_STEP` apart, keeps the static criteria and the
/// range; every line the column's clearance.
fn assert_path_clear(site: &Site<'_>, design: &SweepDesign, waypoints: &[Vector3<f64>]) {
    for (line, w) in waypoints.windows(2).enumerate() {
        assert!(
            distance_from_axis(&w[0], &w[1]) >= design.column_radius,
            "line {line} passes the column"
        );
        let steps = ((w[1] - w[0]).norm() / PATH_STEP).ceil() as usize;
        for k in 0..=steps {
            let p = w[0] + (w[1] - w[0]) * (k as f64 / steps as f64);
            assert_eq!(site.check(&p), Ok(()), "line {line} at {p}");
            assert!(
                (p - site.station).norm() >= design.min_range,
                "line {line} at {p}"
            );
        }
    }
}

#[test]
fn a_planned_sweep_keeps_its_lines_clear_and_beats_the_static_points_swept() {
    let targets = ring(20.0, 8);
    // A wall to the station's left, and the station 6 m away: part of the reach lies inside
    // LOCK's range.
    let obstacles = [Aabb::around(
        &Vector3::new(1.5, 1.2, 1.0),
        &Vector3::new(0.2, 0.4, 1.0),
    )];
    let station = Vector3::new(6.0, 1.0, 1.5);
    let site = site(station, 0.0003, &targets, &obstacles);
    let design = sweep_design();
    let started = std::time::Instant::now();
    let planned = plan_sweep(&site, &design, Some(Vector3::new(0.3, -0.4, 1.2))).unwrap();
    println!(
        "sweep planned in {:.2} s: RMS 1σ {:.2} mm, δ 1σ {:.2} ms, {} samples, {:.1} s, nearest {:.2} m",
        started.elapsed().as_secs_f64(),
        planned.rms_horizontal_sigma * 1e3,
        planned.time_offset_sigma * 1e3,
        planned.samples,
        planned.duration_s,
        planned.nearest_range
    );
    assert_eq!(planned.waypoints.len(), 4);
    assert_path_clear(&site, &design, &planned.waypoints);
    assert!(planned.nearest_range >= 5.5);
    assert!(planned.samples > 20 && planned.duration_s > 2.0);
    assert!(planned.time_offset_sigma > 0.0 && planned.time_offset_sigma < 0.05);
    // Its own prediction again through evaluate_sweep.
    let arm = Some(Vector3::new(0.3, -0.4, 1.2));
    let again = evaluate_sweep(&site, &design, &planned.waypoints, arm).unwrap();
    assert_eq!(again.rms_horizontal_sigma, planned.rms_horizontal_sigma);
    // Where the static plan's points swept in the same tour are clear (the station 10 m
    // ahead, no wall, no range), the planned sweep is predicted to do better.
    let open_site = self::site(Vector3::new(10.0, 0.0, 1.5), 0.0003, &targets, &[]);
    let open_design = SweepDesign {
        min_range: 0.0,
        ..design
    };
    let static_points = plan(&open_site, PlanMethod::TargetOptimal, 4)
        .unwrap()
        .points;
    let toured = around_the_base(&static_points, arm);
    let swept = evaluate_sweep(&open_site, &open_design, &toured, arm).unwrap();
    let planned_open = plan_sweep(&open_site, &open_design, arm).unwrap();
    println!(
        "10 m ahead: planned RMS 1σ {:.2} mm, δ 1σ {:.2} ms; the static plan's points swept \
         {:.2} mm, {:.2} ms",
        planned_open.rms_horizontal_sigma * 1e3,
        planned_open.time_offset_sigma * 1e3,
        swept.rms_horizontal_sigma * 1e3,
        swept.time_offset_sigma * 1e3
    );
    assert!(planned_open.rms_horizontal_sigma < swept.rms_horizontal_sigma);
    // Deterministic.
    let twice = plan_sweep(&site, &design, Some(Vector3::new(0.3, -0.4, 1.2))).unwrap();
    assert_eq!(twice, planned);
}

#[test]
fn a_sweep_that_cannot_be_planned_says_why() {
    let targets = ring(20.0, 8);
    let site = site(Vector3::new(6.0, 1.0, 1.5), 0.0003, &targets, &[]);
    let design = sweep_design();
    let refused = |design: SweepDesign| plan_sweep(&site, &design, None).unwrap_err();
    for (design, field) in [
        (
            SweepDesign {
                speed: 0.0,
                ..design
            },
            PlanField::SweepSpeed,
        ),
        (
            SweepDesign {
                acceleration: f64::NAN,
                ..design
            },
            PlanField::SweepAcceleration,
        ),
        (
            SweepDesign {
                rate_hz: -1.0,
                ..design
            },
            PlanField::SweepRate,
        ),
        (
            SweepDesign {
                min_range: f64::INFINITY,
                ..design
            },
            PlanField::LockMinRange,
        ),
        (
            SweepDesign {
                column_radius: -0.1,
                ..design
            },
            PlanField::ColumnRadius,
        ),
        (
            SweepDesign {
                time_budget_s: Some(0.0),
                ..design
            },
            PlanField::SweepTimeBudget,
        ),
        (
            SweepDesign {
                kinematic: KinematicConfig {
                    timing_sigma: f64::NAN,
                    ..design.kinematic
                },
                ..design
            },
            PlanField::Kinematic,
        ),
    ] {
        assert_eq!(refused(design), PlanError::Invalid { field, index: None });
    }
    // Two waypoints are one line: the rotation about it would not be seen.
    assert_eq!(
        refused(SweepDesign {
            waypoints: 2,
            ..design
        }),
        PlanError::ImpossibleCount { n: 2 }
    );
    // Every candidate inside LOCK's range.
    assert!(matches!(
        refused(SweepDesign {
            min_range: 8.0,
            ..design
        }),
        PlanError::NoFeasiblePoint { .. }
    ));
    // So slow a line would give more samples than the prediction holds.
    assert!(matches!(
        refused(SweepDesign {
            speed: 0.001,
            ..design
        }),
        PlanError::SweepTooLong { line: 1, .. }
    ));
    // A path given by hand that comes inside the range.
    let near = [Vector3::new(0.8, 0.3, 1.2), Vector3::new(0.2, 0.9, 1.0)];
    assert_eq!(
        evaluate_sweep(
            &site,
            &SweepDesign {
                min_range: 5.9,
                ..design
            },
            &near,
            None
        )
        .unwrap_err(),
        PlanError::NoFeasibleSweep
    );
}

#[test]
fn the_tour_goes_around_the_base_from_the_end_nearer_the_arm() {
    let points = [
        Vector3::new(0.5, 0.5, 1.0),
        Vector3::new(0.5, -0.5, 1.0),
        Vector3::new(0.7, 0.0, 1.0),
    ];
    let from_left = around_the_base(&points, Some(Vector3::new(0.4, 0.6, 1.0)));
    assert_eq!(from_left.as_slice(), [points[0], points[2], points[1]]);
    let from_right = around_the_base(&points, Some(Vector3::new(0.4, -0.6, 1.0)));
    assert_eq!(from_right.as_slice(), [points[1], points[2], points[0]]);
    assert!((distance_from_axis(&points[0], &points[1]) - 0.5).abs() < 1e-12);
}

#[test]
fn a_thin_wall_across_a_line_or_the_arms_move_to_its_start_blocks_the_sweep() {
    let targets = ring(20.0, 8);
    let design = SweepDesign {
        min_range: 0.0,
        ..sweep_design()
    };
    let path = [
        Vector3::new(0.8, -0.5, 1.2),
        Vector3::new(0.8, 0.5, 1.2),
        Vector3::new(1.2, 0.5, 0.8),
    ];
    let station = Vector3::new(6.0, 1.0, 1.5);
    let open = site(station, 0.0003, &targets, &[]);
    let open = Site {
        end_effector: None,
        ..open
    };
    assert!(evaluate_sweep(&open, &design, &path, None).is_ok());
    // 1 cm thick, between two of the points checked every 5 cm (y = 0 and 0.05), clear of
    // their lines of sight and of the arm: the prism's way through it is found all the same.
    let wall = [Aabb::new(
        Vector3::new(0.75, 0.01, 1.15),
        Vector3::new(0.85, 0.02, 1.25),
    )];
    let walled = Site {
        obstacles: &wall,
        ..open
    };
    for k in 0..=20 {
        let p = path[0] + (path[1] - path[0]) * (f64::from(k) / 20.0);
        assert_eq!(walled.check(&p), Ok(()), "{p}");
    }
    assert_eq!(
        evaluate_sweep(&walled, &design, &path, None).unwrap_err(),
        PlanError::NoFeasibleSweep
    );
    // A box between where the arm is and the first waypoint.
    let arm = Vector3::new(0.8, -1.2, 1.2);
    let in_the_way = [Aabb::new(
        Vector3::new(0.7, -0.9, 1.1),
        Vector3::new(0.9, -0.8, 1.3),
    )];
    let blocked = Site {
        obstacles: &in_the_way,
        ..open
    };
    assert!(evaluate_sweep(&blocked, &design, &path, None).is_ok());
    assert_eq!(
        evaluate_sweep(&blocked, &design, &path, Some(arm)).unwrap_err(),
        PlanError::NoFeasibleSweep
    );
}

#[test]
fn the_first_blocked_line_is_named_with_what_blocks_it() {
    let path = [
        Vector3::new(0.8, -0.5, 1.2),
        Vector3::new(0.8, 0.5, 1.2),
        Vector3::new(-0.1, 0.5, 1.2),
        Vector3::new(0.1, -0.6, 1.2),
    ];
    let none = Vector3::zeros();
    // Line 3 (from (-0.1, 0.5) to (0.1, -0.6)) passes 0.081 m from the base's axis.
    let across = first_blocked_line(None, &path, &[], &none, 0.25);
    let Some((3, PathBlock::Column { closest_m, min_m })) = across else {
        panic!("{across:?}")
    };
    assert!(closest_m < min_m && min_m == 0.25, "{closest_m}");
    assert_eq!(
        closest_m,
        distance_from_axis(&path[2], &path[3]),
        "the column's distance as the planner measures it"
    );
    // A wall 6 cm beside line 1: the prism alone passes, a tool 0.1 m across does not.
    let wall = [Aabb::new(
        Vector3::new(0.86, -0.1, 1.0),
        Vector3::new(0.9, 0.1, 1.4),
    )];
    let tool = Vector3::new(0.1, 0.1, 0.15);
    assert_eq!(line_block(&path[0], &path[1], &wall, &none, None), None);
    assert_eq!(
        line_block(&path[0], &path[1], &wall, &tool, None),
        Some(PathBlock::Obstacle(0))
    );
    assert_eq!(
        first_blocked_line(None, &path[..3], &wall, &tool, 0.25),
        Some((1, PathBlock::Obstacle(0)))
    );
    // The arm's move is line 0, tested for the prism alone and not against the column: an arm at
    // rest above the base leaves it, and the wall 6 cm beside its way does not stop it.
    let above = Vector3::new(0.0, 0.0, 1.5);
    assert_eq!(
        first_blocked_line(Some(above), &path[..3], &[], &tool, 0.25),
        None
    );
    let beside = Vector3::new(0.8, -0.3, 1.2);
    let lines: Vec<usize> = sweep_lines(Some(beside), &path[..2])
        .map(|(i, _, _)| i)
        .collect();
    assert_eq!(lines, [0, 1]);
    let through = [Aabb::new(
        Vector3::new(0.75, -0.45, 1.1),
        Vector3::new(0.85, -0.4, 1.3),
    )];
    assert_eq!(
        first_blocked_line(Some(beside), &path[..2], &through, &none, 0.25),
        Some((0, PathBlock::Obstacle(0)))
    );
}

#[test]
fn a_time_budget_bounds_the_sweep_and_costs_what_the_prediction_says() {
    let targets = ring(20.0, 8);
    let site = site(Vector3::new(10.0, 0.0, 1.5), 0.0003, &targets, &[]);
    let arm = Some(Vector3::new(0.3, -0.4, 1.2));
    let design = sweep_design();
    let free = plan_sweep(&site, &design, arm).unwrap();
    let mut last = free.rms_horizontal_sigma;
    let mut durations = Vec::new();
    // Budgets from 90 % of the free plan's time down: each plan keeps within its budget, and
    // a tighter budget never buys a smaller predicted error than the free plan's.
    for fraction in [0.9, 0.7, 0.5] {
        let budget = fraction * free.duration_s;
        let bounded = SweepDesign {
            time_budget_s: Some(budget),
            ..design
        };
        let planned = plan_sweep(&site, &bounded, arm).unwrap();
        println!(
            "budget {budget:.1} s: {:.1} s, RMS 1σ {:.3} mm, δ 1σ {:.3} ms (free {:.1} s, {:.3} mm)",
            planned.duration_s,
            planned.rms_horizontal_sigma * 1e3,
            planned.time_offset_sigma * 1e3,
            free.duration_s,
            free.rms_horizontal_sigma * 1e3
        );
        assert!(planned.duration_s <= budget, "{} s", planned.duration_s);
        assert!(planned.rms_horizontal_sigma >= free.rms_horizontal_sigma * (1.0 - 1e-9));
        assert_path_clear(&site, &bounded, &planned.waypoints);
        // The plan is what evaluate_sweep predicts for it, within the budget.
        let again = evaluate_sweep(&site, &bounded, &planned.waypoints, arm).unwrap();
        assert_eq!(again.rms_horizontal_sigma, planned.rms_horizontal_sigma);
        last = last.max(planned.rms_horizontal_sigma);
        durations.push(planned.duration_s);
    }
    assert!(
        last > free.rms_horizontal_sigma,
        "a budget that binds costs accuracy"
    );
    // The free plan itself is refused under a budget it exceeds.
    let tight = SweepDesign {
        time_budget_s: Some(0.5 * free.duration_s),
        ..design
    };
    assert!(matches!(
        evaluate_sweep(&site, &tight, &free.waypoints, arm),
        Err(PlanError::SweepOverBudget { .. })
    ));
    // A budget no tour of four waypoints 0.1 m apart at least can keep: refused, the shortest
    // clear sweep found named.
    let impossible = SweepDesign {
        time_budget_s: Some(0.2),
        ..design
    };
    match plan_sweep(&site, &impossible, arm) {
        Err(PlanError::SweepOverBudget {
            duration_s,
            budget_s,
        }) => {
            assert_eq!(budget_s, 0.2);
            assert!(
                duration_s > 0.2 && duration_s < free.duration_s,
                "{duration_s}"
            );
        }
        other => panic!("{other:?}"),
    }
}
