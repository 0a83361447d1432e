//! The probe's host loop: each protocol at each of its settings, the port opened with them,
//! the query sent and the answer waited for within the protocol's time; the first answer a
//! protocol recognises ends the search. Every attempt is reported (what was heard, how long it
//! took), so a port where something answers in no known protocol says so.

extern crate std;

use std::string::{String, ToString};
use std::time::{Duration, Instant};
use std::vec::Vec;

use embedded_io::{Read, Write};

use super::port::HostPort;
use crate::framer::{Framed, LineFramer};
use crate::link::SetTimeout;
use crate::probe::{ProbeProtocol, Recognised};
use crate::serial::SerialSettings;

/// How long quiet input must stay quiet before a query is sent (late bytes of the last
/// attempt are dropped).
const SETTLE: Duration = Duration::from_millis(60);

/// What one attempt heard.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Heard {
    /// Nothing within the protocol's time.
    Nothing,
    /// Bytes that are not this protocol's answer (this many).
    Foreign(usize),
    /// The protocol's answer.
    Answer,
    /// The port could not be opened with these settings (an adapter that refuses them).
    NotOpened(String),
}

/// One protocol tried at one setting.
#[derive(Debug, Clone)]
pub struct Attempt {
    /// The protocol's name.
    pub protocol: String,
    /// The settings.
    pub settings: SerialSettings,
    /// What came back.
    pub heard: Heard,
    /// How long it took.
    pub took: Duration,
}

/// What the probe found.
#[derive(Debug, Clone)]
pub struct Found {
    /// Its index in the protocols given.
    pub index: usize,
    /// The protocol's name.
    pub protocol: String,
    /// The settings it answered at.
    pub settings: SerialSettings,
    /// The instrument's name, where the protocol tells it.
    pub instrument: Option<String>,
}

/// The probe's outcome.
#[derive(Debug, Clone)]
pub struct ProbeReport {
    /// What answered, if anything did.
    pub found: Option<Found>,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// The whole search.
    pub took: Duration,
}

/// Tries `protocols` in order on `port` (a serial device, or `tcp:HOST:PORT`, where only each
/// protocol's first setting is tried: a network bridge has no serial settings), `progress`
/// told of every attempt as it ends. An error: the port could not be opened at all.
pub fn probe(
    port: &str,
    protocols: &[ProbeProtocol],
    mut progress: impl FnMut(&Attempt),
) -> std::io::Result<ProbeReport> {
    let started = Instant::now();
    let mut attempts = Vec::new();
    let network = port.starts_with("tcp:");
    for (index, protocol) in protocols.iter().enumerate() {
        let settings = protocol.settings();
        let tried = if network {
            &settings[..settings.len().min(1)]
        } else {
            &settings[..]
        };
        for s in tried {
            let begun = Instant::now();
            let (heard, instrument) = match HostPort::open(port, s, Duration::from_secs(2)) {
                Ok(mut io) => attempt(&mut io, protocol),
                // A port that never opened is no port; one that refuses some settings is.
                Err(e) if attempts.is_empty() => return Err(e),
                Err(e) => (Heard::NotOpened(e.to_string()), None),
            };
            let found = heard == Heard::Answer;
            let a = Attempt {
                protocol: protocol.name().into(),
                settings: *s,
                heard,
                took: begun.elapsed(),
            };
            progress(&a);
            attempts.push(a);
            if found {
                return Ok(ProbeReport {
                    found: Some(Found {
                        index,
                        protocol: protocol.name().into(),
                        settings: *s,
                        instrument,
                    }),
                    attempts,
                    took: started.elapsed(),
                });
            }
        }
    }
    Ok(ProbeReport {
        found: None,
        attempts,
        took: started.elapsed(),
    })
}

