//! `tsloc monitor`'s procedure against the live simulated site: the station locks onto the
//! prism on the resting arm; a 2 mm slip of the base across the line of sight (the simulated
//! site's `shift`) is reported within 1.5 s of device time and nothing before it; with
//! `on_shift = stop` the arm is stopped and the monitor ends; settings that cannot work and a
//! prism that is not there are refused with their own errors.

mod common;

use tsloc::procedures::{
    MonitorEnd, MonitorError, MonitorOutcome, MonitorSettings, OnShift, ProcedureError, Record,
    monitor,
};
use tsloc_experiment::{Devices, site_clock};
use tsloc_solver::nalgebra::{Matrix6, Vector3};
use tsloc_solver::shift::{ShiftConfig, ShiftError};
use tsloc_solver::{Base, PoseWithCovariance, Station};

/// The site's speed: device seconds a real second.
const SPEED: f64 = 20.0;

fn settings(on_shift: OnShift, duration_s: u64) -> MonitorSettings {
    MonitorSettings {
        test: ShiftConfig::default(),
        on_shift,
        duration: Some(tsloc_time::Duration::from_secs(duration_s)),
        at_rest: 1e-4,
        tracking: tsloc::choice::Instrument::Pos150.tracking_model(),
        window: 0.5f64.to_radians(),
        relock_every: tsloc_time::Duration::from_secs(1),
    }
}

/// The truth 20 mm off with a localisation's covariance: the monitor tests changes, not the
/// localisation.
fn localized(dev: &Devices) -> PoseWithCovariance<Base, Station> {
    let truth = dev.site.true_pose();
    let off = tsloc_solver::Pose::new(
        *truth.rotation(),
        truth.translation() + Vector3::new(0.012, -0.015, 0.004),
    );
    let mut c = Matrix6::zeros();
    for i in 0..3 {
        c[(i, i)] = 1e-3f64.powi(2);
        c[(i + 3, i + 3)] = 0.01f64.powi(2);
    }
    PoseWithCovariance::new(off, c)
}

/// How many measurements after the first `slipped_after` the one stamped `device_ms` is.
fn measurements_after(records: &[Record], slipped_after: usize, device_ms: i64) -> usize {
    let stamps: Vec<i64> = records
        .iter()
        .filter_map(|r| match r {
            Record::Tracked { device_ms, .. } => Some(*device_ms),
            _ => None,
        })
        .collect();
    let index = stamps
        .iter()
        .position(|t| *t == device_ms)
        .expect("the event's measurement was journalled");
    (index + 1).saturating_sub(slipped_after)
}

/// The horizontal direction across the line of sight from the station to the arm, site frame.
fn across_the_line_of_sight(dev: &Devices) -> Vector3<f64> {
    let station = dev.site.site.stations[dev.site.setup()].position;
    let prism = dev.site.prism_in_site();
    let sight = Vector3::new(prism.x - station.x, prism.y - station.y, 0.0).normalize();
    Vector3::new(-sight.y, sight.x, 0.0)
}

/// Watches the base, the base slipping by `shift` (site frame, metres) after `after` samples;
/// every record and the station's clock at the slip.
fn watch(
    dev: &mut Devices,
    settings: &MonitorSettings,
    shift: Option<(usize, Vector3<f64>)>,
) -> (
    Result<MonitorOutcome, ProcedureError>,
    Vec<Record>,
    Option<f64>,
) {
    let pose = localized(dev);
    let Devices {
        station,
        robot,
        site,
    } = dev;
    let clock = site_clock(SPEED);
    let mut records = Vec::new();
    let mut shifted_at = None;
    let mut samples = 0;
    let outcome = monitor(station, robot, &pose, settings, &clock, &mut |r: Record| {
        if matches!(r, Record::Tracked { .. }) {
            samples += 1;
            if let Some((after, by)) = shift
                && samples == after
            {
                site.shift_base(by.x, by.y).expect("a shift the site takes");
                shifted_at = Some(site.station_clock_ms());
            }
        }
        records.push(r);
    });
    (outcome, records, shifted_at)
}

