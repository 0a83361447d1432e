//! The session journal: JSON Lines, one record per line, each written, flushed and fsynced
//! before the procedure goes on, so a crash or a pulled cable loses nothing already measured;
//! and reading it back to resume.
//!
//! Every record carries `seq`, 1, 2, 3, … in file order, so a duplicated, lost or reordered
//! line is found on reading. A process that died while writing leaves a torn last line (no
//! line end): [`repair`] cuts it off before anything is appended, and says so.
//!
//! Every line is read back into the type it was written from ([`Entry`]: the procedure's
//! [`Record`]s and the session's [`SessionRecord`]s); a line that does not decode is an error
//! naming it, never skipped.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::procedures::{Measured, Record};
use crate::site::SessionConfig;

/// The session's own records, around the procedure's.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "record", rename_all = "snake_case", deny_unknown_fields)]
pub enum SessionRecord {
    /// A session began with this site file.
    Session {
        /// The site file (with any device addresses given on the command line).
        config: SessionConfig,
    },
    /// A session continued the journal.
    Resumed {
        /// The site file.
        config: SessionConfig,
        /// Points the journal held.
        measured_before: usize,
        /// What was mended at its tail.
        repair: String,
    },
    /// The localisation's report.
    Result {
        /// The report, as `tsloc localize --json` prints it.
        report: crate::report::Report,
    },
    /// A network run's adjustment of the session, after its `result`.
    NetworkResult {
        /// The report, as `tsloc localize --json` prints it under `network`.
        report: crate::report::NetworkReport,
    },
    /// What `tsloc monitor` saw after the localisation, when it ended.
    MonitorResult {
        /// As `tsloc monitor --json` prints it under `monitor`.
        outcome: crate::procedures::MonitorOutcome,
    },
    /// The procedure failed; the arm was stopped and the instrument aborted.
    Stopped {
        /// Why.
        error: String,
        /// Stopping the arm failed, and why.
        robot_stop_error: Option<String>,
        /// Aborting the instrument failed, and why.
        station_abort_error: Option<String>,
    },
    /// A stop was requested (a signal); the arm was stopped and the instrument aborted.
    Interrupted {
        /// What the procedure said.
        error: String,
        /// Stopping the arm failed, and why.
        robot_stop_error: Option<String>,
        /// Aborting the instrument failed, and why.
        station_abort_error: Option<String>,
    },
}

impl SessionRecord {
    const KINDS: [&'static str; 7] = [
        "session",
        "resumed",
        "result",
        "network_result",
        "monitor_result",
        "stopped",
        "interrupted",
    ];

    /// The site file of a `session` or `resumed` record.
    pub fn config(&self) -> Option<&SessionConfig> {
        match self {
            SessionRecord::Session { config } | SessionRecord::Resumed { config, .. } => {
                Some(config)
            }
            _ => None,
        }
    }
}

/// What one journal line records.
#[derive(Debug, Clone)]
pub enum JournalRecord {
    /// A step of the procedure.
    Procedure(Record),
    /// The session around it (boxed: it holds the whole site file).
    Session(Box<SessionRecord>),
}

/// One journal line read back.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Its sequence number.
    pub seq: u64,
    /// Its 1-based line in the file.
    pub line: usize,
    /// What it records.
    pub record: JournalRecord,
}

impl Entry {
    /// The record's kind, as the `record` field names it (`moved`, `observed`, `session`, …).
    pub fn kind(&self) -> &'static str {
        match &self.record {
            JournalRecord::Procedure(r) => match r {
                Record::Planned { .. } => "planned",
                Record::Moved { .. } => "moved",
                Record::Observed(_) => "observed",
                Record::Missed { .. } => "missed",
                Record::Control { .. } => "control",
                Record::Tie { .. } => "tie",
                Record::TieMissed { .. } => "tie_missed",
                Record::Solved { .. } => "solved",
                Record::Gate(_) => "gate",
                Record::Tracked { .. } => "tracked",
                Record::TrackingGap { .. } => "tracking_gap",
                Record::LockLost { .. } => "lock_lost",
                Record::Relocked { .. } => "relocked",
                Record::Streamed { .. } => "streamed",
                Record::Refined { .. } => "refined",
                Record::BaseShift(_) => "base_shift",
            },
            JournalRecord::Session(s) => match s.as_ref() {
                SessionRecord::Session { .. } => "session",
                SessionRecord::Resumed { .. } => "resumed",
                SessionRecord::Result { .. } => "result",
                SessionRecord::NetworkResult { .. } => "network_result",
                SessionRecord::MonitorResult { .. } => "monitor_result",
                SessionRecord::Stopped { .. } => "stopped",
                SessionRecord::Interrupted { .. } => "interrupted",
            },
        }
    }
}

