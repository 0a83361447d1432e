//! The session journal: JSON Lines, one record per line, each flushed and fsynced before the
//! procedure goes on, so a crash or a pulled cable loses nothing already measured; and reading
//! it back to resume.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use crate::procedures::Measured;

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
    /// Records written by this process.
    pub written: usize,
}

/// What went wrong with a journal, and where.
#[derive(Debug)]
pub enum JournalError {
    /// The file could not be opened, written or synced.
    Io {
        /// The journal.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A line is not a JSON object (1-based line number).
    Malformed {
        /// The journal.
        path: PathBuf,
        /// The line.
        line: usize,
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for JournalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JournalError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            JournalError::Malformed { path, line, reason } => {
                write!(f, "{}:{line}: {reason}", path.display())
            }
        }
    }
}

impl std::error::Error for JournalError {}

impl Journal {
    /// Creates (or, resuming, appends to) the journal at `path`.
    pub fn open(path: &Path, append: bool) -> Result<Self, JournalError> {
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .append(append)
            .truncate(!append)
            .open(path)
            .map_err(|source| JournalError::Io {
                path: path.into(),
                source,
            })?;
        Ok(Self {
            file,
            path: path.into(),
            written: 0,
        })
    }

    /// Appends one record and makes it durable (write, flush, fsync) before returning.
    pub fn append(&mut self, record: &impl Serialize) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        let mut line =
            serde_json::to_vec(record).map_err(|e| io(std::io::Error::other(e.to_string())))?;
        line.push(b'\n');
        self.file.write_all(&line).map_err(io)?;
        self.file.flush().map_err(io)?;
        self.file.sync_data().map_err(io)?;
        self.written += 1;
        Ok(())
    }
}

/// Every record of a journal. A torn last line (the process died while writing it) is
/// skipped; any other bad line is an error naming it.
pub fn read(path: &Path) -> Result<Vec<Value>, JournalError> {
    let file = File::open(path).map_err(|source| JournalError::Io {
        path: path.into(),
        source,
    })?;
    let lines: Vec<String> = BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|source| JournalError::Io {
            path: path.into(),
            source,
        })?;
    let last = lines.len();
    let mut records = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(v) if v.is_object() => records.push(v),
            Ok(_) => {
                return Err(JournalError::Malformed {
                    path: path.into(),
                    line: i + 1,
                    reason: "not a JSON object".into(),
                });
            }
            Err(_) if i + 1 == last => {}
            Err(e) => {
                return Err(JournalError::Malformed {
                    path: path.into(),
                    line: i + 1,
                    reason: e.to_string(),
                });
            }
        }
    }
    Ok(records)
}

/// The points a journal says were measured (its `observed` records), in order.
pub fn measured_points(records: &[Value]) -> Vec<Measured> {
    records
        .iter()
        .filter(|r| r.get("record").and_then(Value::as_str) == Some("observed"))
        .filter_map(|r| serde_json::from_value(r.clone()).ok())
        .collect()
}
