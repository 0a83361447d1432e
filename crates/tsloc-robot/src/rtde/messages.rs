//! RTDE requests (client → controller) and replies (controller → client), protocol version 2.

use core::fmt;

use crate::rtde::frame::{FrameError, MessageType, split_frame, write_frame};

/// Longest comma-separated name list RTDE accepts, bytes.
pub const MAX_NAMES: usize = 2048;

fn put(out: &mut [u8], at: usize, bytes: &[u8]) -> Result<usize, FrameError> {
    out.get_mut(at..at + bytes.len())
        .ok_or(FrameError::BufferTooSmall)?
        .copy_from_slice(bytes);
    Ok(at + bytes.len())
}

fn names_ok(names: &str) -> Result<(), FrameError> {
    if names.len() <= MAX_NAMES && names.is_ascii() {
        Ok(())
    } else {
        Err(FrameError::BadNames)
    }
}

/// `V`: request protocol `version` (2 for everything here).
pub fn request_protocol_version(version: u16, out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::RequestProtocolVersion, |p| {
        put(p, 0, &version.to_be_bytes())
    })
}

/// `v`: get the URControl version.
pub fn get_urcontrol_version(out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::GetUrControlVersion, |_| Ok(0))
}

/// `O`: output recipe at `frequency` Hz (protocol 2), or without a frequency (protocol 1).
pub fn setup_outputs(
    frequency: Option<f64>,
    names: &str,
    out: &mut [u8],
) -> Result<usize, FrameError> {
    names_ok(names)?;
    write_frame(out, MessageType::SetupOutputs, |p| {
        let at = match frequency {
            Some(f) => put(p, 0, &f.to_be_bytes())?,
            None => 0,
        };
        put(p, at, names.as_bytes())
    })
}

/// `I`: input recipe.
pub fn setup_inputs(names: &str, out: &mut [u8]) -> Result<usize, FrameError> {
    names_ok(names)?;
    write_frame(out, MessageType::SetupInputs, |p| {
        put(p, 0, names.as_bytes())
    })
}

/// `S`: start streaming.
pub fn start(out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::Start, |_| Ok(0))
}

/// `P`: pause streaming.
pub fn pause(out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::Pause, |_| Ok(0))
}

/// `U`: an input data package for `recipe_id` with already serialised big-endian values.
pub fn input_data(recipe_id: u8, values: &[u8], out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::DataPackage, |p| {
        let at = put(p, 0, &[recipe_id])?;
        put(p, at, values)
    })
}

/// A controller reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reply<'a> {
    /// `V`: whether the protocol version was accepted.
    ProtocolVersion {
        /// Accepted.
        accepted: bool,
    },
    /// `v`: the controller's software version.
    UrControlVersion {
        /// Major.
        major: u32,
        /// Minor.
        minor: u32,
        /// Bug fix.
        bugfix: u32,
        /// Build.
        build: u32,
    },
    /// `O` / `I`: the recipe id (0 on failure) and the comma-separated types (`NOT_FOUND`,
    /// `IN_USE` for names that failed).
    Setup {
        /// Outputs (`O`) or inputs (`I`).
        outputs: bool,
        /// Recipe id; 0 means refused.
        recipe_id: u8,
        /// The types, comma-separated.
        types: &'a str,
    },
    /// `S` / `P`: whether start or pause was accepted.
    Control {
        /// Start (`S`) or pause (`P`).
        start: bool,
        /// Accepted.
        accepted: bool,
    },
    /// `M`: a text message (protocol 2 layout).
    Text {
        /// The message.
        message: &'a str,
        /// Its source.
        source: &'a str,
        /// 0 exception, 1 error, 2 warning, 3 info.
        level: u8,
    },
    /// `U`: an output data package.
    Data {
        /// The output recipe id.
        recipe_id: u8,
        /// The values, big-endian, in recipe order.
        values: &'a [u8],
    },
}

impl fmt::Display for Reply<'_> {
    /// The reply in words, for messages about an unexpected one.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reply::ProtocolVersion { accepted } => write!(
                f,
                "a protocol version reply ({})",
                if *accepted { "accepted" } else { "refused" }
            ),
            Reply::UrControlVersion {
                major,
                minor,
                bugfix,
                build,
            } => write!(f, "URControl version {major}.{minor}.{bugfix}.{build}"),
            Reply::Setup {
                outputs, recipe_id, ..
            } => write!(
                f,
                "an {} setup reply (recipe {recipe_id})",
                if *outputs { "output" } else { "input" }
            ),
            Reply::Control { start, accepted } => write!(
                f,
                "a {} reply ({})",
                if *start { "start" } else { "pause" },
                if *accepted { "accepted" } else { "refused" }
            ),
            Reply::Text { message, level, .. } => {
                write!(f, "a text message (level {level}): \"{message}\"")
            }
            Reply::Data { recipe_id, .. } => write!(f, "a data package (recipe {recipe_id})"),
        }
    }
}

fn bad(offset: usize) -> FrameError {
    FrameError::BadPayload { offset }
}

fn exact<const N: usize>(payload: &[u8]) -> Result<[u8; N], FrameError> {
    if payload.len() != N {
        return Err(bad(3 + payload.len().min(N)));
    }
    let mut a = [0u8; N];
    a.copy_from_slice(payload);
    Ok(a)
}

fn ascii(bytes: &[u8], offset: usize) -> Result<&str, FrameError> {
    core::str::from_utf8(bytes)
        .ok()
        .filter(|s| s.is_ascii())
        .ok_or(bad(offset))
}

/// Decodes the first frame of `buf`; returns the reply and the bytes after it.
pub fn decode_reply(buf: &[u8]) -> Result<(Reply<'_>, &[u8]), FrameError> {
    let (kind, p, rest) = split_frame(buf)?;
    let reply = match kind {
        MessageType::RequestProtocolVersion => Reply::ProtocolVersion {
            accepted: exact::<1>(p)?[0] != 0,
        },
        MessageType::GetUrControlVersion => {
            let b = exact::<16>(p)?;
            let u = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
            Reply::UrControlVersion {
                major: u(0),
                minor: u(4),
                bugfix: u(8),
                build: u(12),
            }
        }
        MessageType::SetupOutputs | MessageType::SetupInputs => {
            let (&recipe_id, types) = p.split_first().ok_or(bad(3))?;
            Reply::Setup {
                outputs: kind == MessageType::SetupOutputs,
                recipe_id,
                types: ascii(types, 4)?,
            }
        }
        MessageType::Start | MessageType::Pause => Reply::Control {
            start: kind == MessageType::Start,
            accepted: exact::<1>(p)?[0] != 0,
        },
        MessageType::TextMessage => {
            let (&len, rest) = p.split_first().ok_or(bad(3))?;
            let message = rest.get(..usize::from(len)).ok_or(bad(4))?;
            let rest = rest.get(usize::from(len)..).unwrap_or(&[]);
            let (&slen, rest) = rest.split_first().ok_or(bad(4 + usize::from(len)))?;
            let source = rest
                .get(..usize::from(slen))
                .ok_or(bad(5 + usize::from(len)))?;
            let tail = rest.get(usize::from(slen)..).unwrap_or(&[]);
            let level = exact::<1>(tail)?[0];
            Reply::Text {
                message: ascii(message, 4)?,
                source: ascii(source, 5 + usize::from(len))?,
                level,
            }
        }
        MessageType::DataPackage => {
            let (&recipe_id, values) = p.split_first().ok_or(bad(3))?;
            Reply::Data { recipe_id, values }
        }
    };
    Ok((reply, rest))
}
