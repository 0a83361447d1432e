//! `tsloc localize`: the site file (or a journal to resume) read and checked, the devices opened,
//! one run (single or network) into its journal, the result printed and published.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use tsloc::procedures::Overlap;
use tsloc_solver::{Base, PoseWithCovariance, Station};

use crate::exit::{self, fail_or_interrupted, session_code};
use crate::input::read_site_file;
use crate::interrupt::install_signals;
use crate::progress::{Progress, ProgressMode, show_record};

/// Device addresses given on the command line instead of the site file's (a re-enumerated
/// port, a restarted controller); the site and the task stay those of the site file.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DeviceAddresses {
    /// The station's port instead of the site file's (e.g. a re-enumerated adapter).
    #[arg(long)]
    pub station_port: Option<String>,
    /// The robot controller's host instead of the site file's.
    #[arg(long)]
    pub robot_host: Option<String>,
    /// The controller's RTDE port instead of the site file's.
    #[arg(long)]
    pub rtde_port: Option<u16>,
    /// The controller's primary-interface port instead of the site file's.
    #[arg(long)]
    pub primary_port: Option<u16>,
}

impl DeviceAddresses {
    /// Puts the addresses given into `site`.
    pub fn apply(self, site: &mut tsloc::site::SessionConfig) {
        if let Some(port) = self.station_port {
            site.station.port = port;
        }
        if let Some(host) = self.robot_host {
            site.robot.host = host;
        }
        if let Some(port) = self.rtde_port {
            site.robot.rtde_port = port;
        }
        if let Some(port) = self.primary_port {
            site.robot.primary_port = port;
        }
    }
}

/// `tsloc localize`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct LocalizeArgs {
    /// The site file (TOML): station, robot, task.
    #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// Continue the session of this journal without re-measuring what it holds.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// The journal to write (default: next to the site file).
    #[arg(long, conflicts_with = "resume")]
    pub journal: Option<PathBuf>,
    /// Replace an existing journal (without it, an existing journal is refused).
    #[arg(long, conflicts_with = "resume")]
    pub overwrite_journal: bool,
    /// Device addresses instead of the site file's.
    #[command(flatten)]
    pub addresses: DeviceAddresses,
    /// What the instrument does while the arm moves: track (stay locked on the prism and
    /// follow it; turn where the instrument has no LOCK), turn (to where the next point
    /// will be), sequential (nothing: the baseline).
    #[arg(long, value_enum, default_value_t = Overlap::Track)]
    pub overlap: Overlap,
    /// The same as --overlap sequential.
    #[arg(long, conflicts_with = "overlap")]
    pub no_overlap: bool,
    /// Continuous tracking (`[localize] mode = "tracking"`): one point measured and locked
    /// onto, the others swept through while the instrument follows the prism.
    #[arg(long, conflicts_with_all = ["resume", "overlap", "no_overlap"])]
    pub tracking: bool,
    /// Write JSON instead of text (the result on stdout, progress as JSON lines on stderr).
    #[arg(long)]
    pub json: bool,
    /// The site plan (SVG) to write: the station, the base with its 2σ ellipse, the points,
    /// the lines of sight, the targets' predicted 2σ ellipses (default: beside the journal,
    /// `JOURNAL.svg`).
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// The ROS 2 options.
    #[command(flatten)]
    pub ros: crate::ros2_command::RosArgs,
}

/// What one localisation gave, by the site file's method and mode.
#[derive(Debug, Clone)]
pub enum Localized {
    /// A single registration, stop and go.
    Single(Box<tsloc::procedures::Localization>),
    /// A network run: its registration and the session's adjustment.
    Network(Box<tsloc::network_localize::NetworkRun>),
    /// A single registration from a tracking sweep.
    Tracking(Box<tsloc::tracking_session::TrackingLocalization>),
}

