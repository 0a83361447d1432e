//! The command line: [`Cli`] and its [`Command`]s, each command's own arguments in its module;
//! [`Cli::wants_json`] says whether errors are to be JSON.

use clap::{Parser, Subcommand};

use crate::check_command::CheckArgs;
use crate::demo::DemoArgs;
use crate::gsi_command::GsiArgs;
use crate::init_command::InitArgs;
use crate::localize_command::LocalizeArgs;
use crate::monitor_command::MonitorArgs;
use crate::plan_command::PlanArgs;
use crate::robot_command::RobotAction;
use crate::shell_command::{CompletionsArgs, ManArgs};
use crate::sim_command::SimAction;
use crate::solve_command::SolveArgs;
use crate::station_command::{StationAction, TraceAction};
use crate::study_command::StudyArgs;

/// `tsloc`'s command line.
#[derive(Parser)]
#[command(
    name = "tsloc",
    version,
    about = "Localise a mobile construction robot with a robotic total station"
)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// `tsloc`'s commands.
#[derive(Subcommand)]
pub enum Command {
    /// The paper's experiment on the simulated site, end to end through the real drivers:
    /// Procedure A with the paper's method and with tsloc's, against Procedure B.
    Demo(DemoArgs),
    /// Solve registration problems: one JSON object or JSON Lines, from FILE or stdin.
    /// Writes one JSON line per problem (default) or a readable report (--text).
    Solve(SolveArgs),
    /// Plan the prism positions for one setup from a site file (robot base frame).
    Plan(PlanArgs),
    /// Decode a Leica GSI-8/GSI-16 file: one JSON line per block (--json) or a readable table.
    Gsi(GsiArgs),
    /// Talk to a total station over serial or TCP.
    Station {
        /// What to ask the station.
        #[command(subcommand)]
        action: StationAction,
    },
    /// Work with recorded byte traces.
    Trace {
        /// What to do with the trace.
        #[command(subcommand)]
        action: TraceAction,
    },
    /// Localise the robot with real devices from a site file; every step goes to a journal.
    Localize(LocalizeArgs),
    /// Localise from a site file, then watch the base while the robot works: the station
    /// follows the prism and a base that moved is reported (exit 4), or the arm stopped.
    Monitor(MonitorArgs),
    /// Talk to a robot controller.
    Robot {
        /// What to ask the controller.
        #[command(subcommand)]
        action: RobotAction,
    },
    /// Run simulated devices in the foreground until interrupted.
    Sim {
        /// Which simulated device.
        #[command(subcommand)]
        action: SimAction,
    },
    /// Seeded Monte Carlo study of every estimator against the Cramér–Rao bound (with
    /// --monitor: of `tsloc monitor`'s base-shift test).
    Study(StudyArgs),
    /// Check a site file without touching a device: every problem at once, each with its
    /// line (exit 1 when there is one).
    Check(CheckArgs),
    /// Write a commented starter site file for your devices; `tsloc localize` takes it once
    /// station.port and robot.host are filled in.
    Init(InitArgs),
    /// Print the shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(CompletionsArgs),
    /// Print the man page (roff), or write one per command into --dir.
    Man(ManArgs),
}

impl Cli {
    /// Whether the command line asks for JSON output (then errors are JSON objects too).
    pub fn wants_json(&self) -> bool {
        match &self.command {
            Command::Demo(_) => false,
            Command::Solve(a) => !a.text,
            Command::Plan(PlanArgs { json, .. })
            | Command::Gsi(GsiArgs { json, .. })
            | Command::Study(StudyArgs { json, .. })
            | Command::Trace {
                action: TraceAction::Replay { json, .. },
            } => *json,
            Command::Localize(args) => args.json,
            Command::Check(args) => args.json,
            Command::Monitor(args) => args.json,
            Command::Station { action } => match action {
                StationAction::Info(a) | StationAction::Measure(a) => a.json,
                StationAction::Probe(a) => a.json,
            },
            Command::Robot { action } => match action {
                RobotAction::Pose { json, .. }
                | RobotAction::Move { json, .. }
                | RobotAction::Install { json, .. } => *json,
            },
            Command::Sim { .. } | Command::Init(_) | Command::Completions(_) | Command::Man(_) => {
                false
            }
        }
    }
}
