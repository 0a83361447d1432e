//! The built-in descriptions, each from its public sources (reference §6): Sokkia SET and
//! Topcon GTS. The same descriptions are in `descriptions/*.toml` beside the crate, and a test
//! holds the files to these.

use super::{
    Check, Checksum, ChecksumAlgorithm, ChecksumText, Description, Field, FieldLayout, Format,
    Framing, Measure, Parity, Presence, Quantity, RecordLayout, SerialSettings, Unit,
};
use crate::framer::Terminator;

/// The Sokkia SET measurement request: a bare DC1.
pub const MEASURE_REQUEST: &[u8] = b"\x11";

/// How the Sokkia SET measurement request is framed.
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

/// A Sokkia measurement takes seconds: its record is waited for this long at least.
pub const SOKKIA_MEASURE_TIMEOUT_MS: u32 = 10_000;

fn bytes<const N: usize>(text: &[u8]) -> heapless::Vec<u8, N> {
    heapless::Vec::from_slice(text).unwrap_or_default()
}

fn field(quantity: Quantity, at: u16, width: u16, format: Format) -> Field {
    Field {
        quantity,
        at,
        width,
        format,
    }
}

/// A length in millimetres, as metres.
const MILLIMETRES: Format = Format::Number {
    unit: Unit::Metre,
    scale: 0.001,
};

fn name(text: &str) -> heapless::String<40> {
    let mut name = heapless::String::new();
    let _ = name.push_str(text);
    name
}

/// Sokkia SET (edm-arch's live driver; reference §6.2): the host sends DC1 (bare, or with CR LF
/// as `framing` says); the instrument answers `<SD mm> <V dddmmss> <Hz dddmmss>`, with a fourth
/// field when its checksum output is on: the byte sum of everything before it (the blank
/// included) mod 256 as two hex digits. `E` in a field is an error. No acknowledgements. The
/// serial settings are the common 9600 8N1: the sources give none.
pub fn sokkia_set(framing: RequestFraming) -> Description {
    let request_end: &[u8] = match framing {
        RequestFraming::BareDc1 => b"",
        RequestFraming::Dc1CrLf => b"\r\n",
    };
    let mut commands = heapless::Vec::new();
    let _ = commands.push(bytes(b"\x11"));
    let mut fields = heapless::Vec::new();
    let _ = fields.push(field(Quantity::SlopeDistance, 0, 0, MILLIMETRES));
    let _ = fields.push(field(Quantity::Zenith, 1, 0, Format::Dms));
    let _ = fields.push(field(Quantity::Horizontal, 2, 0, Format::Dms));
    Description {
        name: name("Sokkia SET"),
        serial: SerialSettings::eight_n_one(9600),
        framing: Framing {
            terminator: Terminator::LineEnd,
            request_end: bytes(request_end),
            ack: None,
            nak: None,
            host_ack: None,
            // The file format's default; no acknowledgement is awaited.
            ack_timeout_ms: 2_000,
            retries: 0,
        },
        checksum: Checksum {
            algorithm: ChecksumAlgorithm::ByteSum,
            text: ChecksumText::Hex,
            digits: 2,
            on_requests: false,
            on_records: Presence::Optional,
        },
        measure: Measure {
            commands,
            timeout_ms: SOKKIA_MEASURE_TIMEOUT_MS,
        },
        record: RecordLayout {
            layout: FieldLayout::Separated(b' '),
            prefixes: heapless::Vec::new(),
            error_marker: Some(b'E'),
            fields,
            checks: heapless::Vec::new(),
        },
    }
}

/// Topcon GTS (GTS-300 series; shootpoints-web-api's `gts_300_series.py` and edm-arch's
/// Topcon driver; reference §6.1): 1200 baud 7E1; every message ends in ETX; commands carry a
/// BCC, the XOR of their characters as three decimal digits (`Z34` → `Z34093`, `C` → `C067`);
/// the instrument acknowledges each command with `ACK 006 ETX`, and the host acknowledges each
/// record the same way. A measurement is slope mode (`Z34`) then measure (`C`); the record
/// `?+00041951m0860312+1035120d+00041852t60+00+00103` (or one starting with `R`, which
/// edm-arch reads alike) has the slope distance in mm at 1..10
/// (unit letter `m` at 10), V at 11..18 and Hz at 19..26 as `dddmmss` (unit letter `d` at 26),
/// and its BCC in the last three digits. No refusal code is documented: a command that is not
/// acknowledged within 2 s (shootpoints' wait) fails.
pub fn topcon_gts() -> Description {
    let mut commands = heapless::Vec::new();
    let _ = commands.push(bytes(b"Z34"));
    let _ = commands.push(bytes(b"C"));
    let mut fields = heapless::Vec::new();
    let _ = fields.push(field(Quantity::SlopeDistance, 1, 9, MILLIMETRES));
    let _ = fields.push(field(Quantity::Zenith, 11, 7, Format::Dms));
    let _ = fields.push(field(Quantity::Horizontal, 19, 7, Format::Dms));
    let mut checks = heapless::Vec::new();
    let _ = checks.push(Check {
        at: 10,
        expect: b'm',
    });
    let _ = checks.push(Check {
        at: 26,
        expect: b'd',
    });
    Description {
        name: name("Topcon GTS"),
        serial: SerialSettings {
            baud: 1200,
            data_bits: 7,
            parity: Parity::Even,
            stop_bits: 1,
        },
        framing: Framing {
            terminator: Terminator::Byte(0x03),
            request_end: bytes(b"\x03"),
            ack: Some(bytes(b"\x06006")),
            nak: None,
            host_ack: Some(bytes(b"\x06006\x03")),
            ack_timeout_ms: 2_000,
            retries: 0,
        },
        checksum: Checksum {
            algorithm: ChecksumAlgorithm::Xor,
            text: ChecksumText::Decimal,
            digits: 3,
            on_requests: true,
            on_records: Presence::Required,
        },
        measure: Measure {
            commands,
            timeout_ms: 10_000,
        },
        record: RecordLayout {
            layout: FieldLayout::Fixed,
            // edm-arch reads `R` records with the same layout.
            prefixes: bytes(b"?R"),
            error_marker: None,
            fields,
            checks,
        },
    }
}
