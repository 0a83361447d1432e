//! Continuous tracking against the live simulated site (the virtual station on its pty, the
//! simulated UR controller on RTDE and its primary interface): a sweep gives the base pose
//! against the simulator's truth and the time offset between the two clocks; every sample is
//! numbered and a gap names its samples; an ABB arm's pose streams over EGM; settings that
//! cannot work and a controller without a pose stream are refused with their own errors before
//! anything moves.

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
    sweep_at(SPEED, dev, guess, settings, records)
}

/// One sweep on the clock of a site running at `speed`, with fresh clock mappings.
fn sweep_at(
    speed: f64,
    dev: &mut Devices,
    guess: &Pose<Base, Station>,
    settings: &SweepSettings,
    records: &mut Vec<Record>,
) -> Result<SweepLocalization, ProcedureError> {
    let clock = site_clock(speed);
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
    let offset_error_ms = offset_error_ms(&dev, &swept);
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
    assert_eq!(streamed(&records), swept.robot_samples);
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

/// The time offset the sweep paired the two clocks with, against the simulator's truth, ms.
fn offset_error_ms(dev: &Devices, swept: &SweepLocalization) -> f64 {
    let truth_s = dev
        .site
        .controller_time_of_station_clock(swept.pairing.0)
        .expect("the controller's clock");
    (swept.pairing.1 - truth_s) * 1e3
}

/// The pose samples journalled.
fn streamed(records: &[Record]) -> usize {
    records
        .iter()
        .filter(|r| matches!(r, Record::Streamed { .. }))
        .count()
}

/// The simulated site with an ABB arm (RWS 1.0, its client listening for EGM) at `speed`.
fn abb_site(speed: f64) -> Devices {
    let demo = DemoSettings {
        speed,
        robot: SimRobot::Abb(tsloc_robot::abb::rws::RwsVersion::V1),
        ..DemoSettings::default()
    };
    start(&demo.site, &demo).expect("site")
}

/// An ABB arm's sweep: its EGM runs at 250 Hz of real time, so the site runs slower than the
/// UR one's for the stream to sample the path as densely (every 20 ms of the devices' time).
const ABB_SPEED: f64 = 5.0;

#[test]
fn an_abb_arm_streams_its_pose_over_egm_for_a_sweep() {
    let mut dev = abb_site(ABB_SPEED);
    let truth = dev.site.true_pose();
    let guess = tsloc_solver::Pose::new(
        *truth.rotation(),
        truth.translation() + Vector3::new(0.05, -0.04, 0.02),
    );
    let mut records = Vec::new();
    let swept =
        sweep_at(ABB_SPEED, &mut dev, &guess, &settings(path()), &mut records).expect("sweep");
    let error = (swept.fit.pose.pose.translation() - truth.translation()).norm();
    assert!(error < 0.03, "translation error {:.1} mm", error * 1e3);
    assert!(swept.fit.used >= 15, "{} samples used", swept.fit.used);
    // The pairing against the simulated controller's clock (EGM's tm, in whole ms).
    let offset_error_ms = offset_error_ms(&dev, &swept);
    eprintln!(
        "ABB sweep: {:.1} mm from the truth, time offset error {offset_error_ms:.2} ms, {} station and {} pose samples",
        error * 1e3,
        swept.samples,
        swept.robot_samples
    );
    assert!(
        offset_error_ms.abs() < 15.0,
        "time offset error {offset_error_ms:.2} ms"
    );
    // Every EGM sample of the sweep journalled, many to each station sample.
    assert_eq!(streamed(&records), swept.robot_samples);
    assert!(
        swept.robot_samples > 2 * swept.samples,
        "{} pose samples for {} station samples",
        swept.robot_samples,
        swept.samples
    );
}

#[test]
fn a_controller_without_a_pose_stream_is_refused_before_anything_moves() {
    let mut dev = abb_site(SPEED);
    // The same controller, its client without EGM.
    let tsloc_sim::live::SiteController::Abb(c) = dev.site.controller().clone() else {
        unreachable!("an ABB site")
    };
    let mut config = tsloc_robot::abb::client::AbbConfig::new(
        tsloc_robot::abb::client::RwsEndpoint::parse(&c.url("127.0.0.1")).expect("url"),
    );
    config.envelope.reach_radius = 3.0;
    dev.robot = tsloc::robot::Robot::Abb(Box::new(
        tsloc_robot::abb::client::AbbClient::connect(config).expect("client"),
    ));
    let truth = dev.site.true_pose();
    let mut records = Vec::new();
    let refused = sweep(&mut dev, &truth, &settings(path()), &mut records);
    match refused {
        Err(ProcedureError::Robot(f)) => {
            assert_eq!(f.kind, RobotFailureKind::Unsupported);
            assert!(f.message.contains("egm_port"), "{}", f.message);
        }
        other => panic!("{other:?}"),
    }
    assert!(records.is_empty(), "{records:?}");
    assert_eq!(
        c.with_state(|s| s.data.get("tsloc_request").cloned()),
        Some("0".into())
    );
}
