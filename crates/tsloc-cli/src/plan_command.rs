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

use tsloc::plan_file::PlanOutcome;
use tsloc_solver::plan::Criterion;

/// The readable report.
pub fn plan_text(outcome: &PlanOutcome) -> String {
    let p = &outcome.plan;
    let mut s = format!(
        "plan ({}), {} points in the robot base frame:\n",
        p.method.name(),
        p.points.len()
    );
    for (i, q) in p.points.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {i:>2}  x {:>6.3} m  y {:>6.3} m  z {:>6.3} m",
            q.x, q.y, q.z
        );
    }
    let _ = writeln!(s, "predicted horizontal 1σ at the targets:");
    for t in &p.predicted {
        let _ = writeln!(
            s,
            "  ({:>7.2}, {:>7.2}, {:>5.2}) m   {:>6.2} mm",
            t.target.x,
            t.target.y,
            t.target.z,
            t.horizontal_sigma * 1e3
        );
    }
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
