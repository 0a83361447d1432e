//! The receive buffer every shell reads into and hands to its exchange ([`Received`]), the
//! longest line an exchange keeps ([`MAX_LINE`]), and what the input so far amounts to
//! ([`Progress`]).

/// What the input so far amounts to, in every protocol's exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Progress {
    /// The reply has not arrived yet.
    Waiting,
    /// The reply is complete.
    Replied,
}

/// Longest reply line accepted.
pub const MAX_LINE: usize = 512;

/// Bytes read at a time by the shells.
pub const RX_CHUNK: usize = 64;

/// Bytes a shell has read but not yet handed to its exchange (what follows a reply stays for
/// the next call).
#[derive(Debug, Clone)]
pub struct Received {
    buf: [u8; RX_CHUNK],
    len: usize,
    pos: usize,
}

impl Default for Received {
    fn default() -> Self {
        Self::new()
    }
}

impl Received {
    /// Nothing received.
    pub const fn new() -> Self {
        Self {
            buf: [0; RX_CHUNK],
            len: 0,
            pos: 0,
        }
    }

    /// Whether every byte read was handed over: time to read more.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.len
    }

    /// The buffer to read into next (only when [`Received::is_empty`]).
    pub fn space(&mut self) -> &mut [u8] {
        self.pos = 0;
        self.len = 0;
        &mut self.buf
    }

    /// Records that `n` bytes were read into [`Received::space`].
    pub fn filled(&mut self, n: usize) {
        self.len = n.min(RX_CHUNK);
    }

    /// Hands what is left to an exchange's input handler, which says how much it consumed.
    pub fn feed<E>(
        &mut self,
        handle: impl FnOnce(&[u8]) -> (usize, Result<Progress, E>),
    ) -> Result<Progress, E> {
        let (used, progress) = handle(self.buf.get(self.pos..self.len).unwrap_or(&[]));
        self.pos += used;
        progress
    }
}
