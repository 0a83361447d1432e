//! # hil-tests
//!
//! Scripted devices for hardware-in-the-loop tests: a device on the master end of a real
//! pseudo-terminal (or on a loopback TCP port) follows a [`Script`] — requests it expects,
//! canned replies, delays, injected faults — and [`ScriptedDevice::finish`] fails when an
//! expectation was not met or steps are left unconsumed.

pub mod sim_site;

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use tsloc_station::geocom::parse_request;

/// One step of a device script.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Wait for a GeoCOM request line for this RPC (its transaction id is kept for `{tr}`).
    Request(u16),
    /// Wait for any line that starts with these bytes.
    LineStarting(Vec<u8>),
    /// Send these bytes; `{tr}` becomes the last request's transaction id.
    Reply(String),
    /// Send the reply one byte at a time with this many milliseconds between bytes.
    ReplyBytewise(String, u64),
    /// Send raw bytes (noise, garbage).
    Raw(Vec<u8>),
    /// Wait this many milliseconds.
    Sleep(u64),
    /// Close the device end (the cable is pulled, the adapter unplugged).
    Hangup,
}

/// A device script, run in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Script(pub Vec<Step>);

impl Script {
    /// An empty script.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a step.
    pub fn then(mut self, step: Step) -> Self {
        self.0.push(step);
        self
    }

    /// Expects `rpc` and answers `%R1P,0,{tr}:<body>` CR LF.
    pub fn answer(self, rpc: u16, body: &str) -> Self {
        self.then(Step::Request(rpc))
            .then(Step::Reply(format!("%R1P,0,{{tr}}:{body}\r\n")))
    }
}

/// A transport the device end can use.
trait End: Read + Write + Send {}
impl<T: Read + Write + Send> End for T {}

/// A device running a script on a thread.
#[derive(Debug)]
pub struct ScriptedDevice {
    /// Where clients connect: a pty slave path (or the symlink given), or `tcp:127.0.0.1:PORT`.
    pub address: String,
    thread: Option<JoinHandle<Result<usize, String>>>,
    stop: Arc<AtomicBool>,
    _slave: Option<TTYPort>,
}

/// How long the device waits for an expected line before failing the script.
const EXPECT_TIMEOUT: Duration = Duration::from_secs(10);

