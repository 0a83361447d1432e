//! Reading a described instrument from a TOML file: every key checked while it is read (an
//! unknown key, a wrong type, a value out of range or too long for the no_std description is a
//! [`DescriptionError`] naming the key), then the whole description validated
//! ([`Description::validate`]). The format is in `docs/stations.md`; the built-in descriptions
//! are in `descriptions/` beside the crate, in this format.

extern crate std;

use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use toml::{Table, Value};

use crate::described::{
    Check, Checksum, ChecksumAlgorithm, ChecksumText, Command, Description, Field, FieldLayout,
    Format, Framing, MAX_CHECKS, MAX_COMMANDS, MAX_FIELDS, MAX_PREFIXES, Measure, Parity, Presence,
    Quantity, RecordLayout, SerialSettings, Unit,
};
use crate::framer::Terminator;

/// Why a description file was refused: the key (dotted, with indices: `record.fields[1].width`)
/// and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DescriptionError {
    /// The key.
    pub key: String,
    /// What is wrong.
    pub problem: String,
}

impl core::fmt::Display for DescriptionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}", self.problem)
        } else {
            write!(f, "{}: {}", self.key, self.problem)
        }
    }
}

impl std::error::Error for DescriptionError {}

fn error(key: &str, problem: impl Into<String>) -> DescriptionError {
    DescriptionError {
        key: key.into(),
        problem: problem.into(),
    }
}

/// One table being read: its keys are taken one by one, and whatever is left is unknown.
struct Section {
    path: String,
    table: Table,
}

impl Section {
    fn new(path: &str, table: Table) -> Self {
        Self {
            path: path.into(),
            table,
        }
    }

    fn key(&self, name: &str) -> String {
        if self.path.is_empty() {
            name.into()
        } else {
            format!("{}.{name}", self.path)
        }
    }

    fn take(&mut self, name: &str) -> Option<Value> {
        self.table.remove(name)
    }

    fn required(&mut self, name: &str) -> Result<Value, DescriptionError> {
        self.take(name)
            .ok_or_else(|| error(&self.key(name), "missing"))
    }

    fn table(&mut self, name: &str) -> Result<Section, DescriptionError> {
        let key = self.key(name);
        match self.required(name)? {
            Value::Table(t) => Ok(Section::new(&key, t)),
            other => Err(error(
                &key,
                format!("must be a table, not {}", other.type_str()),
            )),
        }
    }

    fn optional_table(&mut self, name: &str) -> Result<Option<Section>, DescriptionError> {
        if self.table.contains_key(name) {
            self.table(name).map(Some)
        } else {
            Ok(None)
        }
    }

