//! The session journal under faults, on the simulated site through the real drivers: a write
//! or fsync that fails (a writer failing on the n-th call, and a full tmpfs where the machine
//! lets a test mount one) stops the procedure before its next device command; a torn tail is
//! cut off and resume after resume works; a duplicated record names its line; a new session
//! refuses to replace a journal; a stop request ends the procedure before its next command.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use hil_tests::TempDir;
use hil_tests::sim_site::{devices, site};
use tsloc::error::SessionError;
use tsloc::journal::{self, DurableWrite, Journal, JournalError, Repair};
use tsloc::procedures::{Localization, ProcedureError};
use tsloc::robot::RobotFailure;
use tsloc::session::{JournalMode, OpenedJournal, SessionControl, open_journal, run_with_journal};
use tsloc_experiment::session_config;
use tsloc_robot::controller::{
    ControllerInfo, Motion, MoveReport, Pose, RobotController, RobotStatus, StampedPose,
};
use tsloc_robot::stop::StopRequest;
use tsloc_robot::ur::client::UrError;
use tsloc_sim::site::ExperimentSite;
use tsloc_station::{InstrumentInfo, Observation, SearchWindow, Target, TotalStation};

/// The error a killed process leaves: the link to the controller gone.
fn killed() -> RobotFailure {
    RobotFailure::Ur(UrError::ConnectionLost {
        interface: "primary",
        phase: tsloc_robot::controller::Phase::Started,
        detail: "killed".into(),
    })
}

/// Raised once the journal has failed; every device command after it is counted.
#[derive(Clone, Default)]
struct Alarm {
    raised: Arc<AtomicBool>,
    commands_after: Arc<AtomicUsize>,
    moves: Arc<AtomicUsize>,
}

impl Alarm {
    fn command(&self) {
        if self.raised.load(Ordering::SeqCst) {
            self.commands_after.fetch_add(1, Ordering::SeqCst);
        }
    }
}

/// A journal file that fails on its `fail_at`-th write (or fsync).
struct FailingFile {
    file: std::fs::File,
    calls: usize,
    fail_at: usize,
    fail_sync: bool,
    alarm: Alarm,
}

