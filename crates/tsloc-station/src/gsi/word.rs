//! One GSI word: `WI(3) info(3) sign(1) data(8|16)`, decoded by its word index and unit code
//! into SI units (radians, metres) or text.

use core::f64::consts::PI;

/// One international foot, metres (GSI does not say which foot; US survey feet differ by 2 ppm).
pub const FOOT: f64 = 0.3048;

/// The unit code at position 6.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum UnitCode {
    /// 0: metre, last digit 1 mm.
    MetreMm,
    /// 1: feet, last digit 1/1000 ft.
    FootThousandth,
    /// 2: 400 gon, last digit 10⁻⁵ gon.
    Gon,
    /// 3: 360° decimal, last digit 10⁻⁵ °.
    DecimalDegree,
    /// 4: 360° sexagesimal DDDMMSSs (tenths of an arc second in the last digit).
    Sexagesimal,
    /// 5: 6400 mil, last digit 10⁻⁴ mil.
    Mil,
    /// 6: metre, last digit 0.1 mm.
    MetreTenthMm,
    /// 7: feet, last digit 1/10000 ft.
    FootTenThousandth,
    /// 8: metre, last digit 0.01 mm.
    MetreHundredthMm,
}

impl UnitCode {
    /// The code for the character at position 6, `None` for `.` or anything else.
    pub const fn from_char(c: u8) -> Option<Self> {
        Some(match c {
            b'0' => UnitCode::MetreMm,
            b'1' => UnitCode::FootThousandth,
            b'2' => UnitCode::Gon,
            b'3' => UnitCode::DecimalDegree,
            b'4' => UnitCode::Sexagesimal,
            b'5' => UnitCode::Mil,
            b'6' => UnitCode::MetreTenthMm,
            b'7' => UnitCode::FootTenThousandth,
            b'8' => UnitCode::MetreHundredthMm,
            _ => return None,
        })
    }

    /// The character written at position 6 for this code.
    pub const fn to_char(self) -> u8 {
        match self {
            UnitCode::MetreMm => b'0',
            UnitCode::FootThousandth => b'1',
            UnitCode::Gon => b'2',
            UnitCode::DecimalDegree => b'3',
            UnitCode::Sexagesimal => b'4',
            UnitCode::Mil => b'5',
            UnitCode::MetreTenthMm => b'6',
            UnitCode::FootTenThousandth => b'7',
            UnitCode::MetreHundredthMm => b'8',
        }
    }

    /// Whether the code scales an angle.
    pub const fn is_angle(self) -> bool {
        matches!(
            self,
            UnitCode::Gon | UnitCode::DecimalDegree | UnitCode::Sexagesimal | UnitCode::Mil
        )
    }

    /// The SI value of the signed integer `n` written in this unit (`None` for a malformed
    /// sexagesimal value).
    pub fn to_si(self, n: i64) -> Option<f64> {
        let v = n as f64;
        Some(match self {
            UnitCode::MetreMm => v * 1e-3,
            UnitCode::FootThousandth => v * 1e-3 * FOOT,
            UnitCode::Gon => v * 1e-5 * PI / 200.0,
            UnitCode::DecimalDegree => v * 1e-5 * PI / 180.0,
            UnitCode::Sexagesimal => {
                let a = n.unsigned_abs() % 100_000_000; // the last 8 digits: DDDMMSSs
                let (deg, min, tenths) = (a / 100_000, (a / 1000) % 100, a % 1000);
                if min >= 60 || tenths >= 600 {
                    return None;
                }
                let degrees = deg as f64 + min as f64 / 60.0 + tenths as f64 / 36_000.0;
                n.signum() as f64 * degrees * PI / 180.0
            }
            UnitCode::Mil => v * 1e-4 * PI / 3200.0,
            UnitCode::MetreTenthMm => v * 1e-4,
            UnitCode::FootTenThousandth => v * 1e-4 * FOOT,
            UnitCode::MetreHundredthMm => v * 1e-5,
        })
    }
}

/// What a word holds, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value<'a> {
    /// An angle, radians.
    Angle(f64),
    /// A length or coordinate, metres.
    Length(f64),
    /// A number without unit code (kept as written).
    Number(i64),
    /// Alphanumeric data (point ids, codes, remarks) with the zero padding removed; the raw field
    /// is [`Word::data`].
    Text(&'a str),
    /// A `-----` placeholder: no value.
    Missing,
    /// Word 51: atmospheric ppm and prism constant, millimetres.
    PpmPrism {
        /// Atmospheric correction, ppm.
        ppm: i64,
        /// Prism constant, millimetres.
        prism_mm: i64,
    },
}

