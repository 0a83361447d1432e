//! The RTDE session setup as a state machine without I/O or a clock of its own: protocol
//! version 2, the URControl version (which bounds the output frequency: 125 Hz before 5.0,
//! 500 Hz on e-Series), the output recipe, the claimed input, start. The shell writes each
//! request, feeds each reply frame back, and holds the whole setup to [`Handshake::deadline`].

use core::fmt;

use tsloc_time::{Duration, Instant};

use crate::rtde::{self, FrameError, Reply, decode_reply};
use crate::ur::recipe::{INPUT_NAMES, OUTPUT_NAMES, OUTPUT_TYPES};

/// The highest RTDE output frequency of a controller by its URControl major version: 125 Hz
/// before 5.0 (CB3), 500 Hz on e-Series (the UR client library's CB3_MAX_FREQUENCY and
/// URE_MAX_FREQUENCY).
pub fn max_frequency(major: u32) -> f64 {
    if major >= 5 { 500.0 } else { 125.0 }
}

/// Why the setup failed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum HandshakeError {
    /// The controller refused RTDE protocol version 2.
    VersionRefused,
    /// The output frequency asked for is above what this controller streams.
    Frequency {
        /// Asked for, Hz.
        asked_hz: f64,
        /// The controller's limit, Hz.
        limit_hz: f64,
        /// URControl major version.
        major: u32,
        /// URControl minor version.
        minor: u32,
    },
    /// Outputs the controller does not know (`NOT_FOUND`): bit k is the k-th name of
    /// [`OUTPUT_NAMES`].
    OutputsNotFound {
        /// The names, as bits.
        names: u32,
    },
    /// The output recipe was refused or came back with other types.
    OutputsRefused {
        /// The recipe id (0: refused).
        recipe_id: u8,
    },
    /// Inputs another client owns (`IN_USE`): bit k is the k-th name of [`INPUT_NAMES`].
    InputsInUse {
        /// The names, as bits.
        names: u32,
    },
    /// The input recipe was refused.
    InputsRefused,
    /// Start was not accepted.
    StartRefused,
    /// A reply of another kind than the request asks for.
    Unexpected {
        /// What was expected.
        expected: &'static str,
    },
    /// A frame that is not RTDE.
    Frame(FrameError),
    /// The whole setup took longer than its deadline.
    Timeout,
}

impl fmt::Display for HandshakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HandshakeError::VersionRefused => {
                f.write_str("the controller refused RTDE protocol version 2")
            }
            HandshakeError::Frequency {
                asked_hz,
                limit_hz,
                major,
                minor,
            } => write!(
                f,
                "RTDE output frequency {asked_hz} Hz: URControl {major}.{minor} streams at most {limit_hz} Hz (CB3 125 Hz, e-Series from 5.0 500 Hz)"
            ),
            HandshakeError::OutputsNotFound { names } => {
                write!(f, "RTDE outputs unknown to the controller: ")?;
                write_names(f, OUTPUT_NAMES, *names)
            }
            HandshakeError::OutputsRefused { recipe_id } => {
                write!(f, "output recipe refused or mistyped (id {recipe_id})")
            }
            HandshakeError::InputsInUse { names } => {
                write!(f, "RTDE inputs in use by another client: ")?;
                write_names(f, INPUT_NAMES, *names)
            }
            HandshakeError::InputsRefused => f.write_str("input recipe refused"),
            HandshakeError::StartRefused => f.write_str("start not accepted"),
            HandshakeError::Unexpected { expected } => {
                write!(f, "expected {expected}, got another reply")
            }
            HandshakeError::Frame(e) => write!(f, "RTDE frame: {e}"),
            HandshakeError::Timeout => f.write_str("the RTDE setup timed out"),
        }
    }
}

impl core::error::Error for HandshakeError {}

/// Writes the comma-separated names of `all` whose bits are set in `set`.
pub fn write_names(out: &mut impl fmt::Write, all: &str, set: u32) -> fmt::Result {
    let mut first = true;
    for (k, name) in all.split(',').enumerate() {
        if k < 32 && set & (1 << k) != 0 {
            if !first {
                out.write_str(",")?;
            }
            out.write_str(name)?;
            first = false;
        }
    }
    Ok(())
}

/// The names whose type came back as `failure`, as bits.
fn failures(types: &str, failure: &str) -> u32 {
    types
        .split(',')
        .enumerate()
        .filter(|(k, t)| *k < 32 && t.trim() == failure)
        .fold(0, |set, (k, _)| set | 1 << k)
}

