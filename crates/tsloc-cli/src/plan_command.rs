//! `tsloc plan`: choose the prism positions for one setup from a site file; the readable
//! report (the site file, the plan and its JSON are `tsloc::plan_file`).

use crate::exit::{self, fail};
use crate::input::read_input;
use anyhow::Result;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tsloc::plan_file::{SiteFile, plan_json, run_plan};

use std::fmt::Write as _;

use tsloc::plan_file::{PlanOutcome, SweepOutcome};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{Criterion, PredictedTarget};

/// Numbered points, one a line.
fn points_text(points: &[Vector3<f64>]) -> String {
    let mut s = String::new();
    for (i, q) in points.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {i:>2}  x {:>6.3} m  y {:>6.3} m  z {:>6.3} m",
            q.x, q.y, q.z
        );
    }
    s
}

/// Each target with its predicted horizontal 1σ, one a line.
fn targets_text(predicted: &[PredictedTarget]) -> String {
    let mut s = String::new();
    for t in predicted {
        let _ = writeln!(
            s,
            "  ({:>7.2}, {:>7.2}, {:>5.2}) m   {:>6.2} mm",
            t.target.x,
            t.target.y,
            t.target.z,
            t.horizontal_sigma * 1e3
        );
    }
    s
}

/// The readable report.
pub fn plan_text(outcome: &PlanOutcome) -> String {
    let p = &outcome.plan;
    let mut s = format!(
        "plan ({}), {} points in the robot base frame:\n",
        p.method.name(),
        p.points.len()
    );
    s += &points_text(&p.points);
    let _ = writeln!(s, "predicted horizontal 1σ at the targets:");
    s += &targets_text(&p.predicted);
    let _ = writeln!(
        s,
        "  RMS over the targets: {:.2} mm",
        p.rms_horizontal_sigma * 1e3
    );
    if let Some(paper) = &outcome.paper {
        let _ = writeln!(
            s,
            "  the paper's point selection on this site: {:.2} mm ({:.1}x worse)",
            paper.rms_horizontal_sigma * 1e3,
            paper.rms_horizontal_sigma / p.rms_horizontal_sigma
        );
    }
    let _ = write!(
        s,
        "candidates examined: {}; rejected:",
        p.rejections.examined
    );
    for c in Criterion::ALL {
        let _ = write!(s, " {} {}", c.name(), p.rejections.by(c));
    }
    s.push('\n');
    if let Some(sweep) = &outcome.sweep {
        s += &sweep_text(sweep);
    }
    s
}

/// The planned sweep, for people.
fn sweep_text(outcome: &SweepOutcome) -> String {
    let p = &outcome.plan;
    let mut s = format!(
        "sweep (tracking), {} waypoints in the order swept (the first locked onto):\n",
        p.waypoints.len()
    );
    s += &points_text(&p.waypoints);
    let budget = crate::text::budget_note(outcome);
    let _ = writeln!(
        s,
        "  {} samples in {:.1} s of motion{budget}, no nearer the station than {:.2} m",
        p.samples, p.duration_s, p.nearest_range
    );
    let _ = writeln!(s, "predicted horizontal 1σ at the targets after the sweep:");
    s += &targets_text(&p.predicted);
    let _ = writeln!(
        s,
        "  RMS over the targets: {:.2} mm; the time offset's 1σ {:.2} ms",
        p.rms_horizontal_sigma * 1e3,
        p.time_offset_sigma * 1e3
    );
    match &outcome.static_points_swept {
        Ok(q) => {
            let _ = writeln!(
                s,
                "  a target-optimal static plan of {} points swept in the same tour: {:.2} mm, the time offset's 1σ {:.2} ms, {:.1} s of motion",
                q.waypoints.len(),
                q.rms_horizontal_sigma * 1e3,
                q.time_offset_sigma * 1e3,
                q.duration_s
            );
        }
        Err(e) => {
            let _ = writeln!(
                s,
                "  a target-optimal static plan of {} points swept in the same tour: refused ({e})",
                p.waypoints.len()
            );
        }
    }
    s
}

/// `tsloc plan`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct PlanArgs {
    /// The site file (JSON).
    pub site: PathBuf,
    /// Write JSON instead of a readable report.
    #[arg(long)]
    pub json: bool,
    /// Also draw the plan (SVG) here: the station, the base, the planned points with their
    /// lines of sight, the obstacles, the targets' predicted 2σ ellipses.
    #[arg(long)]
    pub svg: Option<PathBuf>,
}

/// Runs `tsloc plan`: the site file read, the setup planned, the plan printed.
pub fn execute(args: PlanArgs) -> Result<ExitCode> {
    let PlanArgs { site, json, svg } = args;
    let bytes = read_input(Some(&site))?;
    let planned =
        SiteFile::from_json(&bytes).and_then(|file| run_plan(&file).map(|outcome| (file, outcome)));
    let (file, outcome) = planned.map_err(|e| {
        fail(
            exit::CONTENT,
            anyhow::anyhow!("{}: {} ({})", site.display(), e.message, e.kind),
        )
    })?;
    let mut out = std::io::stdout().lock();
    if json {
        writeln!(out, "{}", plan_json(&outcome))?;
    } else {
        write!(out, "{}", plan_text(&outcome))?;
    }
    if let Some(path) = svg {
        let picture =
            crate::site_plan::site_plan_svg(&crate::site_plan::plan_site_plan(&outcome, &file));
        std::fs::write(&path, picture)
            .map_err(|e| anyhow::anyhow!("site plan {}: {e}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