impl Localized {
    /// The registration station ← base.
    pub fn pose(&self) -> &PoseWithCovariance<Base, Station> {
        match self {
            Localized::Single(l) => &l.registration.pose,
            Localized::Network(run) => &run.localization.registration.pose,
            Localized::Tracking(t) => &t.sweep.fit.pose,
        }
    }

    /// Whether the registration passed its gate (and a network's adjustment its test).
    pub fn passed(&self) -> bool {
        match self {
            Localized::Single(l) => l.gate.passed,
            Localized::Network(run) => run.localization.gate.passed && run.report.chi2.passed,
            Localized::Tracking(t) => t.gate.passed,
        }
    }

    /// Publishes it for ROS 2 (the pose, the station, the gate on `/diagnostics`), measured at
    /// `measured_at`; failed ones' poses too with `publish_failed`.
    pub fn publish(
        &self,
        bridge: &mut tsloc_ros2::publish::Bridge,
        site: &tsloc::site::SessionConfig,
        measured_at: std::time::Duration,
        publish_failed: bool,
    ) -> Result<tsloc_ros2::publish::Published, tsloc_ros2::publish::BridgeError> {
        use crate::ros2_command::{
            localize_localisation, network_localisation, tracking_localisation,
        };
        match self {
            Localized::Single(l) => {
                bridge.publish(&localize_localisation(l, site, measured_at), publish_failed)
            }
            Localized::Network(run) => bridge.publish(
                &network_localisation(run, self.passed(), measured_at),
                publish_failed,
            ),
            Localized::Tracking(t) => {
                bridge.publish(&tracking_localisation(t, site, measured_at), publish_failed)
            }
        }
    }

    /// The site plan of this localisation: `missed` are the points not measured (base frame).
    pub fn site_plan(
        &self,
        site: &tsloc::site::SessionConfig,
        missed: Vec<[f64; 3]>,
    ) -> crate::site_plan::SitePlan {
        let static_points = |l: &tsloc::procedures::Localization| -> Vec<([f64; 3], bool)> {
            l.measured
                .iter()
                .zip(l.registration.points.iter().map(|p| p.rejected))
                .map(|(m, rejected)| (m.observation, rejected))
                .collect()
        };
        let gate = |g: &tsloc::procedures::Gate| {
            format!(
                "quality gate {}: χ² test {}, worst predicted 1σ at the targets {:.2} mm against {:.2} mm",
                if g.passed { "passed" } else { "FAILED" },
                if g.chi2_passed { "passed" } else { "failed" },
                g.worst_sigma_m * 1e3,
                g.tolerance_m * 1e3
            )
        };
        let (measured, sweep, title, notes) = match self {
            Localized::Single(l) => (
                static_points(l),
                Vec::new(),
                format!("tsloc localize: {} points measured", l.measured.len()),
                vec![gate(&l.gate)],
            ),
            Localized::Network(run) => (
                static_points(&run.localization),
                Vec::new(),
                format!(
                    "tsloc localize (network run, setup {}, stop {}): {} points measured",
                    run.report.setup,
                    run.report.stop,
                    run.localization.measured.len()
                ),
                vec![
                    gate(&run.localization.gate),
                    format!(
                        "network: {} stop(s), {} tie(s), {} observations, χ² {:.2} on {} dof ({})",
                        run.report.stops.len(),
                        run.report.ties.len(),
                        run.report.observations,
                        run.report.chi2.value,
                        run.report.chi2.dof,
                        if run.report.chi2.passed {
                            "passed"
                        } else {
                            "failed"
                        }
                    ),
                ],
            ),
            Localized::Tracking(t) => (
                vec![(t.sweep.start.observation, false)],
                t.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect(),
                format!(
                    "tsloc localize --tracking: a sweep through {} points, {} samples used{}",
                    t.waypoints.len(),
                    t.sweep.fit.used,
                    match t.sweep.sweeps {
                        1 => String::new(),
                        k => format!(" of {k} sweeps (the last drawn)"),
                    }
                ),
                vec![
                    gate(&t.gate),
                    format!(
                        "time offset {:.2} ms (1σ {:.2}); {} gap(s), {} lost lock(s)",
                        t.sweep.fit.time_offset * 1e3,
                        t.sweep.fit.time_offset_sigma * 1e3,
                        t.sweep.gaps.len(),
                        t.sweep.lock_losses
                    ),
                ],
            ),
        };
        let drawn = crate::site_plan::LocalizedPlan {
            pose: self.pose(),
            measured,
            missed,
            sweep,
            title,
            notes,
        };
        match self {
            Localized::Network(run) => crate::site_plan::network_site_plan(site, run, &drawn),
            _ => crate::site_plan::localized_site_plan(site, &drawn),
        }
    }

