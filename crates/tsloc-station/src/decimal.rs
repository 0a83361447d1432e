//! Exact decimal text for the doubles GeoCOM and the trace files carry, with 128-bit integers
//! instead of core's float formatting and parsing (whose tables — Grisu, Dragon, the 128-bit
//! powers of five — are about 25 KB of firmware flash).
//!
//! * [`write_fixed`] writes a double rounded to a number of decimals exactly as `{:.*}` does
//!   (the exact binary value, rounded half to even), for magnitudes below 2⁷⁸ ≈ 3·10²³.
//! * [`parse_decimal`] reads `[+-]digits[.digits][(e|E)[+-]digits]` into the nearest double
//!   (half to even), as `str::parse::<f64>` does, for up to 38 significant digits, at most 31
//!   of them after the point once trailing zeros are dropped (`0.0000003943013383563367` has
//!   22), and integers below 2¹²⁸; anything else is `None`, never a rounded guess.
//!
//! Both ranges are far beyond any angle, distance, time or coordinate a GeoCOM parameter or a
//! trace time carries.

use core::fmt::Write;

/// The largest number of decimals [`write_fixed`] writes.
pub const MAX_DECIMALS: u8 = 15;

/// Magnitudes from here on are refused by [`write_fixed`] (2⁷⁸).
pub const FIXED_LIMIT: f64 = 302_231_454_903_657_293_676_544.0;

/// `value` with exactly `decimals` digits after the point (at most [`MAX_DECIMALS`]; none and no
/// point for 0), rounded half to even from its exact binary value; `Err` for a NaN, an infinity
/// or a magnitude of [`FIXED_LIMIT`] or more.
pub fn write_fixed(out: &mut impl Write, value: f64, decimals: u8) -> Result<(), FixedError> {
    if !value.is_finite() {
        return Err(FixedError::NotFinite);
    }
    if !(value.abs() < FIXED_LIMIT) {
        return Err(FixedError::OutOfRange);
    }
    let decimals = u32::from(decimals.min(MAX_DECIMALS));
    let bits = value.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = u128::from(bits & ((1u64 << 52) - 1));
    // value = mantissa · 2^exponent, mantissa < 2^53.
    let (mantissa, exponent) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | 1 << 52, biased - 1075)
    };
    let scale = 10u128.pow(decimals);
    // mantissa · 10^decimals < 2^53 · 10^15 < 2^103.
    let scaled = mantissa * scale;
    let rounded = if exponent >= 0 {
        // |value| < 2^78 keeps exponent ≤ 25: scaled · 2^25 < 2^128.
        scaled << exponent
    } else {
        let shift = exponent.unsigned_abs();
        if shift >= 104 {
            0 // below 2^-1 of a unit in the last decimal
        } else {
            let quotient = scaled >> shift;
            let remainder = scaled & ((1u128 << shift) - 1);
            let half = 1u128 << (shift - 1);
            let round_up = remainder > half || (remainder == half && quotient & 1 == 1);
            quotient + u128::from(round_up)
        }
    };
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let integer = rounded / scale;
    let fraction = rounded % scale;
    let result = if decimals == 0 {
        write!(out, "{sign}{integer}")
    } else {
        let width = decimals as usize;
        write!(out, "{sign}{integer}.{fraction:0width$}")
    };
    result.map_err(|_| FixedError::Full)
}

/// Why [`write_fixed`] wrote nothing (or not all).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FixedError {
    /// NaN or infinite.
    NotFinite,
    /// A magnitude of [`FIXED_LIMIT`] or more.
    OutOfRange,
    /// The output had no room.
    Full,
}

/// Digits of a decimal number, without sign: `mantissa · 10^exponent`.
struct Decimal {
    negative: bool,
    mantissa: u128,
    exponent: i32,
}

