//! `tsloc gsi`: decode a Leica GSI file, one JSON line or one table row group per block.

use crate::exit::{self, fail};
use crate::input::read_input;
use anyhow::Result;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use std::fmt::Write as _;

use tsloc::gsi_json::block_json;
use tsloc_station::gsi::{Block, GsiError, GsiErrorKind, Value, Word, blocks};

fn word_text(w: &Word<'_>) -> String {
    match w.value() {
        Some(Value::Angle(a)) => {
            format!("{a:.9} rad ({:.5} gon)", a * 200.0 / std::f64::consts::PI)
        }
        Some(Value::Length(l)) => format!("{l:.4} m"),
        Some(Value::Number(n)) => format!("{n}"),
        Some(Value::Text(t)) => format!("\"{t}\""),
        Some(Value::Missing) => "(missing)".into(),
        Some(Value::PpmPrism { ppm, prism_mm }) => format!("{ppm} ppm, prism {prism_mm} mm"),
        None => "(undecoded)".into(),
    }
}

/// The readable table of one block or error.
pub fn block_text(result: &Result<Block<'_>, GsiError>) -> String {
    let mut s = String::new();
    match result {
        Ok(b) => {
            let _ = writeln!(
                s,
                "line {} ({})",
                b.line,
                if b.wide { "GSI-16" } else { "GSI-8" }
            );
            for w in b.words() {
                let block = w.block.map(|n| format!(" block {n}")).unwrap_or_default();
                let _ = writeln!(
                    s,
                    "  WI {:>3}{block:<11}  {:<24}  {}",
                    w.wi,
                    String::from_utf8_lossy(w.raw),
                    word_text(&w)
                );
            }
        }
        Err(e) => {
            let _ = writeln!(s, "ERROR {e}");
        }
    }
    s
}

/// The first word of a block whose value cannot be decoded, as an error with its place.
fn undecodable(block: &Block<'_>) -> Option<GsiError> {
    block
        .words_with_columns()
        .find(|(_, w)| w.value().is_none())
        .map(|(column, w)| GsiError {
            line: block.line,
            column,
            kind: GsiErrorKind::UndecodableWord { wi: w.wi },
        })
}

/// Decodes a whole file; returns the rendered output and the number of errors. A block with
/// a word whose value cannot be decoded is an error naming the word's line and column.
pub fn decode(data: &[u8], json: bool) -> (String, usize) {
    let mut out = String::new();
    let mut errors = 0;
    for result in blocks(data) {
        let result = result.and_then(|b| undecodable(&b).map_or(Ok(b), Err));
        errors += usize::from(result.is_err());
        if json {
            out += &block_json(&result).to_string();
            out.push('\n');
        } else {
            out += &block_text(&result);
        }
    }
    (out, errors)
}

/// `tsloc gsi`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct GsiArgs {
    /// The GSI file.
    pub file: PathBuf,
    /// Write one JSON line per block.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tsloc gsi`: the file decoded block by block; any block that fails is a content error.
pub fn execute(args: GsiArgs) -> Result<ExitCode> {
    let GsiArgs { file, json } = args;
    let data = read_input(Some(&file))?;
    let (rendered, errors) = crate::gsi_command::decode(&data, json);
    write!(std::io::stdout().lock(), "{rendered}")?;
    if errors > 0 {
        return Err(fail(
            exit::CONTENT,
            anyhow::anyhow!("{}: {errors} block(s) could not be decoded", file.display()),
        ));
    }
    Ok(ExitCode::SUCCESS)
}
