//! `tsloc localize`, one run: the localisation procedure against devices from a site file, into
//! its journal (new or resumed), stopping everything when anything fails.

use std::path::{Path, PathBuf};

use tsloc_robot::controller::RobotController;
use tsloc_robot::stop::StopRequest;
use tsloc_solver::{Base, PoseWithCovariance, SolverConfig, Station};
use tsloc_station::TotalStation;
use tsloc_station::tracking::TrackingStation;

use crate::error::SessionError;
use crate::journal::{self, Journal, SessionRecord};
use crate::procedures::{
    Localization, LocalizeSettings, MeasureSettings, Measured, MonitorOutcome, Overlap,
    ProcedureError, Record, Sink, check_stop, localize, monitor,
};
use crate::report::report;
use crate::site::SessionConfig;

/// How a session starts its journal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JournalMode {
    /// A new journal; an existing one is refused unless `overwrite`.
    New {
        /// Replace an existing journal.
        overwrite: bool,
    },
    /// Continue an existing journal: its torn tail is repaired, its points are not measured
    /// again.
    Resume,
}

/// A journal opened for a session: where it stands and what it already holds.
#[derive(Debug)]
pub struct OpenedJournal {
    /// The journal, appending.
    pub journal: Journal,
    /// The points it holds (resuming).
    pub done: Vec<Measured>,
    /// The tracking samples it holds (resuming): a sweep cut short is swept again, since its
    /// clock mappings ended with the process that made them.
    pub tracked_before: usize,
    /// What was mended at its tail (resuming).
    pub repair: journal::Repair,
    /// Whether this continues an earlier session.
    pub resumed: bool,
}

/// Opens (or creates) the journal at `path` for a session.
pub fn open_journal(path: &Path, mode: JournalMode) -> Result<OpenedJournal, SessionError> {
    match mode {
        JournalMode::New { overwrite } => Ok(OpenedJournal {
            journal: Journal::create(path, overwrite).map_err(SessionError::Journal)?,
            done: Vec::new(),
            tracked_before: 0,
            repair: journal::Repair::None,
            resumed: false,
        }),
        JournalMode::Resume => {
            // Locked before it is read or mended, for the whole session.
            let lock = journal::JournalLock::acquire(path, false).map_err(SessionError::Journal)?;
            let (records, repair) = journal::repair(path).map_err(SessionError::Journal)?;
            let done = journal::measured_points(&records);
            let tracked_before = records
                .iter()
                .filter(|e| {
                    matches!(
                        e.record,
                        journal::JournalRecord::Procedure(Record::Tracked { .. })
                    )
                })
                .count();
            Ok(OpenedJournal {
                journal: Journal::append_to(lock, journal::next_seq(&records)),
                done,
                tracked_before,
                repair,
                resumed: true,
            })
        }
    }
}

/// What a running session is told and tells: a stop request checked before every device
/// command, and every record as it is journalled (for progress).
pub struct SessionControl<'a> {
    /// Raised by a signal: the procedure stops before its next device command.
    pub stop: Option<StopRequest>,
    /// Shown every record after it is journalled.
    pub progress: &'a mut dyn FnMut(&Record),
    /// What the instrument does while the arm moves (see [`Overlap`]).
    pub overlap: Overlap,
}

/// The journal as the procedure's sink: a record that cannot be made durable, or a raised
/// stop request, ends the procedure before its next device command.
pub(crate) struct JournalSink<'a, 'b> {
    pub(crate) journal: &'a mut Journal,
    pub(crate) control: &'a mut SessionControl<'b>,
}

impl Sink for JournalSink<'_, '_> {
    fn record(&mut self, record: Record) -> Result<(), ProcedureError> {
        self.journal
            .append(&record)
            .map_err(|e| ProcedureError::Journal(Box::new(e)))?;
        (self.control.progress)(&record);
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<(), ProcedureError> {
        check_stop(self.control.stop.as_ref())
    }
}

/// Runs the procedure with the journal at `journal_path`; with `resume`, the points already
/// in it are not measured again and the journal is appended to (a new journal refuses to
/// replace an existing one).
pub fn run_session<S: TotalStation + Send, R: RobotController>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    journal_path: &Path,
    resume: bool,
) -> Result<Localization, SessionError> {
    let mode = if resume {
        JournalMode::Resume
    } else {
        JournalMode::New { overwrite: false }
    };
    let mut opened = open_journal(journal_path, mode)?;
    let mut quiet = |_: &Record| {};
    let mut control = SessionControl {
        stop: None,
        progress: &mut quiet,
        overlap: Overlap::default(),
    };
    run_with_journal(config, station, robot, &mut opened, &mut control)
}

/// Runs the procedure into an opened journal. Every record is durable before the next device
/// command; a journal failure or a stop request ends the procedure there. Stopping for any
/// reason, the arm is told to stop and the instrument to abort, and what happened is
/// journalled when the journal still takes it.
pub fn run_with_journal<S: TotalStation + Send, R: RobotController>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
) -> Result<Localization, SessionError> {
    localize_with_journal(
        config,
        &config.localize_settings(),
        station,
        robot,
        opened,
        control,
    )
}