    fn string(&mut self, name: &str) -> Result<Option<String>, DescriptionError> {
        let key = self.key(name);
        match self.take(name) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(other) => Err(error(
                &key,
                format!("must be a string, not {}", other.type_str()),
            )),
        }
    }

    fn integer(
        &mut self,
        name: &str,
        range: core::ops::RangeInclusive<i64>,
    ) -> Result<Option<i64>, DescriptionError> {
        let key = self.key(name);
        match self.take(name) {
            None => Ok(None),
            Some(Value::Integer(i)) if range.contains(&i) => Ok(Some(i)),
            Some(Value::Integer(i)) => Err(error(
                &key,
                format!("{i} is out of range ({} to {})", range.start(), range.end()),
            )),
            Some(other) => Err(error(
                &key,
                format!("must be an integer, not {}", other.type_str()),
            )),
        }
    }

    fn boolean(&mut self, name: &str) -> Result<Option<bool>, DescriptionError> {
        let key = self.key(name);
        match self.take(name) {
            None => Ok(None),
            Some(Value::Boolean(b)) => Ok(Some(b)),
            Some(other) => Err(error(
                &key,
                format!("must be true or false, not {}", other.type_str()),
            )),
        }
    }

    fn float(&mut self, name: &str) -> Result<Option<f64>, DescriptionError> {
        let key = self.key(name);
        match self.take(name) {
            None => Ok(None),
            Some(Value::Float(f)) => Ok(Some(f)),
            Some(Value::Integer(i)) => Ok(Some(i as f64)),
            Some(other) => Err(error(
                &key,
                format!("must be a number, not {}", other.type_str()),
            )),
        }
    }

    fn choice<T: Copy>(
        &mut self,
        name: &str,
        choices: &[(&str, T)],
    ) -> Result<Option<T>, DescriptionError> {
        let key = self.key(name);
        let Some(text) = self.string(name)? else {
            return Ok(None);
        };
        choices
            .iter()
            .find(|(n, _)| *n == text)
            .map(|(_, v)| Some(*v))
            .ok_or_else(|| {
                let names: Vec<&str> = choices.iter().map(|(n, _)| *n).collect();
                error(&key, format!("{text:?} is not one of {}", names.join(", ")))
            })
    }

    fn bytes<const N: usize>(
        &mut self,
        name: &str,
    ) -> Result<Option<heapless::Vec<u8, N>>, DescriptionError> {
        let key = self.key(name);
        self.string(name)?.map(|s| bytes_of(&key, &s)).transpose()
    }

    /// Refuses the keys nobody took.
    fn finish(self) -> Result<(), DescriptionError> {
        match self.table.keys().next() {
            Some(name) => Err(error(&self.key(name), "unknown key")),
            None => Ok(()),
        }
    }
}

fn bytes_of<const N: usize>(
    key: &str,
    text: &str,
) -> Result<heapless::Vec<u8, N>, DescriptionError> {
    if !text.is_ascii() {
        return Err(error(key, "must be ASCII (control characters as \\u0003)"));
    }
    heapless::Vec::from_slice(text.as_bytes())
        .map_err(|_| error(key, format!("longer than {N} bytes")))
}

/// Reads a description from the text of a TOML file.
pub fn parse_description(text: &str) -> Result<Description, DescriptionError> {
    let table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| error("", e.message().to_string()))?;
    let mut top = Section::new("", table);
    let name = top
        .string("name")?
        .ok_or_else(|| error("name", "missing"))?;
    let name = heapless::String::try_from(name.as_str())
        .map_err(|_| error("name", "longer than 40 bytes"))?;
    let serial = read_serial(top.table("serial")?)?;
    let framing = read_framing(top.table("framing")?)?;
    let checksum = match top.optional_table("checksum")? {
        Some(section) => read_checksum(section)?,
        None => Checksum {
            algorithm: ChecksumAlgorithm::None,
            text: ChecksumText::Decimal,
            digits: 0,
            on_requests: false,
            on_records: Presence::Required,
        },
    };
    let measure = read_measure(top.table("measure")?)?;
    let record = read_record(top.table("record")?)?;
    top.finish()?;
    let description = Description {
        name,
        serial,
        framing,
        checksum,
        measure,
        record,
    };
    description
        .validate()
        .map_err(|e| error(e.key, e.problem))?;
    Ok(description)
}

fn read_serial(mut s: Section) -> Result<SerialSettings, DescriptionError> {
    let baud = s.integer("baud", 1..=4_000_000)?;
    let data_bits = s.integer("data_bits", 5..=8)?;
    let parity = s.choice(
        "parity",
        &[
            ("none", Parity::None),
            ("even", Parity::Even),
            ("odd", Parity::Odd),
        ],
    )?;
    let stop_bits = s.integer("stop_bits", 1..=2)?;
    s.finish()?;
    let default = SerialSettings::eight_n_one(9600);
    Ok(SerialSettings {
        baud: baud.map_or(default.baud, |b| b as u32),
        data_bits: data_bits.map_or(default.data_bits, |b| b as u8),
        parity: parity.unwrap_or(default.parity),
        stop_bits: stop_bits.map_or(default.stop_bits, |b| b as u8),
    })
}

