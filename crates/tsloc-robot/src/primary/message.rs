//! ROBOT_MESSAGE (type 20) on the primary interface: `i32 size · u8 20 · u64 timestamp ·
//! i8 source · i8 message type · body`. Field order after the UR client library
//! (`src/primary/robot_message/*.cpp`): KEY = `i32 code · i32 argument · u8 title length ·
//! title · text`; RUNTIME_EXCEPTION = `i32 line · i32 column · text`; ERROR_CODE =
//! `i32 code · i32 argument · i32 report level · u32 data type · u32 data · text` (the text at
//! body byte 20: the client library reads the data type as a u32 since commit 886d9e2, after
//! an earlier u8 that put it at 17); TEXT = text.

use crate::primary::state::PrimaryError;

/// Top-level packet type of robot messages.
pub const ROBOT_MESSAGE: u8 = 20;
/// KEY title when a program starts; the text is the program name.
pub const PROGRAM_STARTED: &str = "PROGRAM_XXX_STARTED";
/// KEY title when a program stops; the text is the program name.
pub const PROGRAM_STOPPED: &str = "PROGRAM_XXX_STOPPED";

const TEXT: u8 = 0;
const ERROR_CODE: u8 = 6;
const KEY: u8 = 7;
const RUNTIME_EXCEPTION: u8 = 10;

/// A decoded robot message. Text is taken as UTF-8 where it is, else replaced by `"<binary>"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotMessage<'a> {
    /// A plain text message.
    Text {
        /// The text.
        text: &'a str,
    },
    /// A KEY message, e.g. `PROGRAM_XXX_STARTED` with the program name as text.
    Key {
        /// Message code.
        code: i32,
        /// Message argument.
        argument: i32,
        /// The title.
        title: &'a str,
        /// The text.
        text: &'a str,
    },
    /// An error code (C-codes), with its report level (2 warning, 3 violation, 4 fault, …).
    ErrorCode {
        /// Code, e.g. 210 for C210.
        code: i32,
        /// Argument.
        argument: i32,
        /// Report level.
        level: i32,
        /// The text.
        text: &'a str,
    },
    /// A URScript runtime exception at a line and column of the program.
    RuntimeException {
        /// Line.
        line: i32,
        /// Column.
        column: i32,
        /// The text.
        text: &'a str,
    },
    /// Another message type, not decoded.
    Other {
        /// Its message type.
        message_type: u8,
    },
}

fn text(bytes: &[u8]) -> &str {
    core::str::from_utf8(bytes).unwrap_or("<binary>")
}

fn i32_at(b: &[u8], at: usize) -> Option<i32> {
    let s = b.get(at..at + 4)?;
    Some(i32::from_be_bytes([s[0], s[1], s[2], s[3]]))
}

/// Decodes a ROBOT_MESSAGE packet (`buf` starts at its size field): its controller timestamp
/// (raw), source and message.
pub fn decode_robot_message(buf: &[u8]) -> Result<(u64, i8, RobotMessage<'_>), PrimaryError> {
    let (size, _) = crate::primary::packet_header(buf)?;
    let packet = buf
        .get(..size)
        .ok_or(PrimaryError::Incomplete { needed: size })?;
    let head = packet
        .get(5..15)
        .ok_or(PrimaryError::BadSize { offset: 0 })?;
    let mut ts = [0u8; 8];
    ts.copy_from_slice(&head[..8]);
    let (source, message_type) = (head[8] as i8, head[9]);
    let body = packet.get(15..).unwrap_or(&[]);
    let short = PrimaryError::ShortSubPackage {
        subtype: message_type,
        offset: 15,
    };
    let message = match message_type {
        TEXT => RobotMessage::Text { text: text(body) },
        KEY => {
            let title_len = usize::from(*body.get(8).ok_or(short)?);
            let title = body.get(9..9 + title_len).ok_or(short)?;
            RobotMessage::Key {
                code: i32_at(body, 0).ok_or(short)?,
                argument: i32_at(body, 4).ok_or(short)?,
                title: text(title),
                text: text(body.get(9 + title_len..).unwrap_or(&[])),
            }
        }
        ERROR_CODE => RobotMessage::ErrorCode {
            code: i32_at(body, 0).ok_or(short)?,
            argument: i32_at(body, 4).ok_or(short)?,
            level: i32_at(body, 8).ok_or(short)?,
            text: text(body.get(20..).ok_or(short)?),
        },
        RUNTIME_EXCEPTION => RobotMessage::RuntimeException {
            line: i32_at(body, 0).ok_or(short)?,
            column: i32_at(body, 4).ok_or(short)?,
            text: text(body.get(8..).ok_or(short)?),
        },
        other => RobotMessage::Other {
            message_type: other,
        },
    };
    Ok((u64::from_be_bytes(ts), source, message))
}

/// Writes a ROBOT_MESSAGE packet (the controller's side, for simulators and tests); returns its
/// length. `Other` writes an empty body of that type. `None` when `out` is too small.
pub fn write_robot_message(
    timestamp: u64,
    source: i8,
    message: &RobotMessage<'_>,
    out: &mut [u8],
) -> Option<usize> {
    let mut w = crate::primary::state::Writer::new(out);
    w.put(&[0; 4])?;
    w.put(&[ROBOT_MESSAGE])?;
    w.put(&timestamp.to_be_bytes())?;
    w.put(&[source as u8])?;
    match *message {
        RobotMessage::Text { text } => {
            w.put(&[TEXT])?;
            w.put(text.as_bytes())?;
        }
        RobotMessage::Key {
            code,
            argument,
            title,
            text,
        } => {
            w.put(&[KEY])?;
            w.put(&code.to_be_bytes())?;
            w.put(&argument.to_be_bytes())?;
            w.put(&[u8::try_from(title.len()).ok()?])?;
            w.put(title.as_bytes())?;
            w.put(text.as_bytes())?;
        }
        RobotMessage::ErrorCode {
            code,
            argument,
            level,
            text,
        } => {
            w.put(&[ERROR_CODE])?;
            w.put(&code.to_be_bytes())?;
            w.put(&argument.to_be_bytes())?;
            w.put(&level.to_be_bytes())?;
            // u32 data type, u32 data.
            w.put(&[0; 8])?;
            w.put(text.as_bytes())?;
        }
        RobotMessage::RuntimeException { line, column, text } => {
            w.put(&[RUNTIME_EXCEPTION])?;
            w.put(&line.to_be_bytes())?;
            w.put(&column.to_be_bytes())?;
            w.put(text.as_bytes())?;
        }
        RobotMessage::Other { message_type } => w.put(&[message_type])?,
    }
    w.finish()
}