impl Write for FailingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.calls += 1;
        if !self.fail_sync && self.calls >= self.fail_at {
            self.alarm.raised.store(true, Ordering::SeqCst);
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        self.file.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl DurableWrite for FailingFile {
    fn sync(&mut self) -> std::io::Result<()> {
        if self.fail_sync && self.calls >= self.fail_at {
            self.alarm.raised.store(true, Ordering::SeqCst);
            return Err(std::io::Error::from_raw_os_error(5)); // EIO
        }
        self.file.sync_data()
    }
}

/// The robot, counting moves after the alarm; it may die after some moves (as a killed
/// process would) or raise a stop request during one (a signal arriving mid-move).
struct Watched<R> {
    inner: R,
    alarm: Alarm,
    moves: usize,
    die_after: Option<(usize, fn() -> RobotFailure)>,
    raise_during: Option<(usize, StopRequest)>,
}

impl<R: RobotController<Error = RobotFailure>> RobotController for Watched<R> {
    type Error = RobotFailure;
    fn info(&mut self) -> Result<ControllerInfo, RobotFailure> {
        self.inner.info()
    }
    fn status(&mut self) -> Result<RobotStatus, RobotFailure> {
        self.inner.status()
    }
    fn tcp_pose(&mut self) -> Result<StampedPose, RobotFailure> {
        self.inner.tcp_pose()
    }
    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, RobotFailure> {
        self.alarm.command();
        self.alarm.moves.fetch_add(1, Ordering::SeqCst);
        if let Some((n, error)) = self.die_after
            && n == self.moves
        {
            return Err(error());
        }
        self.moves += 1;
        let report = self.inner.move_linear(target, motion);
        if let Some((n, stop)) = &self.raise_during
            && *n == self.moves
        {
            stop.raise();
            self.alarm.raised.store(true, Ordering::SeqCst);
        }
        report
    }
    fn stop(&mut self) -> Result<(), RobotFailure> {
        self.inner.stop()
    }
}

/// The station, counting motion and measurement commands after the alarm.
struct WatchedStation<S> {
    inner: S,
    alarm: Alarm,
}

impl<S: TotalStation> TotalStation for WatchedStation<S> {
    type Error = S::Error;
    fn identify(&mut self) -> Result<InstrumentInfo, S::Error> {
        self.alarm.command();
        self.inner.identify()
    }
    fn set_target(&mut self, target: Target) -> Result<(), S::Error> {
        self.alarm.command();
        self.inner.set_target(target)
    }
    fn aim(&mut self, hz: f64, v: f64) -> Result<(), S::Error> {
        self.alarm.command();
        self.inner.aim(hz, v)
    }
    fn acquire(&mut self, window: SearchWindow) -> Result<(), S::Error> {
        self.alarm.command();
        self.inner.acquire(window)
    }
    fn set_lock(&mut self, on: bool) -> Result<(), S::Error> {
        self.alarm.command();
        self.inner.set_lock(on)
    }

    fn lock_status(&mut self) -> Result<tsloc_station::LockStatus, S::Error> {
        self.alarm.command();
        self.inner.lock_status()
    }
    fn measure(&mut self) -> Result<Observation, S::Error> {
        self.alarm.command();
        self.inner.measure()
    }
    // Aborting is how a failure stops the instrument: allowed after the alarm.
    fn abort(&mut self) -> Result<(), S::Error> {
        self.inner.abort()
    }
}

/// Runs a session into `opened` on fresh devices, watched by `alarm`; `die_after` kills the
/// robot link after that many moves, `stop` raises the request during that move.
fn run(
    site: &Arc<ExperimentSite>,
    opened: &mut OpenedJournal,
    alarm: &Alarm,
    die_after: Option<(usize, fn() -> RobotFailure)>,
    stop: Option<(usize, StopRequest)>,
) -> Result<Localization, SessionError> {
    let d = devices(site);
    let cfg = session_config(site);
    let mut station = WatchedStation {
        inner: d.station,
        alarm: alarm.clone(),
    };
    let mut robot = Watched {
        inner: d.robot,
        alarm: alarm.clone(),
        moves: 0,
        die_after,
        raise_during: stop.clone(),
    };
    let mut quiet = |_: &tsloc::procedures::Record| {};
    let mut control = SessionControl {
        stop: stop.map(|(_, s)| s),
        progress: &mut quiet,
        overlap: tsloc::procedures::Overlap::Track,
    };
    run_with_journal(&cfg, &mut station, &mut robot, opened, &mut control)
}

fn failing_journal(
    path: &std::path::Path,
    fail_at: usize,
    fail_sync: bool,
    alarm: &Alarm,
) -> OpenedJournal {
    let file = std::fs::File::create(path).unwrap();
    OpenedJournal {
        journal: Journal::from_writer(
            path,
            Box::new(FailingFile {
                file,
                calls: 0,
                fail_at,
                fail_sync,
                alarm: alarm.clone(),
            }),
            1,
        ),
        done: Vec::new(),
        tracked_before: 0,
        repair: Repair::None,
        resumed: false,
    }
}

#[test]
fn a_failed_journal_write_or_fsync_stops_before_the_next_device_command() {
    let site = site();
    for (fail_sync, what) in [(false, "write"), (true, "fsync")] {
        for fail_at in [2, 7] {
            let dir = TempDir::new(&format!("journal-fail-{what}-{fail_at}"));
            let path = dir.0.join("journal.jsonl");
            let alarm = Alarm::default();
            let mut opened = failing_journal(&path, fail_at, fail_sync, &alarm);
            let err = run(&site, &mut opened, &alarm, None, None).unwrap_err();
            let text = err.to_string();
            assert!(
                matches!(&err, SessionError::Procedure(ProcedureError::Journal(e)) if e.downcast_ref::<JournalError>().is_some()),
                "{what} at {fail_at}: {text}"
            );
            assert!(text.contains(&path.display().to_string()), "{text}");
            assert!(text.contains(what), "{text}");
            assert!(alarm.raised.load(Ordering::SeqCst));
            assert_eq!(
                alarm.commands_after.load(Ordering::SeqCst),
                0,
                "{what} failure at call {fail_at}: a device got a command after it"
            );
            // What was written stays readable: the records before the failure.
            let records = journal::read(&path).unwrap().entries;
            let expected = if fail_sync { fail_at } else { fail_at - 1 };
            assert_eq!(records.len(), expected, "{what} at {fail_at}");
        }
    }
}

#[test]
fn a_full_tmpfs_stops_the_session_with_the_journal_readable() {
    let dir = TempDir::new("journal-tmpfs");
    let mount = dir.0.join("tiny");
    std::fs::create_dir_all(&mount).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=4k", "tmpfs"])
        .arg(&mount)
        .output()
        .is_ok_and(|o| o.status.success());
    if !mounted {
        eprintln!("skipped: this machine does not let the test mount a tmpfs");
        return;
    }
    let path = mount.join("journal.jsonl");
    let site = site();
    let alarm = Alarm::default();
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    // The file system fills up mid-session; the journal's failure is the alarm.
    let err = run(&site, &mut opened, &alarm, None, None).unwrap_err();
    let text = err.to_string();
    let records = journal::read(&path).map(|c| c.entries);
    drop(opened);
    let unmounted = std::process::Command::new("umount")
        .arg(&mount)
        .status()
        .is_ok_and(|s| s.success());
    assert!(unmounted, "the test's tmpfs could not be unmounted");
    assert!(
        matches!(&err, SessionError::Procedure(ProcedureError::Journal(e)) if e.downcast_ref::<JournalError>().is_some()),
        "{text}"
    );
    assert!(text.contains("No space left on device"), "{text}");
    let records = records.unwrap();
    let moved = records.iter().filter(|r| r.kind() == "moved").count();
    let observed = records.iter().filter(|r| r.kind() == "observed").count();
    eprintln!(
        "4 KiB tmpfs: {} records kept ({moved} moves, {observed} points) before ENOSPC",
        records.len()
    );
    assert!(records.len() >= 2);
    // Every move the robot made is in the journal but the one whose record no longer fitted:
    // nothing moved after the failure.
    let made = alarm.moves.load(Ordering::SeqCst);
    assert!(made <= moved + 1, "{made} moves made, {moved} journalled");
}

#[test]
fn a_torn_tail_is_cut_off_and_resume_after_resume_finishes_the_session() {
    let site = site();
    let dir = TempDir::new("journal-torn");
    let path = dir.0.join("journal.jsonl");
    let alarm = Alarm::default();
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    run(&site, &mut opened, &alarm, Some((4, killed)), None).unwrap_err();
    drop(opened);
    // The process died while writing a record.
    let tear = |path: &std::path::Path| {
        let mut f = std::fs::OpenOptions::new().append(true).open(path).unwrap();
        f.write_all(b"{\"seq\":999,\"record\":\"obse").unwrap();
    };
    tear(&path);
    let mut opened = open_journal(&path, JournalMode::Resume).unwrap();
    assert!(
        matches!(opened.repair, Repair::CutTornRecord { .. }),
        "{}",
        opened.repair
    );
    let before = opened.done.len();
    assert!(before >= 3, "{before}");
    run(&site, &mut opened, &alarm, Some((2, killed)), None).unwrap_err();
    drop(opened);
    tear(&path);
    let mut opened = open_journal(&path, JournalMode::Resume).unwrap();
    assert!(matches!(opened.repair, Repair::CutTornRecord { .. }));
    let again = opened.done.len();
    assert!(again > before, "{again} after {before}");
    let points = run(&site, &mut opened, &alarm, None, None)
        .unwrap()
        .measured
        .len();
    let cfg = session_config(&site);
    assert!(points <= cfg.task.max_points, "{points} points");
    // The journal reads back whole, numbered without a gap, ending in the result.
    let records = journal::read(&path).unwrap().entries;
    assert_eq!(records.last().unwrap().kind(), "result");
    assert_eq!(records.iter().filter(|r| r.kind() == "resumed").count(), 2);
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r.seq, i as u64 + 1);
    }
}

