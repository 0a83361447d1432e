//! `tsloc monitor`: a localisation from the site file, then the base watched while the robot
//! works — the instrument locked on the prism, every measurement at rest tested against the
//! localised pose, a base shift reported as it happens (a JSON line with `--json`) and, with
//! `on_shift = "stop"`, the arm stopped. Everything goes to one journal.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use tsloc::procedures::{MonitorOutcome, Overlap, Record, ShiftReport};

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
    if !localized.passed() {
        shown.finish();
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
    let watched = {
        let mut measured = 0u64;
        let mut progress = |r: &Record| {
            if matches!(r, Record::Tracked { .. }) {
                measured += 1;
                if measured.is_multiple_of(50) {
                    shown.step(format!("watching the base: {measured} measurements"));
                }
            }
            if let Record::BaseShift(report) = r {
                let mut out = std::io::stdout().lock();
                let _ = if json {
                    writeln!(out, "{}", shift_line(report))
                } else {
                    writeln!(out, "{}", shift_text(report))
                };
                let _ = out.flush();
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
    let outcome = watched.map_err(|e| fail_or_interrupted(&stop, session_code(&e), e))?;
    let mut out = std::io::stdout().lock();
    if json {
        let line = serde_json::json!({"event": "ended", "monitor": outcome});
        writeln!(out, "{line}")?;
    } else {
        write!(out, "{}", outcome_text(&outcome))?;
    }
    drop(out);
    Ok(if outcome.events.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(exit::BASE_SHIFT)
    })
}
