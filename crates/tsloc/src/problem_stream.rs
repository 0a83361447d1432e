//! Problems read as a stream (`tsloc solve`'s input, JSON or JSON Lines of any length): split,
//! capped while read, each solved and handed on as its outcome comes; binary input refused.

use crate::outcome::{Outcome, run_problem};
use crate::problem::ProblemError;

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
