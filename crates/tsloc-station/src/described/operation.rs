//! One measurement of a described instrument as a [`LineOperation`], written once for the
//! blocking and the async shell: each command (with its checksum and request end) sent and,
//! where the framing has one, its acknowledgement awaited (sent again on a refusal or a missing
//! acknowledgement, as often as the description allows); the record read; the host's
//! acknowledgement sent.

use core::convert::Infallible;

use tsloc_time::{Duration, Instant};

use super::Description;
use super::record::{RecordError, parse_record};
use crate::link::{LineOperation, MAX_LINE_REQUEST, ProtocolError, stamp_observation};
use crate::station::Observation;

/// What the operation sends next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// The host's acknowledgement of a record an earlier measurement may have left
    /// unacknowledged (it timed out), before anything else.
    Release,
    Command(usize),
    Record,
    HostAck,
    Done,
}

/// What the request just written waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Awaiting {
    Nothing,
    Ack(usize),
    Record,
}

/// One measurement of the instrument `description` describes.
#[derive(Debug, Clone)]
pub struct Measurement<'d> {
    description: &'d Description,
    next: Step,
    awaiting: Awaiting,
    /// How often the current command was sent.
    attempts: u8,
    observation: Option<Observation>,
    /// A record that came and could not be read: acknowledged all the same (the instrument
    /// waits for that), then the measurement's error.
    unreadable: Option<RecordError>,
}

impl<'d> Measurement<'d> {
    /// A measurement of `description`'s instrument (a valid description: see
    /// [`Description::validate`]).
    pub fn new(description: &'d Description) -> Self {
        Self {
            description,
            next: Step::Command(0),
            awaiting: Awaiting::Nothing,
            attempts: 0,
            observation: None,
            unreadable: None,
        }
    }

    /// The measurement after one that failed (`last_failed`) or not: after a failure (timed
    /// out while a record was due, or met a late one where an acknowledgement was due) it first
    /// acknowledges a record the last one may have left unacknowledged — an instrument that
    /// waits for the host's acknowledgement takes no command until then. Without a host
    /// acknowledgement in the description, or after a success, the same as
    /// [`Measurement::new`].
    pub fn following(description: &'d Description, last_failed: bool) -> Self {
        let mut m = Self::new(description);
        if last_failed && description.framing.host_ack.is_some() {
            m.next = Step::Release;
        }
        m
    }

    fn is_last(&self, index: usize) -> bool {
        index + 1 >= self.description.measure.commands.len()
    }

    /// Writes command `index` as it goes on the wire: its length.
    fn write_command(
        &self,
        index: usize,
        out: &mut [u8],
    ) -> Result<usize, ProtocolError<Infallible>> {
        let d = self.description;
        let too_long = ProtocolError::Malformed { offset: 0 };
        let command = d.measure.commands.get(index).ok_or(too_long)?;
        let mut wire: heapless::Vec<u8, MAX_LINE_REQUEST> = heapless::Vec::new();
        d.encode_command(command, &mut wire).map_err(|_| too_long)?;
        copy_out(&wire, out)
    }

    /// Writes the host's acknowledgement of a record (nothing without one): its length.
    fn write_host_ack(&self, out: &mut [u8]) -> Result<usize, ProtocolError<Infallible>> {
        copy_out(
            self.description.framing.host_ack.as_deref().unwrap_or(&[]),
            out,
        )
    }
}

/// Copies `bytes` to the start of `out`: their length.
fn copy_out(bytes: &[u8], out: &mut [u8]) -> Result<usize, ProtocolError<Infallible>> {
    out.get_mut(..bytes.len())
        .ok_or(ProtocolError::Malformed { offset: 0 })?
        .copy_from_slice(bytes);
    Ok(bytes.len())
}

