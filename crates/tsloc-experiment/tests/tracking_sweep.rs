//! Continuous tracking against the live simulated site (the virtual station on its pty, the
//! simulated UR controller on RTDE and its primary interface): a sweep gives the base pose
//! against the simulator's truth and the time offset between the two clocks; every sample is
//! numbered and a gap names its samples; settings that cannot work and a controller without a
//! pose stream are refused with their own errors.

mod common;

use tsloc::procedures::{
    DeviceClocks, ProcedureError, Record, SweepError, SweepLocalization, SweepSettings,
    localize_tracking,
};
use tsloc_experiment::{
    DemoSettings, Devices, measure_settings, site_clock, start, sweep_settings,
};
use tsloc_robot::controller::{RobotError, RobotFailureKind};
use tsloc_robot::stream::PoseStream;
use tsloc_sim::live::SimRobot;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Base, Pose, Station};

/// Slower than the demo's 200×: a debug build on a busy machine reads the link slowly, and at 200×
/// each real millisecond is 200 of the devices'.
const SPEED: f64 = 20.0;

fn settings(waypoints: Vec<Vector3<f64>>) -> SweepSettings {
    sweep_settings(waypoints, &DemoSettings::default())
}

/// A path in front of the base, in reach, seen by the station of the default site.
fn path() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(1.2, -0.8, 1.3),
        Vector3::new(1.6, 0.6, 1.0),
        Vector3::new(0.9, 0.9, 1.6),
        Vector3::new(1.5, -0.4, 0.8),
    ]
}

/// One sweep on the site's clock with fresh clock mappings, every record kept.
fn sweep(
    dev: &mut Devices,
    guess: &Pose<Base, Station>,
    settings: &SweepSettings,
    records: &mut Vec<Record>,
) -> Result<SweepLocalization, ProcedureError> {
    let clock = site_clock(SPEED);
    localize_tracking(
        &mut dev.station,
        &mut dev.robot,
        guess,
        settings,
        &measure_settings(),
        (&clock, &mut DeviceClocks::new()),
        &mut |r: Record| records.push(r),
    )
}

#[test]
fn a_sweep_gives_the_base_pose_and_the_time_offset_and_numbers_every_sample() {
    let mut dev = common::live_site(SPEED);
    let truth = dev.site.true_pose();
    let guess = tsloc_solver::Pose::new(
        *truth.rotation(),
        truth.translation() + Vector3::new(0.05, -0.04, 0.02),
    );
    let mut records = Vec::new();
    let swept = sweep(&mut dev, &guess, &settings(path()), &mut records).expect("sweep");
    let fit = &swept.fit;
    // The base against the truth: the arm's own errors (its calibration, its kinematics)
    // are in every point, static or swept: a few centimetres at most, as a static design of
    // four points gives.
    let error = (fit.pose.pose.translation() - truth.translation()).norm();
    assert!(error < 0.03, "translation error {:.1} mm", error * 1e3);
    assert!(fit.used >= 15, "{} samples used", fit.used);
    assert!(fit.time_offset_sigma > 0.0 && fit.time_offset_sigma < 0.01);
    // The pairing against the simulator's clocks.
    let truth_s = dev
        .site
        .controller_time_of_station_clock(swept.pairing.0)
        .expect("UR clock");
    let offset_error_ms = (swept.pairing.1 - truth_s) * 1e3;
    assert!(
        offset_error_ms.abs() < 15.0,
        "time offset error {offset_error_ms:.2} ms"
    );
    // The station's clock drifts by the site's 50 ppm; the controller's does not.
    let station_drift = swept.station_clock.drift_ppm;
    assert!((station_drift - 50.0).abs() < 3000.0, "{station_drift} ppm");
    // Every sample journalled once, numbered from 0 without holes; every gap names a sample
    // that was journalled before it.
    let numbers = common::tracked_numbers(&records);
    assert_eq!(numbers.len(), swept.samples);
    assert!(numbers.iter().enumerate().all(|(i, n)| *n as usize == i));
    for (after, missed) in &swept.gaps {
        assert!((*after as usize) < swept.samples && *missed >= 1);
    }
    let streamed = records
        .iter()
        .filter(|r| matches!(r, Record::Streamed { .. }))
        .count();
    assert_eq!(streamed, swept.robot_samples);
    assert!(
        records
            .iter()
            .any(|r| matches!(r, Record::Solved { method, .. } if method == "kinematic"))
    );
}

#[test]
fn a_sweep_that_cannot_work_is_refused_before_anything_moves() {
    let mut dev = common::live_site(SPEED);
    let truth = dev.site.true_pose();
    for bad in [
        settings(path()[..1].to_vec()),
        SweepSettings {
            rate_hz: f64::NAN,
            ..settings(path())
        },
    ] {
        let mut records = Vec::new();
        let refused = sweep(&mut dev, &truth, &bad, &mut records);
        assert!(
            matches!(refused, Err(ProcedureError::Sweep(SweepError::BadSettings))),
            "{refused:?}"
        );
        assert!(records.is_empty(), "{records:?}");
    }
    // One streamed move at a time; nothing to follow without one.
    let target = tsloc_robot::controller::Pose {
        translation: [1.2, 0.0, 1.4],
        rotation: [0.0, 0.0, 1.0, 0.0],
    };
    let motion = settings(path()).motion;
    dev.robot.start_linear(&target, &motion).expect("move");
    let twice = dev
        .robot
        .start_linear(&target, &motion)
        .expect_err("second move");
    assert_eq!(twice.kind(), RobotFailureKind::Refused);
    while matches!(
        dev.robot.poll_motion(&mut |_| {}),
        Ok(tsloc_robot::stream::MotionProgress::Moving)
    ) {}
    let idle = dev.robot.poll_motion(&mut |_| {}).expect_err("no move");
    assert_eq!(idle.kind(), RobotFailureKind::Refused);
}

#[test]
fn a_controller_without_a_pose_stream_is_refused_as_unsupported_after_the_static_point() {
    let demo = DemoSettings {
        speed: SPEED,
        robot: SimRobot::Abb(tsloc_robot::abb::rws::RwsVersion::V1),
        ..DemoSettings::default()
    };
    let mut dev = start(&demo.site, &demo).expect("site");
    let truth = dev.site.true_pose();
    let mut records = Vec::new();
    let refused = sweep(&mut dev, &truth, &settings(path()), &mut records);
    match refused {
        Err(ProcedureError::Robot(f)) => assert_eq!(f.kind, RobotFailureKind::Unsupported),
        other => panic!("{other:?}"),
    }
    // The static point was measured; the arm made no move of the sweep.
    assert!(records.iter().any(|r| matches!(r, Record::Observed(_))));
    let moves = records
        .iter()
        .filter(|r| matches!(r, Record::Moved { .. }))
        .count();
    assert_eq!(moves, 1, "{records:?}");
}
