//! Line-based ASCII instruments described instead of coded: a [`Description`] says how the
//! instrument frames its messages (terminator, acknowledgements, retries), which checksum it
//! uses (none, byte sum, XOR; its digits and text form), which commands make a measurement and
//! where each quantity sits in the record it answers; one generic driver
//! ([`blocking::Described`], and with feature `async` `asynch::Described`) turns it into a
//! `TotalStation`. Sokkia SET ([`sokkia_set`]) and Topcon GTS ([`topcon_gts`]) are built in;
//! others come from a TOML file (`tsloc_station::host::description`, feature `std`).
//!
//! Sans-IO like the other protocols: [`record::parse_record`] is a pure function over a
//! record's bytes, [`operation::Measurement`] the exchange as a [`crate::link::LineOperation`].

#[cfg(feature = "async")]
pub mod asynch;
pub mod blocking;
mod builtin;
pub mod operation;
pub mod record;

pub use blocking::Described;
pub use builtin::{
    MEASURE_REQUEST, RequestFraming, SOKKIA_MEASURE_TIMEOUT_MS, sokkia_set, topcon_gts,
};
pub use operation::Measurement;
pub use record::{RecordError, checksum_of, parse_record};

use crate::framer::Terminator;
pub use crate::serial::{Parity, SerialSettings};

/// Most commands one measurement sends.
pub const MAX_COMMANDS: usize = 4;
/// Longest command, bytes (its checksum and request end not counted).
pub const MAX_COMMAND: usize = 16;
/// Longest acknowledgement, request end or host acknowledgement, bytes.
pub const MAX_FRAME_BYTES: usize = 8;
/// Most fields a record is read for.
pub const MAX_FIELDS: usize = 6;
/// Most fixed characters a record is checked for.
pub const MAX_CHECKS: usize = 4;
/// Most record prefixes accepted.
pub const MAX_PREFIXES: usize = 4;

/// A short byte string of a description (an acknowledgement, a request end).
pub type Bytes = heapless::Vec<u8, MAX_FRAME_BYTES>;
/// One command of a measurement.
pub type Command = heapless::Vec<u8, MAX_COMMAND>;

/// A line-based ASCII instrument, described.
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    /// The instrument's name (what `identify` reports, with "(not identified)").
    pub name: heapless::String<40>,
    /// The serial settings it ships with.
    pub serial: SerialSettings,
    /// How messages are framed.
    pub framing: Framing,
    /// The checksum on requests and records.
    pub checksum: Checksum,
    /// The commands of one measurement.
    pub measure: Measure,
    /// Where each quantity sits in the record.
    pub record: RecordLayout,
}

/// How messages are framed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Framing {
    /// What ends the instrument's messages.
    pub terminator: Terminator,
    /// Bytes appended to every command after its checksum (ETX, CR LF, or nothing).
    pub request_end: Bytes,
    /// The instrument's acknowledgement of a command (without its terminator); `None` when
    /// it acknowledges nothing and answers the last command with the record itself.
    pub ack: Option<Bytes>,
    /// The instrument's refusal of a garbled command (without its terminator), which the
    /// command is sent again for; `None` when it has none.
    pub nak: Option<Bytes>,
    /// What the host sends after every record (its terminator included); `None` when nothing.
    pub host_ack: Option<Bytes>,
    /// How long an acknowledgement may take, milliseconds.
    pub ack_timeout_ms: u32,
    /// How often a command that got no acknowledgement (or a refusal) is sent again.
    pub retries: u8,
}

/// The checksum on requests and records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Checksum {
    /// How it is computed over the bytes before it.
    pub algorithm: ChecksumAlgorithm,
    /// How it is written.
    pub text: ChecksumText,
    /// How many characters it takes (zero-padded).
    pub digits: u8,
    /// Whether commands carry it too (after the command, before the request end).
    pub on_requests: bool,
    /// Whether a record must carry it.
    pub on_records: Presence,
}

/// How a checksum is computed over the bytes before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ChecksumAlgorithm {
    /// No checksum.
    None,
    /// The byte sum mod 256 (Sokkia SET).
    ByteSum,
    /// The XOR of the bytes (Topcon GTS's BCC).
    Xor,
}

/// How a checksum is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ChecksumText {
    /// Decimal digits (`088`).
    Decimal,
    /// Hexadecimal digits, either case on input, upper case on output (`8A`).
    Hex,
}

