//! Progress of long work, shown as it happens on stderr: a bar on a terminal (step k of N, the
//! current step, elapsed and remaining time), plain lines when stderr is not a terminal, JSON
//! lines with `--json` (stdout keeps only the result).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
use tsloc::procedures::Record;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar redrawn in place (stderr is a terminal).
    Bar,
    /// One plain line per step.
    Lines,
    /// One JSON object per line.
    Json,
}

impl ProgressMode {
    /// JSON lines when `json`, else a bar on a terminal and plain lines elsewhere.
    pub fn for_stderr(json: bool) -> Self {
        if json {
            ProgressMode::Json
        } else if std::io::stderr().is_terminal() {
            ProgressMode::Bar
        } else {
            ProgressMode::Lines
        }
    }
}

/// Progress of `total` units of work (points, cycles, scenarios), which may grow.
#[derive(Debug)]
pub struct Progress {
    mode: ProgressMode,
    unit: &'static str,
    bar: Option<ProgressBar>,
    started: Instant,
    done: u64,
    total: u64,
    step: String,
}

impl Progress {
    /// Starts showing progress of `total` `unit`s.
    pub fn new(mode: ProgressMode, unit: &'static str, total: u64) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {prefix} · {msg} (remaining {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_prefix(unit);
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        Self {
            mode,
            unit,
            bar,
            started: Instant::now(),
            done: 0,
            total,
            step: String::new(),
        }
    }

    /// Seconds since the start.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The remaining time at the pace so far, seconds (none before the first unit is done).
    pub fn remaining_s(&self) -> Option<f64> {
        (self.done > 0).then(|| {
            self.elapsed_s() / self.done as f64 * self.total.saturating_sub(self.done) as f64
        })
    }

    /// Adds `more` units to the total (another round planned).
    pub fn add_total(&mut self, more: u64) {
        self.total += more;
        if let Some(bar) = &self.bar {
            bar.set_length(self.total);
        }
    }

    /// What is being done now.
    pub fn step(&mut self, step: impl Into<String>) {
        self.step = step.into();
        match &self.bar {
            Some(bar) => bar.set_message(self.step.clone()),
            None => self.emit("step", None),
        }
    }

    /// One unit done, with what it gave.
    pub fn advance(&mut self, outcome: impl Into<String>) {
        self.done += 1;
        let outcome = outcome.into();
        match &self.bar {
            Some(bar) => {
                bar.set_position(self.done);
                bar.println(&outcome);
            }
            None => self.emit("done", Some(&outcome)),
        }
    }

    /// A line that is not a unit of work (a solution, a verdict).
    pub fn note(&mut self, line: impl Into<String>) {
        let line = line.into();
        match &self.bar {
            Some(bar) => bar.println(&line),
            None => self.emit("note", Some(&line)),
        }
    }

    /// Ends the bar (lines and JSON need nothing).
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }

    fn emit(&self, event: &str, text: Option<&str>) {
        let mut err = std::io::stderr().lock();
        let text = text.unwrap_or(&self.step);
        let _ = match self.mode {
            ProgressMode::Json => writeln!(
                err,
                "{}",
                json!({"progress": {
                    "event": event,
                    "unit": self.unit,
                    "done": self.done,
                    "total": self.total,
                    "text": text,
                    "elapsed_s": (self.elapsed_s() * 1e3).round() / 1e3,
                    "remaining_s": self.remaining_s().map(|r| (r * 10.0).round() / 10.0),
                }})
            ),
            _ => {
                let remaining = self
                    .remaining_s()
                    .map(|r| format!(", ~{r:.0} s left"))
                    .unwrap_or_default();
                writeln!(
                    err,
                    "[{}/{} {}, {:.1} s{remaining}] {text}",
                    self.done,
                    self.total,
                    self.unit,
                    self.elapsed_s()
                )
            }
        };
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Shows a localisation's records: a planned round adds its points, a move says which point
/// is being measured, a measured or missed point is one done.
pub fn show_record(progress: &mut Progress, record: &Record) {
    let line = tsloc::report::progress_line(record).unwrap_or_default();
    match record {
        Record::Planned { points, .. } => {
            progress.add_total(points.len() as u64);
            progress.note(line);
            progress.step(format!("moving to point {}", progress.done + 1));
        }
        Record::Moved { .. } => {
            progress.step(format!(
                "ATR and measurement of point {}",
                progress.done + 1
            ));
        }
        Record::Observed(_) | Record::Missed { .. } => {
            progress.advance(line);
            if progress.done < progress.total {
                progress.step(format!("moving to point {}", progress.done + 1));
            }
        }
        Record::Solved { .. } => {
            progress.note(line);
            progress.step("quality gate");
        }
        Record::Gate(_) | Record::Tie { .. } | Record::TieMissed { .. } => progress.note(line),
        Record::Control { .. } | Record::Tracked { .. } | Record::Streamed { .. } => {}
        Record::TrackingGap { .. }
        | Record::LockLost { .. }
        | Record::Relocked { .. }
        | Record::Refined { .. }
        | Record::BaseShift(_) => progress.note(line),
    }
}
