//! Sokkia SET measurement protocol: the host sends DC1 (0x11); the instrument answers
//! `<SD mm> <V dddmmss> <Hz dddmmss>`, followed, when the instrument's checksum output is on, by
//! `<ck>`: the byte sum of everything before it (the blank included) mod 256, as two hex digits.
//! `E` in a field marks an error.
//!
//! Known answer (reference §6.2): `0002624 0941455 0244103 88` = 2.624 m, V 94°14'55",
//! Hz 24°41'03"; edm-arch's live driver reads the three-field form without a checksum. The
//! request is a bare DC1 by default, as edm-arch sends it; DC1 CR LF is an option.
//!
//! The protocol is described, not coded: [`crate::described::sokkia_set`] is its description,
//! read and driven by the generic driver of [`crate::described`]; this module keeps the names
//! its users know (the shells in [`blocking`] and `asynch`).

use crate::described::{self, ChecksumAlgorithm, RecordError, checksum_of, parse_record};
use crate::station::{InstrumentInfo, Observation};

#[cfg(feature = "async")]
pub mod asynch;
pub mod blocking;

pub use blocking::SokkiaSet;

pub use crate::described::{MEASURE_REQUEST, RequestFraming};

/// The byte sum of `text` mod 256.
pub fn checksum(text: &[u8]) -> u8 {
    checksum_of(ChecksumAlgorithm::ByteSum, text)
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
    let description = described::sokkia_set(RequestFraming::BareDc1);
    parse_record(&description, line).map_err(|e| match e {
        RecordError::Malformed { offset } => SetReplyError::Malformed { offset },
        RecordError::InstrumentError => SetReplyError::InstrumentError,
        // Two hex digits: both fit a byte.
        RecordError::Checksum { received, computed } => SetReplyError::Checksum {
            received: received as u8,
            computed: computed as u8,
        },
    })
}

/// What a Sokkia SET reports as its identity: the request set has no identification command,
/// and the name says so.
pub fn unidentified() -> InstrumentInfo {
    described::blocking::unidentified(&described::sokkia_set(RequestFraming::BareDc1))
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
