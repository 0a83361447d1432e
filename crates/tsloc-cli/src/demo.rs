//! `tsloc demo`'s text: the per-cycle tables and the summary of the experiment's report
//! (the experiment itself is the `tsloc-experiment` crate).

use crate::exit::{self, fail_or_interrupted};
use crate::interrupt::install_signals;
use crate::progress::{Progress, ProgressMode};
use anyhow::{Context as _, Result};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tsloc::choice::Instrument;

use tsloc_experiment::DemoReport;

/// The per-cycle table and the summary, for people.
pub fn report_text(r: &DemoReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let cycles = r.procedure_b_truth_mm.len();
    let _ = writeln!(
        s,
        "\nXY deviation of the working point, Procedure A against Procedure B (mm)"
    );
    let _ = write!(s, "{:<14}", "cycle");
    for k in 1..=cycles {
        let _ = write!(s, "{k:>8}");
    }
    let _ = writeln!(s, "{:>8}{:>8}", "mean", "peak");
    for m in &r.methods {
        let _ = write!(s, "{:<14}", m.name);
        for v in &m.cycles_mm {
            let _ = write!(s, "{v:>8.1}");
        }
        let mean = m.cycles_mm.iter().sum::<f64>() / m.cycles_mm.len().max(1) as f64;
        let peak = m.cycles_mm.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(s, "{mean:>8.1}{peak:>8.1}");
    }
    let _ = writeln!(s, "\nXY error against the simulation's truth (mm)");
    for m in &r.methods {
        let _ = write!(s, "{:<14}", m.name);
        for v in &m.truth_mm {
            let _ = write!(s, "{v:>8.1}");
        }
        let _ = writeln!(s);
    }
    let _ = write!(s, "{:<14}", "B");
    for v in &r.procedure_b_truth_mm {
        let _ = write!(s, "{v:>8.1}");
    }
    let _ = write!(
        s,
        "\n\n{} moves, {} station measurements, {:.1} s",
        r.moves, r.measurements, r.elapsed_s
    );
    if let Some(n) = r.rws_requests {
        let _ = write!(
            s,
            ", {n} RWS requests ({:.1} per move)",
            n as f64 / r.moves.max(1) as f64
        );
    }
    let _ = writeln!(s);
    s
}

/// `tsloc demo`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Write the JSON report here.
    #[arg(long, default_value = "tsloc-demo.json")]
    pub json: PathBuf,
    /// Write the SVG plot here.
    #[arg(long, default_value = "tsloc-demo.svg")]
    pub svg: PathBuf,
    /// Seed of the site.
    #[arg(long, default_value_t = tsloc_sim::site::SiteParams::default().seed)]
    pub seed: u64,
    /// Instrument preset.
    #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
    pub instrument: Instrument,
    /// Tie points per pair of consecutive setups for the network method (2 or 3).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub ties: u8,
    /// The simulated controller.
    #[command(flatten)]
    pub robot: crate::sim_command::SimRobotArgs,
    /// The virtual station's timing: latency, jitter, clock drift, tracking rate, angle–distance lag.
    #[command(flatten)]
    pub station: crate::sim_command::StationTimingArgs,
    /// Show every move and measurement.
    #[arg(short, long)]
    pub verbose: bool,
}

/// Runs `tsloc demo`: the experiment with progress, the JSON report and the SVG written, the
/// summary printed.
pub fn execute(args: DemoArgs) -> Result<ExitCode> {
    let DemoArgs {
        json,
        svg,
        seed,
        instrument,
        ties,
        robot,
        station,
        verbose,
    } = args;
    let station_timing = station.timing()?;
    let stop = install_signals()?;
    let settings = tsloc_experiment::DemoSettings {
        site: tsloc_sim::site::SiteParams {
            seed,
            ties_per_pair: usize::from(ties),
            ..Default::default()
        },
        instrument,
        verbose,
        stop: Some(stop.request()),
        robot: robot.sim_robot(),
        station_timing,
        ..Default::default()
    };
    let mut shown = Progress::new(
        ProgressMode::for_stderr(false),
        "cycles",
        settings.site.cycles as u64,
    );
    let report = tsloc_experiment::run_demo(&settings, &mut |step| match step {
        tsloc_experiment::DemoStep::Doing(line) => shown.step(line),
        tsloc_experiment::DemoStep::CycleDone(line) => shown.advance(line),
        tsloc_experiment::DemoStep::Warning(line) => shown.note(format!("warning: {line}")),
    });
    shown.finish();
    let report = report.map_err(|e| fail_or_interrupted(&stop, exit::CONTENT, e))?;
    let j = serde_json::to_string_pretty(&report)?;
    std::fs::write(&json, j + "\n").with_context(|| format!("cannot write {}", json.display()))?;
    std::fs::write(&svg, crate::svg::demo_plot(&report))
        .with_context(|| format!("cannot write {}", svg.display()))?;
    write!(
        std::io::stdout().lock(),
        "{}",
        crate::demo::report_text(&report)
    )?;
    println!("wrote {} and {}", json.display(), svg.display());
    Ok(ExitCode::SUCCESS)
}
