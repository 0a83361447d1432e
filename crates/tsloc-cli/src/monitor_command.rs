//! `tsloc monitor`: a localisation from the site file, then the base watched while the robot
//! works — the instrument locked on the prism, every measurement at rest tested against the
//! localised pose, a base shift reported as it happens (a JSON line with `--json`) and, with
//! `on_shift = "stop"`, the arm stopped. Everything goes to one journal. With `--ros2` the
//! localisation is published as `tsloc localize --ros2` publishes it, and the watch on
//! `/diagnostics` as the task `monitor`: its state every second, a base shift (ERROR) the
//! moment it is found, the end.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use tsloc::procedures::{MonitorEnd, MonitorOutcome, OnShift, Overlap, Record, ShiftReport};
use tsloc_ros2::msg::DiagnosticStatus;
use tsloc_ros2::publish::TaskStatus;

use crate::exit::{self, fail, fail_or_interrupted, session_code};
use crate::input::read_site_file;
use crate::interrupt::install_signals;
use crate::localize_command::{DeviceAddresses, localize_session};
use crate::progress::{Progress, ProgressMode, show_record};

/// `tsloc monitor`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// The site file (TOML): station, robot, task, and `[monitor]` (shift_mm, on_shift, …).
    #[arg(long)]
    pub config: PathBuf,
    /// The journal to write (default: next to the site file).
    #[arg(long)]
    pub journal: Option<PathBuf>,
    /// Replace an existing journal (without it, an existing journal is refused).
    #[arg(long)]
    pub overwrite_journal: bool,
    /// Watch this many seconds, then end (default: until a signal).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Device addresses instead of the site file's.
    #[command(flatten)]
    pub addresses: DeviceAddresses,
    /// Write JSON lines on stdout (`localized`, each `base-shift` as it happens, `ended`) and
    /// progress as JSON lines on stderr.
    #[arg(long)]
    pub json: bool,
    /// ROS 2: the localisation as `tsloc localize --ros2` publishes it, and the watch on
    /// /diagnostics (status `tsloc<ns>: monitor`): every second, at a base shift (ERROR) and
    /// at the end.
    #[command(flatten)]
    pub ros: crate::ros2_command::RosArgs,
}

/// How often the watch's state goes out on `/diagnostics` (diagnostic_updater's default
/// period).
pub const STATUS_PERIOD: std::time::Duration = std::time::Duration::from_secs(1);

/// What the watch has seen so far.
#[derive(Debug, Clone, Default)]
pub struct WatchState {
    /// Measurements of the prism.
    pub measurements: u64,
    /// Gaps in the stream.
    pub gaps: u64,
    /// Times the lock was lost.
    pub lock_losses: u64,
    /// The base shifts reported.
    pub shifts: Vec<ShiftReport>,
}

impl WatchState {
    /// Counts what `record` is.
    pub fn count(&mut self, record: &Record) {
        match record {
            Record::Tracked { .. } => self.measurements += 1,
            Record::TrackingGap { .. } => self.gaps += 1,
            Record::LockLost { .. } => self.lock_losses += 1,
            Record::BaseShift(report) => self.shifts.push(report.clone()),
            _ => {}
        }
    }
}

/// The watch's state as the task `monitor` on `/diagnostics`: OK while the base has not moved,
/// ERROR from the first shift on, with the latest shift's figures.
pub fn watch_status(
    state: &WatchState,
    on_shift: OnShift,
    stamp: std::time::Duration,
) -> TaskStatus {
    let mut values = vec![
        ("measurements".to_string(), state.measurements.to_string()),
        ("gaps".into(), state.gaps.to_string()),
        ("lock_losses".into(), state.lock_losses.to_string()),
        ("base_shifts".into(), state.shifts.len().to_string()),
        (
            "on_shift".into(),
            match on_shift {
                OnShift::Report => "report",
                OnShift::Stop => "stop",
            }
            .into(),
        ),
    ];
    let (level, message) = match state.shifts.last() {
        None => (
            DiagnosticStatus::OK,
            format!(
                "watching the base: {} measurement(s), no shift",
                state.measurements
            ),
        ),
        Some(r) => {
            values.extend(shift_values(r));
            (
                DiagnosticStatus::ERROR,
                format!(
                    "{}{}",
                    shift_text(r),
                    match on_shift {
                        OnShift::Stop => "; the arm is stopped",
                        OnShift::Report => "",
                    }
                ),
            )
        }
    };
    TaskStatus {
        task: "monitor".into(),
        level,
        message,
        values,
        stamp,
    }
}