/// A journal read back: its entries and, when the process died while writing, the torn last
/// line left out.
#[derive(Debug, Clone)]
pub struct Contents {
    /// Every complete record, in order.
    pub entries: Vec<Entry>,
    /// The torn last line (no line end), left out: its line and length in bytes.
    pub torn: Option<(usize, usize)>,
}

/// Largest journal read back, bytes (a session writes a few hundred records of < 1 kB).
pub const MAX_JOURNAL_BYTES: u64 = 64 * 1024 * 1024;

/// Where journal lines go: written, then made durable.
pub trait DurableWrite: Write + Send {
    /// Makes everything written so far durable (fsync for a file).
    fn sync(&mut self) -> std::io::Result<()>;
}

impl DurableWrite for File {
    fn sync(&mut self) -> std::io::Result<()> {
        self.sync_data()
    }
}

/// An open journal, appending.
pub struct Journal {
    out: Box<dyn DurableWrite>,
    path: PathBuf,
    next_seq: u64,
    /// Records written by this process.
    pub written: usize,
    failed: bool,
}

impl std::fmt::Debug for Journal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Journal")
            .field("path", &self.path)
            .field("next_seq", &self.next_seq)
            .field("written", &self.written)
            .field("failed", &self.failed)
            .finish()
    }
}

/// What went wrong with a journal, and where.
#[derive(Debug)]
pub enum JournalError {
    /// The file could not be opened, read, written or synced.
    Io {
        /// The journal.
        path: PathBuf,
        /// What was being done.
        doing: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// A line is not a record (1-based line number).
    Malformed {
        /// The journal.
        path: PathBuf,
        /// The line.
        line: usize,
        /// Why.
        reason: String,
    },
    /// A journal exists where a new session would write one.
    Exists {
        /// The journal.
        path: PathBuf,
    },
    /// The journal is larger than [`MAX_JOURNAL_BYTES`].
    TooLarge {
        /// The journal.
        path: PathBuf,
        /// Its size, bytes.
        bytes: u64,
    },
    /// An earlier write failed: nothing more is written.
    Failed {
        /// The journal.
        path: PathBuf,
    },
    /// Another process holds the journal's lock (it runs a session on it).
    Locked {
        /// The journal.
        path: PathBuf,
        /// The holder's process id, where the system tells it.
        holder: Option<u32>,
    },
    /// The path is not a regular file (a directory, a device).
    NotAFile {
        /// The path.
        path: PathBuf,
    },
}

impl std::fmt::Display for JournalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JournalError::Io {
                path,
                doing,
                source,
            } => write!(f, "{}: cannot {doing}: {source}", path.display()),
            JournalError::Malformed { path, line, reason } => {
                write!(f, "{}:{line}: {reason}", path.display())
            }
            JournalError::Exists { path } => write!(
                f,
                "{} already holds a session's journal: continue it with --resume {}, or give --overwrite-journal to replace it",
                path.display(),
                path.display()
            ),
            JournalError::TooLarge { path, bytes } => write!(
                f,
                "{}: {bytes} bytes, more than the {MAX_JOURNAL_BYTES} a journal may have",
                path.display()
            ),
            JournalError::Failed { path } => write!(
                f,
                "{}: an earlier write failed, nothing more is written",
                path.display()
            ),
            JournalError::Locked { path, holder } => write!(
                f,
                "{} is in use by another tsloc session ({}): one journal has one writer; wait for it to end or give another journal",
                path.display(),
                match holder {
                    Some(pid) => format!("process {pid}"),
                    None => "its process id is not known".into(),
                }
            ),
            JournalError::NotAFile { path } => write!(
                f,
                "{} is not a regular file (a directory?): give the path of a journal file",
                path.display()
            ),
        }
    }
}