/// Splits `text` into sign, up to 38 significant digits and a decimal exponent; `None` when it
/// is not a plain decimal number or has more significant digits than fit.
fn split(text: &str) -> Option<Decimal> {
    let bytes = text.as_bytes();
    let (negative, mut i) = match bytes.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let (mut mantissa, mut exponent, mut digits, mut seen_point) = (0u128, 0i32, 0usize, false);
    let mut any_digit = false;
    while let Some(&b) = bytes.get(i) {
        match b {
            b'0'..=b'9' => {
                any_digit = true;
                let d = u128::from(b - b'0');
                if mantissa == 0 && d == 0 {
                    // A leading zero: only its place counts.
                    if seen_point {
                        exponent -= 1;
                    }
                } else if digits < 38 {
                    mantissa = mantissa * 10 + d;
                    digits += 1;
                    if seen_point {
                        exponent -= 1;
                    }
                } else if d != 0 {
                    return None; // more significant digits than 38
                } else if !seen_point {
                    exponent += 1; // a trailing zero of the integer part
                }
            }
            b'.' if !seen_point => seen_point = true,
            b'e' | b'E' => break,
            _ => return None,
        }
        i += 1;
    }
    if !any_digit {
        return None;
    }
    if i < bytes.len() {
        let rest = text.get(i + 1..)?;
        let digits_part = rest.strip_prefix(['+', '-']).unwrap_or(rest);
        if digits_part.is_empty() || !digits_part.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        // Saturating: an exponent beyond i32 is out of range whatever its digits (leading
        // zeros count for nothing).
        let e = digits_part.bytes().fold(0i32, |e, b| {
            e.saturating_mul(10).saturating_add(i32::from(b - b'0'))
        });
        exponent = if rest.starts_with('-') {
            exponent.checked_sub(e)?
        } else {
            exponent.checked_add(e)?
        };
    }
    Some(Decimal {
        negative,
        mantissa,
        exponent,
    })
}