/// Runs the script on `end`. Writes are not flushed: a tty or socket write is unbuffered, and
/// `tcdrain` on a pty master can fail while the client drains its own side.
fn run(mut end: Box<dyn End>, script: Script, stop: &AtomicBool) -> Result<usize, String> {
    let mut pending: Vec<u8> = Vec::new();
    let mut tr: u16 = 0;
    let mut done = 0;
    let read_line = |end: &mut Box<dyn End>, pending: &mut Vec<u8>| -> Result<Vec<u8>, String> {
        let started = Instant::now();
        loop {
            if let Some(i) = pending.iter().position(|b| *b == b'\n') {
                return Ok(pending.drain(..=i).collect());
            }
            if started.elapsed() > EXPECT_TIMEOUT {
                return Err(format!(
                    "no line within {EXPECT_TIMEOUT:?} (partial: {:?})",
                    String::from_utf8_lossy(pending)
                ));
            }
            let mut chunk = [0u8; 512];
            match end.read(&mut chunk) {
                // A pty master reads 0 while no client holds the slave open: wait for one.
                Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                Ok(n) => pending.extend_from_slice(&chunk[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(format!("read: {e}")),
            }
        }
    };
    for (index, step) in script.0.into_iter().enumerate() {
        let fail = |what: String| format!("step {index} ({step:?}): {what}");
        match &step {
            Step::Request(rpc) => {
                // Skip the empty lines a leading LF makes.
                let line = loop {
                    let line = read_line(&mut end, &mut pending).map_err(&fail)?;
                    if !line.iter().all(|b| b.is_ascii_whitespace()) {
                        break line;
                    }
                };
                let req = parse_request(&line).map_err(|e| {
                    fail(format!(
                        "not a GeoCOM request {:?}: {e}",
                        String::from_utf8_lossy(&line)
                    ))
                })?;
                if req.rpc != *rpc {
                    return Err(fail(format!("got RPC {} instead", req.rpc)));
                }
                tr = req.transaction.unwrap_or(0);
            }
            Step::LineStarting(prefix) => {
                let line = read_line(&mut end, &mut pending).map_err(&fail)?;
                if !line.starts_with(prefix) {
                    return Err(fail(format!("got {:?}", String::from_utf8_lossy(&line))));
                }
            }
            Step::Reply(text) => {
                let bytes = text.replace("{tr}", &tr.to_string());
                end.write_all(bytes.as_bytes())
                    .map_err(|e| fail(e.to_string()))?;
            }
            Step::ReplyBytewise(text, delay) => {
                for b in text.replace("{tr}", &tr.to_string()).bytes() {
                    end.write_all(&[b]).map_err(|e| fail(e.to_string()))?;
                    std::thread::sleep(Duration::from_millis(*delay));
                }
            }
            Step::Raw(bytes) => {
                end.write_all(bytes).map_err(|e| fail(e.to_string()))?;
            }
            Step::Sleep(ms) => std::thread::sleep(Duration::from_millis(*ms)),
            Step::Hangup => {
                drop(end);
                return Ok(done + 1);
            }
        }
        done += 1;
    }
    // Stay connected (as a device does) until the test finishes: closing now would hang up on
    // a client that has not read the last reply yet.
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(done)
}

impl ScriptedDevice {
    /// Runs `script` on the master end of a new pseudo-terminal; with `link`, a symlink to the
    /// slave is made there (replacing an old one), as udev's `/dev/serial/by-id` names are.
    pub fn on_pty(script: Script, link: Option<&Path>) -> std::io::Result<Self> {
        let (mut master, slave) = TTYPort::pair().map_err(std::io::Error::other)?;
        master
            .set_timeout(Duration::from_millis(50))
            .map_err(std::io::Error::other)?;
        let path = slave
            .name()
            .ok_or_else(|| std::io::Error::other("pty without a name"))?;
        let address = match link {
            Some(l) => {
                let _ = std::fs::remove_file(l);
                std::os::unix::fs::symlink(&path, l)?;
                l.display().to_string()
            }
            None => path,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || run(Box::new(master), script, &flag));
        Ok(Self {
            address,
            thread: Some(thread),
            stop,
            _slave: Some(slave),
        })
    }

    /// Runs `script` for the first connection to a new loopback TCP port.
    pub fn on_tcp(script: Script) -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let address = format!("tcp:{}", listener.local_addr()?);
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let (stream, _): (TcpStream, _) = listener.accept().map_err(|e| e.to_string())?;
            stream
                .set_read_timeout(Some(Duration::from_millis(50)))
                .map_err(|e| e.to_string())?;
            run(Box::new(stream), script, &flag)
        });
        Ok(Self {
            address,
            thread: Some(thread),
            stop,
            _slave: None,
        })
    }

    /// Waits for the script to end; `Err` names the first unmet expectation. Steps left over
    /// when the client stopped are an error too.
    pub fn finish(mut self) -> Result<usize, String> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .map_or(Err("already finished".into()), |t| {
                t.join()
                    .map_err(|_| "the device thread panicked".to_string())?
            })
    }

    /// Closes the slave end this device holds open (clients keep theirs).
    pub fn release_slave(&mut self) {
        self._slave = None;
    }
}

/// A temporary directory for one test, removed on drop.
#[derive(Debug)]
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A fresh directory named after `name` and the process.
    pub fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("tsloc-hil-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        let _ = std::fs::create_dir_all(&p);
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Peak resident memory of this process so far (VmHWM), kilobytes; `None` off Linux.
pub fn peak_rss_kb() -> Option<u64> {
    rss_field("VmHWM:")
}

/// Current resident memory (VmRSS), kilobytes.
pub fn rss_kb() -> Option<u64> {
    rss_field("VmRSS:")
}

fn rss_field(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

impl Drop for ScriptedDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
