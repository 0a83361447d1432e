//! Serving a line-oriented device on the master end of a real pseudo-terminal.

use std::io::{BufRead, BufReader, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

/// A device running on a pty: the slave's path for clients, and a handle that stops it.
#[derive(Debug)]
pub struct PtyDevice {
    /// The slave end's path (e.g. `/dev/pts/7`).
    pub path: String,
    /// The slave end, kept open so the master never sees EIO between clients.
    _slave: TTYPort,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl PtyDevice {
    /// Stops the device and returns the number of lines it answered.
    pub fn stop(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0)
    }
}

impl Drop for PtyDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Longest request line the virtual device keeps while waiting for its line end, bytes.
const MAX_REQUEST_LINE: usize = 4096;

/// Opens a pty pair and answers every line written to the slave with `answer(line)` (no reply
/// for `None`), on a thread, until stopped.
pub fn serve_lines(
    mut answer: impl FnMut(&[u8]) -> Option<Vec<u8>> + Send + 'static,
) -> std::io::Result<PtyDevice> {
    let (mut master, slave) = TTYPort::pair().map_err(std::io::Error::other)?;
    let path = slave
        .name()
        .ok_or_else(|| std::io::Error::other("the pty slave has no name"))?;
    master
        .set_timeout(Duration::from_millis(20))
        .map_err(std::io::Error::other)?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop_flag = stop.clone();
    let thread = std::thread::spawn(move || {
        let Ok(mut writer) = master.try_clone_native() else {
            return 0;
        };
        let mut reader = BufReader::new(master);
        let mut answered = 0;
        let mut line = Vec::new();
        while !stop_flag.load(Ordering::Relaxed) {
            if line.ends_with(b"\n") {
                line.clear();
            }
            match reader.read_until(b'\n', &mut line) {
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(20));
                    continue;
                }
            }
            if !line.ends_with(b"\n") {
                // A request longer than any instrument takes is dropped, not kept growing.
                if line.len() > MAX_REQUEST_LINE {
                    line.clear();
                }
                continue;
            }
            if let Some(reply) = answer(&line) {
                let _ = writer.write_all(&reply);
                let _ = writer.flush();
                answered += 1;
            }
        }
        answered
    });
    Ok(PtyDevice {
        path,
        _slave: slave,
        stop,
        thread: Some(thread),
    })
}
