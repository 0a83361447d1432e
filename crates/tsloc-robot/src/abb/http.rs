//! HTTP/1.1 framing for Robot Web Services, sans-IO: a request written into bytes, a response
//! (or, for a server, a request) read from the bytes received so far — `Ok(None)` until it is
//! whole. Heads through `httparse`; bodies by `Content-Length` or chunked transfer coding, or
//! up to the end of the stream when a response has neither. Sizes are bounded: nothing a
//! controller (or a client) sends can make it allocate without limit.

extern crate alloc;

use alloc::string::{String, ToString};
use alloc::vec::Vec;

/// Most header lines read in one message.
pub const MAX_HEADERS: usize = 64;
/// Largest body taken, bytes (an RWS event log page is a few tens of kB).
pub const MAX_BODY: usize = 4 * 1024 * 1024;

/// Why bytes are not an HTTP message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HttpError {
    /// The head does not parse (`httparse`'s reason).
    Head(&'static str),
    /// A `Content-Length` that is not a number, or two that differ.
    BadLength,
    /// A chunk size line that does not parse.
    BadChunk,
    /// The body is larger than [`MAX_BODY`].
    TooLarge,
    /// The stream ended inside the message.
    Truncated,
}

impl core::fmt::Display for HttpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HttpError::Head(why) => write!(f, "malformed HTTP head: {why}"),
            HttpError::BadLength => f.write_str("malformed Content-Length"),
            HttpError::BadChunk => f.write_str("malformed chunk size"),
            HttpError::TooLarge => write!(f, "HTTP body larger than {MAX_BODY} bytes"),
            HttpError::Truncated => f.write_str("the connection closed inside an HTTP message"),
        }
    }
}

impl core::error::Error for HttpError {}

/// Header lines, names as sent.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Headers(pub Vec<(String, String)>);

impl Headers {
    /// The first value of `name` (any case).
    pub fn get<'a>(&'a self, name: &'a str) -> Option<&'a str> {
        self.all(name).next()
    }