fn read_framing(mut s: Section) -> Result<Framing, DescriptionError> {
    let key = s.key("terminator");
    let terminator = match s.string("terminator")?.as_deref() {
        None | Some("line") => Terminator::LineEnd,
        Some(t) if t.len() == 1 && t.is_ascii() => Terminator::Byte(t.as_bytes()[0]),
        Some(_) => return Err(error(&key, "must be \"line\" or one ASCII character")),
    };
    let framing = Framing {
        terminator,
        request_end: s
            .bytes::<{ crate::described::MAX_FRAME_BYTES }>("request_end")?
            .unwrap_or_default(),
        ack: s.bytes("ack")?,
        nak: s.bytes("nak")?,
        host_ack: s.bytes("host_ack")?,
        ack_timeout_ms: s
            .integer("ack_timeout_ms", 1..=600_000)?
            .map_or(2_000, |t| t as u32),
        retries: s.integer("retries", 0..=10)?.map_or(0, |r| r as u8),
    };
    s.finish()?;
    Ok(framing)
}

fn read_checksum(mut s: Section) -> Result<Checksum, DescriptionError> {
    let algorithm = s
        .choice(
            "algorithm",
            &[
                ("none", ChecksumAlgorithm::None),
                ("sum", ChecksumAlgorithm::ByteSum),
                ("xor", ChecksumAlgorithm::Xor),
            ],
        )?
        .ok_or_else(|| error("checksum.algorithm", "missing"))?;
    let text = s
        .choice(
            "text",
            &[
                ("decimal", ChecksumText::Decimal),
                ("hex", ChecksumText::Hex),
            ],
        )?
        .unwrap_or(ChecksumText::Decimal);
    let default_digits = match text {
        ChecksumText::Decimal => 3,
        ChecksumText::Hex => 2,
    };
    let checksum = Checksum {
        algorithm,
        text,
        digits: s
            .integer("digits", 1..=3)?
            .map_or(default_digits, |d| d as u8),
        on_requests: s.boolean("on_requests")?.unwrap_or(false),
        on_records: s
            .choice(
                "on_records",
                &[
                    ("required", Presence::Required),
                    ("optional", Presence::Optional),
                ],
            )?
            .unwrap_or(Presence::Required),
    };
    s.finish()?;
    Ok(checksum)
}

fn read_measure(mut s: Section) -> Result<Measure, DescriptionError> {
    let key = s.key("commands");
    let Value::Array(list) = s.required("commands")? else {
        return Err(error(&key, "must be a list of strings"));
    };
    let mut commands: heapless::Vec<Command, MAX_COMMANDS> = heapless::Vec::new();
    for (i, value) in list.into_iter().enumerate() {
        let key = format!("{key}[{i}]");
        let Value::String(text) = value else {
            return Err(error(&key, "must be a string"));
        };
        commands
            .push(bytes_of(&key, &text)?)
            .map_err(|_| error(&key, format!("more than {MAX_COMMANDS} commands")))?;
    }
    let measure = Measure {
        commands,
        timeout_ms: s
            .integer("timeout_ms", 1..=600_000)?
            .map_or(10_000, |t| t as u32),
    };
    s.finish()?;
    Ok(measure)
}

fn read_record(mut s: Section) -> Result<RecordLayout, DescriptionError> {
    let layout = s
        .choice("layout", &[("fixed", false), ("separated", true)])?
        .ok_or_else(|| error("record.layout", "missing"))?;
    let separator = s.bytes::<1>("separator")?;
    let layout = match (layout, separator) {
        (false, None) => FieldLayout::Fixed,
        (false, Some(_)) => return Err(error("record.separator", "only for a separated layout")),
        (true, Some(sep)) if sep.len() == 1 => FieldLayout::Separated(sep[0]),
        (true, _) => return Err(error("record.separator", "one character is needed")),
    };
    let prefixes: heapless::Vec<u8, MAX_PREFIXES> = s.bytes("prefixes")?.unwrap_or_default();
    let key = s.key("error_marker");
    let error_marker = match s.string("error_marker")? {
        None => None,
        Some(m) if m.len() == 1 && m.is_ascii() => Some(m.as_bytes()[0]),
        Some(_) => return Err(error(&key, "must be one ASCII character")),
    };
    let fields = read_fields(&mut s, layout)?;
    let checks = read_checks(&mut s)?;
    s.finish()?;
    Ok(RecordLayout {
        layout,
        prefixes,
        error_marker,
        fields,
        checks,
    })
}