/// The nearest double to a decimal number (half to even), as `str::parse::<f64>` gives it;
/// `None` for text that is not a plain decimal number and for numbers outside the exact range
/// (see the module documentation).
pub fn parse_decimal(text: &str) -> Option<f64> {
    let Decimal {
        negative,
        mut mantissa,
        mut exponent,
    } = split(text)?;
    let sign = u64::from(negative) << 63;
    if mantissa == 0 {
        return Some(f64::from_bits(sign));
    }
    while mantissa % 10 == 0 {
        mantissa /= 10;
        exponent += 1;
    }
    let magnitude = if exponent >= 0 {
        // An integer: u128 → f64 rounds to nearest, ties to even.
        let scale = 10u128.checked_pow(u32::try_from(exponent).ok()?)?;
        mantissa.checked_mul(scale)? as f64
    } else {
        // mantissa · 10^-k = mantissa · 5^-k · 2^-k: the division by 5^k (below 2^72 for
        // k ≤ 31) of the mantissa shifted up to 127 bits leaves at least 55 bits of quotient,
        // and the remainder is the sticky bit.
        let k = exponent.unsigned_abs();
        let divisor = 5u128.checked_pow(k).filter(|d| *d < 1 << 72)?;
        let shift = mantissa.leading_zeros().saturating_sub(1);
        let numerator = mantissa << shift;
        let (quotient, sticky) = (numerator / divisor, numerator % divisor != 0);
        let surplus = (128 - quotient.leading_zeros())
            .checked_sub(53)
            .filter(|s| *s >= 2)?;
        let mut significand = quotient >> surplus;
        let rest = quotient & ((1u128 << surplus) - 1);
        let half = 1u128 << (surplus - 1);
        if rest > half || (rest == half && (sticky || significand & 1 == 1)) {
            significand += 1;
        }
        let mut binary_exponent = i64::from(surplus) - i64::from(shift) - i64::from(k);
        if significand == 1 << 53 {
            significand >>= 1;
            binary_exponent += 1;
        }
        // significand · 2^binary_exponent with significand in [2^52, 2^53): at k ≤ 31 the
        // result is a normal double.
        let biased = u64::try_from(binary_exponent + 52 + 1023).ok()?;
        let fraction = u64::try_from(significand).ok()? & ((1u64 << 52) - 1);
        return Some(f64::from_bits(sign | biased << 52 | fraction));
    };
    Some(if negative { -magnitude } else { magnitude })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::format;
    use std::string::String;

    use super::*;

    fn fixed(value: f64, decimals: u8) -> String {
        let mut s = String::new();
        write_fixed(&mut s, value, decimals).unwrap();
        s
    }

    #[test]
    fn agrees_with_core_formatting_on_ties_extremes_and_a_sweep() {
        let mut values = std::vec![
            0.0,
            -0.0,
            0.5,
            1.5,
            2.5,
            0.125,
            0.375,
            -2.5,
            1e-300,
            5e-324,
            1.0 / 3.0,
            core::f64::consts::PI,
            core::f64::consts::TAU,
            1234567.891,
            3.0e23,
            -2.9e23,
            9_007_199_254_740_993.0,
            0.000_000_7,
            81_234_567.0,
        ];
        // A deterministic sweep over magnitudes 1e-20 .. 1e23.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let exponent = (x % 44) as i32 - 20;
            let unit = (x >> 11) as f64 / (1u64 << 53) as f64;
            let sign = if x & 1 == 0 { 1.0 } else { -1.0 };
            values.push(sign * unit * 10f64.powi(exponent));
        }
        for &v in &values {
            for decimals in 0..=15u8 {
                if v.abs() >= FIXED_LIMIT {
                    continue;
                }
                let expected = format!("{:.*}", usize::from(decimals), v);
                assert_eq!(fixed(v, decimals), expected, "{v:e} at {decimals}");
            }
        }
    }

    /// Whether `text` is a number outside what `parse_decimal` promises to read.
    fn beyond_range(text: &str) -> bool {
        let Some(mut d) = split(text) else {
            return true; // more than 38 significant digits, or an exponent out of i32
        };
        if d.mantissa == 0 {
            return false;
        }
        while d.mantissa % 10 == 0 {
            d.mantissa /= 10;
            d.exponent += 1;
        }
        d.exponent < -31
            || 10u128
                .checked_pow(d.exponent.max(0).unsigned_abs())
                .and_then(|s| d.mantissa.checked_mul(s))
                .is_none()
    }

    #[test]
    fn parses_as_core_does_wherever_it_answers() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut answered = 0;
        for _ in 0..40_000 {
            // Doubles written in every way GeoCOM and the traces write them.
            let r = next();
            let exponent = (r % 40) as i32 - 20;
            let v = (r >> 11) as f64 / (1u64 << 53) as f64 * 10f64.powi(exponent);
            let v = if r & 1 == 0 { v } else { -v };
            let decimals = usize::try_from(r % 16).unwrap();
            for text in [
                format!("{v:.decimals$}"),
                format!("{v}"),
                format!("{v:e}"),
                format!("{v:E}"),
                format!("{:.*e}", decimals, v),
            ] {
                let ours = parse_decimal(&text);
                let core: f64 = text.parse().unwrap();
                if let Some(ours) = ours {
                    assert_eq!(ours.to_bits(), core.to_bits(), "{text}");
                    answered += 1;
                } else {
                    assert!(beyond_range(&text), "refused {text}");
                }
            }
        }
        assert!(answered > 150_000, "{answered}");
        // Random text over the number alphabet: the same verdicts as core, or a refusal.
        let alphabet = b"0123456789+-.eE";
        for _ in 0..100_000 {
            let len = (next() % 12) as usize;
            let text: String = (0..len)
                .map(|_| char::from(alphabet[(next() % 15) as usize]))
                .collect();
            let core = text.parse::<f64>().ok();
            match (parse_decimal(&text), core) {
                (Some(ours), Some(core)) => assert_eq!(ours.to_bits(), core.to_bits(), "{text}"),
                (Some(ours), None) => panic!("{text:?} read as {ours} where core refuses"),
                (None, Some(core)) => {
                    assert!(
                        beyond_range(&text),
                        "{text:?} refused where core reads {core}"
                    );
                }
                (None, None) => {}
            }
        }
    }

    #[test]
    fn parses_geocom_replies_and_trace_times() {
        for (text, value) in [
            ("1.2500000000", 1.25f64),
            ("-0.0000007", -0.0000007),
            ("81234567", 81_234_567.0),
            ("8.1234567E+07", 81_234_567.0),
            ("0.000137", 0.000137),
            ("6.283185307179586", core::f64::consts::TAU),
            ("-0", -0.0),
            ("+.5", 0.5),
            ("5.", 5.0),
        ] {
            assert_eq!(
                parse_decimal(text).map(f64::to_bits),
                Some(value.to_bits()),
                "{text}"
            );
        }
        // Leading zeros of an exponent count for nothing, however many.
        assert_eq!(parse_decimal("1e0000001"), Some(10.0));
        assert_eq!(parse_decimal("25E-00000000001"), Some(2.5));
        for bad in [
            "", ".", "-", "e5", "1e", "1e+", "1.2.3", "1-2", "0x10", "inf", "nan",
        ] {
            assert_eq!(parse_decimal(bad), None, "{bad}");
        }
    }

    #[test]
    fn refuses_what_it_cannot_write_exactly() {
        let mut s = String::new();
        assert_eq!(write_fixed(&mut s, f64::NAN, 3), Err(FixedError::NotFinite));
        assert_eq!(
            write_fixed(&mut s, FIXED_LIMIT, 3),
            Err(FixedError::OutOfRange)
        );
        assert_eq!(write_fixed(&mut s, -1e300, 0), Err(FixedError::OutOfRange));
        assert!(s.is_empty());
    }
}