#[test]
fn a_whole_last_record_without_its_line_end_is_kept() {
    let dir = TempDir::new("journal-no-newline");
    let path = dir.0.join("journal.jsonl");
    std::fs::write(
        &path,
        concat!(
            "{\"seq\":1,\"record\":\"gate\",\"chi2_passed\":true,\"worst_sigma_m\":0.004,\"tolerance_m\":0.0095,\"passed\":true}\n",
            "{\"seq\":2,\"record\":\"missed\",\"commanded\":[1.0,0.0,1.0],\"reason\":\"no target\"}"
        ),
    )
    .unwrap();
    let (records, repair) = journal::repair(&path).unwrap();
    assert_eq!(repair, Repair::AddedLineEnd);
    assert_eq!(records.len(), 2);
    assert!(std::fs::read_to_string(&path).unwrap().ends_with("}\n"));
}

#[test]
fn a_duplicated_or_corrupt_record_is_an_error_naming_its_line() {
    let dir = TempDir::new("journal-dup");
    let path = dir.0.join("journal.jsonl");
    let missed = |seq: u64| {
        format!(
            "{{\"seq\":{seq},\"record\":\"missed\",\"commanded\":[1.0,0.0,1.0],\"reason\":\"no target\"}}\n"
        )
    };
    let good = format!("{}{}", missed(1), missed(2));
    std::fs::write(&path, format!("{good}{}", missed(2))).unwrap();
    let err = open_journal(&path, JournalMode::Resume)
        .unwrap_err()
        .to_string();
    assert!(err.contains("journal.jsonl:3"), "{err}");
    assert!(err.contains("duplicated"), "{err}");
    std::fs::write(&path, format!("{}{{oops\n{good}", missed(1))).unwrap();
    let err = open_journal(&path, JournalMode::Resume)
        .unwrap_err()
        .to_string();
    assert!(err.contains("journal.jsonl:2"), "{err}");
    // Every record is read into its type: an unknown kind, a field too many or a session
    // record without its site file is an error naming the line, never skipped.
    for bad in [
        "{\"seq\":2,\"record\":\"teleported\"}",
        "{\"seq\":2,\"record\":\"missed\",\"commanded\":[1.0,0.0,1.0],\"reason\":\"x\",\"extra\":1}",
        "{\"seq\":2,\"record\":\"session\"}",
    ] {
        std::fs::write(&path, format!("{}{bad}\n{}", missed(1), missed(3))).unwrap();
        let err = journal::read(&path).unwrap_err().to_string();
        assert!(err.contains("journal.jsonl:2"), "{bad}: {err}");
    }
    std::fs::write(
        &path,
        "{\"seq\":1,\"record\":\"observed\",\"commanded\":[1,2]}\n",
    )
    .unwrap();
    let err = open_journal(&path, JournalMode::Resume)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("journal.jsonl:1") && err.contains("observed"),
        "{err}"
    );
}