/// Whether a record carries its checksum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Presence {
    /// Always: a record without it is malformed.
    Required,
    /// When the instrument's checksum output is on: a separated record with one field more
    /// than described carries it in that field (Sokkia SET).
    Optional,
}

/// The commands of one measurement.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Measure {
    /// Sent in order, each acknowledged when the framing has an acknowledgement; the record
    /// answers the last.
    pub commands: heapless::Vec<Command, MAX_COMMANDS>,
    /// How long the record may take after the last command, milliseconds.
    pub timeout_ms: u32,
}

/// Where each quantity sits in a record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordLayout {
    /// How fields are found.
    pub layout: FieldLayout,
    /// The record's first byte must be one of these (none: anything).
    pub prefixes: heapless::Vec<u8, MAX_PREFIXES>,
    /// A byte that, anywhere in the record's text, means the instrument reports an error.
    pub error_marker: Option<u8>,
    /// The quantities read.
    pub fields: heapless::Vec<Field, MAX_FIELDS>,
    /// Fixed characters (unit letters) the record must have.
    pub checks: heapless::Vec<Check, MAX_CHECKS>,
}

/// How a record's fields are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FieldLayout {
    /// At fixed byte offsets ([`Field::at`], [`Field::width`]).
    Fixed,
    /// Split on this byte, empty fields skipped; [`Field::at`] is the field's index.
    Separated(u8),
}

/// One quantity of a record.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Field {
    /// What it is.
    pub quantity: Quantity,
    /// Its byte offset (fixed layout) or index (separated layout).
    pub at: u16,
    /// Its width in bytes (fixed layout; ignored when separated).
    pub width: u16,
    /// How it is written.
    pub format: Format,
}

/// What a field is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Quantity {
    /// Slope distance.
    SlopeDistance,
    /// Zenith angle.
    Zenith,
    /// Horizontal direction.
    Horizontal,
    /// Northing of the target from the instrument (coordinate records).
    North,
    /// Easting.
    East,
    /// Height.
    Height,
}

impl Quantity {
    /// Its name in description files.
    pub const fn name(self) -> &'static str {
        match self {
            Quantity::SlopeDistance => "slope_distance",
            Quantity::Zenith => "zenith",
            Quantity::Horizontal => "horizontal",
            Quantity::North => "north",
            Quantity::East => "east",
            Quantity::Height => "height",
        }
    }

    /// Every quantity.
    pub const ALL: [Quantity; 6] = [
        Quantity::SlopeDistance,
        Quantity::Zenith,
        Quantity::Horizontal,
        Quantity::North,
        Quantity::East,
        Quantity::Height,
    ];

    /// Whether it is an angle.
    pub const fn is_angle(self) -> bool {
        matches!(self, Quantity::Zenith | Quantity::Horizontal)
    }
}

/// How a field is written.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Format {
    /// Degrees, minutes and seconds as one integer `dddmmss` (an angle; at most seven digits,
    /// under 360°).
    Dms,
    /// A whole number with an optional sign (a count: no decimal point), times `scale`, in
    /// `unit`.
    Number {
        /// The unit after scaling.
        unit: Unit,
        /// What one count of the field is in `unit` (0.001 for millimetres as metres).
        scale: f64,
    },
}

/// A field's unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Unit {
    /// Metres (a length).
    Metre,
    /// Degrees (an angle).
    Degree,
    /// Gon (an angle).
    Gon,
    /// Radians (an angle).
    Radian,
}

impl Unit {
    /// Whether it measures an angle.
    pub const fn is_angle(self) -> bool {
        !matches!(self, Unit::Metre)
    }

    /// One of it in SI units (metres or radians).
    pub const fn to_si(self) -> f64 {
        match self {
            Unit::Metre | Unit::Radian => 1.0,
            Unit::Degree => core::f64::consts::PI / 180.0,
            Unit::Gon => core::f64::consts::PI / 200.0,
        }
    }
}

/// A fixed character a record must have (a unit letter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Check {
    /// Its byte offset.
    pub at: u16,
    /// The byte.
    pub expect: u8,
}

/// Why a description cannot drive an instrument: the key and what is wrong with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Invalid {
    /// The key in the description file (`record.fields`, `checksum.digits`, …).
    pub key: &'static str,
    /// What is wrong.
    pub problem: &'static str,
}

impl core::fmt::Display for Invalid {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.key, self.problem)
    }
}