impl std::error::Error for JournalError {}

fn io_error(path: &Path, doing: &'static str) -> impl FnOnce(std::io::Error) -> JournalError {
    let path = path.to_path_buf();
    move |source| JournalError::Io {
        path,
        doing,
        source,
    }
}

/// The journal's file, opened to append and locked for this process alone (an advisory
/// `flock`, held until it is dropped): two sessions never drive the arm and write one journal
/// together, and one never truncates a journal another is writing.
#[derive(Debug)]
pub struct JournalLock {
    file: File,
    path: PathBuf,
}

impl JournalLock {
    /// Opens `path` (creating it when `create`) and takes its lock, refused at once when
    /// another process holds it.
    pub fn acquire(path: &Path, create: bool) -> Result<Self, JournalError> {
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(JournalError::NotAFile { path: path.into() });
        }
        let file = OpenOptions::new()
            .append(true)
            .create(create)
            .open(path)
            .map_err(io_error(
                path,
                if create {
                    "create the journal"
                } else {
                    "open the journal to append"
                },
            ))?;
        match file.try_lock() {
            Ok(()) => Ok(Self {
                file,
                path: path.into(),
            }),
            Err(std::fs::TryLockError::WouldBlock) => Err(JournalError::Locked {
                path: path.into(),
                holder: lock_holder(&file),
            }),
            Err(std::fs::TryLockError::Error(e)) => Err(io_error(path, "lock the journal")(e)),
        }
    }
}

/// The process holding a `flock` on `file`, from Linux's `/proc/locks`.
fn lock_holder(file: &File) -> Option<u32> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::MetadataExt;
        let m = file.metadata().ok()?;
        let dev = m.dev();
        let (major, minor) = (
            ((dev >> 8) & 0xfff) | ((dev >> 32) & !0xfff),
            (dev & 0xff) | ((dev >> 12) & !0xff),
        );
        let id = format!("{major:02x}:{minor:02x}:{}", m.ino());
        let locks = std::fs::read_to_string("/proc/locks").ok()?;
        locks.lines().find_map(|line| {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let at = fields.iter().position(|f| *f == "FLOCK")?;
            (fields.get(at + 4) == Some(&id.as_str()))
                .then(|| fields.get(at + 3)?.parse().ok())
                .flatten()
        })
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = file;
        None
    }
}

impl Journal {
    /// Creates a new journal at `path`, locked for this process. An existing non-empty file
    /// is refused unless `overwrite`: a new session never destroys another's measurements
    /// silently, and never one another process is writing (its lock is refused first).
    pub fn create(path: &Path, overwrite: bool) -> Result<Self, JournalError> {
        let lock = JournalLock::acquire(path, true)?;
        let len = lock
            .file
            .metadata()
            .map_err(io_error(path, "read the journal's size"))?
            .len();
        if len > 0 && !overwrite {
            return Err(JournalError::Exists { path: path.into() });
        }
        lock.file
            .set_len(0)
            .map_err(io_error(path, "truncate the journal"))?;
        Ok(Self::append_to(lock, 1))
    }

    /// Appends to the locked journal after its records (read with [`read`] and
    /// [`repair`]ed first, under the lock), continuing the sequence at `next_seq`.
    pub fn append_to(lock: JournalLock, next_seq: u64) -> Self {
        let JournalLock { file, path } = lock;
        Self::from_writer(&path, Box::new(file), next_seq)
    }

    /// A journal named `path` writing into `out` (a file, or a test's failing writer).
    pub fn from_writer(path: &Path, out: Box<dyn DurableWrite>, next_seq: u64) -> Self {
        Self {
            out,
            path: path.into(),
            next_seq,
            written: 0,
            failed: false,
        }
    }

