//! GeoCOM ASCII replies: `%R1P,<COM_RC>,<TrId>[,<CRC>]:<RC>[,<params>]`, parsed without
//! allocation; parameters are tokenised with quotes in mind and decoded on demand.

use nom::IResult;
use nom::Parser;
use nom::bytes::complete::tag;
use nom::character::complete::{char, u16 as dec_u16};
use nom::combinator::opt;
use nom::sequence::preceded;

use crate::geocom::crc::{crc16_arc, crc16_arc_update};

/// What was wrong with a reply line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ReplyErrorKind {
    /// The line does not start with `%R1P,` (a reply) or `%R1Q,` (a request).
    WrongPrefix,
    /// A header number (COM_RC, TrId, CRC or RC) is missing, not decimal, or above 65535.
    BadNumber,
    /// The `:` between header and return code is missing.
    MissingColon,
    /// The CRC field does not match the text.
    CrcMismatch {
        /// The CRC on the wire.
        received: u16,
        /// The CRC of the text.
        computed: u16,
    },
    /// A parameter does not have the requested type.
    BadParameter,
    /// A quoted string is not closed.
    UnterminatedString,
    /// Fewer parameters than requested.
    MissingParameter,
}

/// A reply error with the byte offset in the line where it was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ReplyError {
    /// What was wrong.
    pub kind: ReplyErrorKind,
    /// Zero-based byte offset in the line.
    pub offset: usize,
}

impl core::fmt::Display for ReplyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let what = match self.kind {
            ReplyErrorKind::WrongPrefix => {
                "not a GeoCOM frame of the expected kind (%R1P, or %R1Q,)"
            }
            ReplyErrorKind::BadNumber => "bad or missing header number",
            ReplyErrorKind::MissingColon => "missing ':' after the header",
            ReplyErrorKind::CrcMismatch { received, computed } => {
                return write!(
                    f,
                    "CRC mismatch at byte {}: received {received}, computed {computed}",
                    self.offset
                );
            }
            ReplyErrorKind::BadParameter => "parameter of the wrong type",
            ReplyErrorKind::UnterminatedString => "unterminated string",
            ReplyErrorKind::MissingParameter => "missing parameter",
        };
        write!(f, "{what} at byte {}", self.offset)
    }
}

impl core::error::Error for ReplyError {}

/// A parsed reply. Parameters stay as text until asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply<'a> {
    /// The communication-layer return code (0 or 3072..3110).
    pub com_rc: u16,
    /// The echoed transaction id (0 when the request had none).
    pub transaction: u16,
    /// The CRC field, when present (already checked).
    pub crc: Option<u16>,
    /// The called function's return code.
    pub rc: u16,
    params: &'a [u8],
    params_offset: usize,
}

fn header(input: &[u8]) -> IResult<&[u8], (u16, u16, Option<u16>)> {
    let (rest, _) = tag(&b"%R1P,"[..]).parse(input)?;
    let (rest, com_rc) = dec_u16(rest)?;
    let (rest, transaction) = preceded(char(','), dec_u16).parse(rest)?;
    let (rest, crc) = opt(preceded(char(','), dec_u16)).parse(rest)?;
    Ok((rest, (com_rc, transaction, crc)))
}

/// Strips one trailing CR LF, LF or CR.
pub fn trim_line_end(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// A header that nom could not read: a bad number at the byte where it stopped.
pub(crate) fn bad_number(line: &[u8], e: &nom::Err<nom::error::Error<&[u8]>>) -> ReplyError {
    let offset = match e {
        nom::Err::Error(e) | nom::Err::Failure(e) => line.len() - e.input.len(),
        nom::Err::Incomplete(_) => line.len(),
    };
    ReplyError {
        kind: ReplyErrorKind::BadNumber,
        offset,
    }
}

/// Checks the CRC field that ends just before the `:` at `colon`: it covers the line with the
/// field and its comma removed.
pub(crate) fn check_crc(line: &[u8], colon: usize, received: u16) -> Result<(), ReplyError> {
    let field_start = line
        .iter()
        .take(colon)
        .rposition(|b| *b == b',')
        .unwrap_or(colon);
    let head = line.get(..field_start).unwrap_or(&[]);
    let computed = crc16_arc_update(crc16_arc(head), line.get(colon..).unwrap_or(&[]));
    if computed == received {
        Ok(())
    } else {
        Err(ReplyError {
            kind: ReplyErrorKind::CrcMismatch { received, computed },
            offset: field_start + 1,
        })
    }
}

/// Parses one reply line (with or without its CR LF). A CRC field, when present, is checked.
pub fn parse_reply(line: &[u8]) -> Result<Reply<'_>, ReplyError> {
    let line = trim_line_end(line);
    let at = |rest: &[u8]| line.len() - rest.len();
    if !line.starts_with(b"%R1P,") {
        return Err(ReplyError {
            kind: ReplyErrorKind::WrongPrefix,
            offset: 0,
        });
    }
    let (rest, (com_rc, transaction, crc)) = header(line).map_err(|e| bad_number(line, &e))?;
    let colon = at(rest);
    let Some(after_colon) = rest.strip_prefix(b":") else {
        return Err(ReplyError {
            kind: ReplyErrorKind::MissingColon,
            offset: colon,
        });
    };
    if let Some(received) = crc {
        check_crc(line, colon, received)?;
    }
    let (params, rc) = match dec_u16::<&[u8], nom::error::Error<&[u8]>>(after_colon) {
        Ok((rest, rc)) => (rest, rc),
        Err(_) => {
            return Err(ReplyError {
                kind: ReplyErrorKind::BadNumber,
                offset: colon + 1,
            });
        }
    };
    let params_offset = at(params);
    let params = match params.strip_prefix(b",") {
        Some(p) => p,
        None if params.is_empty() => params,
        None => {
            return Err(ReplyError {
                kind: ReplyErrorKind::BadNumber,
                offset: params_offset,
            });
        }
    };
    Ok(Reply {
        com_rc,
        transaction,
        crc,
        rc,
        params,
        params_offset: params_offset + 1,
    })
}