/// Reads until a frame ends or `deadline` passes; `heard` counts every byte read. One byte a
/// read, so that what follows a frame (a record after its acknowledgement) stays in the port
/// for the next call.
fn read_frame(
    io: &mut HostPort,
    framer: &mut LineFramer<512>,
    deadline: Instant,
    heard: &mut usize,
) -> Option<Vec<u8>> {
    let mut buf = [0u8; 1];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return None;
        }
        io.set_read_timeout(tsloc_time::Duration::from_micros(left.as_micros() as u64));
        match io.read(&mut buf) {
            Ok(0) | Err(_) => return None,
            Ok(n) => {
                *heard += n;
                for &b in &buf[..n] {
                    if let Framed::Line(line) = framer.push(b) {
                        return Some(line.to_vec());
                    }
                }
            }
        }
    }
}

/// One query and its answer.
fn attempt(io: &mut HostPort, protocol: &ProbeProtocol) -> (Heard, Option<String>) {
    let mut framer = LineFramer::<512>::with_terminator(protocol.terminator());
    // Late bytes of an earlier attempt (or a chatty device) first, until the line is quiet
    // (at most a second of them).
    let quiet_by = Instant::now() + Duration::from_secs(1);
    let mut stale = 0;
    while Instant::now() < quiet_by {
        let before = stale;
        let _ = read_frame(
            io,
            &mut framer,
            (Instant::now() + SETTLE).min(quiet_by),
            &mut stale,
        );
        if stale == before {
            break;
        }
    }
    framer.reset();
    if !send(io, &protocol.query()) {
        return (Heard::Nothing, None);
    }
    let deadline = after(protocol.answer_time());
    let mut heard = 0;
    while let Some(frame) = read_frame(io, &mut framer, deadline, &mut heard) {
        if frame.is_empty() {
            continue;
        }
        match protocol.recognise(&frame) {
            Recognised::Found(None) if protocol.tells_name() => {
                // An error code answered (the instrument held garbage from an earlier attempt
                // before the query): the query once more, for the name.
                return (Heard::Answer, ask_name(io, protocol, &mut framer));
            }
            Recognised::Found(name) => {
                take_record(io, protocol, &mut framer);
                return (Heard::Answer, name.map(|n| n.as_str().into()));
            }
            Recognised::Foreign => return (Heard::Foreign(heard), None),
        }
    }
    let heard = if heard == 0 {
        Heard::Nothing
    } else {
        Heard::Foreign(heard)
    };
    (heard, None)
}

/// The query sent again, the name taken from its answer if it has one.
fn ask_name(
    io: &mut HostPort,
    protocol: &ProbeProtocol,
    framer: &mut LineFramer<512>,
) -> Option<String> {
    if !send(io, &protocol.query()) {
        return None;
    }
    let deadline = after(protocol.answer_time());
    let mut heard = 0;
    let frame = read_frame(io, framer, deadline, &mut heard)?;
    match protocol.recognise(&frame) {
        Recognised::Found(name) => name.map(|n| n.as_str().into()),
        Recognised::Foreign => None,
    }
}

/// Writes `bytes` to the port: whether they went.
fn send(io: &mut HostPort, bytes: &[u8]) -> bool {
    io.write_all(bytes).and_then(|()| io.flush()).is_ok()
}

/// The instant `wait` from now.
fn after(wait: tsloc_time::Duration) -> Instant {
    Instant::now() + Duration::from_micros(wait.as_micros())
}

/// A described instrument answered: where it wants the host's acknowledgement of a record, the
/// probe gives it, as the driver would, so the instrument is left as it was — at once when the
/// record was the answer, after taking the record (within its measurement timeout) when the
/// answer was the acknowledgement of the measurement command.
fn take_record(io: &mut HostPort, protocol: &ProbeProtocol, framer: &mut LineFramer<512>) {
    let ProbeProtocol::Described(d) = protocol else {
        return;
    };
    let Some(host_ack) = &d.framing.host_ack else {
        return;
    };
    if d.framing.ack.is_some() {
        let wait = tsloc_time::Duration::from_millis(u64::from(d.measure.timeout_ms));
        let mut heard = 0;
        if read_frame(io, framer, after(wait), &mut heard).is_none() {
            return;
        }
    }
    send(io, host_ack);
}