/// One word of a block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Word<'a> {
    /// The word index (11, 21, 531, …).
    pub wi: u16,
    /// The block number of words 11 and 41 (positions 3–6), when written.
    pub block: Option<u16>,
    /// Positions 4–6 (automatic index, input mode, unit code).
    pub info: [u8; 3],
    /// `-1` or `+1`.
    pub sign: i8,
    /// The 8 or 16 data characters.
    pub data: &'a [u8],
    /// The whole word as on the wire.
    pub raw: &'a [u8],
}

/// Words whose data is alphanumeric.
fn is_text(wi: u16) -> bool {
    matches!(wi, 11 | 12 | 13 | 16 | 41..=49 | 71..=79)
}

/// Words that hold angles (scaled by an angle unit code).
fn is_angle(wi: u16) -> bool {
    matches!(wi, 21 | 22 | 25)
}

impl<'a> Word<'a> {
    /// The unit code at position 6.
    pub fn unit(&self) -> Option<UnitCode> {
        UnitCode::from_char(self.info[2])
    }

    /// The decoded value, or `None` when the data does not fit the word's type.
    pub fn value(&self) -> Option<Value<'a>> {
        if self.data.ends_with(b"-----") {
            return Some(Value::Missing);
        }
        if is_text(self.wi) {
            let text = core::str::from_utf8(self.data).ok()?;
            let trimmed = text.trim_start_matches('0');
            return Some(Value::Text(if trimmed.is_empty() && !text.is_empty() {
                "0"
            } else {
                trimmed
            }));
        }
        if self.wi == 51 {
            // "00000008+0000000": ppm, then a signed prism constant.
            let split = self.data.iter().position(|b| *b == b'+' || *b == b'-')?;
            let ppm = parse_digits(self.data.get(..split)?)? * i64::from(self.sign);
            let prism_sign = if self.data.get(split) == Some(&b'-') {
                -1
            } else {
                1
            };
            let prism_mm = parse_digits(self.data.get(split + 1..)?)? * prism_sign;
            return Some(Value::PpmPrism { ppm, prism_mm });
        }
        let n = parse_digits(self.data)? * i64::from(self.sign);
        match self.unit() {
            Some(u) if u.is_angle() || is_angle(self.wi) => {
                u.to_si(n).filter(|_| u.is_angle()).map(Value::Angle)
            }
            Some(u) => u.to_si(n).map(Value::Length),
            None => Some(Value::Number(n)),
        }
    }
}

fn parse_digits(d: &[u8]) -> Option<i64> {
    if d.is_empty() || !d.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(d).ok()?.parse().ok()
}

/// Why a word could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WordError {
    /// The word has neither the GSI-8 (15) nor the GSI-16 (23) length.
    Length,
    /// The word index is not two or three digits.
    WordIndex,
    /// Position 7 is not `+` or `-`.
    Sign,
}

/// Parses one word (without its separating blank); `wide` selects GSI-16.
pub fn parse_word(raw: &[u8], wide: bool) -> Result<Word<'_>, WordError> {
    let data_len = if wide { 16 } else { 8 };
    if raw.len() != 7 + data_len {
        return Err(WordError::Length);
    }
    let head = raw.get(..6).ok_or(WordError::Length)?;
    let digit = |i: usize| {
        head.get(i)
            .filter(|b| b.is_ascii_digit())
            .map(|b| u16::from(b - b'0'))
    };
    let (d0, d1) = (
        digit(0).ok_or(WordError::WordIndex)?,
        digit(1).ok_or(WordError::WordIndex)?,
    );
    let two = d0 * 10 + d1;
    let (wi, block) = if (two == 11 || two == 41) && (2..6).all(|i| digit(i).is_some()) {
        let block = (2..6).filter_map(digit).fold(0u16, |acc, d| acc * 10 + d);
        (two, Some(block))
    } else {
        match head.get(2) {
            Some(b'.') => (two, None),
            Some(_) => (two * 10 + digit(2).ok_or(WordError::WordIndex)?, None),
            None => return Err(WordError::WordIndex),
        }
    };
    let sign = match raw.get(6) {
        Some(b'+') => 1,
        Some(b'-') => -1,
        _ => return Err(WordError::Sign),
    };
    let info = [head[3], head[4], head[5]];
    Ok(Word {
        wi,
        block,
        info,
        sign,
        data: raw.get(7..).ok_or(WordError::Length)?,
        raw,
    })
}
