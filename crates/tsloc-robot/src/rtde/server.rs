//! The controller's side of RTDE: client requests decoded, replies and output data packages
//! written. Used by simulated controllers and by tests that check a client's bytes.

use crate::rtde::frame::{FrameError, MessageType, split_frame, write_frame};
use crate::rtde::values::RtdeValue;

/// A client request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request<'a> {
    /// `V`: the protocol version asked for.
    ProtocolVersion {
        /// Version.
        version: u16,
    },
    /// `v`: get the URControl version.
    UrControlVersion,
    /// `O`: output recipe (the frequency is present under protocol 2).
    SetupOutputs {
        /// Hz, protocol 2.
        frequency: Option<f64>,
        /// Comma-separated variable names.
        names: &'a str,
    },
    /// `I`: input recipe.
    SetupInputs {
        /// Comma-separated variable names.
        names: &'a str,
    },
    /// `S`: start.
    Start,
    /// `P`: pause.
    Pause,
    /// `U`: input data for a recipe.
    InputData {
        /// Recipe id.
        recipe_id: u8,
        /// Values, big-endian, in recipe order.
        values: &'a [u8],
    },
    /// `M`: a text message from the client.
    Text {
        /// The raw payload.
        payload: &'a [u8],
    },
}

fn names(bytes: &[u8], offset: usize) -> Result<&str, FrameError> {
    core::str::from_utf8(bytes)
        .ok()
        .filter(|s| s.is_ascii())
        .ok_or(FrameError::BadPayload { offset })
}

/// Decodes the first request in `buf` under the negotiated `protocol` (1 or 2; 2 before any
/// negotiation is the safe reading only after `V` was accepted); returns it and the rest.
pub fn decode_request(buf: &[u8], protocol: u16) -> Result<(Request<'_>, &[u8]), FrameError> {
    let (kind, p, rest) = split_frame(buf)?;
    let request = match kind {
        MessageType::RequestProtocolVersion => {
            let b = p
                .get(..2)
                .filter(|_| p.len() == 2)
                .ok_or(FrameError::BadPayload {
                    offset: 3 + p.len().min(2),
                })?;
            Request::ProtocolVersion {
                version: u16::from_be_bytes([b[0], b[1]]),
            }
        }
        MessageType::GetUrControlVersion => Request::UrControlVersion,
        MessageType::SetupOutputs if protocol >= 2 => {
            let f = p.get(..8).ok_or(FrameError::BadPayload { offset: 3 })?;
            let mut a = [0u8; 8];
            a.copy_from_slice(f);
            Request::SetupOutputs {
                frequency: Some(f64::from_be_bytes(a)),
                names: names(p.get(8..).unwrap_or(&[]), 11)?,
            }
        }
        MessageType::SetupOutputs => Request::SetupOutputs {
            frequency: None,
            names: names(p, 3)?,
        },
        MessageType::SetupInputs => Request::SetupInputs {
            names: names(p, 3)?,
        },
        MessageType::Start => Request::Start,
        MessageType::Pause => Request::Pause,
        MessageType::DataPackage => {
            let (&recipe_id, values) = p
                .split_first()
                .ok_or(FrameError::BadPayload { offset: 3 })?;
            Request::InputData { recipe_id, values }
        }
        MessageType::TextMessage => Request::Text { payload: p },
    };
    Ok((request, rest))
}

fn put(out: &mut [u8], at: usize, bytes: &[u8]) -> Result<usize, FrameError> {
    out.get_mut(at..at + bytes.len())
        .ok_or(FrameError::BufferTooSmall)?
        .copy_from_slice(bytes);
    Ok(at + bytes.len())
}

/// `V` reply.
pub fn write_protocol_version_reply(accepted: bool, out: &mut [u8]) -> Result<usize, FrameError> {
    write_frame(out, MessageType::RequestProtocolVersion, |p| {
        put(p, 0, &[u8::from(accepted)])
    })
}