    /// Every value of `name` (any case), in order.
    pub fn all<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.0
            .iter()
            .filter(move |(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn from_parsed(headers: &[httparse::Header<'_>]) -> Self {
        Headers(
            headers
                .iter()
                .map(|h| {
                    (
                        h.name.to_string(),
                        String::from_utf8_lossy(h.value).trim().to_string(),
                    )
                })
                .collect(),
        )
    }

    /// The body's length by `Content-Length`, `Err` when it is malformed or repeated with
    /// another value.
    fn content_length(&self) -> Result<Option<usize>, HttpError> {
        let mut found: Option<usize> = None;
        for v in self.all("content-length") {
            let n: usize = v.trim().parse().map_err(|_| HttpError::BadLength)?;
            if found.is_some_and(|f| f != n) {
                return Err(HttpError::BadLength);
            }
            found = Some(n);
        }
        Ok(found)
    }

    fn chunked(&self) -> bool {
        self.all("transfer-encoding")
            .any(|v| v.to_ascii_lowercase().contains("chunked"))
    }

    /// Whether the sender asked to close the connection after this message.
    pub fn closes(&self) -> bool {
        self.all("connection")
            .any(|v| v.eq_ignore_ascii_case("close"))
    }
}

/// A response read whole.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// Header lines.
    pub headers: Headers,
    /// The body, transfer coding removed.
    pub body: Vec<u8>,
}

/// A request read whole (for a server).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// Method.
    pub method: String,
    /// Request target (path and query).
    pub target: String,
    /// Header lines.
    pub headers: Headers,
    /// Body.
    pub body: Vec<u8>,
}

/// Writes a request: `Host`, `Content-Length` (for a body or a POST/PUT) and `headers`.
pub fn write_request(
    method: &str,
    target: &str,
    host: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Vec<u8> {
    let mut out = Vec::with_capacity(256 + body.len());
    let mut line = |s: &str| {
        out.extend_from_slice(s.as_bytes());
        out.extend_from_slice(b"\r\n");
    };
    line(&alloc::format!("{method} {target} HTTP/1.1"));
    line(&alloc::format!("Host: {host}"));
    for (n, v) in headers {
        line(&alloc::format!("{n}: {v}"));
    }
    if !body.is_empty() || matches!(method, "POST" | "PUT") {
        line(&alloc::format!("Content-Length: {}", body.len()));
    }
    line("");
    out.extend_from_slice(body);
    out
}

/// Writes a response with `Content-Length`.
pub fn write_response(status: u16, reason: &str, headers: &[(&str, &str)], body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(256 + body.len());
    out.extend_from_slice(alloc::format!("HTTP/1.1 {status} {reason}\r\n").as_bytes());
    for (n, v) in headers {
        out.extend_from_slice(alloc::format!("{n}: {v}\r\n").as_bytes());
    }
    out.extend_from_slice(alloc::format!("Content-Length: {}\r\n\r\n", body.len()).as_bytes());
    out.extend_from_slice(body);
    out
}

/// A chunked body starting at `buf`: the decoded body and the bytes used, `Ok(None)` while
/// incomplete.
fn dechunk(buf: &[u8]) -> Result<Option<(Vec<u8>, usize)>, HttpError> {
    let mut body = Vec::new();
    let mut at = 0;
    loop {
        let rest = buf.get(at..).unwrap_or(&[]);
        let Some(eol) = rest.windows(2).position(|w| w == b"\r\n") else {
            return if rest.len() > 64 {
                Err(HttpError::BadChunk)
            } else {
                Ok(None)
            };
        };
        let line = core::str::from_utf8(&rest[..eol]).map_err(|_| HttpError::BadChunk)?;
        let size_text = line.split(';').next().unwrap_or("").trim();
        let size = usize::from_str_radix(size_text, 16).map_err(|_| HttpError::BadChunk)?;
        at += eol + 2;
        if size == 0 {
            // Trailer lines up to an empty one.
            loop {
                let rest = buf.get(at..).unwrap_or(&[]);
                let Some(eol) = rest.windows(2).position(|w| w == b"\r\n") else {
                    return Ok(None);
                };
                at += eol + 2;
                if eol == 0 {
                    return Ok(Some((body, at)));
                }
            }
        }
        if body.len().saturating_add(size) > MAX_BODY {
            return Err(HttpError::TooLarge);
        }
        let Some(chunk) = buf.get(at..at + size) else {
            return Ok(None);
        };
        if buf.get(at + size..at + size + 2).is_none() {
            return Ok(None);
        }
        if buf.get(at + size..at + size + 2) != Some(b"\r\n") {
            return Err(HttpError::BadChunk);
        }
        body.extend_from_slice(chunk);
        at += size + 2;
    }
}

/// The body after a head of `head_len` bytes: by length, chunks, or (`to_eof`) all that
/// follows once the stream has ended.
fn body_of(
    buf: &[u8],
    head_len: usize,
    headers: &Headers,
    none: bool,
    to_eof: Option<bool>,
) -> Result<Option<(Vec<u8>, usize)>, HttpError> {
    let rest = buf.get(head_len..).unwrap_or(&[]);
    if none {
        return Ok(Some((Vec::new(), head_len)));
    }
    if headers.chunked() {
        return Ok(dechunk(rest)?.map(|(b, n)| (b, head_len + n)));
    }
    match (headers.content_length()?, to_eof) {
        (Some(n), _) if n > MAX_BODY => Err(HttpError::TooLarge),
        (Some(n), _) => Ok(rest.get(..n).map(|b| (b.to_vec(), head_len + n))),
        (None, None) => Ok(Some((Vec::new(), head_len))),
        (None, Some(_)) if rest.len() > MAX_BODY => Err(HttpError::TooLarge),
        (None, Some(true)) => Ok(Some((rest.to_vec(), buf.len()))),
        (None, Some(false)) => Ok(None),
    }
}

/// Reads a response from `buf` (everything received on the connection since the previous
/// message); `at_eof` says the stream has ended. Returns the response and the bytes it used.
pub fn parse_response(
    buf: &[u8],
    head_request: bool,
    at_eof: bool,
) -> Result<Option<(Response, usize)>, HttpError> {
    let mut storage = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut parsed = httparse::Response::new(&mut storage);
    let head_len = match parsed.parse(buf) {
        Ok(httparse::Status::Complete(n)) => n,
        Ok(httparse::Status::Partial) if at_eof => return Err(HttpError::Truncated),
        Ok(httparse::Status::Partial) => return Ok(None),
        Err(e) => return Err(HttpError::Head(http_reason(e))),
    };
    let status = parsed.code.unwrap_or(0);
    let headers = Headers::from_parsed(parsed.headers);
    let none = head_request || status == 204 || status == 304 || (100..200).contains(&status);
    match body_of(buf, head_len, &headers, none, Some(at_eof))? {
        Some((body, used)) => Ok(Some((
            Response {
                status,
                headers,
                body,
            },
            used,
        ))),
        None if at_eof => Err(HttpError::Truncated),
        None => Ok(None),
    }
}

/// Reads a request from `buf` (for a server); a request without a length has no body.
pub fn parse_request(buf: &[u8]) -> Result<Option<(Request, usize)>, HttpError> {
    let mut storage = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut parsed = httparse::Request::new(&mut storage);
    let head_len = match parsed.parse(buf) {
        Ok(httparse::Status::Complete(n)) => n,
        Ok(httparse::Status::Partial) => return Ok(None),
        Err(e) => return Err(HttpError::Head(http_reason(e))),
    };
    let method = parsed.method.unwrap_or("").to_string();
    let target = parsed.path.unwrap_or("").to_string();
    let headers = Headers::from_parsed(parsed.headers);
    Ok(
        body_of(buf, head_len, &headers, false, None)?.map(|(body, used)| {
            (
                Request {
                    method,
                    target,
                    headers,
                    body,
                },
                used,
            )
        }),
    )
}

fn http_reason(e: httparse::Error) -> &'static str {
    match e {
        httparse::Error::HeaderName => "invalid header name",
        httparse::Error::HeaderValue => "invalid header value",
        httparse::Error::NewLine => "invalid new line",
        httparse::Error::Status => "invalid status",
        httparse::Error::Token => "invalid token",
        httparse::Error::TooManyHeaders => "too many headers",
        httparse::Error::Version => "invalid HTTP version",
    }
}

/// `application/x-www-form-urlencoded` of `pairs`.
pub fn form_encode(pairs: &[(&str, &str)]) -> String {
    let mut out = String::new();
    for (i, (k, v)) in pairs.iter().enumerate() {
        if i > 0 {
            out.push('&');
        }
        percent_encode_into(&mut out, k);
        out.push('=');
        percent_encode_into(&mut out, v);
    }
    out
}

/// Percent-encodes `text` for a query or form value (unreserved characters kept).
pub fn percent_encode(text: &str) -> String {
    let mut out = String::new();
    percent_encode_into(&mut out, text);
    out
}

fn percent_encode_into(out: &mut String, text: &str) {
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&alloc::format!("%{b:02X}"));
        }
    }
}