/// One raw parameter token and its offset in the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Token<'a> {
    /// The token's bytes as on the wire (strings still quoted and escaped).
    pub raw: &'a [u8],
    /// Zero-based byte offset in the line.
    pub offset: usize,
}

impl<'a> Token<'a> {
    fn error(&self) -> ReplyError {
        ReplyError {
            kind: ReplyErrorKind::BadParameter,
            offset: self.offset,
        }
    }

    fn text(&self) -> Result<&'a str, ReplyError> {
        core::str::from_utf8(self.raw).map_err(|_| self.error())
    }

    /// A long, short or enum value.
    pub fn long(&self) -> Result<i64, ReplyError> {
        self.text()?.parse().map_err(|_| self.error())
    }

    /// A double (finite), read exactly ([`crate::decimal::parse_decimal`]: up to 38
    /// significant digits, 31 after the point).
    pub fn double(&self) -> Result<f64, ReplyError> {
        let t = self.text()?;
        if !t
            .bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'-' | b'+' | b'.' | b'e' | b'E'))
        {
            return Err(self.error());
        }
        crate::decimal::parse_decimal(t)
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.error())
    }

    /// A bool, `0` or `1`.
    pub fn bool(&self) -> Result<bool, ReplyError> {
        match self.raw {
            b"0" => Ok(false),
            b"1" => Ok(true),
            _ => Err(self.error()),
        }
    }

    /// A byte, two hex digits in single quotes (`'2f'`).
    pub fn byte(&self) -> Result<u8, ReplyError> {
        let inner = self
            .raw
            .strip_prefix(b"'")
            .and_then(|r| r.strip_suffix(b"'"))
            .ok_or_else(|| self.error())?;
        if inner.len() != 2 {
            return Err(self.error());
        }
        let text = core::str::from_utf8(inner).map_err(|_| self.error())?;
        u8::from_str_radix(text, 16).map_err(|_| self.error())
    }

    /// A quoted string, unescaped (`\"` → `"`, `\\` → `\`) into `buf`.
    pub fn string<'b>(&self, buf: &'b mut [u8]) -> Result<&'b str, ReplyError> {
        let inner = self
            .raw
            .strip_prefix(b"\"")
            .and_then(|r| r.strip_suffix(b"\""))
            .ok_or_else(|| self.error())?;
        let mut n = 0;
        let mut escaped = false;
        for &b in inner {
            if !escaped && b == b'\\' {
                escaped = true;
                continue;
            }
            escaped = false;
            *buf.get_mut(n).ok_or_else(|| self.error())? = b;
            n += 1;
        }
        core::str::from_utf8(buf.get(..n).ok_or_else(|| self.error())?).map_err(|_| self.error())
    }
}

/// Iterator over the parameter tokens of a reply.
#[derive(Debug, Clone)]
pub struct Tokens<'a> {
    rest: &'a [u8],
    offset: usize,
    done: bool,
}

impl<'a> Iterator for Tokens<'a> {
    type Item = Result<Token<'a>, ReplyError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let (mut in_string, mut escaped) = (false, false);
        let mut end = self.rest.len();
        for (i, &b) in self.rest.iter().enumerate() {
            if in_string {
                if escaped {
                    escaped = false;
                } else if b == b'\\' {
                    escaped = true;
                } else if b == b'"' {
                    in_string = false;
                }
            } else if b == b'"' {
                in_string = true;
            } else if b == b',' {
                end = i;
                break;
            }
        }
        if in_string {
            self.done = true;
            return Some(Err(ReplyError {
                kind: ReplyErrorKind::UnterminatedString,
                offset: self.offset,
            }));
        }
        let token = Token {
            raw: self.rest.get(..end).unwrap_or(&[]),
            offset: self.offset,
        };
        match self.rest.get(end + 1..) {
            Some(next) if end < self.rest.len() => {
                self.rest = next;
                self.offset += end + 1;
            }
            _ => self.done = true,
        }
        Some(Ok(token))
    }
}

