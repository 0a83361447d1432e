//! EGM feedback as a stream: a UDP socket the controller's `EgmRobot` messages arrive on (at up
//! to 250 Hz, `EGMStreamStart` in the RAPID server), read by a thread into the newest feedback
//! and a bounded queue of poses for the move tracker.

extern crate std;

#[allow(unused_imports)]
use std::prelude::rust_2024::*;

use std::collections::VecDeque;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::abb::egm::{EgmFeedback, decode_feedback};

/// Poses the queue keeps before dropping the oldest (16 s at 250 Hz).
pub const QUEUE: usize = 4096;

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
}

/// A running listener; dropping it stops the thread.
#[derive(Debug)]
pub struct EgmListener {
    inbox: Arc<Mutex<EgmInbox>>,
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn lock(m: &Mutex<EgmInbox>) -> std::sync::MutexGuard<'_, EgmInbox> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl EgmListener {
    /// Binds `address:port` (port 0 picks one) and starts reading.
    pub fn start(address: &str, port: u16) -> std::io::Result<Self> {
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
                while !stop.load(Ordering::Relaxed) {
                    let n = match socket.recv(&mut buf) {
                        Ok(n) => n,
                        Err(_) => continue,
                    };
                    let decoded = decode_feedback(buf.get(..n).unwrap_or(&[]));
                    let mut i = lock(&inbox);
                    i.received += 1;
                    match decoded {
                        Ok(f) => {
                            if let (Some(prev), Some(seq)) = (last_seq, f.seqno)
                                && seq > prev + 1
                            {
                                i.missed += u64::from(seq - prev - 1);
                            }
                            last_seq = f.seqno.or(last_seq);
                            if i.queue.len() >= QUEUE {
                                i.queue.pop_front();
                            }
                            i.queue.push_back(f.clone());
                            i.latest = Some((Instant::now(), f));
                        }
                        Err(_) => i.refused += 1,
                    }
                }
            })
        };
        Ok(Self {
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
