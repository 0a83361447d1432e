//! GSI Online: the serial command set of older Leica TPS (`GET/M/WI21/WI22/WI31`, `?`,
//! `@Wnnn`, `@Ennn`, `c`). No transaction ids, no checksums: one request at a time. The
//! replies' codec and the operations, written once for the blocking shell
//! ([`super::blocking::GsiOnline`]) and the async one (`super::asynch::GsiOnline`).

use core::convert::Infallible;

use crate::gsi::block::Block;
use crate::gsi::word::Value;
use tsloc_time::{Duration, Instant};

use crate::link::{LineOperation, ProtocolError, SingleLine, single_line, stamp_observation};
use crate::station::{InstrumentInfo, Observation, Quality};

/// A GSI Online reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnlineReply<'a> {
    /// `?`: acknowledged.
    Ack,
    /// `@Wnnn`.
    Warning(u16),
    /// `@Ennn`.
    Error(u16),
    /// A GSI block (the data of a `GET`).
    Data(Block<'a>),
}

/// Parses one reply line (without terminator).
pub fn parse_online_reply(line: &[u8]) -> Result<OnlineReply<'_>, usize> {
    let line = line.strip_suffix(b" ").unwrap_or(line);
    if line == b"?" {
        return Ok(OnlineReply::Ack);
    }
    let code = |digits: &[u8]| -> Result<u16, usize> {
        let text = core::str::from_utf8(digits).map_err(|_| 2usize)?;
        text.parse().map_err(|_| 2usize)
    };
    if let Some(rest) = line.strip_prefix(b"@W") {
        return code(rest).map(OnlineReply::Warning);
    }
    if let Some(rest) = line.strip_prefix(b"@E") {
        return code(rest).map(OnlineReply::Error);
    }
    match Block::parse(1, line) {
        Ok(Some(block)) => Ok(OnlineReply::Data(block)),
        Ok(None) => Err(0),
        Err(e) => Err(e.column),
    }
}

/// Timeouts, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OnlineTimeouts {
    /// Instant queries and acknowledgements.
    pub default_ms: u32,
    /// A measurement with distance.
    pub measure_ms: u32,
}

impl Default for OnlineTimeouts {
    fn default() -> Self {
        Self {
            default_ms: 3_000,
            measure_ms: 15_000,
        }
    }
}

/// A reply that must be data: `@E` refuses, `@W` warns, anything else is malformed.
fn data(line: &[u8]) -> Result<Block<'_>, ProtocolError<Infallible>> {
    match parse_online_reply(line) {
        Ok(OnlineReply::Data(block)) => Ok(block),
        Ok(OnlineReply::Error(code)) => Err(ProtocolError::Refused { code }),
        Ok(OnlineReply::Warning(code)) => Err(ProtocolError::Warning { code }),
        Ok(OnlineReply::Ack) => Err(ProtocolError::Malformed { offset: 0 }),
        Err(offset) => Err(ProtocolError::Malformed { offset }),
    }
}

/// The GSI Online operations, written once for the blocking and the async driver.
pub mod operations {
    use super::*;

    /// Identification: `GET/I/WI13` (instrument name), then `GET/I/WI12` (serial number).
    #[derive(Debug, Clone)]
    pub struct Identify {
        step: u8,
        timeout: Duration,
        name: heapless::String<48>,
        serial: heapless::String<48>,
    }

    /// See [`Identify`].
    pub fn identify(timeouts: &OnlineTimeouts) -> Identify {
        Identify {
            step: 0,
            timeout: Duration::from_millis(u64::from(timeouts.default_ms)),
            name: heapless::String::new(),
            serial: heapless::String::new(),
        }
    }

    impl LineOperation for Identify {
        type Output = InstrumentInfo;

        fn next_request(
            &mut self,
            out: &mut [u8],
        ) -> Result<Option<(usize, Duration)>, ProtocolError<Infallible>> {
            let command: &[u8] = match self.step {
                0 => b"GET/I/WI13\r\n",
                1 => b"GET/I/WI12\r\n",
                _ => return Ok(None),
            };
            out.get_mut(..command.len())
                .ok_or(ProtocolError::Malformed { offset: 0 })?
                .copy_from_slice(command);
            Ok(Some((command.len(), self.timeout)))
        }

        fn accept(&mut self, line: &[u8]) -> Result<(), ProtocolError<Infallible>> {
            let wi = if self.step == 0 { 13 } else { 12 };
            let block = data(line)?;
            let slot = if self.step == 0 {
                &mut self.name
            } else {
                &mut self.serial
            };
            if let Some(Value::Text(t)) = block.words().find(|w| w.wi == wi).and_then(|w| w.value())
            {
                for ch in t.chars() {
                    if slot.push(ch).is_err() {
                        break;
                    }
                }
            }
            self.step += 1;
            Ok(())
        }

        fn finish(
            self,
            _reply_time: Option<Instant>,
        ) -> Result<InstrumentInfo, ProtocolError<Infallible>> {
            Ok(InstrumentInfo::named(
                self.name,
                self.serial.parse().unwrap_or(0),
            ))
        }
    }

    /// `GET/M/WI21/WI22/WI31`: Hz, V and (when there is one) the slope distance.
    pub fn measure(timeouts: &OnlineTimeouts) -> SingleLine<Observation> {
        single_line(
            b"GET/M/WI21/WI22/WI31\r\n",
            timeouts.measure_ms,
            measurement,
            stamp_observation,
        )
    }

    fn measurement(line: &[u8]) -> Result<Observation, ProtocolError<Infallible>> {
        let (mut hz, mut v, mut sd) = (None, None, None);
        for w in data(line)?.words() {
            match (w.wi, w.value()) {
                (21, Some(Value::Angle(a))) => hz = Some(a),
                (22, Some(Value::Angle(a))) => v = Some(a),
                (31, Some(Value::Length(d))) if d > 0.0 => sd = Some(d),
                _ => {}
            }
        }
        let (Some(hz), Some(v)) = (hz, v) else {
            return Err(ProtocolError::Malformed { offset: 0 });
        };
        let quality = if sd.is_some() {
            Quality::Full
        } else {
            Quality::AnglesOnly
        };
        Ok(Observation {
            hz,
            v,
            sd,
            quality,
            instrument_time_ms: None,
            host_time_ms: None,
        })
    }

    /// `c`: clears (stops) a running measurement; acknowledged with `?`.
    pub fn abort(timeouts: &OnlineTimeouts) -> SingleLine<()> {
        single_line(b"c\r\n", timeouts.default_ms, acknowledged, |(), _| ())
    }

    fn acknowledged(line: &[u8]) -> Result<(), ProtocolError<Infallible>> {
        match parse_online_reply(line) {
            Ok(OnlineReply::Ack) => Ok(()),
            Ok(OnlineReply::Warning(code)) => Err(ProtocolError::Warning { code }),
            Ok(OnlineReply::Error(code)) => Err(ProtocolError::Refused { code }),
            Ok(OnlineReply::Data(_)) => Err(ProtocolError::Malformed { offset: 0 }),
            Err(offset) => Err(ProtocolError::Malformed { offset }),
        }
    }
}
