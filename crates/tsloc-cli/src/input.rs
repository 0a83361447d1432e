//! Inputs read whole, capped while they are read: files or stdin.

use std::io::Read;
use std::path::PathBuf;

use anyhow::{Context, Result};

/// Largest input file read whole (GSI files, traces, site files, a single solve problem),
/// bytes; larger inputs are refused before more is read. `tsloc solve` streams JSON Lines of
/// any length, each line at most [`tsloc::problem_stream::MAX_PROBLEM_BYTES`].
pub const MAX_INPUT_BYTES: u64 = 32 * 1024 * 1024;

/// Opens `file` (stdin when absent or "-") with the name messages give it.
pub fn open_input(file: Option<&PathBuf>) -> Result<(String, Box<dyn std::io::BufRead>)> {
    Ok(match file {
        Some(path) if path.as_os_str() != "-" => (
            path.display().to_string(),
            Box::new(std::io::BufReader::new(
                std::fs::File::open(path)
                    .with_context(|| format!("cannot read {}", path.display()))?,
            )),
        ),
        _ => ("stdin".into(), Box::new(std::io::stdin().lock())),
    })
}

/// Reads `file` (stdin when absent or "-"), at most [`MAX_INPUT_BYTES`].
pub fn read_input(file: Option<&PathBuf>) -> Result<Vec<u8>> {
    let (name, reader) = open_input(file)?;
    let mut bytes = Vec::new();
    reader
        .take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {name}"))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(crate::exit::fail(
            crate::exit::CONTENT,
            anyhow::anyhow!("{name}: larger than the {MAX_INPUT_BYTES} bytes an input may have"),
        ));
    }
    Ok(bytes)
}

/// Reads a UTF-8 text file, at most [`MAX_INPUT_BYTES`].
pub fn read_text(path: &PathBuf) -> Result<String> {
    String::from_utf8(read_input(Some(path))?).map_err(|e| {
        crate::exit::fail(
            crate::exit::CONTENT,
            anyhow::anyhow!(
                "{}: not UTF-8 text (byte {} is not)",
                path.display(),
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// Reads and parses a site file (its checks included), the error naming the file.
pub fn read_site_file(path: &PathBuf) -> Result<tsloc::site::SessionConfig> {
    let text = read_text(path)?;
    tsloc::site::SessionConfig::from_toml(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Reads a description file; its error names the file and the key.
pub fn read_description(
    path: &std::path::Path,
) -> anyhow::Result<tsloc_station::described::Description> {
    let text = read_text(&path.to_path_buf())?;
    tsloc_station::host::parse_description(&text).map_err(|e| {
        crate::exit::fail(
            crate::exit::CONTENT,
            anyhow::anyhow!("{}: {e}", path.display()),
        )
    })
}
