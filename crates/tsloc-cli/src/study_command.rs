//! `tsloc study`: the seeded Monte Carlo study behind the README's accuracy figures — each
//! estimator against the Cramér–Rao bound on the paper's designs, and blunder identification;
//! with `--monitor`, the study of `tsloc monitor`'s base-shift test.

use crate::progress::{Progress, ProgressMode};
use anyhow::Result;
use std::io::Write as _;
use std::process::ExitCode;
use tsloc::choice::Instrument;

use serde_json::{Value, json};
use tsloc_sim::geometry::{
    PAPER_DESIGN_4, PAPER_DESIGN_6, PAPER_L_LAYOUT, STATION_HEIGHT, points, target_ring,
};
use tsloc_sim::study::{AccuracyResult, BlunderResult, Scenario, accuracy, blunder};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{PlanError, PlanMethod, Site, Workspace, plan};
use tsloc_solver::{ARCSEC, InstrumentModel, Method, NoiseModel, SolveError, SolverConfig};

/// The study's settings.
#[derive(Debug, Clone, Copy)]
pub struct StudySettings {
    /// Monte Carlo trials per scenario.
    pub trials: usize,
    /// Seed of the first scenario (later scenarios use seed + k).
    pub seed: u64,
    /// Prism/arm σ, metres.
    pub point_sigma: f64,
    /// The instrument.
    pub instrument: InstrumentModel,
}

/// One scenario's results.
#[derive(Debug, Clone)]
pub struct ScenarioReport {
    /// The scenario.
    pub scenario: Scenario,
    /// One row per method.
    pub rows: Vec<AccuracyResult>,
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct StudyReport {
    /// The settings used.
    pub settings: StudySettings,
    /// Accuracy scenarios.
    pub scenarios: Vec<ScenarioReport>,
    /// Blunder identification per ψ (degrees).
    pub blunders: Vec<(f64, BlunderResult)>,
    /// Predicted error of the paper's design against the target-optimal one, per heading.
    pub planning: Vec<PlanningRow>,
}

/// One heading of the planning comparison (no Monte Carlo: predicted errors).
#[derive(Debug, Clone, Copy)]
pub struct PlanningRow {
    /// Direction of the station seen from the robot, degrees from its x axis.
    pub heading_deg: f64,
    /// Prism/arm σ used, metres.
    pub point_sigma: f64,
    /// RMS predicted horizontal 1σ at the 30 m ring, paper's design, metres.
    pub paper: f64,
    /// The same for the target-optimal design, metres.
    pub target_optimal: f64,
}

/// Paper vs target-optimal N = 4 design, station 10 m away in 8 directions, 16 targets on a
/// 30 m ring, for the instrument alone and with the prism/arm term.
pub fn planning_comparison(
    instrument: InstrumentModel,
    point_sigma: f64,
) -> Result<Vec<PlanningRow>, PlanError> {
    let targets = target_ring(30.0, 16, 1.0);
    let mut rows = Vec::new();
    for sigma in [0.0, point_sigma] {
        for k in 0..8 {
            let heading_deg = 45.0 * k as f64;
            let a = heading_deg.to_radians();
            let site = Site {
                workspace: Workspace::default(),
                station: Vector3::new(10.0 * a.cos(), 10.0 * a.sin(), STATION_HEIGHT),
                noise: NoiseModel::new(instrument, sigma),
                targets: &targets,
                obstacles: &[],
                end_effector: None,
            };
            let rms = |m| plan(&site, m, 4).map(|p| p.rms_horizontal_sigma);
            rows.push(PlanningRow {
                heading_deg,
                point_sigma: sigma,
                paper: rms(PlanMethod::Paper)?,
                target_optimal: rms(PlanMethod::TargetOptimal)?,
            });
        }
    }
    Ok(rows)
}

const GENERAL: [Method; 4] = [
    Method::Ml,
    Method::Kabsch,
    Method::PaperLeastSquares,
    Method::SumOfNorms,
];
const THREE: [Method; 4] = [
    Method::Ml,
    Method::Kabsch,
    Method::ThreePoint,
    Method::ThreePointGramSchmidt,
];

/// Why the study could not run (a scenario the solver or planner refuses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StudyError {
    /// The solver refused a scenario's design.
    Solve(SolveError),
    /// The planner refused a planning comparison.
    Plan(PlanError),
}

