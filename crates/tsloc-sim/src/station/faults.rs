//! A device that misbehaves as field hardware does, around any [`ByteDevice`]: its replies
//! lost, lost once, or replaced by a trickle of bytes that never ends a reply until the line
//! closes. What the conformance kit's scenarios stage (`tsloc_station::conformance`) and
//! `tsloc sim station --fault` serves. [`Faulty`] counts what one read brings as a request;
//! [`WholeRequests`] in front of it makes that one whole request however the bytes arrive (a
//! UART, or an emulated one, sends a byte at a time).

use std::time::Duration;

use crate::station::dialect::ByteDevice;

/// How the device misbehaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fault {
    /// Not at all.
    #[default]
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

impl std::str::FromStr for Fault {
    type Err = String;

    /// `none`, `silent`, `silent-once`, `late:N:MS` (the N-th request's replies MS
    /// milliseconds late) or `trickle:MS` (a `0` every 100 ms for MS milliseconds, then the
    /// line closed).
    fn from_str(text: &str) -> Result<Self, String> {
        let number = |word: Option<&str>, what: &str| -> Result<u64, String> {
            word.and_then(|w| w.parse::<u64>().ok())
                .filter(|&n| n > 0 && n <= 3_600_000)
                .ok_or_else(|| format!("{text:?}: {what} must be a whole number in 1..=3600000"))
        };
        let mut words = text.split(':');
        let fault = match words.next() {
            Some("none") => Fault::None,
            Some("silent") => Fault::Silent,
            Some("silent-once") => Fault::SilentOnce,
            Some("late") => Fault::Late {
                nth: number(words.next(), "N")?,
                delay: Duration::from_millis(number(words.next(), "MS")?),
            },
            Some("trickle") => Fault::Trickle {
                byte: b'0',
                period: Duration::from_millis(100),
                lasting: Duration::from_millis(number(words.next(), "MS")?),
            },
            _ => {
                return Err(format!(
                    "{text:?}: one of none, silent, silent-once, late:N:MS, trickle:MS"
                ));
            }
        };
        if words.next().is_some() {
            return Err(format!("{text:?}: too many fields"));
        }
        Ok(fault)
    }
}

/// The most bytes held while waiting for a request's end; beyond it they go on unframed.
const MAX_PENDING: usize = 4096;

/// Feeds `inner` whole requests only: the bytes up to and including each `end` (CR LF for
/// GeoCOM and GSI Online, DC1 for Sokkia, ETX for Topcon), so that a device counting requests
/// by reads ([`Faulty`]) counts them right when the client writes a byte at a time.
pub struct WholeRequests<D> {
    inner: D,
    end: &'static [u8],
    pending: Vec<u8>,
}

impl<D: ByteDevice> WholeRequests<D> {
    /// `inner`, fed one request ending in `end` at a time; an empty `end` feeds it the bytes as
    /// they come.
    pub fn new(inner: D, end: &'static [u8]) -> Self {
        Self {
            inner,
            end,
            pending: Vec::new(),
        }
    }
}

impl<D: ByteDevice> ByteDevice for WholeRequests<D> {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        if self.end.is_empty() {
            self.inner.feed(input, send);
            return;
        }
        self.pending.extend_from_slice(input);
        while let Some(at) = self
            .pending
            .windows(self.end.len())
            .position(|w| w == self.end)
        {
            let request: Vec<u8> = self.pending.drain(..at + self.end.len()).collect();
            self.inner.feed(&request, send);
            if self.inner.closes() {
                return;
            }
        }
        if self.pending.len() > MAX_PENDING {
            let unframed = std::mem::take(&mut self.pending);
            self.inner.feed(&unframed, send);
        }
    }

    fn closes(&self) -> bool {
        self.inner.closes()
    }
}

/// `device` misbehaving as `fault` says, its requests counted whole (each ending in `end`); with
/// no fault its bytes go to it as they come.
pub fn with_fault<D: ByteDevice>(
    device: D,
    fault: Fault,
    end: &'static [u8],
) -> WholeRequests<Faulty<D>> {
    let end = if fault == Fault::None { &[][..] } else { end };
    WholeRequests::new(Faulty::new(device, fault), end)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Echoes each read back, framed, so the test sees what one read brought.
    struct Echo;

    impl ByteDevice for Echo {
        fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
            send(b"[");
            send(input);
            send(b"]");
        }
    }

    #[test]
    fn whole_requests_are_fed_however_the_bytes_arrive() {
        let mut device = WholeRequests::new(Echo, b"\r\n");
        let mut out = Vec::new();
        for byte in b"\n%R1Q,5003:\r\n%R1Q,5004:\r\n%R1Q" {
            out.extend(device.answer_to(&[*byte]));
        }
        assert_eq!(out, b"[\n%R1Q,5003:\r\n][%R1Q,5004:\r\n]".to_vec());
        // The rest comes with its end.
        assert_eq!(device.answer_to(b",0:\r\n"), b"[%R1Q,0:\r\n]".to_vec());
    }

    #[test]
    fn a_fault_counts_whole_requests_when_bytes_come_one_at_a_time() {
        // The second whole request is the one the fault picks, not the second byte: its reply
        // (late by nothing here) comes framed with it.
        let mut device = WholeRequests::new(
            Faulty::new(
                Echo,
                Fault::Late {
                    nth: 2,
                    delay: Duration::ZERO,
                },
            ),
            &[0x03],
        );
        let mut out = Vec::new();
        for byte in b"ab\x03cd\x03" {
            out.extend(device.answer_to(&[*byte]));
        }
        assert_eq!(out, b"[ab\x03][cd\x03]".to_vec());
        let mut silent = WholeRequests::new(Faulty::new(Echo, Fault::SilentOnce), &[0x03]);
        let mut out = Vec::new();
        for byte in b"ab\x03cd\x03" {
            out.extend(silent.answer_to(&[*byte]));
        }
        assert_eq!(
            out,
            b"[cd\x03]".to_vec(),
            "the first whole request's reply lost"
        );
    }

    #[test]
    fn an_empty_end_feeds_the_bytes_as_they_come() {
        let mut device = WholeRequests::new(Echo, b"");
        assert_eq!(device.answer_to(b"a"), b"[a]".to_vec());
    }

    #[test]
    fn unframed_bytes_beyond_the_cap_go_on_unframed() {
        let mut device = WholeRequests::new(Echo, b"\r\n");
        let junk = vec![b'x'; MAX_PENDING + 1];
        assert_eq!(device.answer_to(&junk).len(), MAX_PENDING + 3);
        assert!(
            device.answer_to(b"y").is_empty(),
            "a byte without its end is held"
        );
    }

    #[test]
    fn faults_parse_from_their_names() {
        assert_eq!("none".parse(), Ok(Fault::None));
        assert_eq!("silent-once".parse(), Ok(Fault::SilentOnce));
        assert_eq!(
            "late:11:4500".parse(),
            Ok(Fault::Late {
                nth: 11,
                delay: Duration::from_millis(4500)
            })
        );
        assert!(matches!(
            "trickle:4000".parse(),
            Ok(Fault::Trickle { lasting, .. }) if lasting == Duration::from_secs(4)
        ));
        for bad in [
            "late",
            "late:0:10",
            "late:1",
            "late:1:x",
            "trickle:1:2",
            "loud",
            "",
        ] {
            assert!(bad.parse::<Fault>().is_err(), "{bad:?}");
        }
    }
}
