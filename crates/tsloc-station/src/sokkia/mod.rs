//! Sokkia SET measurement protocol: the host sends DC1 (0x11); the instrument answers
//! `<SD mm> <V dddmmss> <Hz dddmmss>`, followed, when the instrument's checksum output is on, by
//! `<ck>`: the byte sum of everything before it (the blank included) mod 256, as two hex digits.
//! `E` in a field marks an error.
//!
//! Known answer (reference §6.2): `0002624 0941455 0244103 88` = 2.624 m, V 94°14'55",
//! Hz 24°41'03"; edm-arch's live driver reads the three-field form without a checksum. The
//! request is a bare DC1 by default, as edm-arch sends it; DC1 CR LF is an option. The codec
//! and the measurement operation are here, the shells in [`blocking`] and `asynch`.

use core::convert::Infallible;

use crate::link::{ProtocolError, SingleLine, single_line, stamp_observation};
use crate::station::{InstrumentInfo, Observation, Quality};

#[cfg(feature = "async")]
pub mod asynch;
pub mod blocking;

pub use blocking::SokkiaSet;

/// The measurement request: a bare DC1.
pub const MEASURE_REQUEST: &[u8] = b"\x11";

/// How the measurement request is framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RequestFraming {
    /// DC1 alone (edm-arch's driver; the default).
    #[default]
    BareDc1,
    /// DC1 CR LF, for interfaces that wait for a line end.
    Dc1CrLf,
}

impl RequestFraming {
    /// The request bytes.
    pub const fn bytes(self) -> &'static [u8] {
        match self {
            RequestFraming::BareDc1 => MEASURE_REQUEST,
            RequestFraming::Dc1CrLf => b"\x11\r\n",
        }
    }
}

/// The byte sum of `text` mod 256.
pub fn checksum(text: &[u8]) -> u8 {
    text.iter().fold(0u8, |acc, b| acc.wrapping_add(*b))
}

/// Why a SET reply could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SetReplyError {
    /// Not four blank-separated fields, or a field not numeric; at this byte.
    Malformed {
        /// Zero-based byte offset.
        offset: usize,
    },
    /// The instrument reported an error (`E` in a field).
    InstrumentError,
    /// The checksum does not match.
    Checksum {
        /// On the wire.
        received: u8,
        /// Of the text.
        computed: u8,
    },
}

/// Parses a SET reply into an observation (angles in radians, distance in metres): three
/// fields, or four when the instrument appends its checksum, which is then checked.
pub fn parse_set_reply(line: &[u8]) -> Result<Observation, SetReplyError> {
    let line = line.strip_suffix(b" ").unwrap_or(line);
    let fields_on_line = line.split(|b| *b == b' ').filter(|f| !f.is_empty()).count();
    let text = if fields_on_line == 4 {
        let ck_start = line
            .iter()
            .rposition(|b| *b == b' ')
            .ok_or(SetReplyError::Malformed { offset: 0 })?
            + 1;
        let (text, ck) = (
            line.get(..ck_start).unwrap_or(&[]),
            line.get(ck_start..).unwrap_or(&[]),
        );
        if text.contains(&b'E') {
            return Err(SetReplyError::InstrumentError);
        }
        let received = core::str::from_utf8(ck)
            .ok()
            .filter(|s| s.len() == 2)
            .and_then(|s| u8::from_str_radix(s, 16).ok())
            .ok_or(SetReplyError::Malformed { offset: ck_start })?;
        let computed = checksum(text);
        if received != computed {
            return Err(SetReplyError::Checksum { received, computed });
        }
        text
    } else {
        if line.contains(&b'E') {
            return Err(SetReplyError::InstrumentError);
        }
        line
    };
    let mut fields = [(0usize, &b""[..]); 3];
    let mut count = 0;
    let mut offset = 0;
    for field in text.split(|b| *b == b' ') {
        if !field.is_empty() {
            if let Some(slot) = fields.get_mut(count) {
                *slot = (offset, field);
            }
            count += 1;
        }
        offset += field.len() + 1;
    }
    if count != 3 {
        return Err(SetReplyError::Malformed { offset: 0 });
    }
    let number = |(offset, f): (usize, &[u8])| -> Result<u64, SetReplyError> {
        let bad = SetReplyError::Malformed { offset };
        if f.is_empty() || !f.iter().all(u8::is_ascii_digit) {
            return Err(bad);
        }
        core::str::from_utf8(f)
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or(bad)
    };
    let dms = |field: (usize, &[u8])| -> Result<f64, SetReplyError> {
        let n = number(field)?;
        let (d, m, s) = (n / 10_000, (n / 100) % 100, n % 100);
        if m >= 60 || s >= 60 {
            return Err(SetReplyError::Malformed { offset: field.0 });
        }
        Ok((d as f64 + m as f64 / 60.0 + s as f64 / 3600.0) * core::f64::consts::PI / 180.0)
    };
    let sd = number(fields[0])? as f64 * 1e-3;
    let v = dms(fields[1])?;
    let hz = dms(fields[2])?;
    Ok(Observation {
        hz,
        v,
        sd: (sd > 0.0).then_some(sd),
        quality: Quality::Full,
        instrument_time_ms: None,
        host_time_ms: None,
    })
}

