//! Serving a line-oriented device on the master end of a real pseudo-terminal.

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use crate::station::dialect::{ByteDevice, LineDevice};
use crate::station::uart::resample;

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

/// Opens a pty pair and answers every line written to the slave with `answer(line)` (no reply
/// for `None`), on a thread, until stopped.
pub fn serve_lines(
    answer: impl FnMut(&[u8]) -> Option<Vec<u8>> + Send + 'static,
) -> std::io::Result<PtyDevice> {
    serve_bytes(LineDevice::new(answer), None)
}

/// Opens a pty pair and runs `device` on what is written to the slave, on a thread, until
/// stopped or the device closes its end (the master is closed then: the client's reads and
/// writes fail as on a line that went away). With `baud`, the device's serial line runs at that rate: when the client's port is
/// set to another (its termios, which the pty's master sees), each side reads the other's bytes
/// as a UART at the wrong rate would ([`resample`]).
pub fn serve_bytes(
    mut device: impl ByteDevice + 'static,
    baud: Option<u32>,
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
        let mut answered = 0;
        let mut buf = [0u8; 512];
        while !stop_flag.load(Ordering::Relaxed) {
            let n = match master.read(&mut buf) {
                Ok(0) => continue,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(20));
                    continue;
                }
            };
            let input = &buf[..n];
            let client_baud = baud.and_then(|_| master.baud_rate().ok());
            let mismatch = match (baud, client_baud) {
                (Some(device_baud), Some(client)) if client != device_baud => {
                    Some((device_baud, client))
                }
                _ => None,
            };
            let mut send = |reply: &[u8]| {
                let reply = match mismatch {
                    Some((device_baud, client)) => resample(reply, device_baud, client),
                    None => reply.to_vec(),
                };
                if !reply.is_empty() {
                    let _ = writer.write_all(&reply);
                    let _ = writer.flush();
                    answered += 1;
                }
            };
            match mismatch {
                Some((device_baud, client)) => {
                    device.feed(&resample(input, client, device_baud), &mut send)
                }
                None => device.feed(input, &mut send),
            }
            if device.closes() {
                break;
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
