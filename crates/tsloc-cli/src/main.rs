//! The `tsloc` command: argument parsing and wiring only; the work is in the `tsloc` library.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use tsloc::choice::{Instrument, Protocol};
use tsloc::outcome::outcome_json;
use tsloc::plan_file::{SiteFile, plan_json, run_plan};
use tsloc_cli::exit::{self, device_code, fail, fail_or_interrupted, report_failure};
use tsloc_cli::input::{open_input, read_input, read_text};
use tsloc_cli::interrupt::{SignalStop, install_signals};
use tsloc_cli::plan_command::plan_text;
use tsloc_cli::progress::{Progress, ProgressMode};
use tsloc_cli::sim_command::SimProtocol;
use tsloc_cli::solve_command::solve_stream;
use tsloc_cli::station_command::Connection;
use tsloc_cli::study_command::{StudySettings, render_json, render_text, run};
use tsloc_cli::text::outcome_text;
use tsloc_station::host::{Parity, SerialSettings};

#[derive(Parser)]
#[command(
    name = "tsloc",
    version,
    about = "Localise a mobile construction robot with a robotic total station"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's experiment on the simulated site, end to end through the real drivers:
    /// Procedure A with the paper's method and with tsloc's, against Procedure B.
    Demo {
        /// Write the JSON report here.
        #[arg(long, default_value = "tsloc-demo.json")]
        json: PathBuf,
        /// Write the SVG plot here.
        #[arg(long, default_value = "tsloc-demo.svg")]
        svg: PathBuf,
        /// Seed of the site.
        #[arg(long, default_value_t = tsloc_sim::site::SiteParams::default().seed)]
        seed: u64,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Tie points per pair of consecutive setups for the network method (2 or 3).
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
        ties: u8,
        #[command(flatten)]
        robot: tsloc_cli::sim_command::SimRobotArgs,
        /// Show every move and measurement.
        #[arg(short, long)]
        verbose: bool,
    },
    /// Solve registration problems: one JSON object or JSON Lines, from FILE or stdin.
    /// Writes one JSON line per problem (default) or a readable report (--text).
    Solve {
        /// Input file; reads stdin when absent or "-".
        file: Option<PathBuf>,
        /// Write one JSON line per problem (the default).
        #[arg(long, conflicts_with = "text")]
        json: bool,
        /// Write a readable report instead of JSON.
        #[arg(long)]
        text: bool,
        #[command(flatten)]
        ros: tsloc_cli::ros2_command::RosArgs,
    },
    /// Plan the prism positions for one setup from a site file (robot base frame).
    Plan {
        /// The site file (JSON).
        site: PathBuf,
        /// Write JSON instead of a readable report.
        #[arg(long)]
        json: bool,
    },
    /// Decode a Leica GSI-8/GSI-16 file: one JSON line per block (--json) or a readable table.
    Gsi {
        /// The GSI file.
        file: PathBuf,
        /// Write one JSON line per block.
        #[arg(long)]
        json: bool,
    },
    /// Talk to a total station over serial or TCP.
    Station {
        #[command(subcommand)]
        action: StationAction,
    },
    /// Work with recorded byte traces.
    Trace {
        #[command(subcommand)]
        action: TraceAction,
    },
    /// Localise the robot with real devices from a site file; every step goes to a journal.
    Localize(tsloc_cli::localize_command::LocalizeArgs),
    /// Talk to a robot controller.
    Robot {
        #[command(subcommand)]
        action: RobotAction,
    },
    /// Run simulated devices in the foreground until interrupted.
    Sim {
        #[command(subcommand)]
        action: SimAction,
    },
    /// Seeded Monte Carlo study of every estimator against the Cramér–Rao bound.
    Study {
        /// Trials per scenario.
        #[arg(long, default_value_t = 2000)]
        trials: usize,
        /// Seed of the first scenario.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Prism/arm error, 1σ per axis, millimetres.
        #[arg(long, default_value_t = 0.5)]
        point_sigma_mm: f64,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Write JSON instead of tables.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum StationAction {
    /// Name, serial, firmware, family, capabilities.
    Info(StationArgs),
    /// Fine-adjust with ATR when the instrument has it, then measure once: Hz, V, slope distance.
    Measure(StationArgs),
}

#[derive(Subcommand)]
enum RobotAction {
    /// Controller identity, status and the TCP pose in the base frame.
    Pose {
        #[command(flatten)]
        robot: RobotArgs,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// ABB: upload tsloc's RAPID move server (TslocServer.mod) and load it into T_ROB1.
    Install {
        #[command(flatten)]
        robot: RobotArgs,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Move the TCP linearly, wait for the controller's finish and the settle, report the pose.
    Move {
        #[command(flatten)]
        robot: RobotArgs,
        /// Target in the base frame: x,y,z (m),qw,qx,qy,qz.
        #[arg(long, allow_hyphen_values = true)]
        to: String,
        /// TCP speed, m/s.
        #[arg(long)]
        speed: f64,
        /// TCP acceleration, m/s².
        #[arg(long, default_value_t = 1.2)]
        acceleration: f64,
        /// Check against the envelope and print the program; send nothing.
        #[arg(long)]
        dry_run: bool,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Which controller: exactly one of `--ur` and `--abb`.
#[derive(clap::Args)]
#[group(required = true, multiple = false)]
struct ControllerChoice {
    /// Universal Robots controller host.
    #[arg(long)]
    ur: Option<String>,
    /// ABB controller's Robot Web Services URL: http://HOST[:PORT] (RobotWare 6, RWS 1.0) or
    /// https://HOST[:PORT] (RobotWare 7, RWS 2.0, with --fingerprint).
    #[arg(long)]
    abb: Option<String>,
}

#[derive(clap::Args)]
struct RobotArgs {
    #[command(flatten)]
    controller: ControllerChoice,
    /// ABB: RWS user.
    #[arg(long, default_value = tsloc_robot::abb::client::DEFAULT_USER, requires = "abb")]
    user: String,
    /// ABB: RWS password.
    #[arg(long, default_value = tsloc_robot::abb::client::DEFAULT_PASSWORD, requires = "abb")]
    password: String,
    /// ABB, RWS 2.0: the SHA-256 fingerprint of the controller's certificate (the only one
    /// accepted; without it the error shows the certificate's).
    #[arg(long, requires = "abb")]
    fingerprint: Option<String>,
    /// ABB: listen for EGM feedback on this UDP port (settles moves from it at up to 250 Hz).
    #[arg(long, requires = "abb")]
    egm_port: Option<u16>,
    /// RTDE port.
    #[arg(long, default_value_t = 30004)]
    rtde_port: u16,
    /// Primary-interface port (30001: the one that reports program start and stop).
    #[arg(long, default_value_t = 30001)]
    primary_port: u16,
    /// Reach of the envelope about the arm base, metres.
    #[arg(long, default_value_t = 0.85)]
    reach: f64,
    /// Lowest TCP height allowed, metres.
    #[arg(long, default_value_t = 0.0)]
    min_z: f64,
    /// Highest TCP speed allowed, m/s.
    #[arg(long, default_value_t = 0.25)]
    max_speed: f64,
    /// Highest TCP acceleration allowed, m/s².
    #[arg(long, default_value_t = 1.2)]
    max_acceleration: f64,
}

impl RobotArgs {
    /// The controller as named on the command line.
    fn address(&self) -> &str {
        self.controller
            .ur
            .as_deref()
            .or(self.controller.abb.as_deref())
            .unwrap_or("")
    }

    /// The envelope of the command line, refused (a usage error) when a limit is not finite
    /// or outside its documented range.
    fn envelope(&self) -> Result<tsloc_robot::envelope::SafetyEnvelope> {
        let envelope = tsloc_robot::envelope::SafetyEnvelope {
            reach_radius: self.reach,
            min_z: self.min_z,
            max_speed: self.max_speed,
            max_acceleration: self.max_acceleration,
            ..Default::default()
        };
        envelope
            .validate()
            .map_err(|e| anyhow::anyhow!("--reach/--min-z/--max-speed/--max-acceleration: {e}"))?;
        Ok(envelope)
    }
}

/// Where a simulated controller listens (the standard UR ports by default).
#[derive(clap::Args)]
struct ControllerListen {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// RTDE port (0 picks a free one).
    #[arg(long, default_value_t = 30004)]
    rtde_port: u16,
    /// Primary-interface port (0 picks a free one).
    #[arg(long, default_value_t = 30001)]
    primary_port: u16,
}

#[derive(Subcommand)]
enum SimAction {
    /// A simulated robot controller: Universal Robots (RTDE and the primary interface on TCP)
    /// or ABB (Robot Web Services 1.0 or 2.0, EGM).
    #[command(group = clap::ArgGroup::new("vendor").required(true).args(["ur", "abb"]))]
    Robot {
        /// Simulate a Universal Robots controller.
        #[arg(long)]
        ur: bool,
        /// Simulate an ABB controller (RWS 1.0 over HTTP with Digest by default).
        #[arg(long)]
        abb: bool,
        #[command(flatten)]
        listen: ControllerListen,
        /// ABB: the RWS port (0 picks a free one; the URL is printed).
        #[arg(long, default_value_t = 8080, requires = "abb")]
        rws_port: u16,
        /// ABB: 1 = RobotWare 6 (HTTP, Digest), 2 = RobotWare 7 (HTTPS with a certificate made
        /// at start, its fingerprint printed; Basic).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2), requires = "abb")]
        rws_version: u8,
        /// ABB: stream EGM feedback (250 Hz) to this UDP HOST:PORT.
        #[arg(long, requires = "abb")]
        egm_to: Option<std::net::SocketAddr>,
        /// ABB: start with this fault.
        #[arg(long, value_enum, requires = "abb")]
        fault: Option<tsloc_cli::sim_command::SimAbbFault>,
        /// ABB: start without the RAPID move server loaded (install it with `tsloc robot install`).
        #[arg(long, requires = "abb")]
        no_server: bool,
        /// Seed of the arm's errors.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A virtual total station on a pseudo-terminal (its path is the first line printed).
    Station {
        /// Protocol.
        #[arg(long, value_enum, default_value_t = SimProtocol::Geocom)]
        protocol: SimProtocol,
        /// Also make a symlink to the pty here.
        #[arg(long)]
        link: Option<PathBuf>,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Seed of the noise and of the site.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The coupled simulated site `tsloc localize` runs against: the virtual station (on a
    /// pseudo-terminal, its path the first line printed) and the simulated UR controller over
    /// one site, the prism on the arm's TCP the one the station sees. Reads commands on stdin:
    /// place K, drive K, status, help, quit.
    Site {
        /// Seed of the site (placements, the robot's errors, the noise).
        #[arg(long, default_value_t = tsloc_sim::site::SiteParams::default().seed)]
        seed: u64,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Device seconds per real second (1 = real time: positioning, ATR, measurement and
        /// the arm's motion at their real speeds; 10 runs every duration ten times faster).
        #[arg(long, default_value_t = 1.0)]
        time_scale: f64,
        /// Also make a symlink to the station's pty here.
        #[arg(long)]
        link: Option<PathBuf>,
        /// Also serve the station on this TCP port, as a serial-to-network bridge would (0 picks
        /// a free one).
        #[arg(long)]
        station_tcp: Option<u16>,
        #[command(flatten)]
        listen: ControllerListen,
        #[command(flatten)]
        robot: tsloc_cli::sim_command::SimRobotArgs,
        /// ABB: the RWS port (0 picks a free one).
        #[arg(long, default_value_t = 8080)]
        rws_port: u16,
        /// Print JSON lines instead of text (after the first line, the pty path).
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum TraceAction {
    /// Decode the exchanges of a trace recorded with --record.
    Replay {
        /// The trace file.
        file: PathBuf,
        /// One JSON line per decoded line.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct StationArgs {
    /// Serial device (e.g. /dev/ttyUSB0) or tcp:HOST:PORT.
    #[arg(long)]
    port: String,
    /// Baud rate.
    #[arg(long, default_value_t = 19200)]
    baud: u32,
    /// Data bits (5-8).
    #[arg(long, default_value_t = 8)]
    data_bits: u8,
    /// Parity.
    #[arg(long, value_enum, default_value_t = ParityArg::None)]
    parity: ParityArg,
    /// Stop bits (1 or 2).
    #[arg(long, default_value_t = 1)]
    stop_bits: u8,
    /// Protocol.
    #[arg(long, value_enum, default_value_t = Protocol::Geocom)]
    protocol: Protocol,
    /// Timeout of ordinary commands, seconds (positioning and search take longer).
    #[arg(long, default_value_t = 3.0)]
    timeout: f64,
    /// Record every byte into this trace file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Serial parity on the command line (the station crate's `Parity` has no clap: it builds
/// without std).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ParityArg {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

impl StationArgs {
    fn connection(&self) -> Result<Connection> {
        let protocol = self.protocol;
        let parity = match self.parity {
            ParityArg::None => Parity::None,
            ParityArg::Even => Parity::Even,
            ParityArg::Odd => Parity::Odd,
        };
        anyhow::ensure!(
            self.timeout.is_finite() && self.timeout > 0.0 && self.timeout <= MAX_TIMEOUT_S,
            "--timeout {} must be a number of seconds in (0, {MAX_TIMEOUT_S}]",
            self.timeout
        );
        Ok(Connection {
            port: self.port.clone(),
            serial: SerialSettings {
                baud: self.baud,
                data_bits: self.data_bits,
                parity,
                stop_bits: self.stop_bits,
            },
            protocol,
            timeout: std::time::Duration::from_secs_f64(self.timeout),
            record: self.record.clone(),
        })
    }
}

/// Longest `--timeout`, seconds (an hour; a command's deadline, not a session's).
const MAX_TIMEOUT_S: f64 = 3600.0;

/// Runs a simulated controller until a signal: `run` gets the stop request and prints its
/// ready line (where it listens) through the callback, flushed at once for a waiting client.
fn run_simulated_controller(
    run: impl FnOnce(&tsloc_robot::stop::StopRequest, &mut dyn FnMut(String)) -> std::io::Result<()>,
) -> Result<ExitCode> {
    let stop = install_signals()?;
    let mut ready = |line: String| {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{line}");
        let _ = out.flush();
    };
    run(&stop.request(), &mut ready).context("cannot start the simulated controller")?;
    Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
}

fn robot_config(
    r: &RobotArgs,
    envelope: tsloc_robot::envelope::SafetyEnvelope,
    stop: Option<&SignalStop>,
) -> Result<tsloc::robot::RobotConfig> {
    let config = match (&r.controller.ur, &r.controller.abb) {
        (Some(host), _) => tsloc::robot::RobotConfig::Ur(tsloc::robot::ur_config(
            host,
            r.rtde_port,
            r.primary_port,
            envelope,
        )),
        (None, Some(url)) => tsloc::robot::RobotConfig::Abb(
            tsloc::robot::abb_config(
                url,
                &r.user,
                &r.password,
                r.fingerprint.as_deref(),
                r.egm_port,
                envelope,
            )
            .map_err(|e| {
                fail(
                    exit::USAGE_OR_IO,
                    anyhow::anyhow!("--abb/--fingerprint: {e}"),
                )
            })?,
        ),
        (None, None) => anyhow::bail!("give --ur HOST or --abb URL"),
    };
    Ok(config.with_stop(stop.map(SignalStop::request)))
}

/// Whether the command line asks for JSON output (then errors are JSON objects too).
fn json_requested(cli: &Cli) -> bool {
    match &cli.command {
        Command::Demo { .. } => false,
        Command::Solve { text, .. } => !text,
        Command::Plan { json, .. }
        | Command::Gsi { json, .. }
        | Command::Study { json, .. }
        | Command::Trace {
            action: TraceAction::Replay { json, .. },
        } => *json,
        Command::Localize(args) => args.json,
        Command::Station { action } => match action {
            StationAction::Info(a) | StationAction::Measure(a) => a.json,
        },
        Command::Robot { action } => match action {
            RobotAction::Pose { json, .. }
            | RobotAction::Move { json, .. }
            | RobotAction::Install { json, .. } => *json,
        },
        Command::Sim { .. } => false,
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = json_requested(&cli);
    match run_cli(cli) {
        Ok(code) => code,
        // A reader that stopped early (`| head`) is not an error of ours.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            let (code, e) = exit::code_of(e);
            report_failure(json, code, &format!("{e:#}"));
            ExitCode::from(code)
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Demo {
            json,
            svg,
            seed,
            instrument,
            ties,
            robot,
            verbose,
        } => {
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
            std::fs::write(&json, j + "\n")
                .with_context(|| format!("cannot write {}", json.display()))?;
            std::fs::write(&svg, tsloc_cli::svg::deviation_plot(&report))
                .with_context(|| format!("cannot write {}", svg.display()))?;
            write!(
                std::io::stdout().lock(),
                "{}",
                tsloc_cli::demo::report_text(&report)
            )?;
            println!("wrote {} and {}", json.display(), svg.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Solve {
            file,
            json: _,
            text,
            ros,
        } => {
            let (name, reader) = open_input(file.as_ref())?;
            let mut bridge = ros.bridge().context("ROS 2")?;
            let mut out = std::io::stdout().lock();
            let mut index = 0;
            let mut ros_error = None;
            let (total, failed) = solve_stream(reader, |outcome| {
                index += 1;
                if let (Some(b), Ok(registration), Some(problem)) =
                    (bridge.as_mut(), &outcome.result, &outcome.problem)
                {
                    // A problem file carries no measurement time: stamped when solved.
                    let l = tsloc_cli::ros2_command::registration_localisation(
                        registration,
                        &problem.targets,
                        tsloc_ros2::convert::now(),
                    );
                    if let Err(e) = b.publish(&l, ros.ros_publish_failed) {
                        ros_error.get_or_insert(e);
                    }
                }
                if text {
                    write!(out, "{}", outcome_text(index, outcome))
                } else {
                    writeln!(out, "{}", outcome_json(outcome))
                }
            })
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::InvalidData => {
                    fail(exit::CONTENT, anyhow::anyhow!("{name}: {e}"))
                }
                _ => anyhow::Error::new(e).context("cannot read the problems or write the results"),
            })?;
            drop(out);
            if let Some(e) = ros_error {
                return Err(anyhow::Error::new(e).context("ROS 2"));
            }
            if let Some(b) = bridge.as_mut() {
                b.linger(ros.linger()).context("ROS 2")?;
            }
            if total == 0 {
                anyhow::bail!("the input holds no problem");
            }
            if failed > 0 {
                eprintln!("tsloc: {failed} of {total} problem(s) failed");
                return Ok(ExitCode::from(exit::CONTENT));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan { site, json } => {
            let bytes = read_input(Some(&site))?;
            let outcome = SiteFile::from_json(&bytes).and_then(|file| run_plan(&file));
            let mut out = std::io::stdout().lock();
            match outcome {
                Ok(outcome) if json => writeln!(out, "{}", plan_json(&outcome))?,
                Ok(outcome) => write!(out, "{}", plan_text(&outcome))?,
                Err(e) => {
                    return Err(fail(
                        exit::CONTENT,
                        anyhow::anyhow!("{}: {} ({})", site.display(), e.message, e.kind),
                    ));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Gsi { file, json } => {
            let data = read_input(Some(&file))?;
            let (rendered, errors) = tsloc_cli::gsi_command::decode(&data, json);
            write!(std::io::stdout().lock(), "{rendered}")?;
            if errors > 0 {
                return Err(fail(
                    exit::CONTENT,
                    anyhow::anyhow!("{}: {errors} block(s) could not be decoded", file.display()),
                ));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Station { action } => {
            let (args, measure) = match &action {
                StationAction::Info(a) => (a, false),
                StationAction::Measure(a) => (a, true),
            };
            let c = args.connection()?;
            let mut out = std::io::stdout().lock();
            let result = if measure {
                tsloc_cli::station_command::measure(&c).map(|(info, o)| {
                    if args.json {
                        format!("{}\n", tsloc_cli::station_command::observation_json(&o))
                    } else {
                        format!(
                            "{}: {}",
                            info.name,
                            tsloc_cli::station_command::observation_text(&o)
                        )
                    }
                })
            } else {
                tsloc_cli::station_command::info(&c).map(|info| {
                    let j = tsloc_cli::station_command::info_json(&info);
                    if args.json {
                        format!("{j}\n")
                    } else {
                        format!("{}\n", serde_json::to_string_pretty(&j).unwrap_or_default())
                    }
                })
            };
            match result {
                Ok(text) => write!(out, "{text}")?,
                Err(e) => {
                    return Err(fail(device_code(&e), anyhow::anyhow!("{}: {e}", c.port)));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Trace {
            action: TraceAction::Replay { file, json },
        } => {
            let text = read_text(&file)?;
            let records = tsloc_station::host::parse_trace(&text)
                .map_err(|e| fail(exit::CONTENT, anyhow::anyhow!("{}: {e}", file.display())))?;
            write!(
                std::io::stdout().lock(),
                "{}",
                tsloc_cli::station_command::replay(&records, json)
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Localize(args) => tsloc_cli::localize_command::run(args),
        Command::Robot { action } => {
            let (robot, json, stop, result) = match &action {
                RobotAction::Pose { robot, json } => (
                    robot,
                    *json,
                    None,
                    tsloc_cli::robot_command::pose(robot_config(robot, robot.envelope()?, None)?),
                ),
                RobotAction::Install { robot, json } => {
                    let result = match robot_config(robot, robot.envelope()?, None)? {
                        tsloc::robot::RobotConfig::Abb(c) => tsloc_cli::robot_command::install(c),
                        tsloc::robot::RobotConfig::Ur(_) => {
                            return Err(fail(
                                exit::USAGE_OR_IO,
                                anyhow::anyhow!(
                                    "install is for ABB controllers (--abb URL): a UR controller takes tsloc's programs as they are sent"
                                ),
                            ));
                        }
                    };
                    (robot, *json, None, result)
                }
                RobotAction::Move {
                    robot,
                    to,
                    speed,
                    acceleration,
                    dry_run,
                    json,
                } => {
                    let target =
                        tsloc_cli::robot_command::parse_target(to).map_err(anyhow::Error::msg)?;
                    let envelope = robot.envelope()?;
                    let motion = tsloc_cli::robot_command::motion(*speed, *acceleration);
                    if *dry_run {
                        let result = tsloc_cli::robot_command::dry_run(
                            &envelope,
                            robot.controller.abb.is_some(),
                            &target,
                            &motion,
                        );
                        (robot, *json, None, result)
                    } else {
                        let stop = install_signals()?;
                        let config = robot_config(robot, envelope, Some(&stop))?;
                        let result = tsloc_cli::robot_command::move_to(config, &target, &motion);
                        (robot, *json, Some(stop), result)
                    }
                }
            };
            let mut out = std::io::stdout().lock();
            match result {
                Ok((j, _)) if json => writeln!(out, "{j}")?,
                Ok((_, text)) => write!(out, "{text}")?,
                Err(e) => {
                    let code = device_code(&e);
                    let error = anyhow::anyhow!("{}: {e}", robot.address());
                    return Err(match &stop {
                        Some(stop) => fail_or_interrupted(stop, code, error),
                        None => fail(code, error),
                    });
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Sim {
            action:
                SimAction::Robot {
                    abb: true,
                    listen: ControllerListen { host, .. },
                    rws_port,
                    rws_version,
                    egm_to,
                    fault,
                    no_server,
                    seed,
                    ..
                },
        } => {
            let config = tsloc_sim::abb::SimAbbConfig {
                host,
                rws_port,
                version: tsloc_cli::sim_command::rws_version(rws_version),
                egm_to,
                fault: fault.map(Into::into),
                server_loaded: !no_server,
                seed,
                ..Default::default()
            };
            run_simulated_controller(|stop, ready| {
                tsloc_cli::sim_command::run_simulated_abb(config, stop, ready)
            })
        }
        Command::Sim {
            action:
                SimAction::Robot {
                    listen:
                        ControllerListen {
                            host,
                            rtde_port,
                            primary_port,
                        },
                    seed,
                    ..
                },
        } => {
            let config = tsloc_sim::ur::SimUrConfig {
                host,
                rtde_port,
                primary_port,
                seed,
                ..Default::default()
            };
            run_simulated_controller(|stop, ready| {
                tsloc_cli::sim_command::run_simulated_ur(config, stop, ready)
            })
        }
        Command::Sim {
            action:
                SimAction::Station {
                    protocol,
                    link,
                    instrument,
                    seed,
                },
        } => {
            let stop = install_signals()?;
            tsloc_cli::sim_command::run_simulated_station(
                protocol,
                instrument,
                seed,
                link.as_deref(),
                &stop.request(),
                |path| {
                    let mut out = std::io::stdout().lock();
                    let _ = writeln!(out, "{path}");
                    let _ = out.flush();
                },
            )
            .map_err(anyhow::Error::msg)?;
            Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
        }
        Command::Sim {
            action:
                SimAction::Site {
                    seed,
                    instrument,
                    time_scale,
                    link,
                    station_tcp,
                    listen:
                        ControllerListen {
                            host,
                            rtde_port,
                            primary_port,
                        },
                    robot,
                    rws_port,
                    json,
                },
        } => {
            let sim_robot = robot.sim_robot();
            let rtde_port = match sim_robot {
                tsloc_sim::live::SimRobot::Ur => rtde_port,
                tsloc_sim::live::SimRobot::Abb(_) => rws_port,
            };
            anyhow::ensure!(
                time_scale.is_finite() && time_scale > 0.0 && time_scale <= 1000.0,
                "--time-scale {time_scale} must be in (0, 1000]"
            );
            let options = tsloc_cli::sim_command::SimSiteOptions {
                config: tsloc_sim::live::LiveSiteConfig {
                    site: tsloc_sim::site::SiteParams {
                        seed,
                        ..Default::default()
                    },
                    speed: time_scale,
                    host,
                    rtde_port,
                    primary_port,
                    station_tcp,
                    robot: sim_robot,
                    ..tsloc_sim::live::LiveSiteConfig::new((
                        instrument.virtual_name().into(),
                        instrument.model(),
                    ))
                },
                link,
                json,
            };
            let stop = install_signals()?;
            tsloc_cli::sim_command::run_simulated_site(&options, &stop.request())
                .map_err(|e| fail(exit::USAGE_OR_IO, anyhow::Error::msg(e)))?;
            Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
        }
        Command::Study {
            trials,
            seed,
            point_sigma_mm,
            instrument,
            json,
        } => {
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
            let mut shown = Progress::new(
                ProgressMode::for_stderr(json),
                "steps",
                tsloc_cli::study_command::STUDY_STEPS,
            );
            let mut previous: Option<String> = None;
            let report = run(settings, |line| {
                if let Some(done) = previous.replace(line.to_string()) {
                    shown.advance(done);
                }
                shown.step(line);
            });
            if let (Ok(_), Some(done)) = (&report, previous) {
                shown.advance(done);
            }
            shown.finish();
            let report = report?;
            let mut out = std::io::stdout().lock();
            if json {
                writeln!(out, "{}", render_json(&report))?;
            } else {
                write!(out, "{}", render_text(&report))?;
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
