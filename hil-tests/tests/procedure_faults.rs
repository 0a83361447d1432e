//! The localisation session on the simulated site (the GeoCOM driver on the virtual station's
//! pty, the UR client on the simulated controller's TCP ports) under faults: each ends in a
//! typed error with a clear message and a consistent journal, or is handled by the procedure.

use hil_tests::TempDir;
use hil_tests::sim_site::{devices, site};
use tsloc::error::SessionError;
use tsloc::procedures::{
    DeviceFailure, LocalizeSettings, MeasureSettings, ProcedureError, localize,
};
use tsloc::session::run_session;
use tsloc::station::{StationDriver, StationFailure};
use tsloc_experiment::session_config;
use tsloc_robot::controller::RobotFailureKind;
use tsloc_sim::ur::UrFault;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Method, SolverConfig};
use tsloc_station::{FailureKind, InstrumentInfo, Observation, SearchWindow, Target, TotalStation};

/// Every line of the journal is a whole JSON object; returns the records.
fn consistent_journal(path: &std::path::Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("whole JSON line");
            assert!(v.is_object());
            v
        })
        .collect()
}

fn run_with_fault(fault: UrFault, name: &str) -> (SessionError, Vec<serde_json::Value>) {
    let dir = TempDir::new(name);
    let path = dir.0.join("journal.jsonl");
    let site = site();
    let mut d = devices(&site);
    // Healthy for the first points, then the fault strikes on a later move.
    let cfg = session_config(&site);
    let tsloc_sim::live::SiteController::Ur(ur) = d.site.controller().clone() else {
        panic!("the demo site runs the UR controller by default");
    };
    let mut moves = 0;
    let mut robot = FaultAfter {
        inner: &mut d.robot,
        moves: &mut moves,
        after: 4,
        arm: Box::new(move || ur.with_state(|c| c.arm.set_fault(Some(fault)))),
    };
    let err = run_session(&cfg, &mut d.station, &mut robot, &path, false).unwrap_err();
    (err, consistent_journal(&path))
}

/// Arms a fault in the simulated controller before the `after`-th move.
struct FaultAfter<'a, R> {
    inner: &'a mut R,
    moves: &'a mut usize,
    after: usize,
    arm: Box<dyn Fn()>,
}

impl<R: tsloc_robot::controller::RobotController> tsloc_robot::controller::RobotController
    for FaultAfter<'_, R>
{
    type Error = R::Error;
    fn info(&mut self) -> Result<tsloc_robot::controller::ControllerInfo, R::Error> {
        self.inner.info()
    }
    fn status(&mut self) -> Result<tsloc_robot::controller::RobotStatus, R::Error> {
        self.inner.status()
    }
    fn tcp_pose(&mut self) -> Result<tsloc_robot::controller::StampedPose, R::Error> {
        self.inner.tcp_pose()
    }
    fn move_linear(
        &mut self,
        target: &tsloc_robot::controller::Pose,
        motion: &tsloc_robot::controller::Motion,
    ) -> Result<tsloc_robot::controller::MoveReport, R::Error> {
        *self.moves += 1;
        if *self.moves == self.after {
            (self.arm)();
        }
        self.inner.move_linear(target, motion)
    }
    fn stop(&mut self) -> Result<(), R::Error> {
        self.inner.stop()
    }
}

#[test]
fn the_controller_dropping_the_connection_mid_move_stops_with_the_journal_intact() {
    let (err, journal) = run_with_fault(UrFault::DisconnectMidMove, "disconnect");
    let text = err.to_string();
    assert!(
        matches!(
            err,
            SessionError::Procedure(ProcedureError::Robot(DeviceFailure {
                kind: RobotFailureKind::Link,
                ..
            }))
        ),
        "{text}"
    );
    // The phase the client was in when the link went: at mid-move normally the program's
    // finish, but on a loaded machine the client may not have read the program's start yet.
    assert!(
        text.contains("connection lost during program finish")
            || text.contains("connection lost during program start"),
        "{text}"
    );
    assert!(text.contains("in the journal"), "{text}");
    let observed = journal.iter().filter(|r| r["record"] == "observed").count();
    assert_eq!(observed, 3, "the three points before the fault are kept");
    assert_eq!(journal[0]["record"], "session");
}

#[test]
fn a_protective_stop_mid_move_stops_with_its_own_error() {
    let (err, journal) = run_with_fault(UrFault::ProtectiveStopMidMove, "protective");
    let text = err.to_string();
    assert!(
        text.contains("protective stop during program finish")
            || text.contains("protective stop during program start"),
        "{text}"
    );
    assert!(journal.iter().filter(|r| r["record"] == "observed").count() == 3);
    assert!(journal.iter().all(|r| r["record"] != "result"));
}

/// A station whose `n`-th measurement locked a reflector 50 mm beside the prism (inside the
/// ATR window and the distance gate, so only the solver's tests can catch it), through the real
/// driver otherwise.
struct WrongLockOnce<'a, S> {
    inner: &'a mut S,
    count: usize,
    at: usize,
}

