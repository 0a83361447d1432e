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

use tsloc::outcome::{Outcome, run_problem};
use tsloc::problem::ProblemError;

/// Splits the input into problems: the whole input when it is exactly one JSON value (a
/// pretty-printed object), otherwise one problem per non-blank line (JSON Lines).
pub fn split_problems(input: &[u8]) -> Vec<(usize, &[u8])> {
    let mut stream =
        serde_json::Deserializer::from_slice(input).into_iter::<serde::de::IgnoredAny>();
    let single = matches!(stream.next(), Some(Ok(_))) && stream.next().is_none();
    if single {
        return vec![(1, input)];
    }
    input
        .split(|b| *b == b'\n')
        .enumerate()
        .filter(|(_, line)| line.iter().any(|b| !b.is_ascii_whitespace()))
        .map(|(i, line)| (i + 1, line))
        .collect()
}

/// Longest problem read, bytes: a single JSON object, or one line of JSON Lines (a problem
/// holds at most 32 points and 1 024 targets, well under this).
pub const MAX_PROBLEM_BYTES: usize = 1 << 20;

/// An [`InvalidData`](std::io::ErrorKind::InvalidData) error for the first NUL byte of
/// `bytes`, which start at `offset` of the input.
fn refuse_nul(bytes: &[u8], offset: u64) -> std::io::Result<()> {
    match bytes.iter().position(|b| *b == 0) {
        Some(at) => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "byte {} is NUL: binary input, not JSON problems",
                offset + at as u64
            ),
        )),
        None => Ok(()),
    }
}

/// Solves the problems of `input` as they are read and hands each outcome to `emit`, in
/// order; memory stays bounded whatever the input's length. An input of at most
/// [`MAX_PROBLEM_BYTES`] is split as [`split_problems`] does (one object or JSON Lines); a longer
/// one must be JSON Lines, and a line longer than [`MAX_PROBLEM_BYTES`] is an error outcome for
/// that line, emitted as soon as the line is overlong (its bytes are then skipped, not kept).
/// A NUL byte (binary input, not JSON) ends the stream at once with an
/// [`InvalidData`](std::io::ErrorKind::InvalidData) error naming its offset. Returns the
/// number of problems and of failures.
pub fn solve_stream(
    input: impl std::io::BufRead,
    mut emit: impl FnMut(&Outcome) -> std::io::Result<()>,
) -> std::io::Result<(usize, usize)> {
    use std::io::{BufRead as _, Read as _};
    let mut input = input;
    let mut head = Vec::new();
    (&mut input)
        .take(MAX_PROBLEM_BYTES as u64 + 1)
        .read_to_end(&mut head)?;
    refuse_nul(&head, 0)?;
    let mut counts = (0, 0);
    let mut deliver = |outcome: Outcome| {
        counts.0 += 1;
        counts.1 += usize::from(outcome.result.is_err());
        emit(&outcome)
    };
    if head.len() <= MAX_PROBLEM_BYTES {
        for (line, bytes) in split_problems(&head) {
            deliver(run_problem(line, bytes))?;
        }
        return Ok(counts);
    }
    let mut reader = std::io::Cursor::new(head).chain(input);
    let mut line = 0usize;
    let mut offset = 0u64;
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let n = (&mut reader)
            .take(MAX_PROBLEM_BYTES as u64 + 1)
            .read_until(b'\n', &mut buf)?;
        if n == 0 {
            return Ok(counts);
        }
        refuse_nul(&buf, offset)?;
        offset += n as u64;
        line += 1;
        if buf.len() > MAX_PROBLEM_BYTES && buf.last() != Some(&b'\n') {
            deliver(Outcome {
                line,
                problem: None,
                result: Err(ProblemError::invalid(format!(
                    "longer than the {MAX_PROBLEM_BYTES} bytes a problem may have"
                ))),
            })?;
            // Skip the rest of the overlong line without keeping it.
            let mut skipped = Vec::new();
            loop {
                skipped.clear();
                let m = (&mut reader)
                    .take(64 * 1024)
                    .read_until(b'\n', &mut skipped)?;
                refuse_nul(&skipped, offset)?;
                offset += m as u64;
                if m == 0 || skipped.last() == Some(&b'\n') {
                    break;
                }
            }
            continue;
        }
        if buf.iter().any(|b| !b.is_ascii_whitespace()) {
            deliver(run_problem(line, &buf))?;
        }
    }
}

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
