//! The `tsloc` command: argument parsing and wiring only; the work is in the `tsloc` library.

use std::io::{IsTerminal, Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use tsloc::plan_command::{SiteFile, plan_json, plan_text, run_plan};
use tsloc::problem::instrument_preset;
use tsloc::solve_command::{outcome_json, run_all};
use tsloc::station_command::{Connection, Protocol};
use tsloc::study_command::{StudySettings, render_json, render_text, run};
use tsloc::text::outcome_text;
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
        /// Instrument preset: pos150 or ts16.
        #[arg(long, default_value = "pos150")]
        instrument: String,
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
    Localize {
        /// The site file (TOML): station, robot, task.
        #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
        config: Option<PathBuf>,
        /// Continue the session of this journal without re-measuring what it holds.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// The journal to write (default: next to the site file).
        #[arg(long, conflicts_with = "resume")]
        journal: Option<PathBuf>,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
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
        /// Instrument preset: pos150 or ts16.
        #[arg(long, default_value = "pos150")]
        instrument: String,
        /// Write JSON instead of tables.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum StationAction {
    /// Name, serial, firmware, generation, capabilities.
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

#[derive(clap::Args)]
struct RobotArgs {
    /// Universal Robots controller host.
    #[arg(long)]
    ur: String,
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
}

impl RobotArgs {
    fn envelope(&self) -> tsloc_robot::envelope::SafetyEnvelope {
        tsloc_robot::envelope::SafetyEnvelope {
            reach_radius: self.reach,
            min_z: self.min_z,
            max_speed: self.max_speed,
            ..Default::default()
        }
    }
}

#[derive(Subcommand)]
enum SimAction {
    /// A simulated robot controller (RTDE and primary interface on TCP).
    Robot {
        /// Simulate a Universal Robots controller (the only one so far).
        #[arg(long, required = true)]
        ur: bool,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
        /// RTDE port (0 picks a free one).
        #[arg(long, default_value_t = 30004)]
        rtde_port: u16,
        /// Primary-interface port (0 picks a free one).
        #[arg(long, default_value_t = 30001)]
        primary_port: u16,
        /// Seed of the arm's errors.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A virtual total station on a pseudo-terminal (its path is the first line printed).
    Station {
        /// Protocol: geocom or gsi.
        #[arg(long, default_value = "geocom")]
        protocol: String,
        /// Also make a symlink to the pty here.
        #[arg(long)]
        link: Option<PathBuf>,
        /// Instrument preset: pos150 or ts16.
        #[arg(long, default_value = "pos150")]
        instrument: String,
        /// Seed of the noise and of the site.
        #[arg(long, default_value_t = 1)]
        seed: u64,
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
    /// Parity: none, even or odd.
    #[arg(long, default_value = "none")]
    parity: String,
    /// Stop bits (1 or 2).
    #[arg(long, default_value_t = 1)]
    stop_bits: u8,
    /// Protocol: geocom, gsi or sokkia.
    #[arg(long, default_value = "geocom")]
    protocol: String,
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

impl StationArgs {
    fn connection(&self) -> Result<Connection> {
        let protocol = Protocol::from_name(&self.protocol).with_context(|| {
            format!(
                "unknown protocol {:?} (expected geocom, gsi or sokkia)",
                self.protocol
            )
        })?;
        let parity = match self.parity.as_str() {
            "none" => Parity::None,
            "even" => Parity::Even,
            "odd" => Parity::Odd,
            other => anyhow::bail!("unknown parity {other:?} (expected none, even or odd)"),
        };
        anyhow::ensure!(
            self.timeout.is_finite() && self.timeout > 0.0,
            "--timeout must be a positive number of seconds"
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

fn robot_config(r: &RobotArgs) -> tsloc_robot::ur::client::UrConfig {
    tsloc::robot_command::ur_config(&r.ur, r.rtde_port, r.primary_port, r.envelope())
}

fn read_input(file: Option<&PathBuf>) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    match file {
        Some(path) if path.as_os_str() != "-" => {
            bytes =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        }
        _ => {
            std::io::stdin()
                .read_to_end(&mut bytes)
                .context("cannot read stdin")?;
        }
    }
    Ok(bytes)
}

fn main() -> ExitCode {
    match run_cli(Cli::parse()) {
        Ok(code) => code,
        // A reader that stopped early (`| head`) is not an error of ours.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("tsloc: {e:#}");
            ExitCode::from(2)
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
            verbose,
        } => {
            anyhow::ensure!(
                instrument == "pos150" || instrument == "ts16",
                "unknown instrument {instrument:?} (expected pos150 or ts16)"
            );
            let settings = tsloc::demo::DemoSettings {
                site: tsloc_sim::site::SiteParams {
                    seed,
                    ..Default::default()
                },
                instrument,
                verbose,
                ..Default::default()
            };
            let report = tsloc::demo::run_demo(&settings, &mut |line| eprintln!("{line}"))?;
            let j = serde_json::to_string_pretty(&report)?;
            std::fs::write(&json, j + "\n")
                .with_context(|| format!("cannot write {}", json.display()))?;
            std::fs::write(&svg, tsloc::svg::deviation_plot(&report))
                .with_context(|| format!("cannot write {}", svg.display()))?;
            write!(
                std::io::stdout().lock(),
                "{}",
                tsloc::demo::report_text(&report)
            )?;
            println!("wrote {} and {}", json.display(), svg.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Solve {
            file,
            json: _,
            text,
        } => {
            let input = read_input(file.as_ref())?;
            let outcomes = run_all(&input);
            if outcomes.is_empty() {
                anyhow::bail!("the input holds no problem");
            }
            let mut out = std::io::stdout().lock();
            for (i, outcome) in outcomes.iter().enumerate() {
                if text {
                    write!(out, "{}", outcome_text(i + 1, outcome))?;
                } else {
                    writeln!(out, "{}", outcome_json(outcome))?;
                }
            }
            let failed = outcomes.iter().filter(|o| o.result.is_err()).count();
            if failed > 0 {
                eprintln!("tsloc: {failed} of {} problem(s) failed", outcomes.len());
                return Ok(ExitCode::from(1));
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
                    if json {
                        writeln!(
                            out,
                            "{}",
                            serde_json::json!({"ok": false, "kind": e.kind, "error": e.message})
                        )?;
                    }
                    eprintln!("tsloc: {}: {}", site.display(), e.message);
                    return Ok(ExitCode::from(1));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Gsi { file, json } => {
            let data = read_input(Some(&file))?;
            let (rendered, errors) = tsloc::gsi_command::decode(&data, json);
            write!(std::io::stdout().lock(), "{rendered}")?;
            if errors > 0 {
                eprintln!(
                    "tsloc: {}: {errors} block(s) could not be decoded",
                    file.display()
                );
                return Ok(ExitCode::from(1));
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
                tsloc::station_command::measure(&c).map(|(info, o)| {
                    if args.json {
                        format!("{}\n", tsloc::station_command::observation_json(&o))
                    } else {
                        format!(
                            "{}: {}",
                            info.name,
                            tsloc::station_command::observation_text(&o)
                        )
                    }
                })
            } else {
                tsloc::station_command::info(&c).map(|info| {
                    let j = tsloc::station_command::info_json(&info);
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
                    eprintln!("tsloc: {}: {e}", c.port);
                    return Ok(ExitCode::from(1));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Trace {
            action: TraceAction::Replay { file, json },
        } => {
            let bytes = read_input(Some(&file))?;
            let text = String::from_utf8(bytes)
                .with_context(|| format!("{}: not UTF-8 text", file.display()))?;
            let records = tsloc_station::host::parse_trace(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
            write!(
                std::io::stdout().lock(),
                "{}",
                tsloc::station_command::replay(&records, json)
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Localize {
            config,
            resume,
            journal,
            json,
        } => {
            use tsloc::session::{SessionConfig, default_journal, open_devices, run_session};
            let (site, journal_path, resuming) = match (&config, &resume) {
                (Some(path), _) => {
                    let text = std::fs::read_to_string(path)
                        .with_context(|| format!("cannot read {}", path.display()))?;
                    let site = SessionConfig::from_toml(&text)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                    (
                        site,
                        journal.unwrap_or_else(|| default_journal(path)),
                        false,
                    )
                }
                (None, Some(path)) => {
                    let records = tsloc::journal::read(path)?;
                    let site = records
                        .iter()
                        .find(|r| r["record"] == "session")
                        .and_then(|r| {
                            serde_json::from_value::<SessionConfig>(r["config"].clone()).ok()
                        })
                        .with_context(|| {
                            format!("{}: no session record with a site file", path.display())
                        })?;
                    site.validate().map_err(|e| {
                        anyhow::anyhow!("{}: the journal's site file: {e}", path.display())
                    })?;
                    (site, path.clone(), true)
                }
                (None, None) => anyhow::bail!("give --config SITE.toml or --resume JOURNAL"),
            };
            let (mut station, mut robot) = open_devices(&site)?;
            eprintln!("journal: {}", journal_path.display());
            let l = run_session(&site, &mut station, &mut robot, &journal_path, resuming)?;
            let mut out = std::io::stdout().lock();
            if json {
                writeln!(out, "{}", tsloc::session::report_json(&l, &site))?;
            } else {
                write!(out, "{}", tsloc::session::report_text(&l, &site))?;
            }
            Ok(if l.gate.passed {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(3)
            })
        }
        Command::Robot { action } => {
            let (robot, json, result) = match &action {
                RobotAction::Pose { robot, json } => (
                    robot,
                    *json,
                    tsloc::robot_command::pose(robot_config(robot)),
                ),
                RobotAction::Move {
                    robot,
                    to,
                    speed,
                    acceleration,
                    dry_run,
                    json,
                } => {
                    let target =
                        tsloc::robot_command::parse_target(to).map_err(anyhow::Error::msg)?;
                    let motion = tsloc::robot_command::motion(*speed, *acceleration);
                    let result = if *dry_run {
                        tsloc::robot_command::dry_run(&robot.envelope(), &target, &motion)
                    } else {
                        tsloc::robot_command::move_to(robot_config(robot), &target, &motion)
                    };
                    (robot, *json, result)
                }
            };
            let mut out = std::io::stdout().lock();
            match result {
                Ok((j, _)) if json => writeln!(out, "{j}")?,
                Ok((_, text)) => write!(out, "{text}")?,
                Err(e) => {
                    if json {
                        writeln!(out, "{}", serde_json::json!({"ok": false, "error": e}))?;
                    }
                    eprintln!("tsloc: {}: {e}", robot.ur);
                    return Ok(ExitCode::from(1));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Sim {
            action:
                SimAction::Robot {
                    ur: _,
                    host,
                    rtde_port,
                    primary_port,
                    seed,
                },
        } => {
            let config = tsloc_sim::ur::SimUrConfig {
                host,
                rtde_port,
                primary_port,
                seed,
                ..Default::default()
            };
            tsloc::sim_command::run_simulated_ur(config, |line| {
                let mut out = std::io::stdout().lock();
                let _ = writeln!(out, "{line}");
                let _ = out.flush();
            })
            .context("cannot start the simulated controller")?;
            Ok(ExitCode::SUCCESS)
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
            let protocol = match protocol.as_str() {
                "geocom" => tsloc::sim_command::SimProtocol::GeoCom,
                "gsi" => tsloc::sim_command::SimProtocol::Gsi,
                other => anyhow::bail!("unknown protocol {other:?} (expected geocom or gsi)"),
            };
            tsloc::sim_command::run_simulated_station(
                protocol,
                &instrument,
                seed,
                link.as_deref(),
                |path| {
                    let mut out = std::io::stdout().lock();
                    let _ = writeln!(out, "{path}");
                    let _ = out.flush();
                },
            )
            .map_err(anyhow::Error::msg)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Study {
            trials,
            seed,
            point_sigma_mm,
            instrument,
            json,
        } => {
            let instrument = instrument_preset(&instrument).with_context(|| {
                format!("unknown instrument {instrument:?} (expected pos150 or ts16)")
            })?;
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
            let show_progress = std::io::stderr().is_terminal() || !json;
            let report = run(settings, |line| {
                if show_progress {
                    eprintln!("running {line}");
                }
            })?;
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