#[test]
fn a_new_session_never_replaces_an_existing_journal() {
    let dir = TempDir::new("journal-exists");
    let path = dir.0.join("journal.jsonl");
    std::fs::write(&path, "precious measurements\n").unwrap();
    let err = Journal::create(&path, false).unwrap_err();
    assert!(matches!(err, JournalError::Exists { .. }));
    assert!(err.to_string().contains("--resume"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "precious measurements\n"
    );
    Journal::create(&path, true).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "");
}

#[test]
fn a_stop_request_mid_move_ends_the_procedure_before_the_next_command() {
    let site = site();
    let dir = TempDir::new("journal-stop");
    let path = dir.0.join("journal.jsonl");
    let alarm = Alarm::default();
    let stop = StopRequest::new();
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    let err = run(&site, &mut opened, &alarm, None, Some((3, stop))).unwrap_err();
    assert!(
        matches!(err, SessionError::Procedure(ProcedureError::Interrupted)),
        "{err}"
    );
    assert_eq!(alarm.commands_after.load(Ordering::SeqCst), 0);
    let records = journal::read(&path).unwrap().entries;
    let last = records.last().unwrap();
    assert_eq!(last.kind(), "interrupted", "{last:?}");
    assert_eq!(records.iter().filter(|r| r.kind() == "moved").count(), 3);
}

