//! GeoCOM ASCII requests: `[LF]%R1Q,<RPC>[,<TrId>[,<CRC>]]:<params>CR LF`, written into the
//! caller's buffer.

use core::fmt::Write as _;

use crate::decimal::{FIXED_LIMIT, write_fixed};
use crate::geocom::crc::crc16_arc;
use crate::geocom::reply::{
    ReplyError, ReplyErrorKind, Tokens, bad_number, check_crc, trim_line_end,
};

/// A transaction id, 0..=32767 (the instrument overflows larger ids and ignores negative ones).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TransactionId(u16);

impl TransactionId {
    /// The largest id the instrument echoes correctly.
    pub const MAX: u16 = 32767;
    /// The id [`TransactionId::MAX`], whose successor is 1.
    pub const MAX_ID: Self = Self(Self::MAX);

    /// An id, or `None` above [`TransactionId::MAX`].
    pub const fn new(id: u16) -> Option<Self> {
        if id <= Self::MAX {
            Some(Self(id))
        } else {
            None
        }
    }

    /// The id's value.
    pub const fn get(self) -> u16 {
        self.0
    }

    /// The next id of a wrapping counter over 1..=32767 (0 means "no id" and is skipped).
    pub const fn next(self) -> Self {
        if self.0 >= Self::MAX {
            Self(1)
        } else {
            Self(self.0 + 1)
        }
    }
}

/// One request parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Param<'a> {
    /// A long, short or enum value.
    Long(i64),
    /// A double, written with at most [`Framing::double_digits`] decimals, trailing zeros dropped.
    Double(f64),
    /// `0` or `1`.
    Bool(bool),
    /// A string, quoted, with `"` and `\` escaped.
    Str(&'a str),
    /// A byte, as two hex digits in single quotes.
    Byte(u8),
}

/// A request to encode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request<'a> {
    /// The remote procedure number.
    pub rpc: u16,
    /// The transaction id to echo (none: the reply carries 0).
    pub transaction: Option<TransactionId>,
    /// The parameters, in order.
    pub params: &'a [Param<'a>],
}

/// How requests are framed on this link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Framing {
    /// Send a leading LF, which clears the instrument's receive buffer.
    pub leading_lf: bool,
    /// Add the CRC-16/ARC header field (the transaction id is then always written).
    pub crc: bool,
    /// Decimals for doubles (the instrument's `COM_GetDoublePrecision`, 0..=15).
    pub double_digits: u8,
}

impl Default for Framing {
    fn default() -> Self {
        Self {
            leading_lf: false,
            crc: false,
            double_digits: 15,
        }
    }
}

