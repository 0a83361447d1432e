//! `tsloc localize`: the site file (or a journal to resume) read and checked, the devices opened,
//! one run (single or network) into its journal, the result printed and published.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use tsloc::procedures::Overlap;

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
    /// Write JSON instead of text (the result on stdout, progress as JSON lines on stderr).
    #[arg(long)]
    pub json: bool,
    /// The ROS 2 options.
    #[command(flatten)]
    pub ros: crate::ros2_command::RosArgs,
}

/// One localisation of the site file's method (single or network) into the opened journal: the
/// localisation, and the network run's adjustment when it is one.
pub fn localize_session<S, R>(
    site: &tsloc::site::SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut tsloc::session::OpenedJournal,
    control: &mut tsloc::session::SessionControl<'_>,
) -> Result<
    (
        tsloc::procedures::Localization,
        Option<tsloc::network_localize::NetworkRun>,
    ),
    tsloc::error::SessionError,
>
where
    S: tsloc_station::TotalStation + Send,
    R: tsloc_robot::controller::RobotController,
{
    match site.task.method {
        tsloc::choice::LocalizeMethod::Single => {
            tsloc::session::run_with_journal(site, station, robot, opened, control)
                .map(|l| (l, None))
        }
        tsloc::choice::LocalizeMethod::Network => {
            tsloc::network_localize::run_network(site, station, robot, opened, control)
                .map(|run| (run.localization.clone(), Some(run)))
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
        json,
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
    let mut progress = |r: &tsloc::procedures::Record| show_record(&mut shown, r);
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
    let (l, network) = result.map_err(|e| fail_or_interrupted(&stop, session_code(&e), e))?;
    let registration = tsloc::report::report(&l, &site);
    let network_passed = network.as_ref().is_none_or(|n| n.report.chi2.passed);
    let mut out = std::io::stdout().lock();
    match (network.as_ref().map(|run| &run.report), json) {
        (None, true) => writeln!(out, "{}", serde_json::to_string(&registration)?)?,
        (None, false) => write!(out, "{}", tsloc::report::report_text(&registration))?,
        (Some(n), true) => writeln!(
            out,
            "{}",
            serde_json::json!({"method": "network", "registration": registration, "network": n})
        )?,
        (Some(n), false) => write!(
            out,
            "{}{}",
            tsloc::report::report_text(&registration),
            tsloc::report::network_report_text(n)
        )?,
    }
    drop(out);
    // After the result is out: a failure to publish does not hide it.
    if let Some(b) = bridge.as_mut() {
        let passed = l.gate.passed && network_passed;
        let published = match &network {
            None => b.publish(
                &crate::ros2_command::localize_localisation(&l, &site, measured_at),
                ros.ros_publish_failed,
            ),
            Some(run) => b.publish(
                &crate::ros2_command::network_localisation(run, passed, measured_at),
                ros.ros_publish_failed,
            ),
        };
        published.context("ROS 2")?;
    }
    if let Some(b) = bridge.as_mut() {
        b.linger(ros.linger()).context("ROS 2")?;
    }
    Ok(if l.gate.passed && network_passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(exit::GATE)
    })
}