/// What a Sokkia SET reports as its identity: the request set has no identification command,
/// and the name says so.
pub fn unidentified() -> InstrumentInfo {
    let mut name = heapless::String::new();
    let _ = name.push_str("Sokkia SET (not identified)");
    InstrumentInfo::named(name, 0)
}

/// One measurement: the request (framed as configured) and its reply line, written once for
/// the blocking and the async driver.
pub fn measure(framing: RequestFraming, timeout_ms: u32) -> SingleLine<Observation> {
    single_line(framing.bytes(), timeout_ms, measurement, stamp_observation)
}

fn measurement(line: &[u8]) -> Result<Observation, ProtocolError<Infallible>> {
    parse_set_reply(line).map_err(|e| match e {
        SetReplyError::Malformed { offset } => ProtocolError::Malformed { offset },
        SetReplyError::InstrumentError => ProtocolError::Refused { code: 0 },
        SetReplyError::Checksum { received, computed } => ProtocolError::Checksum {
            received: u16::from(received),
            computed: u16::from(computed),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_answer_from_the_reference() {
        assert_eq!(checksum(b"0002624 0941455 0244103 "), 0x88);
        let o = parse_set_reply(b"0002624 0941455 0244103 88").unwrap();
        assert_eq!(o.sd, Some(2.624));
        let deg = |d: f64, m: f64, s: f64| (d + m / 60.0 + s / 3600.0).to_radians();
        assert!((o.v - deg(94.0, 14.0, 55.0)).abs() < 1e-12);
        assert!((o.hz - deg(24.0, 41.0, 3.0)).abs() < 1e-12);
    }

    #[test]
    fn the_three_field_reply_without_a_checksum_reads_too() {
        // The instrument's checksum output switched off: edm-arch reads exactly three fields.
        for line in [&b"0002624 0941455 0244103"[..], b"0002624 0941455 0244103 "] {
            let o = parse_set_reply(line).unwrap();
            assert_eq!(o.sd, Some(2.624));
            let with = parse_set_reply(b"0002624 0941455 0244103 88").unwrap();
            assert_eq!((o.hz, o.v), (with.hz, with.v));
        }
        assert_eq!(
            parse_set_reply(b"0002624 E E"),
            Err(SetReplyError::InstrumentError)
        );
        assert_eq!(
            parse_set_reply(b"0002624 0941455"),
            Err(SetReplyError::Malformed { offset: 0 })
        );
    }

    #[test]
    fn bad_replies_are_typed() {
        assert_eq!(
            parse_set_reply(b"0002624 0941455 0244103 89"),
            Err(SetReplyError::Checksum {
                received: 0x89,
                computed: 0x88
            })
        );
        assert_eq!(
            parse_set_reply(b"0002624 E E 12"),
            Err(SetReplyError::InstrumentError)
        );
        assert_eq!(
            parse_set_reply(b"garbage"),
            Err(SetReplyError::Malformed { offset: 0 })
        );
        assert_eq!(
            parse_set_reply(b"0002624 0947055 0244103 8a"),
            Err(SetReplyError::Malformed { offset: 8 })
        );
        assert!(parse_set_reply(b"").is_err());
    }
}