/// Why a request could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall {
        /// Its size.
        capacity: usize,
    },
    /// Parameter `param` is a NaN or infinite double.
    NotFinite {
        /// Zero-based parameter index.
        param: usize,
    },
    /// Parameter `param` is a double of magnitude 2⁷⁸ (≈ 3·10²³) or more, beyond any
    /// GeoCOM quantity and beyond what the encoder writes exactly.
    OutOfRange {
        /// Zero-based parameter index.
        param: usize,
    },
    /// Parameter `param` is a string with a CR or LF, which would end the frame.
    LineBreakInString {
        /// Zero-based parameter index.
        param: usize,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::BufferTooSmall { capacity } => {
                write!(f, "request does not fit in {capacity} bytes")
            }
            EncodeError::NotFinite { param } => {
                write!(f, "parameter {param}: double is NaN or infinite")
            }
            EncodeError::OutOfRange { param } => {
                write!(f, "parameter {param}: double of 3e23 or more in magnitude")
            }
            EncodeError::LineBreakInString { param } => {
                write!(f, "parameter {param}: string contains CR or LF")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// A `fmt::Write` over a byte slice that fails instead of truncating.
struct Cursor<'b> {
    buf: &'b mut [u8],
    len: usize,
}

impl core::fmt::Write for Cursor<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len.checked_add(s.len()).ok_or(core::fmt::Error)?;
        let dst = self.buf.get_mut(self.len..end).ok_or(core::fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Writes `value` with at most `digits` decimals, trailing zeros dropped but one kept after
/// the point (1.99975 at 3 digits → `2.0`).
fn write_double(out: &mut Cursor<'_>, value: f64, digits: u8) -> core::fmt::Result {
    let mut scratch = [0u8; 48];
    let mut tmp = Cursor {
        buf: &mut scratch,
        len: 0,
    };
    write_fixed(&mut tmp, value, digits).map_err(|_| core::fmt::Error)?;
    let mut text = tmp.buf.get(..tmp.len).ok_or(core::fmt::Error)?;
    if text.contains(&b'.') {
        while text.len() > 1 && text.ends_with(b"0") && !text.ends_with(b".0") {
            text = text.get(..text.len() - 1).ok_or(core::fmt::Error)?;
        }
        if text.ends_with(b".") {
            out.write_str(core::str::from_utf8(text).map_err(|_| core::fmt::Error)?)?;
            return out.write_str("0");
        }
    } else {
        out.write_str(core::str::from_utf8(text).map_err(|_| core::fmt::Error)?)?;
        return out.write_str(".0");
    }
    out.write_str(core::str::from_utf8(text).map_err(|_| core::fmt::Error)?)
}

/// Encodes `request` into `out` with CR LF; returns the number of bytes written.
pub fn encode_request(
    request: &Request<'_>,
    framing: &Framing,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    for (param, p) in request.params.iter().enumerate() {
        match p {
            Param::Double(v) if !v.is_finite() => return Err(EncodeError::NotFinite { param }),
            Param::Double(v) if !(v.abs() < FIXED_LIMIT) => {
                return Err(EncodeError::OutOfRange { param });
            }
            Param::Str(s) if s.contains(['\r', '\n']) => {
                return Err(EncodeError::LineBreakInString { param });
            }
            _ => {}
        }
    }
    let capacity = out.len();
    let full = EncodeError::BufferTooSmall { capacity };
    let mut c = Cursor { buf: out, len: 0 };
    if framing.leading_lf {
        c.write_str("\n").map_err(|_| full)?;
    }
    let start = c.len;
    write!(c, "%R1Q,{}", request.rpc).map_err(|_| full)?;
    let transaction = match (request.transaction, framing.crc) {
        (Some(t), _) => Some(t.get()),
        (None, true) => Some(0),
        (None, false) => None,
    };
    if let Some(t) = transaction {
        write!(c, ",{t}").map_err(|_| full)?;
    }
    let header_end = c.len;
    c.write_str(":").map_err(|_| full)?;
    for (i, p) in request.params.iter().enumerate() {
        if i > 0 {
            c.write_str(",").map_err(|_| full)?;
        }
        match *p {
            Param::Long(v) => write!(c, "{v}"),
            Param::Double(v) => write_double(&mut c, v, framing.double_digits),
            Param::Bool(b) => c.write_str(if b { "1" } else { "0" }),
            Param::Byte(b) => write!(c, "'{b:02x}'"),
            Param::Str(s) => {
                c.write_str("\"").map_err(|_| full)?;
                for ch in s.chars() {
                    if ch == '"' || ch == '\\' {
                        c.write_str("\\").map_err(|_| full)?;
                    }
                    c.write_char(ch).map_err(|_| full)?;
                }
                c.write_str("\"")
            }
        }
        .map_err(|_| full)?;
    }
    let mut end = c.len;
    if framing.crc {
        let text = c.buf.get(start..end).ok_or(full)?;
        let crc = crc16_arc(text);
        let mut field = [0u8; 8];
        let mut f = Cursor {
            buf: &mut field,
            len: 0,
        };
        write!(f, ",{crc}").map_err(|_| full)?;
        let n = f.len;
        let new_end = end.checked_add(n).filter(|e| *e <= capacity).ok_or(full)?;
        c.buf.copy_within(header_end..end, header_end + n);
        c.buf
            .get_mut(header_end..header_end + n)
            .ok_or(full)?
            .copy_from_slice(field.get(..n).ok_or(full)?);
        end = new_end;
    }
    c.len = end;
    c.write_str("\r\n").map_err(|_| full)?;
    Ok(c.len)
}

/// A request as the instrument (or a simulator) receives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParsedRequest<'a> {
    /// The remote procedure number.
    pub rpc: u16,
    /// The transaction id, when given.
    pub transaction: Option<u16>,
    /// The CRC field, when given (already checked).
    pub crc: Option<u16>,
    params: &'a [u8],
    params_offset: usize,
}

impl<'a> ParsedRequest<'a> {
    /// The parameter tokens.
    pub fn tokens(&self) -> Tokens<'a> {
        Tokens::new(self.params, self.params_offset)
    }
}

/// RPC number, then the optional transaction id with its optional CRC.
type RequestHeader = (u16, Option<(u16, Option<u16>)>);

fn request_header(input: &[u8]) -> nom::IResult<&[u8], RequestHeader> {
    use nom::Parser;
    use nom::character::complete::{char, u16 as dec};
    use nom::combinator::opt;
    use nom::sequence::preceded;
    let (rest, _) = nom::bytes::complete::tag(&b"%R1Q,"[..]).parse(input)?;
    let (rest, rpc) = dec(rest)?;
    let (rest, ids) = opt((preceded(char(','), dec), opt(preceded(char(','), dec)))).parse(rest)?;
    Ok((rest, (rpc, ids)))
}