/// A base shift's figures, as on its JSON line.
fn shift_values(r: &ShiftReport) -> Vec<(String, String)> {
    vec![
        ("shift_mm".to_string(), format!("{:.3}", r.horizontal_mm)),
        (
            "shift_station_mm".into(),
            format!(
                "{:.3}, {:.3}, {:.3}",
                r.shift_mm[0], r.shift_mm[1], r.shift_mm[2]
            ),
        ),
        ("sigma_mm".into(), format!("{:.3}", r.horizontal_sigma_mm)),
        ("samples".into(), r.samples.to_string()),
        ("statistic".into(), format!("{:.3}", r.statistic)),
        ("threshold".into(), format!("{:.3}", r.threshold)),
        ("device_ms".into(), r.device_ms.to_string()),
        ("t".into(), format!("{:.3}", r.t)),
    ]
}

/// A watch that ended without its outcome (a signal, a device's failure) as the task `monitor`.
fn failed_status(e: &dyn std::fmt::Display, interrupted: bool) -> TaskStatus {
    TaskStatus {
        task: "monitor".into(),
        level: if interrupted {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::ERROR
        },
        message: if interrupted {
            "the watch ended: stopped by a signal".into()
        } else {
            format!("the watch ended: {e}")
        },
        values: vec![(
            "ended".into(),
            if interrupted { "signal" } else { "failed" }.into(),
        )],
        stamp: tsloc_ros2::convert::now(),
    }
}

/// The watch's end as the task `monitor` on `/diagnostics`.
pub fn ended_status(o: &MonitorOutcome, stamp: std::time::Duration) -> TaskStatus {
    let mut values = vec![
        ("measurements".to_string(), o.samples.to_string()),
        ("tested".into(), o.tested.to_string()),
        ("while_moving".into(), o.moving.to_string()),
        ("gaps".into(), o.gaps.to_string()),
        ("lock_losses".into(), o.lock_losses.to_string()),
        ("base_shifts".into(), o.events.len().to_string()),
        ("threshold".into(), format!("{:.3}", o.threshold)),
        ("watched_s".into(), format!("{:.3}", o.watched_s)),
        (
            "ended".into(),
            match o.ended {
                MonitorEnd::ArmStopped => "arm-stopped",
                MonitorEnd::Elapsed => "elapsed",
            }
            .into(),
        ),
    ];
    if let Some(r) = o.events.last() {
        values.extend(shift_values(r));
    }
    TaskStatus {
        task: "monitor".into(),
        level: if o.events.is_empty() {
            DiagnosticStatus::OK
        } else {
            DiagnosticStatus::ERROR
        },
        message: outcome_text(o).trim_end().to_string(),
        values,
        stamp,
    }
}

/// A base shift as the JSON line `tsloc monitor --json` prints the moment it is found.
pub fn shift_line(report: &ShiftReport) -> serde_json::Value {
    serde_json::json!({
        "event": "base-shift",
        "shift_mm": report.horizontal_mm,
        "t": report.t,
        "shift_station_mm": report.shift_mm,
        "sigma_mm": report.horizontal_sigma_mm,
        "samples": report.samples,
        "statistic": report.statistic,
        "threshold": report.threshold,
        "device_ms": report.device_ms,
    })
}