impl Description {
    /// Whether the description can drive an instrument: every rule a file could break, each
    /// naming its key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let invalid = |key, problem| Err(Invalid { key, problem });
        let s = &self.serial;
        if s.baud == 0 {
            return invalid("serial.baud", "must be above 0");
        }
        if !(5..=8).contains(&s.data_bits) {
            return invalid("serial.data_bits", "must be 5 to 8");
        }
        if !(1..=2).contains(&s.stop_bits) {
            return invalid("serial.stop_bits", "must be 1 or 2");
        }
        if self.framing.ack.is_some() && self.framing.ack_timeout_ms == 0 {
            return invalid("framing.ack_timeout_ms", "must be above 0 with an ack");
        }
        if let Terminator::Byte(end) = self.framing.terminator {
            for (key, bytes) in [
                ("framing.ack", &self.framing.ack),
                ("framing.nak", &self.framing.nak),
            ] {
                if bytes.as_ref().is_some_and(|b| b.contains(&end)) {
                    return invalid(key, "must not contain the terminator");
                }
            }
        }
        if self.framing.ack.is_some() && self.framing.ack == self.framing.nak {
            return invalid("framing.nak", "must differ from the ack");
        }
        if self.framing.ack.is_none() && (self.framing.nak.is_some() || self.framing.retries > 0) {
            return invalid(
                "framing.nak",
                "a refusal or retries need an ack to wait for",
            );
        }
        let line_end = |b: &u8| *b == b'\r' || *b == b'\n';
        for (key, bytes) in [
            ("framing.ack", &self.framing.ack),
            ("framing.nak", &self.framing.nak),
        ] {
            let Some(bytes) = bytes else { continue };
            let never_framed = match self.framing.terminator {
                // A line end inside would end the line there.
                Terminator::LineEnd => bytes.iter().any(line_end),
                // The framer skips CR and LF before a message's first byte.
                Terminator::Byte(_) => bytes.first().is_none_or(line_end),
            };
            if never_framed {
                return invalid(key, "can never be read as one message with this terminator");
            }
        }
        self.validate_checksum()?;
        if self.measure.commands.is_empty() {
            return invalid("measure.commands", "at least one command is needed");
        }
        if self.measure.commands.iter().any(|c| c.is_empty()) {
            return invalid("measure.commands", "a command must not be empty");
        }
        if self.measure.timeout_ms == 0 {
            return invalid("measure.timeout_ms", "must be above 0");
        }
        self.validate_record()
    }

    fn validate_checksum(&self) -> Result<(), Invalid> {
        let c = &self.checksum;
        let invalid = |key, problem| Err(Invalid { key, problem });
        if c.algorithm == ChecksumAlgorithm::None {
            if c.on_requests {
                return invalid("checksum.on_requests", "needs a checksum algorithm");
            }
            return Ok(());
        }
        let fits = match c.text {
            ChecksumText::Decimal => c.digits >= 3,
            ChecksumText::Hex => c.digits >= 2,
        };
        if c.digits == 0 || c.digits > 3 || !fits {
            return invalid(
                "checksum.digits",
                "a checksum of 0-255 takes 3 decimal or 2 hex digits (at most 3)",
            );
        }
        if c.on_records == Presence::Optional
            && !matches!(self.record.layout, FieldLayout::Separated(_))
        {
            return invalid(
                "checksum.on_records",
                "an optional checksum needs a separated record layout",
            );
        }
        Ok(())
    }

    fn validate_record(&self) -> Result<(), Invalid> {
        let r = &self.record;
        let invalid = |key, problem| Err(Invalid { key, problem });
        let has = |q: Quantity| r.fields.iter().filter(|f| f.quantity == q).count();
        if Quantity::ALL.iter().any(|&q| has(q) > 1) {
            return invalid("record.fields", "a quantity is given twice");
        }
        let polar = has(Quantity::Zenith) + has(Quantity::Horizontal);
        let coordinates = has(Quantity::North) + has(Quantity::East) + has(Quantity::Height);
        match (polar, coordinates, has(Quantity::SlopeDistance)) {
            (2, 0, _) | (0, 3, 0) => {}
            _ => {
                return invalid(
                    "record.fields",
                    "give zenith and horizontal (and slope_distance), or north, east and height",
                );
            }
        }
        for f in &r.fields {
            match f.format {
                Format::Dms if !f.quantity.is_angle() => {
                    return invalid("record.fields", "dms is a format for angles");
                }
                Format::Number { unit, scale } => {
                    if unit.is_angle() != f.quantity.is_angle() {
                        return invalid("record.fields", "the unit does not fit the quantity");
                    }
                    if !(scale.is_finite() && scale > 0.0) {
                        return invalid("record.fields", "scale must be finite and above 0");
                    }
                }
                Format::Dms => {}
            }
            if r.layout == FieldLayout::Fixed && f.width == 0 {
                return invalid("record.fields", "a fixed field needs a width above 0");
            }
        }
        if let FieldLayout::Separated(sep) = r.layout {
            let mut indices = r.fields.iter().map(|f| f.at);
            let count = r.fields.len() as u16;
            if indices.any(|i| i >= count) {
                return invalid(
                    "record.fields",
                    "separated fields are numbered 0 to one less than their count",
                );
            }
            if sep.is_ascii_digit() || Some(sep) == r.error_marker {
                return invalid(
                    "record.separator",
                    "must not be a digit or the error marker",
                );
            }
        }
        if r.error_marker
            .is_some_and(|m| m.is_ascii_digit() || m == b'+' || m == b'-')
        {
            return invalid("record.error_marker", "must not be a digit or a sign");
        }
        Ok(())
    }
}