fn record_error(e: RecordError) -> ProtocolError<Infallible> {
    match e {
        RecordError::Malformed { offset } => ProtocolError::Malformed { offset },
        RecordError::InstrumentError => ProtocolError::Refused { code: 0 },
        RecordError::Checksum { received, computed } => {
            ProtocolError::Checksum { received, computed }
        }
    }
}

fn millis(ms: u32) -> Duration {
    Duration::from_millis(u64::from(ms))
}

impl LineOperation for Measurement<'_> {
    type Output = Observation;

    fn next_request(
        &mut self,
        out: &mut [u8],
    ) -> Result<Option<(usize, Duration)>, ProtocolError<Infallible>> {
        let d = self.description;
        match self.next {
            Step::Release => {
                let n = self.write_host_ack(out)?;
                self.awaiting = Awaiting::Nothing;
                self.next = Step::Command(0);
                Ok(Some((n, Duration::ZERO)))
            }
            Step::Command(index) => {
                let n = self.write_command(index, out)?;
                self.attempts = self.attempts.saturating_add(1);
                let (awaiting, timeout) = if d.framing.ack.is_some() {
                    (Awaiting::Ack(index), millis(d.framing.ack_timeout_ms))
                } else if self.is_last(index) {
                    (Awaiting::Record, millis(d.measure.timeout_ms))
                } else {
                    self.next = Step::Command(index + 1);
                    self.attempts = 0;
                    (Awaiting::Nothing, Duration::ZERO)
                };
                self.awaiting = awaiting;
                Ok(Some((n, timeout)))
            }
            Step::Record => {
                self.awaiting = Awaiting::Record;
                Ok(Some((0, millis(d.measure.timeout_ms))))
            }
            Step::HostAck => {
                let n = self.write_host_ack(out)?;
                self.awaiting = Awaiting::Nothing;
                self.next = Step::Done;
                Ok(Some((n, Duration::ZERO)))
            }
            Step::Done => Ok(None),
        }
    }

    fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>> {
        let d = self.description;
        match self.awaiting {
            Awaiting::Ack(index) => {
                if d.framing.ack.as_deref() == Some(line) {
                    self.attempts = 0;
                    self.next = if self.is_last(index) {
                        Step::Record
                    } else {
                        Step::Command(index + 1)
                    };
                    Ok(())
                } else if d.framing.nak.as_deref() == Some(line) {
                    if self.attempts <= d.framing.retries {
                        self.next = Step::Command(index);
                        Ok(())
                    } else {
                        Err(ProtocolError::Refused { code: 0 })
                    }
                } else {
                    Err(ProtocolError::Malformed { offset: 0 })
                }
            }
            Awaiting::Record => {
                let record = parse_record(d, line);
                if d.framing.host_ack.is_none() {
                    self.observation = Some(record.map_err(record_error)?);
                    self.next = Step::Done;
                    return Ok(());
                }
                // A record that came is acknowledged even when it cannot be read: the
                // instrument waits for that before it takes another command.
                match record {
                    Ok(o) => self.observation = Some(o),
                    Err(e) => self.unreadable = Some(e),
                }
                self.next = Step::HostAck;
                Ok(())
            }
            Awaiting::Nothing => Ok(()),
        }
    }

    fn awaits_reply(&self) -> bool {
        self.awaiting != Awaiting::Nothing
    }

    fn timed_out(&mut self) -> bool {
        match self.awaiting {
            Awaiting::Ack(index) if self.attempts <= self.description.framing.retries => {
                self.next = Step::Command(index);
                true
            }
            _ => false,
        }
    }

    fn finish(self, reply_time: Option<Instant>) -> Result<Observation, ProtocolError<Infallible>> {
        if let Some(e) = self.unreadable {
            return Err(record_error(e));
        }
        let observation = self
            .observation
            .ok_or(ProtocolError::Malformed { offset: 0 })?;
        Ok(stamp_observation(observation, reply_time))
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;
    use crate::described::topcon_gts;

    /// Runs the operation against scripted replies (`None`: a timeout): what it wrote.
    fn run(
        d: &Description,
        replies: &[Option<&[u8]>],
    ) -> (Vec<Vec<u8>>, Result<Observation, ProtocolError<Infallible>>) {
        let mut op = Measurement::new(d);
        let mut sent = Vec::new();
        let mut replies = replies.iter();
        let mut out = [0u8; MAX_LINE_REQUEST];
        loop {
            match op.next_request(&mut out) {
                Ok(Some((n, _))) => sent.push(out[..n].to_vec()),
                Ok(None) => break,
                Err(e) => return (sent, Err(e)),
            }
            if !op.awaits_reply() {
                continue;
            }
            match replies.next().copied().flatten() {
                Some(line) => {
                    if let Err(e) = op.accept(line) {
                        return (sent, Err(e));
                    }
                }
                None if op.timed_out() => continue,
                None => return (sent, Err(ProtocolError::Link(crate::LinkError::Timeout))),
            }
        }
        (sent, op.finish(None))
    }

    #[test]
    fn a_topcon_measurement_on_the_wire() {
        let d = topcon_gts();
        let record: &[u8] = b"?+00041951m0860312+1035120d+00041852t60+00+00103";
        let (sent, result) = run(&d, &[Some(b"\x06006"), Some(b"\x06006"), Some(record)]);
        assert_eq!(
            sent,
            [
                b"Z34093\x03".to_vec(),
                b"C067\x03".to_vec(),
                Vec::new(),
                b"\x06006\x03".to_vec()
            ]
        );
        assert_eq!(result.unwrap().sd, Some(41.951));
    }

    #[test]
    fn an_unreadable_record_is_acknowledged_then_refused_and_a_timeout_is_released_first() {
        let d = topcon_gts();
        let bad: &[u8] = b"?+00041951m0860312+1035120d+00041852t60+00+00104";
        let (sent, result) = run(&d, &[Some(b"\x06006"), Some(b"\x06006"), Some(bad)]);
        assert_eq!(sent.last().unwrap().as_slice(), b"\x06006\x03");
        assert_eq!(
            result,
            Err(ProtocolError::Checksum {
                received: 104,
                computed: 103
            })
        );
        // After a timeout: the host's acknowledgement first, then the commands.
        let mut op = Measurement::following(&d, true);
        let mut out = [0u8; MAX_LINE_REQUEST];
        let (n, _) = op.next_request(&mut out).unwrap().unwrap();
        assert_eq!(&out[..n], b"\x06006\x03");
        assert!(!op.awaits_reply());
        let (n, _) = op.next_request(&mut out).unwrap().unwrap();
        assert_eq!(&out[..n], b"Z34093\x03");
    }

    #[test]
    fn a_missing_or_refused_ack_is_retried_as_described() {
        let mut d = topcon_gts();
        let record: &[u8] = b"?+00041951m0860312+1035120d+00041852t60+00+00103";
        // No retries: a missing ack is the timeout.
        let (sent, result) = run(&d, &[None]);
        assert_eq!(sent.len(), 1);
        assert_eq!(result, Err(ProtocolError::Link(crate::LinkError::Timeout)));
        // One retry: the command goes again, once.
        d.framing.retries = 1;
        d.framing.nak = Some(heapless::Vec::from_slice(b"\x15").unwrap());
        let (sent, result) = run(
            &d,
            &[
                None,
                Some(b"\x06006"),
                Some(b"\x15"),
                Some(b"\x06006"),
                Some(record),
            ],
        );
        assert_eq!(sent[0], sent[1]);
        assert_eq!(sent[2], sent[3]);
        assert!(result.is_ok());
        let (_, result) = run(&d, &[Some(b"\x15"), Some(b"\x15")]);
        assert_eq!(result, Err(ProtocolError::Refused { code: 0 }));
        // Something else where the ack was due.
        let (_, result) = run(&d, &[Some(b"junk")]);
        assert_eq!(result, Err(ProtocolError::Malformed { offset: 0 }));
    }
}
