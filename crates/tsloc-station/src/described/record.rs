//! Reading a described instrument's record: a pure function from the record's bytes (without
//! its terminator) to an [`Observation`], or a [`RecordError`] that says where it went wrong.

use super::{
    ChecksumAlgorithm, ChecksumText, Description, FieldLayout, Format, Presence, Quantity,
};
use crate::station::{Observation, Quality};

/// Why a record could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RecordError {
    /// Not the described layout (a missing field, a wrong prefix or unit letter, a field that
    /// is not a number, minutes or seconds of 60 and more); at this byte.
    Malformed {
        /// Zero-based byte offset.
        offset: usize,
    },
    /// The instrument reported an error (its error marker in the record).
    InstrumentError,
    /// The checksum does not match.
    Checksum {
        /// On the wire.
        received: u16,
        /// Of the text.
        computed: u16,
    },
}

/// The checksum of `text` by `algorithm` (0 for none).
pub fn checksum_of(algorithm: ChecksumAlgorithm, text: &[u8]) -> u8 {
    match algorithm {
        ChecksumAlgorithm::None => 0,
        ChecksumAlgorithm::ByteSum => text.iter().fold(0u8, |acc, b| acc.wrapping_add(*b)),
        ChecksumAlgorithm::Xor => text.iter().fold(0u8, |acc, b| acc ^ b),
    }
}

/// The fields of a separated record: each with its byte offset, empty ones skipped.
fn separated(text: &[u8], sep: u8) -> impl Iterator<Item = (usize, &[u8])> {
    let mut offset = 0;
    text.split(move |b| *b == sep).filter_map(move |field| {
        let at = offset;
        offset += field.len() + 1;
        (!field.is_empty()).then_some((at, field))
    })
}

/// A record split at its checksum: the text the checksum covers, and where the checksum starts
/// with its bytes (`None` when the record carries none).
type Split<'a> = (&'a [u8], Option<(usize, &'a [u8])>);

/// Splits the checksum off a record.
fn split_checksum<'a>(d: &Description, line: &'a [u8]) -> Result<Split<'a>, RecordError> {
    let c = &d.checksum;
    if c.algorithm == ChecksumAlgorithm::None {
        return Ok((line, None));
    }
    let digits = usize::from(c.digits);
    match (c.on_records, d.record.layout) {
        (Presence::Optional, FieldLayout::Separated(sep)) => {
            if separated(line, sep).count() != d.record.fields.len() + 1 {
                return Ok((line, None));
            }
            let start = line
                .iter()
                .rposition(|b| *b == sep)
                .ok_or(RecordError::Malformed { offset: 0 })?
                + 1;
            let (text, ck) = line.split_at_checked(start).unwrap_or((line, &[]));
            Ok((text, Some((start, ck))))
        }
        _ => {
            let start = line
                .len()
                .checked_sub(digits)
                .ok_or(RecordError::Malformed { offset: 0 })?;
            let (text, ck) = line.split_at_checked(start).unwrap_or((line, &[]));
            Ok((text, Some((start, ck))))
        }
    }
}

/// Whether a line has the record's shape (its field count, with or without the checksum, or
/// its prefix): only then is its error marker the instrument's error, not a byte of noise.
fn shaped_as_a_record(d: &Description, line: &[u8]) -> bool {
    match d.record.layout {
        FieldLayout::Separated(sep) => {
            let count = separated(line, sep).count();
            let n = d.record.fields.len();
            count == n || count == n + 1
        }
        FieldLayout::Fixed => {
            d.record.prefixes.is_empty()
                || line.first().is_some_and(|b| d.record.prefixes.contains(b))
        }
    }
}

/// The checksum's value as written, when it is exactly the described digits.
fn read_checksum(d: &Description, ck: &[u8]) -> Option<u16> {
    let radix = match d.checksum.text {
        ChecksumText::Decimal => 10,
        ChecksumText::Hex => 16,
    };
    let text = core::str::from_utf8(ck).ok()?;
    if text.len() != usize::from(d.checksum.digits) || !text.chars().all(|c| c.is_digit(radix)) {
        return None;
    }
    u16::from_str_radix(text, radix).ok()
}

/// A whole number with an optional sign (`+00041951`, `0002624`): the instruments described
/// write counts of a unit (mm, 0.1 mm), never a decimal point, so one is malformed rather than
/// a value a thousand times off.
fn number(field: &[u8]) -> Option<f64> {
    let (negative, digits) = match field.split_first() {
        Some((b'-', rest)) => (true, rest),
        Some((b'+', rest)) => (false, rest),
        _ => (false, field),
    };
    if digits.is_empty() || digits.len() > 18 || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let value = digits
        .iter()
        .fold(0u64, |acc, d| acc * 10 + u64::from(d - b'0')) as f64;
    Some(if negative { -value } else { value })
}

