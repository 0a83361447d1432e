//! A device that misbehaves as field hardware does, around any [`ByteDevice`]: its replies
//! lost, lost once, or replaced by a trickle of bytes that never ends a reply until the line
//! closes. What the conformance kit's scenarios stage (`tsloc_station::conformance`).

use std::time::Duration;

use crate::station::dialect::ByteDevice;

/// How the device misbehaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Not at all.
    None,
    /// Every reply is lost (the device hears and acts, nothing comes back).
    Silent,
    /// The replies to the first request are lost, every later one comes back.
    SilentOnce,
    /// The replies to the `nth` request (from 1; a request is what one read brings) come
    /// `delay` late, the device taking nothing in meanwhile; every other one at once.
    Late {
        /// Which request.
        nth: u64,
        /// How late.
        delay: Duration,
    },
    /// At the first request, `byte` every `period` for `lasting`, never a reply's end; then the
    /// device closes the line.
    Trickle {
        /// The byte sent.
        byte: u8,
        /// Between two bytes.
        period: Duration,
        /// How long it trickles before closing.
        lasting: Duration,
    },
}

/// `inner` with `fault`.
pub struct Faulty<D> {
    inner: D,
    fault: Fault,
    requests: u64,
    closed: bool,
}

impl<D: ByteDevice> Faulty<D> {
    /// `inner` misbehaving as `fault` says.
    pub fn new(inner: D, fault: Fault) -> Self {
        Self {
            inner,
            fault,
            requests: 0,
            closed: false,
        }
    }
}

impl<D: ByteDevice> ByteDevice for Faulty<D> {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        self.requests += 1;
        match self.fault {
            Fault::None => self.inner.feed(input, send),
            Fault::Silent => self.inner.feed(input, &mut |_| {}),
            Fault::SilentOnce if self.requests == 1 => self.inner.feed(input, &mut |_| {}),
            Fault::SilentOnce => self.inner.feed(input, send),
            Fault::Late { nth, delay } if self.requests == nth => {
                let mut held = Vec::new();
                self.inner
                    .feed(input, &mut |bytes| held.extend_from_slice(bytes));
                std::thread::sleep(delay);
                send(&held);
            }
            Fault::Late { .. } => self.inner.feed(input, send),
            Fault::Trickle {
                byte,
                period,
                lasting,
            } => {
                let until = std::time::Instant::now().checked_add(lasting);
                let period = period.max(Duration::from_millis(1));
                while until.is_some_and(|t| std::time::Instant::now() < t) {
                    send(&[byte]);
                    std::thread::sleep(period);
                }
                self.closed = true;
            }
        }
    }

    fn closes(&self) -> bool {
        self.closed
    }
}