/// A base shift for people.
pub fn shift_text(report: &ShiftReport) -> String {
    format!(
        "base shift at {:.2} s: {:.2} mm horizontally (1σ {:.2} mm; station frame [{:.2}, {:.2}, {:.2}] mm) over {} sample(s)",
        report.t,
        report.horizontal_mm,
        report.horizontal_sigma_mm,
        report.shift_mm[0],
        report.shift_mm[1],
        report.shift_mm[2],
        report.samples
    )
}

/// The monitor's summary for people.
pub fn outcome_text(o: &MonitorOutcome) -> String {
    format!(
        "monitor: {:.1} s watched, {} measurement(s) ({} tested, {} while the arm moved), {} gap(s), {} lost lock(s), {} base shift(s){}\n",
        o.watched_s,
        o.samples,
        o.tested,
        o.moving,
        o.gaps,
        o.lock_losses,
        o.events.len(),
        match o.ended {
            tsloc::procedures::MonitorEnd::ArmStopped => ": the arm was stopped",
            tsloc::procedures::MonitorEnd::Elapsed => "",
        }
    )
}

/// Runs `tsloc monitor`: exit 0 when the base did not move, 4 when it did, 3 when the
/// localisation failed its gate (nothing is watched then); errors carry their code.
pub fn run(args: MonitorArgs) -> Result<ExitCode> {
    use tsloc::session::{
        JournalMode, SessionControl, default_journal, monitor_with_journal, open_journal,
    };
    let MonitorArgs {
        config,
        journal,
        overwrite_journal,
        duration_s,
        addresses,
        json,
        ros,
    } = args;
    let duration = duration_s
        .map(|s| {
            if s.is_finite() && s > 0.0 && s <= 366.0 * 86_400.0 {
                Ok(tsloc_time::Duration::from_micros((s * 1e6) as u64))
            } else {
                Err(anyhow::anyhow!(
                    "--duration-s {s}: a positive number of seconds up to a year"
                ))
            }
        })
        .transpose()?;
    let mut site = read_site_file(&config)?;
    addresses.apply(&mut site);
    site.validate()
        .map_err(|e| anyhow::anyhow!("{}: site file: {e}", config.display()))?;
    let journal_path = journal.unwrap_or_else(|| default_journal(&config));
    let stop = install_signals()?;
    // Bad ROS options are refused before anything moves.
    let mut bridge = ros.bridge().context("ROS 2")?;
    let mut opened = open_journal(
        &journal_path,
        JournalMode::New {
            overwrite: overwrite_journal,
        },
    )?;
    let mut shown = Progress::new(ProgressMode::for_stderr(json), "points", 0);
    shown.step("connecting to the station and the robot");
    let (mut station, mut robot) = tsloc::devices::open_devices(&site, Some(stop.request()))?;
    shown.note(format!("journal: {}", journal_path.display()));
    let localized = {
        let mut progress = |r: &Record| show_record(&mut shown, r);
        let mut control = SessionControl {
            stop: Some(stop.request()),
            progress: &mut progress,
            overlap: Overlap::default(),
        };
        localize_session(&site, &mut station, &mut robot, &mut opened, &mut control)
    };
    // The last measurement has just been made: the poses are stamped with now.
    let measured_at = tsloc_ros2::convert::now();
    let localized = localized.map_err(|e| fail_or_interrupted(&stop, session_code(&e), e))?;
    let registration = localized.report(&site);
    {
        let mut out = std::io::stdout().lock();
        if json {
            let line = serde_json::json!({"event": "localized", "registration": registration});
            writeln!(out, "{line}")?;
        } else {
            write!(out, "{}", tsloc::report::report_text(&registration))?;
        }
        out.flush()?;
    }
    // A failure to publish is said and the watch goes on: the base is watched (and the arm
    // stopped) whether ROS hears of it or not.
    let mut ros_failures: Vec<String> = Vec::new();
    if let Some(b) = bridge.as_mut()
        && let Err(e) = localized.publish(b, &site, measured_at, ros.ros_publish_failed)
    {
        shown.note(format!("ROS 2: the localisation was not published: {e}"));
        ros_failures.push(e.to_string());
    }
    if !localized.passed() {
        shown.finish();
        // The verdict reaches a subscriber before the participant goes.
        if let Some(b) = bridge.as_mut() {
            let _ = b.linger(ros.linger());
        }
        return Err(fail(
            exit::GATE,
            anyhow::anyhow!(
                "the localisation did not pass its quality gate: the base is not watched from it"
            ),
        ));
    }
    shown.step(match duration_s {
        Some(s) => format!("watching the base for {s} s"),
        None => "watching the base (until a signal)".to_string(),
    });
    let on_shift = site.monitor.unwrap_or_default().on_shift;
    let watched = {
        let mut state = WatchState::default();
        let mut last_status: Option<std::time::Instant> = None;
        let mut last_tick: Option<std::time::Instant> = None;
        let mut said_failure = false;
        let mut progress = |r: &Record| {
            state.count(r);
            if matches!(r, Record::Tracked { .. }) && state.measurements.is_multiple_of(50) {
                shown.step(format!(
                    "watching the base: {} measurements",
                    state.measurements
                ));
            }
            // A shift's line first: what the site acts on does not wait for ROS.
            if let Record::BaseShift(report) = r {
                let mut out = std::io::stdout().lock();
                let _ = if json {
                    writeln!(out, "{}", shift_line(report))
                } else {
                    writeln!(out, "{}", shift_text(report))
                };
                let _ = out.flush();
            }
            if let Some(b) = bridge.as_mut() {
                let shifted = matches!(r, Record::BaseShift(_));
                let due = last_status.is_none_or(|t| t.elapsed() >= STATUS_PERIOD);
                // With on_shift = "stop" the arm is stopped right after this record: the
                // shift goes out with the end's status, not before the stop.
                let publish = (due || shifted) && !(shifted && on_shift == OnShift::Stop);
                let mut published = Ok(());
                if publish {
                    last_status = Some(std::time::Instant::now());
                    let now = tsloc_ros2::convert::now();
                    published = b.publish_status(&watch_status(&state, on_shift, now));
                }
                let tick_due =
                    last_tick.is_none_or(|t| t.elapsed() >= std::time::Duration::from_millis(100));
                if tick_due {
                    last_tick = Some(std::time::Instant::now());
                    published = published.and_then(|()| b.tick());
                }
                if let Err(e) = published {
                    if !said_failure {
                        shown.note(format!("ROS 2: the monitor's state was not published: {e}"));
                        said_failure = true;
                    }
                    ros_failures.push(e.to_string());
                }
            }
            show_record(&mut shown, r);
        };
        let mut control = SessionControl {
            stop: Some(stop.request()),
            progress: &mut progress,
            overlap: Overlap::default(),
        };
        monitor_with_journal(
            &site,
            &mut station,
            &mut robot,
            &mut opened,
            &mut control,
            localized.pose(),
            duration,
        )
    };
    shown.finish();
    let outcome = match watched {
        Ok(outcome) => outcome,
        Err(e) => {
            // The watch's end, as far as it is known, reaches ROS too (a signal is the usual
            // end without --duration-s).
            if let Some(b) = bridge.as_mut() {
                let _ = b
                    .publish_status(&failed_status(&e, stop.request().is_raised()))
                    .and_then(|()| b.linger(ros.linger()));
            }
            return Err(fail_or_interrupted(&stop, session_code(&e), e));
        }
    };
    let mut out = std::io::stdout().lock();
    if json {
        let line = serde_json::json!({"event": "ended", "monitor": outcome});
        writeln!(out, "{line}")?;
    } else {
        write!(out, "{}", outcome_text(&outcome))?;
    }
    drop(out);
    if let Some(b) = bridge.as_mut() {
        let ended = b
            .publish_status(&ended_status(&outcome, tsloc_ros2::convert::now()))
            .and_then(|()| b.linger(ros.linger()));
        if let Err(e) = ended {
            ros_failures.push(e.to_string());
        }
    }
    if !outcome.events.is_empty() {
        // The shift's exit code wins: it is what the site must act on; a failed publication
        // is said all the same.
        if let Some(first) = ros_failures.first() {
            eprintln!(
                "tsloc: ROS 2: {} publication(s) failed, the first: {first}",
                ros_failures.len()
            );
        }
        return Ok(ExitCode::from(exit::BASE_SHIFT));
    }
    if let Some(first) = ros_failures.first() {
        return Err(fail(
            exit::USAGE_OR_IO,
            anyhow::anyhow!(
                "ROS 2: {} publication(s) failed, the first: {first}",
                ros_failures.len()
            ),
        ));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shift() -> ShiftReport {
        ShiftReport {
            shift_mm: [1.5, -2.0, 0.1],
            horizontal_mm: 2.5,
            horizontal_sigma_mm: 0.4,
            samples: 3,
            statistic: 12.5,
            threshold: 9.2,
            device_ms: 123_456,
            t: 4.25,
        }
    }

    fn value<'a>(s: &'a TaskStatus, key: &str) -> &'a str {
        s.values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
            .unwrap_or_else(|| panic!("no {key} in {:?}", s.values))
    }

    #[test]
    fn the_watch_is_ok_until_the_base_shifts_then_an_error_with_its_figures() {
        let mut state = WatchState::default();
        for _ in 0..3 {
            state.count(&Record::Tracked {
                number: 0,
                observation: [0.0; 3],
                device_ms: 0,
            });
        }
        let stamp = std::time::Duration::from_secs(1_000);
        let ok = watch_status(&state, OnShift::Stop, stamp);
        assert_eq!(
            (ok.task.as_str(), ok.level),
            ("monitor", DiagnosticStatus::OK)
        );
        assert_eq!(value(&ok, "measurements"), "3");
        assert_eq!(value(&ok, "base_shifts"), "0");
        assert_eq!(value(&ok, "on_shift"), "stop");
        assert!(!ok.values.iter().any(|(k, _)| k == "shift_mm"));
        state.count(&Record::BaseShift(shift()));
        let error = watch_status(&state, OnShift::Stop, stamp);
        assert_eq!(error.level, DiagnosticStatus::ERROR);
        assert_eq!(value(&error, "shift_mm"), "2.500");
        assert_eq!(value(&error, "device_ms"), "123456");
        assert_eq!(value(&error, "base_shifts"), "1");
        assert!(error.message.contains("2.50 mm") && error.message.ends_with("the arm is stopped"));
        assert_eq!(error.stamp, stamp);
    }

    #[test]
    fn the_end_says_how_the_watch_ended() {
        let mut outcome = MonitorOutcome {
            samples: 500,
            tested: 480,
            moving: 20,
            gaps: 1,
            lock_losses: 0,
            events: Vec::new(),
            threshold: 9.2,
            watched_s: 50.0,
            ended: MonitorEnd::Elapsed,
        };
        let stamp = std::time::Duration::ZERO;
        let calm = ended_status(&outcome, stamp);
        assert_eq!(calm.level, DiagnosticStatus::OK);
        assert_eq!(value(&calm, "ended"), "elapsed");
        assert_eq!(value(&calm, "measurements"), "500");
        outcome.events.push(shift());
        outcome.ended = MonitorEnd::ArmStopped;
        let stopped = ended_status(&outcome, stamp);
        assert_eq!(stopped.level, DiagnosticStatus::ERROR);
        assert_eq!(value(&stopped, "ended"), "arm-stopped");
        assert_eq!(value(&stopped, "shift_mm"), "2.500");
        assert!(
            stopped.message.contains("the arm was stopped"),
            "{}",
            stopped.message
        );
    }
}