/// `v` reply: major, minor, bugfix, build.
pub fn write_urcontrol_version_reply(
    version: [u32; 4],
    out: &mut [u8],
) -> Result<usize, FrameError> {
    write_frame(out, MessageType::GetUrControlVersion, |p| {
        version
            .iter()
            .try_fold(0, |at, v| put(p, at, &v.to_be_bytes()))
    })
}

/// `O` / `I` reply: the recipe id (0 refuses) and the comma-separated types.
pub fn write_setup_reply(
    outputs: bool,
    recipe_id: u8,
    types: &str,
    out: &mut [u8],
) -> Result<usize, FrameError> {
    let kind = if outputs {
        MessageType::SetupOutputs
    } else {
        MessageType::SetupInputs
    };
    write_frame(out, kind, |p| {
        let at = put(p, 0, &[recipe_id])?;
        put(p, at, types.as_bytes())
    })
}

/// `S` / `P` reply.
pub fn write_control_reply(
    start: bool,
    accepted: bool,
    out: &mut [u8],
) -> Result<usize, FrameError> {
    let kind = if start {
        MessageType::Start
    } else {
        MessageType::Pause
    };
    write_frame(out, kind, |p| put(p, 0, &[u8::from(accepted)]))
}

/// `M` text message, protocol 2 layout (message and source at most 255 bytes each).
pub fn write_text_message(
    message: &str,
    source: &str,
    level: u8,
    out: &mut [u8],
) -> Result<usize, FrameError> {
    let m = u8::try_from(message.len()).map_err(|_| FrameError::BadNames)?;
    let s = u8::try_from(source.len()).map_err(|_| FrameError::BadNames)?;
    write_frame(out, MessageType::TextMessage, |p| {
        let at = put(p, 0, &[m])?;
        let at = put(p, at, message.as_bytes())?;
        let at = put(p, at, &[s])?;
        let at = put(p, at, source.as_bytes())?;
        put(p, at, &[level])
    })
}

/// Serialises one value big-endian at `at`; returns the end offset.
pub fn put_value(value: &RtdeValue, out: &mut [u8], at: usize) -> Result<usize, FrameError> {
    match *value {
        RtdeValue::Bool(b) => put(out, at, &[u8::from(b)]),
        RtdeValue::Unsigned(u) => put(out, at, &u.to_be_bytes()),
        RtdeValue::Int(i) => put(out, at, &i.to_be_bytes()),
        RtdeValue::Double(d) => put(out, at, &d.to_be_bytes()),
        RtdeValue::Vector3(v) => v.iter().try_fold(at, |a, x| put(out, a, &x.to_be_bytes())),
        RtdeValue::Vector6(v) => v.iter().try_fold(at, |a, x| put(out, a, &x.to_be_bytes())),
        RtdeValue::Int6(v) => v.iter().try_fold(at, |a, x| put(out, a, &x.to_be_bytes())),
        RtdeValue::Uint6(v) => v.iter().try_fold(at, |a, x| put(out, a, &x.to_be_bytes())),
    }
}

/// `U` output data package: `values` serialised with the recipe's `types` (so an unsigned
/// value takes the width its type says).
pub fn write_data_package(
    recipe_id: u8,
    types: &str,
    values: &[RtdeValue],
    out: &mut [u8],
) -> Result<usize, FrameError> {
    write_frame(out, MessageType::DataPackage, |p| {
        let mut at = put(p, 0, &[recipe_id])?;
        let mut kinds = types.split(',');
        for v in values {
            let kind = kinds.next().map(str::trim).ok_or(FrameError::BadNames)?;
            at = match (kind, v) {
                ("UINT8", RtdeValue::Unsigned(u)) => put(
                    p,
                    at,
                    &[u8::try_from(*u).map_err(|_| FrameError::BadNames)?],
                )?,
                ("UINT32", RtdeValue::Unsigned(u)) => put(
                    p,
                    at,
                    &u32::try_from(*u)
                        .map_err(|_| FrameError::BadNames)?
                        .to_be_bytes(),
                )?,
                _ => put_value(v, p, at)?,
            };
        }
        Ok(at)
    })
}