impl std::fmt::Display for StudyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StudyError::Solve(e) => write!(f, "solver: {e}"),
            StudyError::Plan(e) => write!(f, "planner: {e}"),
        }
    }
}

impl std::error::Error for StudyError {}

impl From<SolveError> for StudyError {
    fn from(e: SolveError) -> Self {
        StudyError::Solve(e)
    }
}

impl From<PlanError> for StudyError {
    fn from(e: PlanError) -> Self {
        StudyError::Plan(e)
    }
}

/// The steps [`run`] announces: six accuracy scenarios, two blunder studies, the planning
/// comparison.
pub const STUDY_STEPS: u64 = 9;

/// Runs the study; `progress` is called with a line before each of its [`STUDY_STEPS`] steps.
pub fn run(
    settings: StudySettings,
    mut progress: impl FnMut(&str),
) -> Result<StudyReport, StudyError> {
    let noise = NoiseModel::new(settings.instrument, settings.point_sigma);
    let config = SolverConfig::new(noise);
    let make = |label: &str, design: &[[f64; 3]], psi: f64| Scenario {
        label: label.to_string(),
        design: points(design),
        distance: 10.0,
        psi: psi.to_radians(),
        noise,
        targets: target_ring(20.0, 16, 1.0),
    };
    let mut scenarios = Vec::new();
    let mut seed = settings.seed;
    for (label, design, methods) in [
        ("paper design N=4", &PAPER_DESIGN_4[..], &GENERAL[..]),
        ("paper design N=6", &PAPER_DESIGN_6[..], &GENERAL[..]),
        ("three-point L, d=2.51 m", &PAPER_L_LAYOUT[..], &THREE[..]),
    ] {
        for psi in [90.0, 180.0] {
            let scenario = make(&format!("{label}, psi {psi:.0} deg"), design, psi);
            progress(&format!("{} ({} trials)", scenario.label, settings.trials));
            let rows = accuracy(&scenario, methods, &config, settings.trials, seed)?;
            seed += 1;
            scenarios.push(ScenarioReport { scenario, rows });
        }
    }
    let mut blunders = Vec::new();
    for psi in [90.0, 180.0] {
        progress(&format!(
            "blunder 15 mm, paper design N=6, psi {psi:.0} deg ({} trials)",
            settings.trials
        ));
        let scenario = make("blunder", &PAPER_DESIGN_6, psi);
        let baselines = [
            Method::Kabsch,
            Method::PaperLeastSquares,
            Method::SumOfNorms,
        ];
        let result = blunder(&scenario, &config, 0.015, &baselines, settings.trials, seed);
        blunders.push((psi, result));
        seed += 1;
    }
    progress("planning: paper vs target-optimal design over 8 headings");
    let planning = planning_comparison(settings.instrument, settings.point_sigma)?;
    Ok(StudyReport {
        settings,
        scenarios,
        blunders,
        planning,
    })
}

/// The study as a Markdown table (the README's format).
pub fn render_text(report: &StudyReport) -> String {
    let mut s = format!(
        "Monte Carlo: {} trials per scenario, seed {}, instrument {:.1}\" / {:.1} mm + {:.1} ppm, prism/arm {:.2} mm, D = 10 m, targets: ring of 16 at L = 20 m\n\n",
        report.settings.trials,
        report.settings.seed,
        report.settings.instrument.angle_sigma / ARCSEC,
        report.settings.instrument.distance_sigma_constant * 1e3,
        report.settings.instrument.distance_sigma_ppm,
        report.settings.point_sigma * 1e3
    );
    s += "| scenario | method | target RMS (mm) | √CRLB (mm) | efficiency | yaw RMS (\") | NEES mean | refused |\n";
    s += "|---|---|---|---|---|---|---|---|\n";
    for sc in &report.scenarios {
        for r in &sc.rows {
            s += &format!(
                "| {} | {} | {:.2} | {:.2} | {:.3} | {:.1} | {:.2} | {} |\n",
                sc.scenario.label,
                r.method.name(),
                r.target_rms_h * 1e3,
                r.target_crlb_h * 1e3,
                r.efficiency,
                r.yaw_rms / ARCSEC,
                r.nees_mean,
                r.failed
            );
        }
    }
    s += "\n| blunder (15 mm, random direction, N = 6) | ML identified | wrong point rejected | ML target RMS (mm) | baselines' target RMS (mm) |\n|---|---|---|---|---|\n";
    for (psi, b) in &report.blunders {
        let baselines: Vec<String> = b
            .baselines
            .iter()
            .map(|(m, rms)| format!("{} {:.2}", m.name(), rms * 1e3))
            .collect();
        s += &format!(
            "| psi {psi:.0} deg | {:.1} % | {:.1} % | {:.2} | {} |\n",
            100.0 * b.identified as f64 / b.trials as f64,
            100.0 * b.wrong_rejections as f64 / b.trials as f64,
            b.target_rms_h * 1e3,
            baselines.join(", ")
        );
    }
    s += "\n| station heading (deg from robot x) | prism/arm (mm) | paper design, RMS at 30 m (mm) | target-optimal (mm) | ratio |\n|---|---|---|---|---|\n";
    for r in &report.planning {
        s += &format!(
            "| {:.0} | {:.1} | {:.2} | {:.2} | {:.2} |\n",
            r.heading_deg,
            r.point_sigma * 1e3,
            r.paper * 1e3,
            r.target_optimal * 1e3,
            r.paper / r.target_optimal
        );
    }
    s
}