fn tables(s: &mut Section, name: &str, required: bool) -> Result<Vec<Section>, DescriptionError> {
    let key = s.key(name);
    let list = match s.take(name) {
        None if required => return Err(error(&key, "missing")),
        None => return Ok(Vec::new()),
        Some(Value::Array(list)) => list,
        Some(_) => return Err(error(&key, "must be a list of tables")),
    };
    list.into_iter()
        .enumerate()
        .map(|(i, value)| {
            let key = format!("{key}[{i}]");
            match value {
                Value::Table(t) => Ok(Section::new(&key, t)),
                _ => Err(error(&key, "must be a table")),
            }
        })
        .collect()
}

fn read_fields(
    s: &mut Section,
    layout: FieldLayout,
) -> Result<heapless::Vec<Field, MAX_FIELDS>, DescriptionError> {
    let quantities: Vec<(&str, Quantity)> = Quantity::ALL.iter().map(|q| (q.name(), *q)).collect();
    let mut fields = heapless::Vec::new();
    for mut f in tables(s, "fields", true)? {
        let quantity = f
            .choice("quantity", &quantities)?
            .ok_or_else(|| error(&f.key("quantity"), "missing"))?;
        let at = f
            .integer("at", 0..=511)?
            .ok_or_else(|| error(&f.key("at"), "missing"))? as u16;
        let width = f.integer("width", 1..=64)?;
        if layout == FieldLayout::Fixed && width.is_none() {
            return Err(error(&f.key("width"), "missing (a fixed layout needs it)"));
        }
        let format_key = f.key("format");
        let format = match f.string("format")?.as_deref() {
            Some("dms") => Format::Dms,
            Some("number") => {
                let unit = f
                    .choice(
                        "unit",
                        &[
                            ("m", Unit::Metre),
                            ("deg", Unit::Degree),
                            ("gon", Unit::Gon),
                            ("rad", Unit::Radian),
                        ],
                    )?
                    .ok_or_else(|| error(&f.key("unit"), "missing (a number needs it)"))?;
                let scale = f.float("scale")?.unwrap_or(1.0);
                Format::Number { unit, scale }
            }
            Some(other) => {
                return Err(error(
                    &format_key,
                    format!("{other:?} is not one of dms, number"),
                ));
            }
            None => return Err(error(&format_key, "missing")),
        };
        let key = f.path.clone();
        f.finish()?;
        fields
            .push(Field {
                quantity,
                at,
                width: width.map_or(0, |w| w as u16),
                format,
            })
            .map_err(|_| error(&key, format!("more than {MAX_FIELDS} fields")))?;
    }
    Ok(fields)
}

fn read_checks(s: &mut Section) -> Result<heapless::Vec<Check, MAX_CHECKS>, DescriptionError> {
    let mut checks = heapless::Vec::new();
    for mut c in tables(s, "checks", false)? {
        let at = c
            .integer("at", 0..=511)?
            .ok_or_else(|| error(&c.key("at"), "missing"))? as u16;
        let expect_key = c.key("expect");
        let expect = match c.string("expect")? {
            Some(e) if e.len() == 1 && e.is_ascii() => e.as_bytes()[0],
            Some(_) => return Err(error(&expect_key, "must be one ASCII character")),
            None => return Err(error(&expect_key, "missing")),
        };
        let key = c.path.clone();
        c.finish()?;
        checks
            .push(Check { at, expect })
            .map_err(|_| error(&key, format!("more than {MAX_CHECKS} checks")))?;
    }
    Ok(checks)
}