impl<S: TotalStation> TotalStation for WrongLockOnce<'_, S> {
    type Error = S::Error;
    fn identify(&mut self) -> Result<InstrumentInfo, S::Error> {
        self.inner.identify()
    }
    fn set_target(&mut self, target: Target) -> Result<(), S::Error> {
        self.inner.set_target(target)
    }
    fn aim(&mut self, hz: f64, v: f64) -> Result<(), S::Error> {
        self.inner.aim(hz, v)
    }
    fn acquire(&mut self, window: SearchWindow) -> Result<(), S::Error> {
        self.inner.acquire(window)
    }
    fn set_lock(&mut self, on: bool) -> Result<(), S::Error> {
        self.inner.set_lock(on)
    }

    fn lock_status(&mut self) -> Result<tsloc_station::LockStatus, S::Error> {
        self.inner.lock_status()
    }
    fn measure(&mut self) -> Result<Observation, S::Error> {
        let mut o = self.inner.measure()?;
        self.count += 1;
        if self.count == self.at {
            o.hz += 0.05 / o.sd.unwrap_or(1.0);
        }
        Ok(o)
    }
    fn abort(&mut self) -> Result<(), S::Error> {
        self.inner.abort()
    }
}

#[test]
fn a_blunder_point_is_rejected_and_measured_again() {
    let dir = TempDir::new("blunder");
    let path = dir.0.join("journal.jsonl");
    let site = site();
    let mut d = devices(&site);
    let cfg = session_config(&site);
    let mut station = WrongLockOnce {
        inner: &mut d.station,
        count: 0,
        at: 6,
    };
    let l = run_session(&cfg, &mut station, &mut d.robot, &path, false).unwrap();
    let journal = consistent_journal(&path);
    let solves: Vec<&serde_json::Value> =
        journal.iter().filter(|r| r["record"] == "solved").collect();
    let first_rejected = solves[0]["rejected"].as_array().unwrap();
    assert_eq!(first_rejected.len(), 1, "{solves:?}");
    assert_eq!(first_rejected[0], 5, "the sixth point");
    // The same commanded point was measured again, and the final fit keeps every point.
    let observed: Vec<&serde_json::Value> = journal
        .iter()
        .filter(|r| r["record"] == "observed")
        .collect();
    let sixth = &observed[5]["commanded"];
    assert!(observed[6..].iter().any(|o| &o["commanded"] == sixth));
    assert_eq!(l.registration.rejected().count(), 0);
    assert!(l.registration.fit.passed);
}

#[test]
fn a_geometry_the_solver_refuses_is_a_typed_error() {
    let site = site();
    let mut d = devices(&site);
    let cfg = session_config(&site);
    let mut settings: LocalizeSettings = cfg.localize_settings();
    // Three points on one line through the arm's reach.
    settings.reuse_points = vec![
        Vector3::new(1.0, -1.0, 1.0),
        Vector3::new(1.0, 0.0, 1.0),
        Vector3::new(1.0, 1.0, 1.0),
    ];
    settings.gate = false;
    settings.points = 3;
    settings.method = Method::Ml;
    let measure: MeasureSettings = cfg.measure_settings();
    let err = localize(
        &mut d.station,
        &mut d.robot,
        &cfg.guess(),
        &settings,
        &SolverConfig::new(cfg.noise()),
        &measure,
        &[],
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(err, ProcedureError::Solve(_)), "{err}");
    assert!(err.to_string().contains("collinear"), "{err}");
}

/// The station through the real driver with faults: its `at`-th acquisition fails with
/// `error` (a lost link, a timeout, or a genuine miss), and its LOCK never holds (it reads
/// locked out) or, `lock_absent`, is refused as unsupported. Counts the lock calls.
struct Faulty<'a> {
    inner: &'a mut StationDriver<tsloc_station::host::HostPort>,
    count: usize,
    at: usize,
    error: tsloc_station::geocom::DriverError<std::io::Error>,
    lock_absent: bool,
    set_lock_on: usize,
    status_reads: usize,
    last_lock: Option<bool>,
}

impl<'a> Faulty<'a> {
    fn new(inner: &'a mut StationDriver<tsloc_station::host::HostPort>) -> Self {
        Self {
            inner,
            count: 0,
            at: usize::MAX,
            error: tsloc_station::geocom::DriverError::Closed,
            lock_absent: false,
            set_lock_on: 0,
            status_reads: 0,
            last_lock: None,
        }
    }
}

type GeoComError = StationFailure<std::io::Error>;

