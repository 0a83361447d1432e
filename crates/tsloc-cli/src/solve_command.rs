//! `tsloc solve`: registration problems in (one JSON object or JSON Lines), one JSON line per
//! problem out, in input order; errors are per problem and never stop the others.

use crate::exit::{self, fail};
use crate::input::open_input;
use crate::text::outcome_text;
use anyhow::{Context as _, Result};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tsloc::outcome::outcome_json;

use tsloc::problem_stream::solve_stream;

/// `tsloc solve`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// Input file; reads stdin when absent or "-".
    pub file: Option<PathBuf>,
    /// Write one JSON line per problem (the default).
    #[arg(long, conflicts_with = "text")]
    pub json: bool,
    /// Write a readable report instead of JSON.
    #[arg(long)]
    pub text: bool,
    /// Publishing the results on ROS 2.
    #[command(flatten)]
    pub ros: crate::ros2_command::RosArgs,
}

/// Runs `tsloc solve`: every problem of the input solved and written as it comes.
pub fn execute(args: SolveArgs) -> Result<ExitCode> {
    let SolveArgs {
        file,
        json: _,
        text,
        ros,
    } = args;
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
            let l = crate::ros2_command::registration_localisation(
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
        std::io::ErrorKind::InvalidData => fail(exit::CONTENT, anyhow::anyhow!("{name}: {e}")),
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