/// Where the setup is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Step {
    /// Asking for protocol version 2.
    Version,
    /// Asking for the URControl version.
    UrControl,
    /// Setting up the outputs.
    Outputs,
    /// Setting up the claimed input.
    Inputs,
    /// Starting the stream.
    Start,
    /// Streaming.
    Streaming,
}

/// The RTDE setup.
#[derive(Debug, Clone)]
pub struct Handshake {
    step: Step,
    frequency: f64,
    deadline: Instant,
    software: [u32; 4],
    output_recipe: u8,
}

impl Handshake {
    /// A setup for outputs at `frequency` Hz, started at `now`, to be done within `timeout`.
    pub fn new(frequency: f64, now: Instant, timeout: Duration) -> Self {
        Self {
            step: Step::Version,
            frequency,
            deadline: now + timeout,
            software: [0; 4],
            output_recipe: 0,
        }
    }

    /// Where the setup is.
    pub const fn step(&self) -> Step {
        self.step
    }

    /// When the whole setup must be done.
    pub const fn deadline(&self) -> Instant {
        self.deadline
    }

    /// The URControl version (major, minor, bugfix, build) once read.
    pub const fn software(&self) -> [u32; 4] {
        self.software
    }

    /// The output recipe id the data packages carry, once set up.
    pub const fn output_recipe(&self) -> u8 {
        self.output_recipe
    }

    /// Writes the next request into `out`: its length, or `None` once streaming.
    pub fn next_request(&self, out: &mut [u8]) -> Result<Option<usize>, HandshakeError> {
        let written = match self.step {
            Step::Version => rtde::request_protocol_version(2, out),
            Step::UrControl => rtde::get_urcontrol_version(out),
            Step::Outputs => rtde::setup_outputs(Some(self.frequency), OUTPUT_NAMES, out),
            Step::Inputs => rtde::setup_inputs(INPUT_NAMES, out),
            Step::Start => rtde::start(out),
            Step::Streaming => return Ok(None),
        };
        written.map(Some).map_err(HandshakeError::Frame)
    }

    /// Fails once `now` has passed the deadline before streaming.
    pub fn handle_timeout(&self, now: Instant) -> Result<(), HandshakeError> {
        if self.step != Step::Streaming && now >= self.deadline {
            Err(HandshakeError::Timeout)
        } else {
            Ok(())
        }
    }

    /// Takes one reply frame. Text messages may come at any time and are passed over
    /// (`Ok(false)`); the reply to the request moves the setup on (`Ok(true)`).
    pub fn handle_reply(&mut self, frame: &[u8]) -> Result<bool, HandshakeError> {
        let (reply, _) = decode_reply(frame).map_err(HandshakeError::Frame)?;
        if matches!(reply, Reply::Text { .. }) {
            return Ok(false);
        }
        let unexpected = |expected| Err(HandshakeError::Unexpected { expected });
        self.step = match (self.step, reply) {
            (Step::Version, Reply::ProtocolVersion { accepted: true }) => Step::UrControl,
            (Step::Version, Reply::ProtocolVersion { accepted: false }) => {
                return Err(HandshakeError::VersionRefused);
            }
            (Step::Version, _) => return unexpected("a version reply"),
            (
                Step::UrControl,
                Reply::UrControlVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                },
            ) => {
                self.software = [major, minor, bugfix, build];
                let limit_hz = max_frequency(major);
                if !(self.frequency > 0.0 && self.frequency <= limit_hz) {
                    return Err(HandshakeError::Frequency {
                        asked_hz: self.frequency,
                        limit_hz,
                        major,
                        minor,
                    });
                }
                Step::Outputs
            }
            (Step::UrControl, _) => return unexpected("a URControl version"),
            (
                Step::Outputs,
                Reply::Setup {
                    outputs: true,
                    recipe_id,
                    types,
                },
            ) => {
                let missing = failures(types, "NOT_FOUND");
                if missing != 0 {
                    return Err(HandshakeError::OutputsNotFound { names: missing });
                }
                if recipe_id == 0 || types != OUTPUT_TYPES {
                    return Err(HandshakeError::OutputsRefused { recipe_id });
                }
                self.output_recipe = recipe_id;
                Step::Inputs
            }
            (Step::Outputs, _) => return unexpected("an output setup"),
            (
                Step::Inputs,
                Reply::Setup {
                    outputs: false,
                    recipe_id,
                    types,
                },
            ) => {
                let in_use = failures(types, "IN_USE");
                if in_use != 0 {
                    return Err(HandshakeError::InputsInUse { names: in_use });
                }
                if recipe_id == 0 {
                    return Err(HandshakeError::InputsRefused);
                }
                Step::Start
            }
            (Step::Inputs, _) => return unexpected("an input setup"),
            (
                Step::Start,
                Reply::Control {
                    start: true,
                    accepted: true,
                },
            ) => Step::Streaming,
            (Step::Start, _) => return Err(HandshakeError::StartRefused),
            (Step::Streaming, _) => Step::Streaming,
        };
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::String;

