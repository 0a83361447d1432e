//! Splitting a byte stream into lines, fed in chunks of any size. Accepts CR LF, LF and CR-only
//! line ends, or frames that end in one byte of their own (ETX for Topcon GTS); a line longer
//! than the buffer is reported once and skipped, so the framer always makes progress.

/// What ends a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Terminator {
    /// CR LF, LF or CR alone.
    #[default]
    LineEnd,
    /// This byte (not kept in the line); CR and LF before a line's first byte are skipped, so
    /// an instrument that sends `ETX CR LF` frames the same as one that sends `ETX`.
    Byte(u8),
}

/// A line framer with a fixed buffer of `N` bytes.
#[derive(Debug, Clone)]
pub struct LineFramer<const N: usize> {
    buf: heapless::Vec<u8, N>,
    overflowed: bool,
    last_was_cr: bool,
    /// The buffer holds a line already handed out; clear it on the next byte.
    complete: bool,
    terminator: Terminator,
}

/// What one input byte produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framed<'a> {
    /// Nothing yet.
    Pending,
    /// A complete line, without its terminator.
    Line(&'a [u8]),
    /// A line longer than the buffer ended here; its bytes were dropped.
    Overflow,
}

impl<const N: usize> Default for LineFramer<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> LineFramer<N> {
    /// An empty framer.
    pub const fn new() -> Self {
        Self {
            buf: heapless::Vec::new(),
            overflowed: false,
            last_was_cr: false,
            complete: false,
            terminator: Terminator::LineEnd,
        }
    }

    /// An empty framer whose lines end as `terminator` says.
    pub const fn with_terminator(terminator: Terminator) -> Self {
        let mut framer = Self::new();
        framer.terminator = terminator;
        framer
    }

    /// What ends a line from now on (a partial line is dropped).
    pub fn set_terminator(&mut self, terminator: Terminator) {
        self.reset();
        self.terminator = terminator;
    }

    /// Feeds one byte.
    pub fn push(&mut self, byte: u8) -> Framed<'_> {
        if core::mem::take(&mut self.complete) {
            self.buf.clear();
        }
        if let Terminator::Byte(end) = self.terminator {
            return self.push_framed(byte, end);
        }
        let after_cr = core::mem::replace(&mut self.last_was_cr, byte == b'\r');
        if byte == b'\n' && after_cr {
            return Framed::Pending; // the LF of a CR LF: the line ended at the CR
        }
        if byte == b'\r' || byte == b'\n' {
            if core::mem::take(&mut self.overflowed) {
                self.buf.clear();
                return Framed::Overflow;
            }
            self.complete = true;
            return Framed::Line(&self.buf);
        }
        if self.buf.push(byte).is_err() {
            self.overflowed = true;
        }
        Framed::Pending
    }

    fn push_framed(&mut self, byte: u8, end: u8) -> Framed<'_> {
        if byte == end {
            if core::mem::take(&mut self.overflowed) {
                self.buf.clear();
                return Framed::Overflow;
            }
            self.complete = true;
            return Framed::Line(&self.buf);
        }
        if (byte == b'\r' || byte == b'\n') && self.buf.is_empty() && !self.overflowed {
            return Framed::Pending;
        }
        if self.buf.push(byte).is_err() {
            self.overflowed = true;
        }
        Framed::Pending
    }

    /// The line most recently returned by [`LineFramer::push`] (empty if none is complete).
    pub fn last_line(&self) -> &[u8] {
        if self.complete { &self.buf } else { &[] }
    }

    /// Bytes of an unterminated line waiting for its end (empty right after a line).
    pub fn pending(&self) -> &[u8] {
        if self.complete || self.overflowed {
            &[]
        } else {
            &self.buf
        }
    }

    /// Drops any partial line.
    pub fn reset(&mut self) {
        self.buf.clear();
        self.overflowed = false;
        self.last_was_cr = false;
        self.complete = false;
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;

    fn lines(input: &[u8]) -> Vec<Vec<u8>> {
        let mut f = LineFramer::<16>::new();
        let mut out = Vec::new();
        for &b in input {
            match f.push(b) {
                Framed::Line(l) => out.push(l.to_vec()),
                Framed::Overflow => out.push(b"<overflow>".to_vec()),
                Framed::Pending => {}
            }
        }
        if !f.pending().is_empty() {
            out.push(f.pending().to_vec());
        }
        out
    }

    #[test]
    fn frames_that_end_in_a_byte_of_their_own() {
        let mut f = LineFramer::<16>::with_terminator(Terminator::Byte(0x03));
        let mut out = Vec::new();
        for &b in b"\x06006\x03\r\n?+01\x03\n0123456789abcdefXYZ\x03ok\x03" {
            match f.push(b) {
                Framed::Line(l) => out.push(l.to_vec()),
                Framed::Overflow => out.push(b"<overflow>".to_vec()),
                Framed::Pending => {}
            }
        }
        assert_eq!(
            out,
            [
                b"\x06006".to_vec(),
                b"?+01".to_vec(),
                b"<overflow>".to_vec(),
                b"ok".to_vec()
            ]
        );
    }

    #[test]
    fn every_line_end_and_overflow() {
        assert_eq!(
            lines(b"a\r\nb\nc\rd"),
            [b"a".to_vec(), b"b".to_vec(), b"c".to_vec(), b"d".to_vec()]
        );
        assert_eq!(lines(b"\r\n\r\n"), [b"".to_vec(), b"".to_vec()]);
        assert_eq!(
            lines(b"0123456789abcdefXYZ\nok\n"),
            [b"<overflow>".to_vec(), b"ok".to_vec()]
        );
    }
}
