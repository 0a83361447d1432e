//! GSI Online: the serial command set of older Leica TPS (`GET/M/WI21/WI22/WI31`, `?`,
//! `@Wnnn`, `@Ennn`, `c`). No transaction ids, no checksums: one request at a time.

use embedded_io::{Read, Write};

use crate::geocom::Quality;
use crate::gsi::block::Block;
use crate::gsi::word::Value;
use crate::link::{LineLink, ProtocolError, SetTimeout};
use crate::station::{HostClock, InstrumentInfo, Observation, TotalStation};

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

/// A GSI Online instrument on a transport.
#[derive(Debug)]
pub struct GsiOnline<T> {
    link: LineLink<T>,
    timeouts: OnlineTimeouts,
}

impl<T, E> GsiOnline<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io`.
    pub fn new(io: T, timeouts: OnlineTimeouts) -> Self {
        Self {
            link: LineLink::new(io),
            timeouts,
        }
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.link.into_inner()
    }

    /// Time-stamps every measurement with `clock` when its reply arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.link.set_clock(clock);
    }

    /// Sends `command` (CR LF added) and reads the reply; `@E` is an error, `@W` is returned.
    pub fn exchange<R>(
        &mut self,
        command: &[u8],
        timeout_ms: u32,
        read: impl FnOnce(OnlineReply<'_>) -> Result<R, ProtocolError<E>>,
    ) -> Result<R, ProtocolError<E>> {
        let mut out = [0u8; 128];
        let n = command.len();
        let frame = out
            .get_mut(..n + 2)
            .ok_or(ProtocolError::Malformed { offset: 0 })?;
        frame
            .get_mut(..n)
            .ok_or(ProtocolError::Malformed { offset: 0 })?
            .copy_from_slice(command);
        frame
            .get_mut(n..)
            .ok_or(ProtocolError::Malformed { offset: 0 })?
            .copy_from_slice(b"\r\n");
        self.link.send(frame, timeout_ms)?;
        let line = self.link.read_line()?;
        match parse_online_reply(line) {
            Ok(OnlineReply::Error(code)) => Err(ProtocolError::Refused { code }),
            Ok(reply) => read(reply),
            Err(offset) => Err(ProtocolError::Malformed { offset }),
        }
    }

    fn text_word(&mut self, wi: u16) -> Result<heapless::String<48>, ProtocolError<E>> {
        let mut command: heapless::String<16> = heapless::String::new();
        let _ = core::fmt::write(&mut command, format_args!("GET/I/WI{wi}"));
        self.exchange(
            command.as_bytes(),
            self.timeouts.default_ms,
            |reply| match reply {
                OnlineReply::Data(block) => {
                    let mut s = heapless::String::new();
                    if let Some(Value::Text(t)) =
                        block.words().find(|w| w.wi == wi).and_then(|w| w.value())
                    {
                        for ch in t.chars() {
                            if s.push(ch).is_err() {
                                break;
                            }
                        }
                    }
                    Ok(s)
                }
                OnlineReply::Warning(code) => Err(ProtocolError::Warning { code }),
                _ => Err(ProtocolError::Malformed { offset: 0 }),
            },
        )
    }
}

impl<T, E> TotalStation for GsiOnline<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = ProtocolError<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        let name = self.text_word(13)?;
        let serial = self.text_word(12)?;
        Ok(InstrumentInfo::named(name, serial.parse().unwrap_or(0)))
    }

    crate::link::no_motion!();

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        let observation =
            self.exchange(b"GET/M/WI21/WI22/WI31", self.timeouts.measure_ms, |reply| {
                let OnlineReply::Data(block) = reply else {
                    return Err(match reply {
                        OnlineReply::Warning(code) => ProtocolError::Warning { code },
                        _ => ProtocolError::Malformed { offset: 0 },
                    });
                };
                let (mut hz, mut v, mut sd) = (None, None, None);
                for w in block.words() {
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
            })?;
        Ok(Observation {
            host_time_ms: self.link.line_time(),
            ..observation
        })
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        self.exchange(b"c", self.timeouts.default_ms, |reply| match reply {
            OnlineReply::Ack => Ok(()),
            OnlineReply::Warning(code) => Err(ProtocolError::Warning { code }),
            _ => Err(ProtocolError::Malformed { offset: 0 }),
        })
    }
}
