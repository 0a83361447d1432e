//! `tsloc localize`'s session on the simulated site: a run killed midway (the robot link dies
//! after a few moves) resumes from its journal without re-measuring and reaches the same pose
//! as an uninterrupted run; every journal line is a complete JSON record.

use std::sync::Arc;

use tsloc::session::{SessionConfig, SessionError, run_session};
use tsloc_cli::demo::{DemoSettings, Devices, session_config as config, start};
use tsloc_robot::controller::{
    ControllerInfo, Motion, MoveReport, Pose, RobotController, RobotStatus, StampedPose,
};
use tsloc_robot::ur::client::UrError;
use tsloc_sim::site::{ExperimentSite, SiteParams};

/// A controller that dies (as the process would) after `moves` moves.
struct DiesAfter<R> {
    inner: R,
    moves: usize,
}

impl<R: RobotController<Error = UrError>> RobotController for DiesAfter<R> {
    type Error = UrError;
    fn info(&mut self) -> Result<ControllerInfo, UrError> {
        self.inner.info()
    }
    fn status(&mut self) -> Result<RobotStatus, UrError> {
        self.inner.status()
    }
    fn tcp_pose(&mut self) -> Result<StampedPose, UrError> {
        self.inner.tcp_pose()
    }
    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, UrError> {
        if self.moves == 0 {
            return Err(killed());
        }
        self.moves -= 1;
        self.inner.move_linear(target, motion)
    }
    fn stop(&mut self) -> Result<(), UrError> {
        self.inner.stop()
    }
}

/// The error a killed process leaves: the link to the controller gone.
fn killed() -> UrError {
    UrError::ConnectionLost {
        interface: "primary",
        phase: tsloc_robot::controller::Phase::Started,
        detail: "killed".into(),
    }
}

fn site() -> Arc<ExperimentSite> {
    Arc::new(ExperimentSite::generate(SiteParams::default()))
}

fn devices(site: &Arc<ExperimentSite>) -> Devices {
    start(&site.params, &DemoSettings::default()).expect("simulated site")
}

#[test]
fn a_killed_session_resumes_from_its_journal_to_the_same_pose() {
    let dir = std::env::temp_dir().join(format!("tsloc-journal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let site = site();
    let cfg = config(&site);

    // Uninterrupted.
    let clean_path = dir.join("clean.jsonl");
    let mut d = devices(&site);
    let clean = run_session(&cfg, &mut d.station, &mut d.robot, &clean_path, false).unwrap();
    drop(d);

    // Killed after 5 moves, then resumed on fresh devices (a restarted process).
    let path = dir.join("killed.jsonl");
    let mut d = devices(&site);
    let mut dying = DiesAfter {
        inner: d.robot,
        moves: 5,
    };
    let err = run_session(&cfg, &mut d.station, &mut dying, &path, false).unwrap_err();
    assert!(matches!(err, SessionError::Procedure(_)), "{err}");
    assert!(err.to_string().contains("in the journal"));
    drop(dying);
    drop(d.station);
    let before = tsloc::journal::read(&path).unwrap().entries;
    let observed_before = tsloc::journal::measured_points(&before).len();
    assert!((3..=5).contains(&observed_before), "{observed_before}");

    let mut d = devices(&site);
    let resumed = run_session(&cfg, &mut d.station, &mut d.robot, &path, true).unwrap();
    let records = tsloc::journal::read(&path).unwrap().entries;
    let moves_after = records
        .iter()
        .skip(before.len())
        .filter(|r| r.kind() == "moved")
        .count();
    // Nothing measured before the kill was measured again.
    assert_eq!(moves_after, clean.measured.len() - observed_before);
    assert_eq!(resumed.measured.len(), clean.measured.len());
    assert_eq!(records.last().unwrap().kind(), "result");
    assert!(records.iter().any(|r| r.kind() == "resumed"));

    // The same pose: the simulator's noise depends on what is measured, so only the settle
    // jitter of the reported TCP (µm) differs between the runs.
    let (a, b) = (
        &clean.registration.pose.pose,
        &resumed.registration.pose.pose,
    );
    let dt = (a.translation() - b.translation()).norm();
    let dr = (a.rotation().inverse() * b.rotation()).angle();
    assert!(
        dt < 1e-4 && dr < 2e-5,
        "translation {dt} m, rotation {dr} rad apart"
    );
    assert_eq!(clean.gate.passed, resumed.gate.passed);

    // Every line is a whole JSON object.
    let text = std::fs::read_to_string(&path).unwrap();
    for line in text.lines() {
        assert!(
            serde_json::from_str::<serde_json::Value>(line)
                .unwrap()
                .is_object()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn site_files_are_checked_with_the_field_named() {
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&good).expect("shipped example parses");
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&sim).expect("shipped example parses");
    for (bad, needle) in [
        (
            good.replace("instrument = \"ts16\"", "instrument = \"xyz\""),
            "unknown variant `xyz`, expected `pos150` or `ts16`",
        ),
        (
            good.replace("vendor = \"ur\"", "vendor = \"abb\""),
            "unknown variant `abb`, expected `ur`",
        ),
        (
            good.replace("speed = 0.25 ", "speedy = 0.25 "),
            "unknown field",
        ),
        (good.replace("points = 6", "points = 2"), "task.points"),
        (
            good.replace("protocol = \"geocom\"", "protocol = \"gsi\""),
            "motorised GeoCOM",
        ),
        ("[station]\nport = 3".to_string(), "invalid type"),
    ] {
        let e = SessionConfig::from_toml(&bad).unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}