    use super::*;
    use crate::rtde::{
        write_control_reply, write_protocol_version_reply, write_setup_reply, write_text_message,
        write_urcontrol_version_reply,
    };

    #[test]
    fn a_controller_that_agrees_gets_to_streaming_with_text_in_between() {
        let mut hs = Handshake::new(125.0, Instant::ZERO, Duration::from_millis(1000));
        let mut out = [0u8; 1024];
        let mut reply = [0u8; 256];
        assert!(hs.next_request(&mut out).unwrap().is_some());
        let n = write_protocol_version_reply(true, &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(true));
        let n = write_text_message("hello", "test", 3, &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(false));
        let n = write_urcontrol_version_reply([5, 8, 0, 0], &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(true));
        let n = write_setup_reply(true, 1, OUTPUT_TYPES, &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(true));
        let n = write_setup_reply(false, 2, "INT32", &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(true));
        assert_eq!(hs.step(), Step::Start);
        let n = write_control_reply(true, true, &mut reply).unwrap();
        assert_eq!(hs.handle_reply(&reply[..n]), Ok(true));
        assert_eq!(
            (hs.step(), hs.output_recipe(), hs.software()),
            (Step::Streaming, 1, [5, 8, 0, 0])
        );
        assert_eq!(hs.next_request(&mut out), Ok(None));
        assert_eq!(hs.handle_timeout(Instant::from_millis(5000)), Ok(()));
    }

    /// Feeds the reply that `write` makes.
    fn feed(
        hs: &mut Handshake,
        write: impl FnOnce(&mut [u8]) -> Result<usize, FrameError>,
    ) -> Result<bool, HandshakeError> {
        let mut reply = [0u8; 256];
        let n = write(&mut reply).unwrap();
        hs.handle_reply(&reply[..n])
    }

    #[test]
    fn refusals_name_what_was_refused() {
        let mut hs = Handshake::new(500.0, Instant::ZERO, Duration::from_millis(1000));
        feed(&mut hs, |b| write_protocol_version_reply(true, b)).unwrap();
        assert!(matches!(
            feed(&mut hs, |b| write_urcontrol_version_reply([3, 15, 0, 0], b)),
            Err(HandshakeError::Frequency {
                limit_hz: 125.0,
                ..
            })
        ));
        let mut hs = Handshake::new(125.0, Instant::ZERO, Duration::from_millis(1000));
        feed(&mut hs, |b| write_protocol_version_reply(true, b)).unwrap();
        feed(&mut hs, |b| write_urcontrol_version_reply([5, 8, 0, 0], b)).unwrap();
        let mut missing = Handshake::new(125.0, Instant::ZERO, Duration::from_millis(1000));
        feed(&mut missing, |b| write_protocol_version_reply(true, b)).unwrap();
        feed(&mut missing, |b| {
            write_urcontrol_version_reply([5, 8, 0, 0], b)
        })
        .unwrap();
        assert_eq!(
            feed(&mut missing, |b| write_setup_reply(
                true,
                0,
                "DOUBLE,NOT_FOUND",
                b
            )),
            Err(HandshakeError::OutputsNotFound { names: 0b10 })
        );
        feed(&mut hs, |b| write_setup_reply(true, 1, OUTPUT_TYPES, b)).unwrap();
        let e = feed(&mut hs, |b| write_setup_reply(false, 0, "IN_USE", b)).unwrap_err();
        assert_eq!(e, HandshakeError::InputsInUse { names: 1 });
        let mut text = String::new();
        core::fmt::write(&mut text, format_args!("{e}")).unwrap();
        assert!(text.ends_with("input_int_register_24"), "{text}");
        assert_eq!(hs.handle_timeout(Instant::from_millis(999)), Ok(()));
        assert_eq!(
            hs.handle_timeout(Instant::from_millis(1000)),
            Err(HandshakeError::Timeout)
        );
    }
}
