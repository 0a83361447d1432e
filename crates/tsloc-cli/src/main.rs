//! The `tsloc` command: the command line parsed ([`tsloc_cli::args`]), the command run by its
//! module, a failure reported with its exit code ([`tsloc_cli::exit`]).

use std::process::ExitCode;

use anyhow::Result;
use clap::{CommandFactory, Parser};
use tsloc_cli::args::{Cli, Command};
use tsloc_cli::exit::{self, report_failure};
use tsloc_cli::{
    check_command, demo, gsi_command, init_command, localize_command, monitor_command,
    plan_command, robot_command, shell_command, sim_command, solve_command, station_command,
    study_command,
};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = cli.wants_json();
    match run(cli.command) {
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

fn run(command: Command) -> Result<ExitCode> {
    match command {
        Command::Demo(args) => demo::execute(args),
        Command::Solve(args) => solve_command::execute(args),
        Command::Plan(args) => plan_command::execute(args),
        Command::Gsi(args) => gsi_command::execute(args),
        Command::Station { action } => station_command::execute(action),
        Command::Trace { action } => station_command::execute_trace(action),
        Command::Localize(args) => localize_command::run(args),
        Command::Monitor(args) => monitor_command::run(args),
        Command::Robot { action } => robot_command::execute(action),
        Command::Sim { action } => sim_command::execute(action),
        Command::Study(args) => study_command::execute(args),
        Command::Check(args) => check_command::execute(args),
        Command::Init(args) => init_command::execute(args),
        Command::Completions(args) => shell_command::completions(args, Cli::command()),
        Command::Man(args) => shell_command::man(args, Cli::command()),
    }
}
