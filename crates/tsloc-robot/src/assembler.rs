//! Reassembling length-prefixed frames (RTDE frames, primary-interface packets) from a byte
//! stream fed in chunks of any size, in a fixed buffer: no I/O, no allocation. The shells read
//! whatever the socket has, [`FrameAssembler::push`] it, and take frames out with
//! [`FrameAssembler::frame`] and [`FrameAssembler::pop`].

/// How long the first frame in a buffer is, from its header: `Ok(None)` until the header is
/// complete, `Err` for a size that cannot be a frame.
pub type FrameLength = fn(&[u8]) -> Result<Option<usize>, FrameSizeError>;

/// A size field that no frame of this stream can have: the stream cannot be resynchronised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FrameSizeError {
    /// Shorter than the frame's own header.
    BelowHeader {
        /// The size field.
        size: usize,
    },
    /// Longer than the assembler holds.
    TooLong {
        /// The size field.
        size: usize,
        /// The assembler's capacity.
        capacity: usize,
    },
}

impl core::fmt::Display for FrameSizeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameSizeError::BelowHeader { size } => {
                write!(f, "a size field of {size}, shorter than the header")
            }
            FrameSizeError::TooLong { size, capacity } => {
                write!(f, "{size} bytes, more than the {capacity} a frame may have")
            }
        }
    }
}

impl core::error::Error for FrameSizeError {}

/// The size of an RTDE frame (`u16` big-endian, the 3-byte header included).
pub fn rtde_frame_length(buf: &[u8]) -> Result<Option<usize>, FrameSizeError> {
    let (Some(&hi), Some(&lo), Some(_)) = (buf.first(), buf.get(1), buf.get(2)) else {
        return Ok(None);
    };
    let size = usize::from(u16::from_be_bytes([hi, lo]));
    if size < 3 {
        return Err(FrameSizeError::BelowHeader { size });
    }
    Ok(Some(size))
}

/// The size of a primary-interface packet (`i32` big-endian, the 5-byte header included).
pub fn primary_packet_length(buf: &[u8]) -> Result<Option<usize>, FrameSizeError> {
    let Some(head) = buf.get(..5) else {
        return Ok(None);
    };
    let size = i32::from_be_bytes([head[0], head[1], head[2], head[3]]);
    match usize::try_from(size) {
        Ok(size) if size >= 5 => Ok(Some(size)),
        Ok(size) => Err(FrameSizeError::BelowHeader { size }),
        // A negative size field: as long as its magnitude says, which no capacity holds.
        Err(_) => Err(FrameSizeError::TooLong {
            size: size.unsigned_abs() as usize,
            capacity: 0,
        }),
    }
}

/// Frames of at most `N` bytes, reassembled.
#[derive(Debug, Clone)]
pub struct FrameAssembler<const N: usize> {
    buf: heapless::Vec<u8, N>,
    length: FrameLength,
}

impl<const N: usize> FrameAssembler<N> {
    /// An empty assembler for frames whose size `length` reads.
    pub const fn new(length: FrameLength) -> Self {
        Self {
            buf: heapless::Vec::new(),
            length,
        }
    }

    /// Takes as much of `input` as there is room for; returns how many bytes it took (take
    /// the complete frames out to make room for the rest).
    pub fn push(&mut self, input: &[u8]) -> usize {
        let room = N - self.buf.len();
        let taken = input.len().min(room);
        let _ = self
            .buf
            .extend_from_slice(input.get(..taken).unwrap_or(&[]));
        taken
    }

    /// The first complete frame, header included, if there is one.
    pub fn frame(&self) -> Result<Option<&[u8]>, FrameSizeError> {
        match (self.length)(&self.buf).map_err(|e| match e {
            FrameSizeError::TooLong { size, .. } => FrameSizeError::TooLong { size, capacity: N },
            below => below,
        })? {
            Some(size) if size > N => Err(FrameSizeError::TooLong { size, capacity: N }),
            Some(size) => Ok(self.buf.get(..size)),
            None => Ok(None),
        }
    }

    /// Drops the first frame (the one [`FrameAssembler::frame`] returned).
    pub fn pop(&mut self) {
        if let Ok(Some(size)) = (self.length)(&self.buf) {
            let size = size.min(self.buf.len());
            self.buf.copy_within(size.., 0);
            self.buf.truncate(self.buf.len() - size);
        }
    }

    /// Bytes of an incomplete frame waiting for the rest.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::*;

    #[test]
    fn frames_come_out_whole_at_every_chunk_size() {
        let mut stream = Vec::new();
        for (i, len) in [3usize, 7, 20, 3, 64].iter().enumerate() {
            let mut frame = std::vec![0u8; *len];
            frame[..2].copy_from_slice(&(*len as u16).to_be_bytes());
            frame[2] = b'U';
            for (k, b) in frame.iter_mut().enumerate().skip(3) {
                *b = (i * 31 + k) as u8;
            }
            stream.extend(frame);
        }
        for chunk in 1..=70 {
            let mut asm = FrameAssembler::<64>::new(rtde_frame_length);
            let mut frames = Vec::new();
            for piece in stream.chunks(chunk) {
                let mut rest = piece;
                while !rest.is_empty() {
                    let taken = asm.push(rest);
                    rest = &rest[taken..];
                    while let Some(frame) = asm.frame().unwrap() {
                        frames.push(frame.to_vec());
                        asm.pop();
                    }
                }
            }
            assert_eq!(frames.concat(), stream, "chunk {chunk}");
            assert_eq!(frames.len(), 5);
            assert_eq!(asm.pending(), 0);
        }
    }

    #[test]
    fn impossible_sizes_are_errors() {
        let mut asm = FrameAssembler::<16>::new(rtde_frame_length);
        asm.push(&[0, 2, b'U']);
        assert_eq!(asm.frame(), Err(FrameSizeError::BelowHeader { size: 2 }));
        let mut asm = FrameAssembler::<16>::new(rtde_frame_length);
        asm.push(&[0, 17, b'U']);
        assert_eq!(
            asm.frame(),
            Err(FrameSizeError::TooLong {
                size: 17,
                capacity: 16
            })
        );
        let mut asm = FrameAssembler::<16>::new(primary_packet_length);
        asm.push(&[0xff, 0xff, 0xff, 0xff, 16]);
        assert!(asm.frame().is_err());
        let mut asm = FrameAssembler::<16>::new(primary_packet_length);
        asm.push(&[0, 0, 0, 6, 16, 9, 0, 0]);
        assert_eq!(asm.frame(), Ok(Some(&[0, 0, 0, 6, 16, 9][..])));
    }
}
