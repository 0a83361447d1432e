//! Checking a move against the safety envelope and writing its program: the one path every move
//! takes before anything is sent, and all a dry run does.

use core::fmt;

use crate::controller::{Motion, Pose};
use crate::envelope::{EnvelopeError, SafetyEnvelope};
use crate::ur::script::{ScriptError, move_program, program_name};

/// Longest move program, bytes.
pub const MAX_PROGRAM: usize = 256;

/// A move checked and written, not yet sent.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedMove {
    /// The program name (`tsloc_move_<seq>`), as the controller reports it.
    pub name: heapless::String<32>,
    /// The URScript program.
    pub script: heapless::String<MAX_PROGRAM>,
}

/// Why a move was refused before anything was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PrepareError {
    /// Outside the safety envelope.
    Envelope(EnvelopeError),
    /// The program could not be written (bad orientation or values).
    Script(ScriptError),
}

impl fmt::Display for PrepareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PrepareError::Envelope(e) => write!(f, "refused by the safety envelope: {e}"),
            PrepareError::Script(ScriptError::BadValue) => {
                write!(f, "target orientation or motion is not a valid value")
            }
            PrepareError::Script(ScriptError::BufferTooSmall) => {
                write!(f, "move program longer than {MAX_PROGRAM} bytes")
            }
        }
    }
}

impl core::error::Error for PrepareError {}

/// Checks `target` and `motion` against `envelope` and writes program number `seq`. The
/// position (µm), speed and acceleration (1e-4) are rounded to the program's decimals before
/// the check, so the program never holds a value the envelope did not pass.
pub fn prepare_move(
    envelope: &SafetyEnvelope,
    seq: u32,
    target: &Pose,
    motion: &Motion,
) -> Result<PreparedMove, PrepareError> {
    // The values checked are the values sent: rounded to the program's decimals first.
    let (translation, speed, acceleration) = envelope
        .check_as_sent(target.translation, motion.speed, motion.acceleration)
        .map_err(PrepareError::Envelope)?;
    let mut buf = [0u8; MAX_PROGRAM];
    let n = move_program(
        seq,
        translation,
        target.rotation,
        speed,
        acceleration,
        &mut buf,
    )
    .map_err(PrepareError::Script)?;
    let text = core::str::from_utf8(buf.get(..n).unwrap_or(&[]))
        .map_err(|_| PrepareError::Script(ScriptError::BadValue))?;
    let mut script = heapless::String::new();
    script
        .push_str(text)
        .map_err(|_| PrepareError::Script(ScriptError::BufferTooSmall))?;
    let mut name = heapless::String::new();
    program_name(seq, &mut name);
    Ok(PreparedMove { name, script })
}
