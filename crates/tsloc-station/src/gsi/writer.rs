//! Writing GSI-8 and GSI-16 blocks: words in the exact layout the reader expects
//! (`WI info sign data` and a blank), GSI-16 lines starting with `*`, CR LF at the end.

use core::f64::consts::PI;

use crate::gsi::word::{FOOT, UnitCode};

/// What one word carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WordValue<'a> {
    /// An angle in radians, written in `unit` (gon, degrees, DMS or mil).
    Angle {
        /// Radians.
        radians: f64,
        /// An angle unit code.
        unit: UnitCode,
    },
    /// A length in metres, written in `unit` (a metre or foot code).
    Length {
        /// Metres.
        metres: f64,
        /// A length unit code.
        unit: UnitCode,
    },
    /// Alphanumeric data, right-aligned and zero-padded.
    Text(&'a str),
    /// The `-----` placeholder.
    Missing,
}

/// One word to write.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WordSpec<'a> {
    /// Word index (11, 21, 531, …).
    pub wi: u16,
    /// Block number, for words 11 and 41.
    pub block: Option<u16>,
    /// Positions 4 and 5 (automatic index / compensator flag, input mode); `.` for none.
    pub flags: [u8; 2],
    /// The value.
    pub value: WordValue<'a>,
}

/// Why a block could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WriteError {
    /// The output buffer is too small.
    BufferTooSmall,
    /// Word `word` has a value that is NaN, too large for its digits, in the wrong kind of unit,
    /// or text that does not fit.
    BadValue {
        /// Zero-based index of the word in the block.
        word: usize,
    },
    /// Word `word` has an index above 999 or a block number above 9999.
    BadIndex {
        /// Zero-based index of the word in the block.
        word: usize,
    },
}

struct Out<'b> {
    buf: &'b mut [u8],
    len: usize,
}

impl Out<'_> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), WriteError> {
        let end = self.len + bytes.len();
        self.buf
            .get_mut(self.len..end)
            .ok_or(WriteError::BufferTooSmall)?
            .copy_from_slice(bytes);
        self.len = end;
        Ok(())
    }

    fn digits(&mut self, mut n: u64, width: usize) -> Result<(), WriteError> {
        let mut tmp = [b'0'; 20];
        for slot in tmp.iter_mut().rev().take(width) {
            *slot = b'0' + (n % 10) as u8;
            n /= 10;
        }
        self.put(tmp.get(20 - width..).ok_or(WriteError::BufferTooSmall)?)
    }
}

fn scaled(value: &WordValue<'_>) -> Option<(i64, u8)> {
    let (si, unit) = match *value {
        WordValue::Angle { radians, unit } if unit.is_angle() => (radians, unit),
        WordValue::Length { metres, unit } if !unit.is_angle() => (metres, unit),
        _ => return None,
    };
    if !si.is_finite() {
        return None;
    }
    let round = |x: f64| libm::round(x);
    let n = match unit {
        UnitCode::MetreMm => round(si * 1e3),
        UnitCode::FootThousandth => round(si / FOOT * 1e3),
        UnitCode::MetreTenthMm => round(si * 1e4),
        UnitCode::FootTenThousandth => round(si / FOOT * 1e4),
        UnitCode::MetreHundredthMm => round(si * 1e5),
        UnitCode::Gon => round(si * 200.0 / PI * 1e5),
        UnitCode::DecimalDegree => round(si * 180.0 / PI * 1e5),
        UnitCode::Mil => round(si * 3200.0 / PI * 1e4),
        UnitCode::Sexagesimal => {
            let tenths = round(libm::fabs(si) * 180.0 / PI * 36_000.0);
            let (deg, rest) = (libm::floor(tenths / 36_000.0), tenths % 36_000.0);
            let (min, sec_tenths) = (libm::floor(rest / 600.0), rest % 600.0);
            libm::copysign(deg * 100_000.0 + min * 1000.0 + sec_tenths, si)
        }
    };
    let code = unit.to_char();
    (libm::fabs(n) < 9.0e18).then_some((n as i64, code))
}

/// Writes one block (one line, CR LF included) into `out`; `wide` selects GSI-16.
pub fn write_block(
    words: &[WordSpec<'_>],
    wide: bool,
    out: &mut [u8],
) -> Result<usize, WriteError> {
    let width = if wide { 16 } else { 8 };
    let limit = if wide { 10u64.pow(16) } else { 10u64.pow(8) };
    let mut o = Out { buf: out, len: 0 };
    if wide {
        o.put(b"*")?;
    }
    for (i, w) in words.iter().enumerate() {
        match w.block {
            Some(block) if (w.wi == 11 || w.wi == 41) && block <= 9999 => {
                o.digits(u64::from(w.wi), 2)?;
                o.digits(u64::from(block), 4)?;
            }
            Some(_) => return Err(WriteError::BadIndex { word: i }),
            None if w.wi < 100 => {
                o.digits(u64::from(w.wi), 2)?;
                o.put(b".")?;
            }
            None if w.wi <= 999 => o.digits(u64::from(w.wi), 3)?,
            None => return Err(WriteError::BadIndex { word: i }),
        }
        if w.block.is_none() {
            o.put(&w.flags)?;
        }
        match w.value {
            WordValue::Text(t) => {
                if w.block.is_none() {
                    o.put(b".")?;
                }
                if t.len() > width || !t.bytes().all(|b| b.is_ascii_graphic()) {
                    return Err(WriteError::BadValue { word: i });
                }
                o.put(b"+")?;
                for _ in t.len()..width {
                    o.put(b"0")?;
                }
                o.put(t.as_bytes())?;
            }
            WordValue::Missing => {
                if w.block.is_none() {
                    o.put(b".")?;
                }
                o.put(b"+")?;
                o.digits(0, width - 5)?;
                o.put(b"-----")?;
            }
            value => {
                let (n, code) = scaled(&value).ok_or(WriteError::BadValue { word: i })?;
                if w.block.is_some() || n.unsigned_abs() >= limit {
                    return Err(WriteError::BadValue { word: i });
                }
                o.put(&[code, if n < 0 { b'-' } else { b'+' }])?;
                o.digits(n.unsigned_abs(), width)?;
            }
        }
        o.put(b" ")?;
    }
    o.put(b"\r\n")?;
    Ok(o.len)
}