/// Decodes `application/x-www-form-urlencoded` (or a query string) into pairs; `None` for a
/// bad escape or text that is not UTF-8.
pub fn form_decode(text: &str) -> Option<Vec<(String, String)>> {
    let decode = |s: &str| -> Option<String> {
        let mut bytes = Vec::with_capacity(s.len());
        let mut it = s.bytes();
        while let Some(b) = it.next() {
            match b {
                b'+' => bytes.push(b' '),
                b'%' => {
                    let hi = (it.next()? as char).to_digit(16)?;
                    let lo = (it.next()? as char).to_digit(16)?;
                    bytes.push((hi * 16 + lo) as u8);
                }
                b => bytes.push(b),
            }
        }
        String::from_utf8(bytes).ok()
    };
    text.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            Some((decode(k)?, decode(v)?))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_response_is_read_by_length_by_chunks_and_to_the_end() {
        let r =
            b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 2\r\n\r\n{}rest";
        let (resp, used) = parse_response(r, false, false).unwrap().unwrap();
        assert_eq!(
            (resp.status, resp.body.as_slice(), used),
            (200, &b"{}"[..], r.len() - 4)
        );
        let c = b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n2;x=y\r\nde\r\n0\r\n\r\n";
        let (resp, used) = parse_response(c, false, false).unwrap().unwrap();
        assert_eq!((resp.body.as_slice(), used), (&b"abcde"[..], c.len()));
        for n in 0..c.len() {
            assert_eq!(parse_response(&c[..n], false, false), Ok(None), "{n}");
        }
        let e = b"HTTP/1.0 200 OK\r\n\r\nall of it";
        assert_eq!(parse_response(e, false, false), Ok(None));
        assert_eq!(
            parse_response(e, false, true).unwrap().unwrap().0.body,
            b"all of it"
        );
        let empty = b"HTTP/1.1 204 No Content\r\n\r\n";
        assert!(parse_response(empty, false, false).unwrap().is_some());
    }

    #[test]
    fn bad_messages_are_refused_with_their_reason() {
        assert!(matches!(
            parse_response(
                b"HTTP/1.1 200 OK\r\nContent-Length: x\r\n\r\n",
                false,
                false
            ),
            Err(HttpError::BadLength)
        ));
        assert!(matches!(
            parse_response(
                b"HTTP/1.1 200 OK\r\nContent-Length: 99999999999\r\n\r\n",
                false,
                false
            ),
            Err(HttpError::TooLarge)
        ));
        assert!(matches!(
            parse_response(
                b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n",
                false,
                false
            ),
            Err(HttpError::BadChunk)
        ));
        assert!(matches!(
            parse_response(
                b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nab",
                false,
                true
            ),
            Err(HttpError::Truncated)
        ));
        assert!(matches!(
            parse_response(b"NOT HTTP\r\n\r\n", false, false),
            Err(HttpError::Head(_))
        ));
    }

    #[test]
    fn a_request_round_trips_and_forms_decode() {
        let body = form_encode(&[("value", "[[1,2,3],[1,0,0,0]]"), ("a b", "c&d")]);
        assert_eq!(
            body,
            "value=%5B%5B1%2C2%2C3%5D%2C%5B1%2C0%2C0%2C0%5D%5D&a%20b=c%26d"
        );
        let bytes = write_request(
            "POST",
            "/rw/rapid/execution?action=start",
            "127.0.0.1:80",
            &[("Accept", "application/json")],
            body.as_bytes(),
        );
        let (req, used) = parse_request(&bytes).unwrap().unwrap();
        assert_eq!(used, bytes.len());
        assert_eq!(
            (req.method.as_str(), req.target.as_str()),
            ("POST", "/rw/rapid/execution?action=start")
        );
        let pairs = form_decode(core::str::from_utf8(&req.body).unwrap()).unwrap();
        assert_eq!(pairs[0], ("value".into(), "[[1,2,3],[1,0,0,0]]".into()));
        assert_eq!(pairs[1], ("a b".into(), "c&d".into()));
        assert_eq!(form_decode("a=%zz"), None);
    }
}