/// `dddmmss` (at most seven digits, under 360°) as radians.
fn dms(field: &[u8]) -> Option<f64> {
    if field.is_empty() || field.len() > 7 || !field.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let n = field
        .iter()
        .fold(0u64, |acc, d| acc * 10 + u64::from(d - b'0'));
    let (d, m, s) = (n / 10_000, (n / 100) % 100, n % 100);
    if d >= 360 || m >= 60 || s >= 60 {
        return None;
    }
    Some((d as f64 + m as f64 / 60.0 + s as f64 / 3600.0) * core::f64::consts::PI / 180.0)
}

/// Reads one record as `d` describes it (without its terminator). The checks run in this
/// order: the checksum split off, the error marker, the checksum, the prefix, the fixed
/// characters, the fields.
pub fn parse_record(d: &Description, record: &[u8]) -> Result<Observation, RecordError> {
    let r = &d.record;
    let mut line = record;
    if let FieldLayout::Separated(sep) = r.layout {
        while let Some(rest) = line.strip_suffix(&[sep]) {
            line = rest;
        }
    }
    let (text, checksum) = split_checksum(d, line)?;
    if r.error_marker.is_some_and(|m| text.contains(&m)) && shaped_as_a_record(d, line) {
        return Err(RecordError::InstrumentError);
    }
    if let Some((start, ck)) = checksum {
        let received = read_checksum(d, ck).ok_or(RecordError::Malformed { offset: start })?;
        let computed = u16::from(checksum_of(d.checksum.algorithm, text));
        if received != computed {
            return Err(RecordError::Checksum { received, computed });
        }
    }
    if !r.prefixes.is_empty() && !text.first().is_some_and(|b| r.prefixes.contains(b)) {
        return Err(RecordError::Malformed { offset: 0 });
    }
    for check in &r.checks {
        let at = usize::from(check.at);
        if text.get(at) != Some(&check.expect) {
            return Err(RecordError::Malformed { offset: at });
        }
    }
    let mut values = [None::<f64>; Quantity::ALL.len()];
    let mut read = |quantity: Quantity, at: usize, field: &[u8], format: Format| {
        let value = match format {
            Format::Dms => dms(field),
            Format::Number { unit, scale } => number(field).map(|n| n * scale * unit.to_si()),
        }
        .ok_or(RecordError::Malformed { offset: at })?;
        // A distance is never negative: a sign there is a garbled record, not "no distance".
        if quantity == Quantity::SlopeDistance && value.is_sign_negative() {
            return Err(RecordError::Malformed { offset: at });
        }
        if let Some(slot) = values.get_mut(quantity as usize) {
            *slot = Some(value);
        }
        Ok(())
    };
    match r.layout {
        FieldLayout::Fixed => {
            for f in &r.fields {
                let at = usize::from(f.at);
                let field = at
                    .checked_add(usize::from(f.width))
                    .and_then(|end| text.get(at..end))
                    .ok_or(RecordError::Malformed { offset: at })?;
                read(f.quantity, at, field, f.format)?;
            }
        }
        FieldLayout::Separated(sep) => {
            let mut fields: heapless::Vec<(usize, &[u8]), { super::MAX_FIELDS }> =
                heapless::Vec::new();
            for field in separated(text, sep) {
                fields
                    .push(field)
                    .map_err(|_| RecordError::Malformed { offset: field.0 })?;
            }
            if fields.len() != r.fields.len() {
                return Err(RecordError::Malformed { offset: 0 });
            }
            for f in &r.fields {
                let (at, field) = fields
                    .get(usize::from(f.at))
                    .copied()
                    .ok_or(RecordError::Malformed { offset: 0 })?;
                read(f.quantity, at, field, f.format)?;
            }
        }
    }
    observation(&values).ok_or(RecordError::Malformed { offset: 0 })
}

/// The observation from the quantities read (polar, or coordinates turned into polar about
/// the instrument: the instrument's own station coordinates and heights must be zero).
fn observation(values: &[Option<f64>; Quantity::ALL.len()]) -> Option<Observation> {
    let get = |q: Quantity| values.get(q as usize).copied().flatten();
    let (hz, v, sd) = match (get(Quantity::Zenith), get(Quantity::Horizontal)) {
        (Some(v), Some(hz)) => (hz, v, get(Quantity::SlopeDistance)),
        _ => {
            let (n, e, h) = (
                get(Quantity::North)?,
                get(Quantity::East)?,
                get(Quantity::Height)?,
            );
            let hd = libm::hypot(n, e);
            let hz = within_a_turn(libm::atan2(e, n));
            (hz, libm::atan2(hd, h), Some(libm::hypot(hd, h)))
        }
    };
    let sd = sd.filter(|sd| *sd > 0.0);
    Some(Observation {
        hz,
        v,
        sd,
        quality: if sd.is_some() {
            Quality::Full
        } else {
            Quality::AnglesOnly
        },
        instrument_time_ms: None,
        host_time_ms: None,
    })
}