impl<'a> Tokens<'a> {
    /// Tokens of a comma-separated parameter list that starts at byte `offset` of its line.
    pub(crate) fn new(params: &'a [u8], offset: usize) -> Self {
        Self {
            rest: params,
            offset,
            done: params.is_empty(),
        }
    }
}

impl<'a> Reply<'a> {
    /// The parameter tokens after the return code (none for a bare RC).
    pub fn tokens(&self) -> Tokens<'a> {
        Tokens::new(self.params, self.params_offset)
    }

    /// The `index`-th parameter token.
    pub fn param(&self, index: usize) -> Result<Token<'a>, ReplyError> {
        self.tokens().nth(index).unwrap_or(Err(ReplyError {
            kind: ReplyErrorKind::MissingParameter,
            offset: self.params_offset + self.params.len(),
        }))
    }

    /// The number of parameters (an unterminated string counts as one).
    pub fn param_count(&self) -> usize {
        self.tokens().count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_reference_examples() {
        let r = parse_reply(b"%R1P,0,0:0\r\n").unwrap();
        assert_eq!(
            (r.com_rc, r.transaction, r.crc, r.rc, r.param_count()),
            (0, 0, None, 0, 0)
        );
        let r = parse_reply(b"%R1P,0,11,22896:0").unwrap();
        assert_eq!((r.transaction, r.crc), (11, Some(22896)));
        let r = parse_reply(b"%R1P,0,0:5").unwrap();
        assert_eq!(r.rc, 5);
    }

    #[test]
    fn decodes_every_parameter_type() {
        let line = b"%R1P,0,7:1285,1.25,-0.25,1,'2f',\"TS16 1\\\" R500\",\"a,b\",42";
        let r = parse_reply(line).unwrap();
        assert_eq!(r.rc, 1285);
        assert_eq!(r.param(0).unwrap().double().unwrap(), 1.25);
        assert_eq!(r.param(1).unwrap().double().unwrap(), -0.25);
        assert!(r.param(2).unwrap().bool().unwrap());
        assert_eq!(r.param(3).unwrap().byte().unwrap(), 0x2f);
        let mut buf = [0u8; 32];
        assert_eq!(
            r.param(4).unwrap().string(&mut buf).unwrap(),
            "TS16 1\" R500"
        );
        assert_eq!(r.param(5).unwrap().string(&mut buf).unwrap(), "a,b");
        assert_eq!(r.param(6).unwrap().long().unwrap(), 42);
        assert_eq!(r.param_count(), 7);
        let missing = r.param(7).unwrap_err();
        assert_eq!(missing.kind, ReplyErrorKind::MissingParameter);
        assert_eq!(missing.offset, line.len());
        // Offsets point at the token.
        assert_eq!(r.param(6).unwrap().offset, line.len() - 2);
    }

    #[test]
    fn malformed_lines_say_what_and_where() {
        let kind_at = |l: &[u8]| parse_reply(l).map(|_| ()).unwrap_err();
        assert_eq!(kind_at(b"%R1Q,0:").kind, ReplyErrorKind::WrongPrefix);
        assert_eq!(
            kind_at(b"garbage"),
            ReplyError {
                kind: ReplyErrorKind::WrongPrefix,
                offset: 0
            }
        );
        assert_eq!(
            kind_at(b"%R1P,x,0:0"),
            ReplyError {
                kind: ReplyErrorKind::BadNumber,
                offset: 5
            }
        );
        assert_eq!(
            kind_at(b"%R1P,0,0"),
            ReplyError {
                kind: ReplyErrorKind::MissingColon,
                offset: 8
            }
        );
        assert_eq!(
            kind_at(b"%R1P,0,0:"),
            ReplyError {
                kind: ReplyErrorKind::BadNumber,
                offset: 9
            }
        );
        assert_eq!(
            kind_at(b"%R1P,0,0:0x"),
            ReplyError {
                kind: ReplyErrorKind::BadNumber,
                offset: 10
            }
        );
        assert_eq!(kind_at(b"%R1P,99999,0:0").kind, ReplyErrorKind::BadNumber);
        assert_eq!(
            kind_at(b"%R1P,0,11,22897:0"),
            ReplyError {
                kind: ReplyErrorKind::CrcMismatch {
                    received: 22897,
                    computed: 22896
                },
                offset: 10
            }
        );
        let r = parse_reply(b"%R1P,0,0:0,\"open").unwrap();
        assert_eq!(
            r.param(0).unwrap_err().kind,
            ReplyErrorKind::UnterminatedString
        );
        let r = parse_reply(b"%R1P,0,0:0,abc,'zz',2,1e999").unwrap();
        assert_eq!(
            r.param(0).unwrap().double().unwrap_err(),
            ReplyError {
                kind: ReplyErrorKind::BadParameter,
                offset: 11
            }
        );
        assert!(r.param(1).unwrap().byte().is_err());
        assert!(r.param(2).unwrap().bool().is_err());
        assert!(r.param(3).unwrap().double().is_err());
    }
}