    /// Appends one record (an object; `seq` is added) and makes it durable (write, flush,
    /// fsync) before returning. After a failure every later append fails too.
    pub fn append(&mut self, record: &impl Serialize) -> Result<(), JournalError> {
        if self.failed {
            return Err(JournalError::Failed {
                path: self.path.clone(),
            });
        }
        let mut value = serde_json::to_value(record)
            .map_err(|e| io_error(&self.path, "encode a record")(std::io::Error::other(e)))?;
        let Value::Object(fields) = &mut value else {
            return Err(io_error(&self.path, "encode a record")(
                std::io::Error::other("a journal record must be an object"),
            ));
        };
        let mut ordered = serde_json::Map::new();
        ordered.insert("seq".into(), self.next_seq.into());
        ordered.append(fields);
        let mut line = serde_json::to_vec(&Value::Object(ordered))
            .map_err(|e| io_error(&self.path, "encode a record")(std::io::Error::other(e)))?;
        line.push(b'\n');
        let result = self
            .out
            .write_all(&line)
            .map_err(io_error(&self.path, "write the journal"))
            .and_then(|()| {
                self.out
                    .flush()
                    .map_err(io_error(&self.path, "flush the journal"))
            })
            .and_then(|()| {
                self.out
                    .sync()
                    .map_err(io_error(&self.path, "fsync the journal"))
            });
        if result.is_err() {
            self.failed = true;
        }
        result?;
        self.next_seq += 1;
        self.written += 1;
        Ok(())
    }
}

/// What [`repair`] did to a journal's tail.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Repair {
    /// The file ended with a complete line.
    None,
    /// A complete last record had no line end: one was written.
    AddedLineEnd,
    /// A torn last record was cut off.
    CutTornRecord {
        /// Its 1-based line number.
        line: usize,
        /// Bytes removed.
        bytes: usize,
    },
}

impl std::fmt::Display for Repair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Repair::None => write!(f, "the journal ends cleanly"),
            Repair::AddedLineEnd => write!(f, "added the missing line end of the last record"),
            Repair::CutTornRecord { line, bytes } => write!(
                f,
                "cut off the torn record at line {line} ({bytes} bytes: its write never completed, the process died or the disk was full)"
            ),
        }
    }
}

fn read_bounded(path: &Path) -> Result<Vec<u8>, JournalError> {
    let file = File::open(path).map_err(io_error(path, "open the journal"))?;
    let bytes = file
        .metadata()
        .map_err(io_error(path, "read the journal"))?
        .len();
    if bytes > MAX_JOURNAL_BYTES {
        return Err(JournalError::TooLarge {
            path: path.into(),
            bytes,
        });
    }
    let mut data = Vec::new();
    file.take(MAX_JOURNAL_BYTES + 1)
        .read_to_end(&mut data)
        .map_err(io_error(path, "read the journal"))?;
    Ok(data)
}

/// Every record of a journal, in order. A torn last line (no line end; the process died while
/// writing it) is left out; a bad line anywhere else, a sequence number out of order (a
/// duplicated or lost record) or a line that is not a JSON object is an error naming the line.
pub fn read(path: &Path) -> Result<Contents, JournalError> {
    let data = read_bounded(path)?;
    let (entries, complete) = parse(path, &data)?;
    let torn = (complete < data.len()).then(|| {
        let line = data[..complete].iter().filter(|&&b| b == b'\n').count() + 1;
        (line, data.len() - complete)
    });
    Ok(Contents { entries, torn })
}

/// Decodes one record (its `seq` taken off) into the type it was written from.
fn decode(value: Value) -> Result<JournalRecord, String> {
    let kind = value
        .get("record")
        .and_then(Value::as_str)
        .ok_or("no \"record\" kind")?
        .to_string();
    if SessionRecord::KINDS.contains(&kind.as_str()) {
        serde_json::from_value(value)
            .map(|r| JournalRecord::Session(Box::new(r)))
            .map_err(|e| format!("{kind} record: {e}"))
    } else {
        serde_json::from_value(value)
            .map(JournalRecord::Procedure)
            .map_err(|e| format!("{kind} record: {e}"))
    }
}