/// `angle` in [0, 2π).
fn within_a_turn(angle: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    let r = angle - tau * libm::floor(angle / tau);
    if r >= tau { 0.0 } else { r }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use crate::described::RequestFraming;
    use crate::described::{sokkia_set, topcon_gts};

    fn deg(d: f64, m: f64, s: f64) -> f64 {
        (d + m / 60.0 + s / 3600.0).to_radians()
    }

    #[test]
    fn topcon_slope_records_from_two_independent_sources() {
        let d = topcon_gts();
        // edm-arch's example record.
        let o = parse_record(&d, b"?+00041951m0860312+1035120d+00041852t60+00+00103").unwrap();
        assert_eq!(o.sd, Some(41.951));
        assert!((o.v - deg(86.0, 3.0, 12.0)).abs() < 1e-12);
        assert!((o.hz - deg(103.0, 51.0, 20.0)).abs() < 1e-12);
        // A public Android survey app's recorded GTS-602 reply (repository not identified),
        // BCC 096.
        let o = parse_record(&d, b"?+00001060m0905356+3545105d+00001060t60+00+00096").unwrap();
        assert_eq!(o.sd, Some(1.06));
        assert!((o.hz - deg(354.0, 51.0, 5.0)).abs() < 1e-12);
    }

    #[test]
    fn bad_topcon_records_are_typed() {
        let d = topcon_gts();
        assert_eq!(
            parse_record(&d, b"?+00041951m0860312+1035120d+00041852t60+00+00104"),
            Err(RecordError::Checksum {
                received: 104,
                computed: 103
            })
        );
        // Feet instead of metres: the unit letter is checked (BCC recomputed for the text).
        let text = b"?+00041951f0860312+1035120d+00041852t60+00+00";
        let mut record = text.to_vec();
        let bcc = checksum_of(ChecksumAlgorithm::Xor, text);
        record.extend_from_slice(std::format!("{bcc:03}").as_bytes());
        assert_eq!(
            parse_record(&d, &record),
            Err(RecordError::Malformed { offset: 10 })
        );
        assert_eq!(
            parse_record(&d, b"?+0"),
            Err(RecordError::Malformed { offset: 0 })
        );
        assert_eq!(
            parse_record(&d, b"ab"),
            Err(RecordError::Malformed { offset: 0 })
        );
        assert!(parse_record(&d, b"").is_err());
    }

    #[test]
    fn coordinate_records_turn_into_polar() {
        let mut d = topcon_gts();
        let field = |quantity, at| crate::described::Field {
            quantity,
            at,
            width: 11,
            format: Format::Number {
                unit: crate::described::Unit::Metre,
                scale: 1e-4,
            },
        };
        d.record.fields.clear();
        for (q, at) in [
            (Quantity::North, 1),
            (Quantity::East, 12),
            (Quantity::Height, 23),
        ] {
            d.record.fields.push(field(q, at)).unwrap();
        }
        d.record.checks.clear();
        d.record
            .checks
            .push(crate::described::Check {
                at: 34,
                expect: b'm',
            })
            .unwrap();
        d.record.prefixes = heapless::Vec::from_slice(b"/").unwrap();
        assert_eq!(d.validate(), Ok(()));
        let text = b"/+0000030000+0000040000-0000000000m";
        let mut record = text.to_vec();
        let bcc = checksum_of(ChecksumAlgorithm::Xor, text);
        record.extend_from_slice(std::format!("{bcc:03}").as_bytes());
        let o = parse_record(&d, &record).unwrap();
        assert!((o.sd.unwrap() - 5.0).abs() < 1e-12);
        assert!((o.hz - libm::atan2(4.0, 3.0)).abs() < 1e-12);
        assert!((o.v - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn sokkia_records_read_as_the_coded_driver_did() {
        let d = sokkia_set(RequestFraming::BareDc1);
        let o = parse_record(&d, b"0002624 0941455 0244103 88").unwrap();
        assert_eq!(o.sd, Some(2.624));
        assert_eq!(
            parse_record(&d, b"0002624 0947055 0244103 8a"),
            Err(RecordError::Malformed { offset: 8 })
        );
        assert_eq!(
            parse_record(&d, b"0002624 E E 12"),
            Err(RecordError::InstrumentError)
        );
    }
}