/// Parses a request line (optional leading LF, with or without CR LF); checks a CRC field.
pub fn parse_request(line: &[u8]) -> Result<ParsedRequest<'_>, ReplyError> {
    let line = trim_line_end(line.strip_prefix(b"\n").unwrap_or(line));
    let at = |rest: &[u8]| line.len() - rest.len();
    if !line.starts_with(b"%R1Q,") {
        return Err(ReplyError {
            kind: ReplyErrorKind::WrongPrefix,
            offset: 0,
        });
    }
    let (rest, (rpc, ids)) = request_header(line).map_err(|e| bad_number(line, &e))?;
    let colon = at(rest);
    let Some(params) = rest.strip_prefix(b":") else {
        return Err(ReplyError {
            kind: ReplyErrorKind::MissingColon,
            offset: colon,
        });
    };
    let (transaction, crc) = match ids {
        Some((t, crc)) => (Some(t), crc),
        None => (None, None),
    };
    if let Some(received) = crc {
        check_crc(line, colon, received)?;
    }
    Ok(ParsedRequest {
        rpc,
        transaction,
        crc,
        params,
        params_offset: colon + 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    extern crate std;
    use std::vec::Vec;

    fn enc(req: Request<'_>, framing: Framing) -> Vec<u8> {
        let mut buf = [0u8; 128];
        let n = encode_request(&req, &framing, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    #[test]
    fn wire_examples_from_the_reference() {
        let t = |id| TransactionId::new(id);
        let plain = Framing::default();
        assert_eq!(
            enc(
                Request {
                    rpc: 0,
                    transaction: None,
                    params: &[]
                },
                plain
            )
            .as_slice(),
            b"%R1Q,0:\r\n"
        );
        assert_eq!(
            enc(
                Request {
                    rpc: 0,
                    transaction: t(1),
                    params: &[]
                },
                plain
            )
            .as_slice(),
            b"%R1Q,0,1:\r\n"
        );
        let search = [Param::Double(1.0), Param::Double(1.0), Param::Long(0)];
        assert_eq!(
            enc(
                Request {
                    rpc: 9029,
                    transaction: None,
                    params: &search
                },
                plain
            )
            .as_slice(),
            b"%R1Q,9029:1.0,1.0,0\r\n"
        );
        let crc = Framing { crc: true, ..plain };
        assert_eq!(
            enc(
                Request {
                    rpc: 0,
                    transaction: t(11),
                    params: &[]
                },
                crc
            )
            .as_slice(),
            b"%R1Q,0,11,28925:\r\n"
        );
        assert_eq!(
            enc(
                Request {
                    rpc: 5004,
                    transaction: t(1),
                    params: &[]
                },
                crc
            )
            .as_slice(),
            b"%R1Q,5004,1,25439:\r\n"
        );
        let lf = Framing {
            leading_lf: true,
            ..crc
        };
        assert_eq!(
            enc(
                Request {
                    rpc: 0,
                    transaction: t(1),
                    params: &[]
                },
                lf
            )
            .as_slice(),
            b"\n%R1Q,0,1,47813:\r\n"
        );
    }

    #[test]
    fn parameters_are_written_as_the_instrument_reads_them() {
        let p = [
            Param::Double(1.99975),
            Param::Bool(true),
            Param::Byte(0x2f),
            Param::Str("a\"b"),
            Param::Long(-7),
        ];
        let f = Framing {
            double_digits: 3,
            ..Framing::default()
        };
        assert_eq!(
            enc(
                Request {
                    rpc: 1,
                    transaction: None,
                    params: &p
                },
                f
            )
            .as_slice(),
            b"%R1Q,1:2.0,1,'2f',\"a\\\"b\",-7\r\n"
        );
        let q = [
            Param::Double(0.5),
            Param::Double(-core::f64::consts::PI),
            Param::Double(100.0),
        ];
        assert_eq!(
            enc(
                Request {
                    rpc: 2,
                    transaction: None,
                    params: &q
                },
                Framing::default()
            )
            .as_slice(),
            b"%R1Q,2:0.5,-3.141592653589793,100.0\r\n"
        );
    }

    #[test]
    fn bad_parameters_and_small_buffers_are_errors() {
        let mut small = [0u8; 8];
        let r = Request {
            rpc: 5004,
            transaction: None,
            params: &[],
        };
        assert_eq!(
            encode_request(&r, &Framing::default(), &mut small),
            Err(EncodeError::BufferTooSmall { capacity: 8 })
        );
        let mut buf = [0u8; 64];
        let nan = [Param::Long(1), Param::Double(f64::NAN)];
        let r = Request {
            rpc: 1,
            transaction: None,
            params: &nan,
        };
        assert_eq!(
            encode_request(&r, &Framing::default(), &mut buf),
            Err(EncodeError::NotFinite { param: 1 })
        );
        let s = [Param::Str("x\r\n")];
        let r = Request {
            rpc: 1,
            transaction: None,
            params: &s,
        };
        assert_eq!(
            encode_request(&r, &Framing::default(), &mut buf),
            Err(EncodeError::LineBreakInString { param: 0 })
        );
    }

    #[test]
    fn transaction_ids_wrap_within_range() {
        assert_eq!(TransactionId::new(32768), None);
        assert_eq!(
            TransactionId::new(32767).map(TransactionId::next),
            TransactionId::new(1)
        );
        assert_eq!(
            TransactionId::new(0).map(TransactionId::next),
            TransactionId::new(1)
        );
    }
}