#[test]
fn a_slip_of_two_millimetres_is_reported_within_a_second_and_a_half_and_nothing_before() {
    let mut dev = common::live_site(SPEED);
    let across = across_the_line_of_sight(&dev) * 0.002;
    // 100 samples set the reference; 60 more are watched before the slip.
    let (outcome, records, shifted_at) = watch(
        &mut dev,
        &settings(OnShift::Report, 60),
        Some((160, across)),
    );
    let outcome = outcome.expect("monitor");
    let shifted_at = shifted_at.unwrap_or_else(|| panic!("no slip: {outcome:?}"));
    assert_eq!(outcome.ended, MonitorEnd::Elapsed);
    // The arm rests: only the first measurement, before two reads showed it, is not tested.
    assert_eq!(outcome.moving, 1, "{outcome:?}");
    assert!(outcome.samples >= 200, "{outcome:?}");
    assert_eq!(outcome.events.len(), 1, "{:?}", outcome.events);
    let event = &outcome.events[0];
    assert!(
        event.device_ms as f64 > shifted_at,
        "{event:?} before {shifted_at}"
    );
    // Within 1.5 s of the instrument's rate: 15 measurements after the slip at most.
    let after = measurements_after(&records, 160, event.device_ms);
    assert!(
        (1..=15).contains(&after),
        "reported {after} measurements after the slip"
    );
    // Across the line of sight the station sees it to a fraction of a millimetre; the
    // reported size carries the distance's noise of the few samples since.
    assert!(event.horizontal_mm > 0.5, "{event:?}");
    assert!(event.horizontal_sigma_mm > 0.0 && event.horizontal_sigma_mm < 5.0);
    // The event is journalled where it happened: after the sample that showed it.
    let journalled: Vec<&Record> = records
        .iter()
        .filter(|r| matches!(r, Record::BaseShift(_)))
        .collect();
    assert_eq!(journalled.len(), 1);
    let numbers = common::tracked_numbers(&records);
    assert_eq!(numbers.len(), outcome.samples);
    assert!(numbers.windows(2).all(|w| w[1] > w[0]), "numbered in order");
}

#[test]
fn with_on_shift_stop_the_arm_is_stopped_and_the_monitor_ends() {
    let mut dev = common::live_site(SPEED);
    let across = across_the_line_of_sight(&dev) * 0.004;
    let (outcome, records, _) = watch(&mut dev, &settings(OnShift::Stop, 60), Some((120, across)));
    let outcome = outcome.expect("monitor");
    assert_eq!(outcome.ended, MonitorEnd::ArmStopped);
    assert_eq!(outcome.events.len(), 1);
    assert!(outcome.watched_s < 60.0);
    // The event came after the slip, and it was the last thing the monitor did.
    assert!(measurements_after(&records, 120, outcome.events[0].device_ms) >= 1);
    assert!(
        matches!(records.last(), Some(Record::BaseShift(_))),
        "{:?}",
        records.last()
    );
}

#[test]
fn settings_that_cannot_work_and_a_prism_that_is_not_there_are_refused() {
    let mut dev = common::live_site(SPEED);
    let mut bad = settings(OnShift::Report, 5);
    bad.test.shift = 0.0;
    let (refused, records, _) = watch(&mut dev, &bad, None);
    assert!(
        matches!(
            refused,
            Err(ProcedureError::Monitor(MonitorError::Test(
                ShiftError::BadConfig("shift")
            )))
        ),
        "{refused:?}"
    );
    assert!(records.is_empty(), "nothing was done: {records:?}");
    // A pose 3 m off: the station aims where no prism is.
    let pose = localized(&dev);
    let far = PoseWithCovariance::new(
        tsloc_solver::Pose::new(
            *pose.pose.rotation(),
            pose.pose.translation() + Vector3::new(0.0, 3.0, 0.0),
        ),
        pose.covariance,
    );
    let clock = site_clock(SPEED);
    let missing = monitor(
        &mut dev.station,
        &mut dev.robot,
        &far,
        &settings(OnShift::Report, 5),
        &clock,
        &mut |_: Record| {},
    );
    assert!(
        matches!(
            missing,
            Err(ProcedureError::Monitor(MonitorError::NotFound { .. }))
        ),
        "{missing:?}"
    );
}