    /// The registration's report for `site`'s targets.
    pub fn report(&self, site: &tsloc::site::SessionConfig) -> tsloc::report::Report {
        match self {
            Localized::Single(l) => tsloc::report::report(l, site),
            Localized::Network(run) => tsloc::report::report(&run.localization, site),
            Localized::Tracking(t) => tsloc::tracking_session::tracking_report(t, site),
        }
    }
}

/// One localisation of the site file's method (single or network) and mode (stop and go or
/// tracking) into the opened journal.
pub fn localize_session<S, R>(
    site: &tsloc::site::SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut tsloc::session::OpenedJournal,
    control: &mut tsloc::session::SessionControl<'_>,
) -> Result<Localized, tsloc::error::SessionError>
where
    S: tsloc_station::tracking::TrackingStation + Send,
    R: tsloc_robot::stream::PoseStream,
{
    match site.task.method {
        tsloc::choice::LocalizeMethod::Single if site.tracking() => {
            tsloc::tracking_session::localize_tracking_with_journal(
                site, station, robot, opened, control,
            )
            .map(|t| Localized::Tracking(Box::new(t)))
        }
        tsloc::choice::LocalizeMethod::Single => {
            tsloc::session::run_with_journal(site, station, robot, opened, control)
                .map(|l| Localized::Single(Box::new(l)))
        }
        tsloc::choice::LocalizeMethod::Network => {
            tsloc::network_localize::run_network(site, station, robot, opened, control)
                .map(|run| Localized::Network(Box::new(run)))
        }
    }
}