/// [`run_with_journal`] with the procedure's settings given (a network run measures the points
/// of an earlier run at the same stop first).
pub(crate) fn localize_with_journal<S: TotalStation + Send, R: RobotController>(
    config: &SessionConfig,
    settings: &LocalizeSettings,
    station: &mut S,
    robot: &mut R,
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
) -> Result<Localization, SessionError> {
    append_head(config, opened)?;
    let journal = &mut opened.journal;
    let result = {
        let measure = MeasureSettings {
            overlap: control.overlap,
            ..config.measure_settings()
        };
        let mut sink = JournalSink { journal, control };
        localize(
            station,
            robot,
            &config.guess(),
            settings,
            &SolverConfig::new(config.noise()),
            &measure,
            &opened.done,
            &mut sink,
        )
    };
    let result = stop_wins(control, result);
    conclude(opened, station, robot, result, |l| SessionRecord::Result {
        report: report(l, config),
    })
}

/// Runs `procedure` with the host's clock (since now) into the opened journal as its sink.
pub(crate) fn with_host_clock<T>(
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
    procedure: impl FnOnce(&dyn Fn() -> tsloc_time::Instant, &mut dyn Sink) -> Result<T, ProcedureError>,
) -> Result<T, ProcedureError> {
    let host = tsloc_time::host::SinceStart::new();
    let clock = move || host.now();
    let mut sink = JournalSink {
        journal: &mut opened.journal,
        control,
    };
    procedure(&clock, &mut sink)
}

/// How a session ends: the record of its outcome journalled, or whatever stopped it handled as
/// [`stopped`] does.
fn conclude<T, S: TotalStation, R: RobotController>(
    opened: &mut OpenedJournal,
    station: &mut S,
    robot: &mut R,
    result: Result<T, ProcedureError>,
    record: impl FnOnce(&T) -> SessionRecord,
) -> Result<T, SessionError> {
    match result {
        Ok(outcome) => {
            opened
                .journal
                .append(&record(&outcome))
                .map_err(SessionError::Journal)?;
            Ok(outcome)
        }
        Err(e) => Err(stopped(&mut opened.journal, station, robot, e)),
    }
}

/// [`conclude`] for a procedure that tracks: a stop request wins, and on any failure LOCK and
/// the tracking programme end too (the abort only stops a measurement).
pub(crate) fn conclude_tracking<T, S: TrackingStation, R: RobotController>(
    (opened, control): (&mut OpenedJournal, &SessionControl<'_>),
    station: &mut S,
    robot: &mut R,
    result: Result<T, ProcedureError>,
    record: impl FnOnce(&T) -> SessionRecord,
) -> Result<T, SessionError> {
    let result = stop_wins(control, result);
    if result.is_err() {
        let _ = station.stop_tracking();
    }
    conclude(opened, station, robot, result, record)
}

/// The session's first record: a new session with its site file, or a resumed one with what
/// its journal held and what was mended.
pub(crate) fn append_head(
    config: &SessionConfig,
    opened: &mut OpenedJournal,
) -> Result<(), SessionError> {
    let head = if opened.resumed {
        SessionRecord::Resumed {
            config: config.clone(),
            measured_before: opened.done.len(),
            repair: opened.repair.to_string(),
        }
    } else {
        SessionRecord::Session {
            config: config.clone(),
        }
    };
    opened.journal.append(&head).map_err(SessionError::Journal)
}

/// A procedure that failed while a stop was requested was interrupted, whatever its own error
/// (a device command cut short by the stop).
fn stop_wins<T>(
    control: &SessionControl<'_>,
    result: Result<T, ProcedureError>,
) -> Result<T, ProcedureError> {
    match result {
        Err(_) if control.stop.as_ref().is_some_and(StopRequest::is_raised) => {
            Err(ProcedureError::Interrupted)
        }
        other => other,
    }
}

/// Whatever stopped the procedure, nothing keeps moving: the arm is told to stop and the
/// instrument to abort, and what happened is journalled when the journal still takes it.
pub(crate) fn stopped<S: TotalStation, R: RobotController>(
    journal: &mut Journal,
    station: &mut S,
    robot: &mut R,
    e: ProcedureError,
) -> SessionError {
    let robot_stop = robot.stop().err().map(|e| e.to_string());
    let station_abort = station.abort().err().map(|e| e.to_string());
    let (error, robot_stop_error, station_abort_error) = (e.to_string(), robot_stop, station_abort);
    let _ = journal.append(&if matches!(e, ProcedureError::Interrupted) {
        SessionRecord::Interrupted {
            error,
            robot_stop_error,
            station_abort_error,
        }
    } else {
        SessionRecord::Stopped {
            error,
            robot_stop_error,
            station_abort_error,
        }
    });
    SessionError::Procedure(e)
}

/// The journal path next to a site file when none is given: `<site>.journal.jsonl`.
pub fn default_journal(site: &Path) -> PathBuf {
    site.with_extension("journal.jsonl")
}

/// `tsloc monitor` after its localisation: the base watched from `localized` into the same
/// journal (every sample and event), the outcome journalled at the end. A failure or a stop
/// request stops the arm and aborts the instrument, as a localisation's does.
pub fn monitor_with_journal<S: TrackingStation, R: RobotController>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
    localized: &PoseWithCovariance<Base, Station>,
    duration: Option<tsloc_time::Duration>,
) -> Result<MonitorOutcome, SessionError> {
    let settings = config.monitor_settings(duration);
    let result = with_host_clock(opened, control, |clock, sink| {
        monitor(station, robot, localized, &settings, clock, sink)
    });
    conclude_tracking((opened, control), station, robot, result, |outcome| {
        SessionRecord::MonitorResult {
            outcome: outcome.clone(),
        }
    })
}
