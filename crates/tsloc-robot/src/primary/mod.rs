//! The UR primary/secondary interface (TCP 30001/30002): packets `i32 size · u8 type`.
//!
//! * [`state`]: ROBOT_STATE (type 16), walked by sub-package size; written back for simulators.
//! * [`message`]: ROBOT_MESSAGE (type 20): text, KEY (`PROGRAM_XXX_STARTED` / `_STOPPED`),
//!   error-code and runtime-exception messages.
//! * [`split_packet`]: splits a byte stream into whole packets.

pub mod message;
pub mod state;

pub use message::{
    PROGRAM_STARTED, PROGRAM_STOPPED, ROBOT_MESSAGE, RobotMessage, decode_robot_message,
    write_robot_message,
};
pub use state::{
    CartesianInfo, ConfigurationData, Joint, KinematicsInfo, MAX_PACKET, PrimaryError, ROBOT_STATE,
    RobotModeData, RobotState, decode_robot_state, model_name, packet_header, write_robot_state,
};

/// A whole packet and the bytes after it.
pub type Split<'a> = (&'a [u8], &'a [u8]);

/// Splits the first whole packet off `buf`: `Ok(Some((packet, rest)))`, `Ok(None)` until the
/// packet has arrived, or an error for a size field that cannot be a packet.
pub fn split_packet(buf: &[u8]) -> Result<Option<Split<'_>>, PrimaryError> {
    if buf.len() < 5 {
        return Ok(None);
    }
    let (size, _) = packet_header(buf)?;
    if buf.len() < size {
        return Ok(None);
    }
    Ok(Some(buf.split_at(size)))
}
