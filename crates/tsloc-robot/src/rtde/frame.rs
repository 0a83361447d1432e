//! RTDE frames (TCP 30004, big-endian): `u16 size` (whole frame, header included), `u8 type`,
//! payload. Requests are written into the caller's buffer; replies are read without allocation.

use core::fmt;

/// RTDE message types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum MessageType {
    /// `V`: request protocol version.
    RequestProtocolVersion,
    /// `v`: get URControl version.
    GetUrControlVersion,
    /// `M`: text message.
    TextMessage,
    /// `O`: control package setup outputs.
    SetupOutputs,
    /// `I`: control package setup inputs.
    SetupInputs,
    /// `S`: control package start.
    Start,
    /// `P`: control package pause.
    Pause,
    /// `U`: data package.
    DataPackage,
}

impl MessageType {
    /// The type byte.
    pub const fn code(self) -> u8 {
        match self {
            MessageType::RequestProtocolVersion => b'V',
            MessageType::GetUrControlVersion => b'v',
            MessageType::TextMessage => b'M',
            MessageType::SetupOutputs => b'O',
            MessageType::SetupInputs => b'I',
            MessageType::Start => b'S',
            MessageType::Pause => b'P',
            MessageType::DataPackage => b'U',
        }
    }

    /// The type for a type byte.
    pub const fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            b'V' => MessageType::RequestProtocolVersion,
            b'v' => MessageType::GetUrControlVersion,
            b'M' => MessageType::TextMessage,
            b'O' => MessageType::SetupOutputs,
            b'I' => MessageType::SetupInputs,
            b'S' => MessageType::Start,
            b'P' => MessageType::Pause,
            b'U' => MessageType::DataPackage,
            _ => return None,
        })
    }
}

/// What was wrong with a frame, and at which byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FrameError {
    /// Fewer bytes than the header or the size field says; more are needed.
    Incomplete {
        /// Bytes the frame needs in all.
        needed: usize,
    },
    /// The size field is below the 3-byte header.
    BadSize {
        /// The size field.
        size: u16,
    },
    /// The type byte is not an RTDE type.
    UnknownType {
        /// The byte.
        code: u8,
    },
    /// The payload is shorter than its message needs, or has bytes left over, at this offset.
    BadPayload {
        /// Byte offset in the frame.
        offset: usize,
    },
    /// The output buffer is too small for the request.
    BufferTooSmall,
    /// A request's names are longer than RTDE's 2048-byte limit, or not ASCII.
    BadNames,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Incomplete { needed } => {
                write!(f, "incomplete frame: {needed} bytes needed")
            }
            FrameError::BadSize { size } => {
                write!(f, "size field {size} is smaller than the header")
            }
            FrameError::UnknownType { code } => write!(f, "unknown message type {code:#04x}"),
            FrameError::BadPayload { offset } => write!(f, "malformed payload at byte {offset}"),
            FrameError::BufferTooSmall => write!(f, "output buffer too small"),
            FrameError::BadNames => write!(f, "variable names longer than 2048 bytes or not ASCII"),
        }
    }
}

impl core::error::Error for FrameError {}

/// The length of the first frame in `buf` once its header has arrived (`None` before that).
pub fn frame_len(buf: &[u8]) -> Option<usize> {
    let size = u16::from_be_bytes([*buf.first()?, *buf.get(1)?]);
    Some(usize::from(size))
}

/// Splits off the first complete frame: its type, its payload and the rest of `buf`.
pub fn split_frame(buf: &[u8]) -> Result<(MessageType, &[u8], &[u8]), FrameError> {
    let size = frame_len(buf).ok_or(FrameError::Incomplete { needed: 3 })?;
    if size < 3 {
        return Err(FrameError::BadSize { size: size as u16 });
    }
    if buf.len() < size {
        return Err(FrameError::Incomplete { needed: size });
    }
    let code = *buf.get(2).ok_or(FrameError::Incomplete { needed: 3 })?;
    let kind = MessageType::from_code(code).ok_or(FrameError::UnknownType { code })?;
    let payload = buf
        .get(3..size)
        .ok_or(FrameError::Incomplete { needed: size })?;
    Ok((kind, payload, buf.get(size..).unwrap_or(&[])))
}

/// Writes a frame of `kind` whose payload `write` fills; returns the frame length.
pub(crate) fn write_frame(
    out: &mut [u8],
    kind: MessageType,
    write: impl FnOnce(&mut [u8]) -> Result<usize, FrameError>,
) -> Result<usize, FrameError> {
    let payload = out.get_mut(3..).ok_or(FrameError::BufferTooSmall)?;
    let n = write(payload)?;
    let size = u16::try_from(n + 3).map_err(|_| FrameError::BufferTooSmall)?;
    let head = out.get_mut(..3).ok_or(FrameError::BufferTooSmall)?;
    head.copy_from_slice(&[(size >> 8) as u8, size as u8, kind.code()]);
    Ok(n + 3)
}