impl TotalStation for Faulty<'_> {
    type Error = GeoComError;
    fn identify(&mut self) -> Result<InstrumentInfo, GeoComError> {
        self.inner.identify()
    }
    fn set_target(&mut self, target: Target) -> Result<(), GeoComError> {
        self.inner.set_target(target)
    }
    fn aim(&mut self, hz: f64, v: f64) -> Result<(), GeoComError> {
        self.inner.aim(hz, v)
    }
    fn acquire(&mut self, window: SearchWindow) -> Result<(), GeoComError> {
        self.count += 1;
        if self.count == self.at {
            return Err(StationFailure::Geocom(match &self.error {
                tsloc_station::geocom::DriverError::Timeout { rpc } => {
                    tsloc_station::geocom::DriverError::Timeout { rpc: *rpc }
                }
                tsloc_station::geocom::DriverError::Instrument { rpc, code } => {
                    tsloc_station::geocom::DriverError::Instrument {
                        rpc: *rpc,
                        code: *code,
                    }
                }
                _ => tsloc_station::geocom::DriverError::Closed,
            }));
        }
        self.inner.acquire(window)
    }
    fn set_lock(&mut self, on: bool) -> Result<(), GeoComError> {
        if on {
            self.set_lock_on += 1;
        }
        self.last_lock = Some(on);
        if self.lock_absent {
            return Err(StationFailure::Geocom(
                tsloc_station::geocom::DriverError::Unsupported {
                    rpc: 18007,
                    generation: tsloc_station::geocom::Generation::Tps1000,
                },
            ));
        }
        self.inner.set_lock(on)
    }
    // Never locked: every point is acquired with ATR, so the `at`-th acquisition is a point's.
    fn lock_status(&mut self) -> Result<tsloc_station::LockStatus, GeoComError> {
        self.status_reads += 1;
        Ok(tsloc_station::LockStatus::LockedOut)
    }
    fn measure(&mut self) -> Result<Observation, GeoComError> {
        self.inner.measure()
    }
    fn abort(&mut self) -> Result<(), GeoComError> {
        self.inner.abort()
    }
}

#[test]
fn a_lost_link_during_acquisition_stops_the_procedure_and_only_a_real_miss_is_a_missed_point() {
    use tsloc_station::geocom::DriverError;
    let site = site();
    let cfg = session_config(&site);
    for (error, lost) in [
        (
            DriverError::Timeout { rpc: 9037 },
            Some(FailureKind::Timeout),
        ),
        (DriverError::Closed, Some(FailureKind::Link)),
        (
            DriverError::Instrument {
                rpc: 9037,
                code: 8710,
            },
            None,
        ),
    ] {
        let what = error.to_string();
        let dir = TempDir::new("acquire-fails");
        let path = dir.0.join("journal.jsonl");
        let mut d = devices(&site);
        let mut station = Faulty {
            at: 4,
            error,
            ..Faulty::new(&mut d.station)
        };
        let result = run_session(&cfg, &mut station, &mut d.robot, &path, false);
        let journal = consistent_journal(&path);
        let missed = journal.iter().filter(|r| r["record"] == "missed").count();
        if let Some(kind) = lost {
            let err = result.unwrap_err();
            assert!(
                matches!(&err, SessionError::Procedure(ProcedureError::Station(f)) if f.kind == kind),
                "{what}: {err}"
            );
            assert_eq!(missed, 0, "{what}: recorded as a missed point");
            let last = journal.last().unwrap();
            assert_eq!(last["record"], "stopped", "{what}: {last}");
            assert!(
                last["error"].as_str().unwrap().contains(&what),
                "{what}: {last}"
            );
            assert_eq!(
                journal.iter().filter(|r| r["record"] == "observed").count(),
                3,
                "{what}"
            );
        } else {
            assert!(
                result.is_ok(),
                "{what}: {:?}",
                result.err().map(|e| e.to_string())
            );
            assert!(missed >= 1, "{what}: the miss was not recorded");
        }
    }
}

#[test]
fn a_lost_lock_falls_back_to_aiming_and_an_instrument_without_lock_turns_instead() {
    let site = site();
    let cfg = session_config(&site);
    for absent in [false, true] {
        let dir = TempDir::new("broken-lock");
        let path = dir.0.join("journal.jsonl");
        let mut d = devices(&site);
        let mut station = Faulty {
            lock_absent: absent,
            ..Faulty::new(&mut d.station)
        };
        let l = run_session(&cfg, &mut station, &mut d.robot, &path, false)
            .unwrap_or_else(|e| panic!("absent {absent}: {e}"));
        assert!(l.gate.passed, "absent {absent}");
        let points = l.measured.len();
        let journal = consistent_journal(&path);
        let missed = journal.iter().filter(|r| r["record"] == "missed").count();
        assert_eq!(missed, 0, "absent {absent}: every point aimed at and found");
        if absent {
            // Refused once as unsupported: never asked again, never read.
            assert_eq!(
                (station.set_lock_on, station.status_reads),
                (1, 0),
                "absent"
            );
        } else {
            // Locked after every point, found lost before every next one, and the LOCK mode
            // switched off once the points were in.
            assert_eq!(station.set_lock_on, points, "lost");
            assert_eq!(station.status_reads, points - 1, "lost");
            assert_eq!(station.last_lock, Some(false), "lost");
        }
    }
}
