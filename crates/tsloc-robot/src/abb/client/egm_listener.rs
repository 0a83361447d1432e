//! EGM feedback as a stream: a UDP socket the controller's `EgmRobot` messages arrive on (at up
//! to 250 Hz, `EGMStreamStart` in the RAPID server), read by a thread into the newest feedback
//! and a bounded queue of poses for the move tracker.
//!
//! Only the controller is listened to: a datagram from any other address is refused, and the
//! first accepted one pins the sender's port for the session (on a loopback controller every
//! local process shares its address). A stamp (`tm`) that runs backwards, or forwards by far
//! more than the host's time since the previous one, is refused and never becomes the new
//! reference, so one forged or corrupt datagram cannot make the real samples look old.

extern crate std;

#[allow(unused_imports)]
use std::prelude::rust_2024::*;

use std::collections::VecDeque;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::abb::egm::{EgmFeedback, decode_feedback};

/// Poses the queue keeps before dropping the oldest (16 s at 250 Hz).
pub const QUEUE: usize = 4096;

/// How much faster than the host's a controller's stamps may advance between two datagrams,
/// beside [`STAMP_SLACK_MS`]: a real controller's clock runs at the host's rate, a simulated
/// one up to this many times faster (`tsloc demo`'s site runs 200×). A forged or corrupt
/// stamp (`tm = u32::MAX`, weeks ahead) is still far past it.
pub const STAMP_RATE_LIMIT: u64 = 1000;

/// Stamp advance allowed beyond [`STAMP_RATE_LIMIT`] times the host's, ms (network jitter).
pub const STAMP_SLACK_MS: u64 = 1000;

/// What the listener has received.
#[derive(Debug, Default)]
pub struct EgmInbox {
    /// The newest feedback and when it arrived.
    pub latest: Option<(Instant, EgmFeedback)>,
    /// Feedback not yet taken by a tracker.
    pub queue: VecDeque<EgmFeedback>,
    /// Datagrams received.
    pub received: u64,
    /// Datagrams that were not controller feedback (decode errors, a sensor's message).
    pub refused: u64,
    /// Datagrams lost by the controller's sequence numbers.
    pub missed: u64,
    /// Datagrams from a sender that is not the controller (another address, or another
    /// port than the one the first accepted datagram came from).
    pub foreign: u64,
    /// Feedback refused for its stamp: backwards, or a jump ahead of the host's clock.
    pub jumped: u64,
    /// The sender accepted, once one was.
    pub peer: Option<SocketAddr>,
}

/// Whether stamp `tm` may follow `previous`, received `host_ms` earlier.
pub fn stamp_follows(previous: u32, tm: u32, host_ms: u64) -> bool {
    let forward = tm.wrapping_sub(previous);
    if forward > u32::MAX / 2 {
        return false;
    }
    u64::from(forward) <= host_ms.saturating_mul(STAMP_RATE_LIMIT) + STAMP_SLACK_MS
}

/// Whether `ip` is one of `expected` (IPv4-mapped IPv6 addresses compared as IPv4).
fn is_expected(expected: &[IpAddr], ip: IpAddr) -> bool {
    expected
        .iter()
        .any(|e| e.to_canonical() == ip.to_canonical())
}

/// A running listener; dropping it stops the thread.
#[derive(Debug)]
pub struct EgmListener {
    inbox: Arc<Mutex<EgmInbox>>,
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
}

fn lock(m: &Mutex<EgmInbox>) -> std::sync::MutexGuard<'_, EgmInbox> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl EgmListener {
    /// Binds `address:port` (port 0 picks one) and starts reading datagrams from the
    /// controller, whose addresses are `controller`.
    pub fn start(address: IpAddr, port: u16, controller: Vec<IpAddr>) -> std::io::Result<Self> {
        let socket = UdpSocket::bind((address, port))?;
        socket.set_read_timeout(Some(Duration::from_millis(50)))?;
        let port = socket.local_addr()?.port();
        let inbox = Arc::new(Mutex::new(EgmInbox::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (inbox, stop) = (inbox.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                let mut last_seq: Option<u32> = None;
                let mut last_stamp: Option<(Instant, u32)> = None;
                while !stop.load(Ordering::Relaxed) {
                    let (n, from) = match socket.recv_from(&mut buf) {
                        Ok(got) => got,
                        Err(_) => continue,
                    };
                    let mut i = lock(&inbox);
                    i.received += 1;
                    if !is_expected(&controller, from.ip()) || i.peer.is_some_and(|p| p != from) {
                        i.foreign += 1;
                        continue;
                    }
                    let f = match decode_feedback(buf.get(..n).unwrap_or(&[])) {
                        Ok(f) => f,
                        Err(_) => {
                            i.refused += 1;
                            continue;
                        }
                    };
                    let now = Instant::now();
                    if let (Some((t, previous)), Some(tm)) = (last_stamp, f.tm)
                        && !stamp_follows(previous, tm, now.duration_since(t).as_millis() as u64)
                    {
                        i.jumped += 1;
                        continue;
                    }
                    if let Some(tm) = f.tm {
                        last_stamp = Some((now, tm));
                    }
                    i.peer = Some(from);
                    if let (Some(prev), Some(seq)) = (last_seq, f.seqno) {
                        // Sequence numbers wrap at 2³²; a step back is no loss.
                        let step = seq.wrapping_sub(prev);
                        if step > 1 && step < u32::MAX / 2 {
                            i.missed += u64::from(step - 1);
                        }
                    }
                    last_seq = f.seqno.or(last_seq);
                    if i.queue.len() >= QUEUE {
                        i.queue.pop_front();
                    }
                    i.queue.push_back(f.clone());
                    i.latest = Some((now, f));
                }
            })
        };
        Ok(Self {
            started: Instant::now(),
            inbox,
            port,
            stop,
            thread: Some(thread),
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Runs `f` on what was received.
    pub fn with_inbox<R>(&self, f: impl FnOnce(&mut EgmInbox) -> R) -> R {
        f(&mut lock(&self.inbox))
    }

    /// The newest feedback younger than `fresh`, waiting for one while the listener itself is
    /// younger than `fresh` (a controller streaming already has not been heard yet).
    pub fn fresh_or_wait(&self, fresh: Duration) -> Option<EgmFeedback> {
        loop {
            let newest = self.fresh(fresh);
            if newest.is_some() || self.started.elapsed() > fresh {
                return newest;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The newest feedback when it is younger than `fresh`.
    pub fn fresh(&self, fresh: Duration) -> Option<EgmFeedback> {
        self.with_inbox(|i| {
            i.latest
                .as_ref()
                .filter(|(t, _)| t.elapsed() <= fresh)
                .map(|(_, f)| f.clone())
        })
    }
}

impl Drop for EgmListener {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_may_not_run_back_or_jump_ahead_of_the_host() {
        assert!(stamp_follows(1000, 1004, 4));
        assert!(stamp_follows(1000, 1000, 4));
        // A simulated controller at 5x, and a pause of 2 s.
        assert!(stamp_follows(1000, 11_000, 2000));
        assert!(!stamp_follows(1000, 999, 4));
        assert!(!stamp_follows(1000, u32::MAX, 4));
        assert!(!stamp_follows(1000, 100_000, 4));
        // Across the wrap of the 32-bit millisecond counter.
        assert!(stamp_follows(u32::MAX - 1, 2, 4));
    }
}