#[test]
fn a_resume_with_one_point_aims_from_it_and_keeps_the_maximum() {
    let site = site();
    let dir = TempDir::new("journal-one");
    let path = dir.0.join("journal.jsonl");
    let alarm = Alarm::default();
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    run(&site, &mut opened, &alarm, Some((1, killed)), None).unwrap_err();
    drop(opened);
    let mut opened = open_journal(&path, JournalMode::Resume).unwrap();
    assert_eq!(opened.done.len(), 1);
    let points = run(&site, &mut opened, &alarm, None, None)
        .unwrap()
        .measured
        .len();
    assert!(points <= session_config(&site).task.max_points);
    let records = journal::read(&path).unwrap().entries;
    assert_eq!(records.last().unwrap().kind(), "result");
}

#[test]
fn a_move_the_controller_reports_interrupted_ends_the_procedure_as_interrupted() {
    // The robot's failure kind is acted on: an interrupted move is an interrupted procedure,
    // not a robot fault.
    fn interrupted() -> RobotFailure {
        RobotFailure::Ur(UrError::Interrupted {
            phase: tsloc_robot::controller::Phase::Finished,
            at_rest: true,
        })
    }
    let site = site();
    let dir = TempDir::new("journal-robot-interrupted");
    let path = dir.0.join("journal.jsonl");
    let alarm = Alarm::default();
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    let err = run(&site, &mut opened, &alarm, Some((2, interrupted)), None).unwrap_err();
    assert!(
        matches!(err, SessionError::Procedure(ProcedureError::Interrupted)),
        "{err}"
    );
    let records = journal::read(&path).unwrap().entries;
    assert_eq!(records.last().unwrap().kind(), "interrupted");
}

#[test]
fn a_killed_session_resumes_from_its_journal_to_the_same_pose() {
    let site = site();
    let dir = TempDir::new("journal-killed");
    let alarm = Alarm::default();
    // Uninterrupted.
    let clean_path = dir.0.join("clean.jsonl");
    let mut opened = open_journal(&clean_path, JournalMode::New { overwrite: false }).unwrap();
    let clean = run(&site, &mut opened, &alarm, None, None).unwrap();
    drop(opened);

    // Killed after 5 moves, then resumed on fresh devices (a restarted process).
    let path = dir.0.join("killed.jsonl");
    let mut opened = open_journal(&path, JournalMode::New { overwrite: false }).unwrap();
    let err = run(&site, &mut opened, &alarm, Some((5, killed)), None).unwrap_err();
    assert!(matches!(err, SessionError::Procedure(_)), "{err}");
    assert!(err.to_string().contains("in the journal"));
    drop(opened);
    let before = journal::read(&path).unwrap().entries;
    let observed_before = journal::measured_points(&before).len();
    assert!((3..=5).contains(&observed_before), "{observed_before}");

    let mut opened = open_journal(&path, JournalMode::Resume).unwrap();
    let resumed = run(&site, &mut opened, &alarm, None, None).unwrap();
    let records = journal::read(&path).unwrap().entries;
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
}