impl Description {
    /// Appends `command` as it goes on the wire to `out`: the command, its checksum where
    /// requests carry one, the request end.
    pub(crate) fn encode_command<const N: usize>(
        &self,
        command: &[u8],
        out: &mut heapless::Vec<u8, N>,
    ) -> Result<(), ()> {
        out.extend_from_slice(command).map_err(|_| ())?;
        if self.checksum.on_requests {
            write_checksum(&self.checksum, command, out)?;
        }
        out.extend_from_slice(&self.framing.request_end)
            .map_err(|_| ())
    }
}

/// Appends a checksum of `text` as `checksum` writes it to `out`.
pub(crate) fn write_checksum<const N: usize>(
    checksum: &Checksum,
    text: &[u8],
    out: &mut heapless::Vec<u8, N>,
) -> Result<(), ()> {
    let value = checksum_of(checksum.algorithm, text);
    let digits = usize::from(checksum.digits);
    let radix: u32 = match checksum.text {
        ChecksumText::Decimal => 10,
        ChecksumText::Hex => 16,
    };
    let mut buf = [b'0'; 3];
    let mut rest = u32::from(value);
    for slot in buf.iter_mut().take(digits).rev() {
        let digit = (rest % radix) as u8;
        *slot = if digit < 10 {
            b'0' + digit
        } else {
            b'A' + digit - 10
        };
        rest /= radix;
    }
    out.extend_from_slice(buf.get(..digits).ok_or(())?)
        .map_err(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_descriptions_are_valid() {
        assert_eq!(sokkia_set(RequestFraming::BareDc1).validate(), Ok(()));
        assert_eq!(sokkia_set(RequestFraming::Dc1CrLf).validate(), Ok(()));
        assert_eq!(topcon_gts().validate(), Ok(()));
    }

    #[test]
    fn a_bad_description_names_its_key() {
        let mut d = topcon_gts();
        d.checksum.digits = 2;
        assert_eq!(d.validate().unwrap_err().key, "checksum.digits");
        let mut d = topcon_gts();
        d.record.fields.pop();
        assert_eq!(d.validate().unwrap_err().key, "record.fields");
        let mut d = topcon_gts();
        d.measure.commands.clear();
        assert_eq!(d.validate().unwrap_err().key, "measure.commands");
        let mut d = topcon_gts();
        d.checksum.on_records = Presence::Optional;
        assert_eq!(d.validate().unwrap_err().key, "checksum.on_records");
        let mut d = sokkia_set(RequestFraming::BareDc1);
        d.record.fields[0].format = Format::Dms;
        assert_eq!(d.validate().unwrap_err().key, "record.fields");
    }

    #[test]
    fn checksums_are_written_as_described() {
        let topcon = topcon_gts().checksum;
        let mut out: heapless::Vec<u8, 8> = heapless::Vec::new();
        write_checksum(&topcon, b"Z64", &mut out).unwrap();
        assert_eq!(&out[..], b"088");
        out.clear();
        write_checksum(&topcon, b"C", &mut out).unwrap();
        assert_eq!(&out[..], b"067");
        let sokkia = sokkia_set(RequestFraming::BareDc1).checksum;
        out.clear();
        write_checksum(&sokkia, b"0002624 0941455 0244103 ", &mut out).unwrap();
        assert_eq!(&out[..], b"88");
    }
}