/// The study as JSON.
pub fn render_json(report: &StudyReport) -> Value {
    json!({
        "trials": report.settings.trials,
        "seed": report.settings.seed,
        "point_sigma_mm": report.settings.point_sigma * 1e3,
        "scenarios": report.scenarios.iter().map(|sc| json!({
            "label": sc.scenario.label,
            "methods": sc.rows.iter().map(|r| json!({
                "method": r.method.name(),
                "target_rms_h_mm": r.target_rms_h * 1e3,
                "target_crlb_h_mm": r.target_crlb_h * 1e3,
                "efficiency": r.efficiency,
                "yaw_rms_arcsec": r.yaw_rms / ARCSEC,
                "yaw_crlb_arcsec": r.yaw_crlb / ARCSEC,
                "base_rms_h_mm": r.base_rms_h * 1e3,
                "nees_mean": r.nees_mean,
                "solved": r.solved,
                "refused": r.failed,
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "blunders": report.blunders.iter().map(|(psi, b)| json!({
            "psi_deg": psi, "trials": b.trials, "identified": b.identified,
            "wrong_rejections": b.wrong_rejections, "flagged_only": b.flagged_only,
            "target_rms_h_mm": b.target_rms_h * 1e3,
            "baselines": b.baselines.iter().map(|(m, rms)| json!({"method": m.name(), "target_rms_h_mm": rms * 1e3})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "planning": report.planning.iter().map(|r| json!({
            "heading_deg": r.heading_deg, "point_sigma_mm": r.point_sigma * 1e3,
            "paper_rms_mm": r.paper * 1e3, "target_optimal_rms_mm": r.target_optimal * 1e3,
        })).collect::<Vec<_>>(),
    })
}

/// `tsloc study`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct StudyArgs {
    /// Trials per scenario.
    #[arg(long, default_value_t = 2000)]
    pub trials: usize,
    /// Seed of the first scenario.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Prism/arm error, 1σ per axis, millimetres.
    #[arg(long, default_value_t = 0.5)]
    pub point_sigma_mm: f64,
    /// Instrument preset.
    #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
    pub instrument: Instrument,
    /// Write JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Study `tsloc monitor`'s base-shift test instead: false alarms over `--hours` at rest,
    /// and the time to report a shift (`--trials` runs per direction and size).
    #[arg(long)]
    pub monitor: bool,
    /// With --monitor: hours of samples at rest.
    #[arg(long, default_value_t = 100.0, requires = "monitor")]
    pub hours: f64,
}

/// Runs `work` with progress on stderr: each line it gives starts a step and ends the one
/// before; the last ends when it succeeds.
fn in_steps<T, E>(
    json: bool,
    steps: u64,
    work: impl FnOnce(&mut dyn FnMut(&str)) -> Result<T, E>,
) -> Result<T, E> {
    let mut shown = Progress::new(ProgressMode::for_stderr(json), "steps", steps);
    let mut previous: Option<String> = None;
    let result = work(&mut |line| {
        if let Some(done) = previous.replace(line.to_string()) {
            shown.advance(done);
        }
        shown.step(line);
    });
    if let (Ok(_), Some(done)) = (&result, previous) {
        shown.advance(done);
    }
    shown.finish();
    result
}

/// The monitor study's steps: the hours at rest, then two sizes in three directions.
const MONITOR_STEPS: u64 = 7;

/// `tsloc study --monitor`: the base-shift test with the default `[monitor]` settings and the
/// instrument's tracking noise, 10 m away.
fn execute_monitor(args: &StudyArgs) -> Result<ExitCode> {
    use tsloc_sim::shift_study::{ShiftStudy, shift_study};
    anyhow::ensure!(
        args.hours.is_finite() && args.hours > 0.0 && args.hours <= 10_000.0,
        "--hours must be a positive number up to 10000"
    );
    anyhow::ensure!(args.trials > 0, "--trials must be at least 1");
    let defaults = tsloc::site::MonitorSection::default();
    let study = ShiftStudy {
        test: tsloc_solver::shift::ShiftConfig {
            shift: defaults.shift_mm * 1e-3,
            false_alarms_per_hour: defaults.false_alarms_per_hour,
            rate_hz: defaults.rate_hz,
            reference: defaults.reference_samples,
        },
        tracking: args.instrument.tracking_model(),
        distance: 10.0,
        hours: args.hours,
        trials: args.trials,
        patience_s: 30.0,
        seed: args.seed,
    };
    let result = in_steps(args.json, MONITOR_STEPS, |progress| {
        shift_study(&study, progress)
    });
    let r = result.map_err(|e| anyhow::anyhow!("{e}"))?;
    let rows: Vec<Value> = r
        .detection
        .iter()
        .map(|d| {
            json!({
                "direction_deg": d.direction_deg,
                "shift_mm": d.shift_mm,
                "trials": d.trials,
                "missed": d.missed,
                "median_s": d.median_s,
                "p95_s": d.p95_s,
                "size_error_rms_mm": d.size_error_rms_mm,
            })
        })
        .collect();
    let mut out = std::io::stdout().lock();
    if args.json {
        let j = json!({
            "seed": args.seed,
            "threshold": r.threshold,
            "hours": r.hours,
            "false_alarms": r.false_alarms,
            "false_alarms_per_hour": r.false_alarms as f64 / r.hours,
            "bound_per_hour": r.bound_per_hour,
            "distance_m": study.distance,
            "rate_hz": study.test.rate_hz,
            "detection": rows,
        });
        writeln!(out, "{j}")?;
    } else {
        writeln!(
            out,
            "base-shift test (shift {} mm, {} Hz, threshold {:.2}), prism at rest {} m away, seed {}",
            defaults.shift_mm, study.test.rate_hz, r.threshold, study.distance, args.seed
        )?;
        writeln!(
            out,
            "false alarms: {} in {} h at rest ({:.4} an hour; the bound allows {})",
            r.false_alarms,
            r.hours,
            r.false_alarms as f64 / r.hours,
            r.bound_per_hour
        )?;
        writeln!(
            out,
            "{:>9} {:>11} {:>7} {:>7} {:>9} {:>7} {:>14}",
            "shift mm", "to sight °", "trials", "missed", "median s", "p95 s", "size err mm"
        )?;
        for d in &r.detection {
            writeln!(
                out,
                "{:>9.1} {:>11.0} {:>7} {:>7} {:>9.2} {:>7.2} {:>14.2}",
                d.shift_mm,
                d.direction_deg,
                d.trials,
                d.missed,
                d.median_s,
                d.p95_s,
                d.size_error_rms_mm
            )?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `tsloc study` with progress and prints its tables or JSON.
pub fn execute(args: StudyArgs) -> Result<ExitCode> {
    let StudyArgs {
        trials,
        seed,
        point_sigma_mm,
        instrument,
        json,
        monitor,
        ..
    } = args;
    if monitor {
        return execute_monitor(&args);
    }
    let instrument = instrument.model();
    anyhow::ensure!(
        point_sigma_mm.is_finite() && point_sigma_mm >= 0.0,
        "--point-sigma-mm must be a non-negative number"
    );
    anyhow::ensure!(trials > 0, "--trials must be at least 1");
    let settings = StudySettings {
        trials,
        seed,
        point_sigma: point_sigma_mm * 1e-3,
        instrument,
    };
    let report = in_steps(json, STUDY_STEPS, |progress| run(settings, progress))?;
    let mut out = std::io::stdout().lock();
    if json {
        writeln!(out, "{}", render_json(&report))?;
    } else {
        write!(out, "{}", render_text(&report))?;
    }
    Ok(ExitCode::SUCCESS)
}