/// Runs `tsloc localize`: exit 0 when the gate passed, 3 when not; errors carry their code.
pub fn run(args: LocalizeArgs) -> Result<ExitCode> {
    let LocalizeArgs {
        config,
        resume,
        journal,
        overwrite_journal,
        addresses,
        overlap,
        no_overlap,
        tracking,
        json,
        svg,
        ros,
    } = args;
    use tsloc::session::{JournalMode, SessionControl, default_journal, open_journal};
    let (mut site, journal_path, mode) = match (&config, &resume) {
        (Some(path), _) => (
            read_site_file(path)?,
            journal.unwrap_or_else(|| default_journal(path)),
            JournalMode::New {
                overwrite: overwrite_journal,
            },
        ),
        (None, Some(path)) => {
            let contents = tsloc::journal::read(path)?;
            let site = tsloc::journal::last_config(&contents.entries)
                .with_context(|| format!("{}: no session record with a site file", path.display()))?
                .clone();
            (site, path.clone(), JournalMode::Resume)
        }
        (None, None) => anyhow::bail!("give --config SITE.toml or --resume JOURNAL"),
    };
    addresses.apply(&mut site);
    if tracking {
        site.localize = Some(tsloc::site::LocalizeSection {
            mode: tsloc::choice::LocalizeMode::Tracking,
            ..site.localize.unwrap_or_default()
        });
    }
    site.validate()
        .map_err(|e| anyhow::anyhow!("{}: site file: {e}", journal_path.display()))?;
    let stop = install_signals()?;
    let mut bridge = ros.bridge().context("ROS 2")?;
    // The journal first: a session that cannot write it never moves anything.
    let mut opened = open_journal(&journal_path, mode)?;
    let mut shown = Progress::new(ProgressMode::for_stderr(json), "points", 0);
    if opened.repair != tsloc::journal::Repair::None {
        shown.note(format!(
            "journal: {}: {}",
            journal_path.display(),
            opened.repair
        ));
    }
    shown.step("connecting to the station and the robot");
    let (mut station, mut robot) = tsloc::devices::open_devices(&site, Some(stop.request()))?;
    shown.note(format!(
        "journal: {} ({} point(s) measured before)",
        journal_path.display(),
        opened.done.len()
    ));
    if site.tracking() && opened.tracked_before > 0 {
        shown.note(format!(
            "journal: {} tracking sample(s) of an earlier sweep stay in it; the sweep is made again",
            opened.tracked_before
        ));
    }
    let mut missed: Vec<[f64; 3]> = Vec::new();
    let mut progress = |r: &tsloc::procedures::Record| {
        if let tsloc::procedures::Record::Missed { commanded, .. } = r {
            missed.push(*commanded);
        }
        show_record(&mut shown, r);
        // A sweep's pose as it is refined, gated as its result will be, on a topic of its own
        // (never the result's); a failure to publish it is said and the sweep goes on.
        if let Some(b) = bridge.as_mut()
            && let Some(l) =
                crate::ros2_command::refined_localisation(r, &site, tsloc_ros2::convert::now())
            && let Err(e) = b.publish_refining(&l, ros.ros_publish_failed)
        {
            shown.note(format!("ROS 2: the refined pose was not published: {e}"));
        }
    };
    let mut control = SessionControl {
        stop: Some(stop.request()),
        progress: &mut progress,
        overlap: if no_overlap {
            Overlap::Sequential
        } else {
            overlap
        },
    };
    let result = localize_session(&site, &mut station, &mut robot, &mut opened, &mut control);
    // The last measurement has just been made: the poses are stamped with now.
    let measured_at = tsloc_ros2::convert::now();
    drop(control);
    shown.finish();
    let localized = result.map_err(|e| fail_or_interrupted(&stop, session_code(&e), e))?;
    let registration = localized.report(&site);
    let passed = localized.passed();
    let mut out = std::io::stdout().lock();
    match (&localized, json) {
        (Localized::Network(run), true) => writeln!(
            out,
            "{}",
            serde_json::json!({"method": "network", "registration": registration, "network": run.report})
        )?,
        (Localized::Network(run), false) => write!(
            out,
            "{}{}",
            tsloc::report::report_text(&registration),
            tsloc::report::network_report_text(&run.report)
        )?,
        (_, true) => writeln!(out, "{}", serde_json::to_string(&registration)?)?,
        (_, false) => write!(out, "{}", tsloc::report::report_text(&registration))?,
    }
    drop(out);
    // After the result is out: a failure to publish or draw does not hide it.
    if let Some(b) = bridge.as_mut() {
        localized
            .publish(b, &site, measured_at, ros.ros_publish_failed)
            .context("ROS 2")?;
    }
    // The picture last: it is drawn from what is printed and journalled, and a failure to
    // write it is said, not the session's.
    let svg_path = svg.unwrap_or_else(|| journal_path.with_extension("svg"));
    if svg_path == journal_path {
        shown.note(format!(
            "site plan not written: {} is the journal",
            svg_path.display()
        ));
    } else if let Err(e) = std::fs::write(
        &svg_path,
        crate::site_plan::site_plan_svg(&localized.site_plan(&site, missed)),
    ) {
        shown.note(format!("site plan {} not written: {e}", svg_path.display()));
    }
    if let Some(b) = bridge.as_mut() {
        b.linger(ros.linger()).context("ROS 2")?;
    }
    Ok(if passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(exit::GATE)
    })
}