/// Parses journal bytes: the records, and the byte length of the complete lines (where a torn
/// tail begins).
fn parse(path: &Path, data: &[u8]) -> Result<(Vec<Entry>, usize), JournalError> {
    let malformed = |line: usize, reason: String| JournalError::Malformed {
        path: path.into(),
        line,
        reason,
    };
    let mut records = Vec::new();
    let mut start = 0;
    let mut line_no = 0;
    let mut expected_seq: Option<u64> = None;
    while start < data.len() {
        line_no += 1;
        let end = data[start..].iter().position(|&b| b == b'\n');
        let Some(len) = end else {
            // No line end: the tail the process was writing when it died.
            return Ok((records, start));
        };
        let line = &data[start..start + len];
        start += len + 1;
        let text = std::str::from_utf8(line)
            .map_err(|e| malformed(line_no, format!("not UTF-8 text: {e}")))?;
        if text.trim().is_empty() {
            continue;
        }
        let mut value: Value = serde_json::from_str(text)
            .map_err(|e| malformed(line_no, format!("not a JSON record: {e}")))?;
        let Some(fields) = value.as_object_mut() else {
            return Err(malformed(line_no, "not a JSON object".into()));
        };
        if fields.get("record").and_then(Value::as_str).is_none() {
            return Err(malformed(line_no, "no \"record\" kind".into()));
        }
        let seq = fields.remove("seq");
        let want = expected_seq.unwrap_or(1);
        match seq.as_ref().and_then(Value::as_u64) {
            Some(seq) if seq == want => expected_seq = Some(want + 1),
            Some(seq) => {
                let what = if seq < want {
                    "a duplicated or repeated record"
                } else {
                    "records are missing before it"
                };
                return Err(malformed(
                    line_no,
                    format!("record number {seq} where {want} was expected: {what}"),
                ));
            }
            None => return Err(malformed(line_no, "no record number (\"seq\")".into())),
        }
        let record = decode(value).map_err(|reason| malformed(line_no, reason))?;
        records.push(Entry {
            seq: want,
            line: line_no,
            record,
        });
    }
    Ok((records, start))
}

/// The sequence number the next record of a journal holding `records` gets.
pub fn next_seq(records: &[Entry]) -> u64 {
    records.last().map_or(1, |r| r.seq + 1)
}

/// Reads a journal to resume it and mends a torn tail before anything is appended: a last
/// record without its line end gets one when it is whole, and is cut off when it is torn.
pub fn repair(path: &Path) -> Result<(Vec<Entry>, Repair), JournalError> {
    let data = read_bounded(path)?;
    let (mut records, complete) = parse(path, &data)?;
    if complete == data.len() {
        return Ok((records, Repair::None));
    }
    let tail = &data[complete..];
    let line = data[..complete].iter().filter(|&&b| b == b'\n').count() + 1;
    // A whole last record: a JSON object with the next sequence number that decodes.
    let seq = next_seq(&records);
    let whole = std::str::from_utf8(tail)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(t).ok())
        .filter(|v| v.get("seq").and_then(Value::as_u64) == Some(seq))
        .and_then(|mut v| {
            v.as_object_mut()?.remove("seq");
            decode(v).ok()
        })
        .map(|record| Entry { seq, line, record });
    let mut file = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(io_error(path, "open the journal to repair it"))?;
    let repair = if let Some(record) = whole {
        file.seek(SeekFrom::End(0))
            .and_then(|_| file.write_all(b"\n"))
            .map_err(io_error(path, "repair the journal"))?;
        records.push(record);
        Repair::AddedLineEnd
    } else {
        file.set_len(complete as u64)
            .map_err(io_error(path, "cut the torn record"))?;
        Repair::CutTornRecord {
            line,
            bytes: tail.len(),
        }
    };
    file.sync_data()
        .map_err(io_error(path, "fsync the repaired journal"))?;
    Ok((records, repair))
}

/// The points a journal says were measured (its `observed` records), in order.
pub fn measured_points(entries: &[Entry]) -> Vec<Measured> {
    entries
        .iter()
        .filter_map(|e| match &e.record {
            JournalRecord::Procedure(Record::Observed(m)) => Some(*m),
            _ => None,
        })
        .collect()
}

/// The site file of the last `session` or `resumed` record.
pub fn last_config(entries: &[Entry]) -> Option<&SessionConfig> {
    entries.iter().rev().find_map(|e| match &e.record {
        JournalRecord::Session(s) => s.config(),
        JournalRecord::Procedure(_) => None,
    })
}
