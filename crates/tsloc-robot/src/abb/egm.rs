//! ABB's Externally Guided Motion messages, as `egm.proto` defines them (ABB sensor interface
//! V1.1, proto2, package `abb.egm`, the file RobotWare ships and `ros-industrial/abb_libegm`
//! carries): the controller sends [`EgmRobot`] every cycle (up to 250 Hz) to a UDP address it is
//! configured with; a sensor answers [`EgmSensor`]. Written with prost's derive, field numbers
//! and types as in the file; `required` fields are plain, `optional` ones `Option`s, and the
//! repeated doubles are *not* packed on the wire (proto2's default; decoding takes both).
//! Units as EGM has them: millimetres, degrees, quaternion `u0` scalar first.

extern crate alloc;

use alloc::vec::Vec;

/// `EgmHeader`.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmHeader {
    /// Sequence number (to find lost messages).
    #[prost(uint32, optional, tag = "1")]
    pub seqno: Option<u32>,
    /// The controller's send time stamp, ms.
    #[prost(uint32, optional, tag = "2")]
    pub tm: Option<u32>,
    /// What the message is.
    #[prost(enumeration = "MessageType", optional, tag = "3")]
    pub mtype: Option<i32>,
}

/// `EgmHeader.MessageType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MessageType {
    /// Undefined.
    Undefined = 0,
    /// For future use.
    Command = 1,
    /// Sent by the robot controller.
    Data = 2,
    /// Sent by a sensor for position guidance.
    Correction = 3,
    /// Sent by a sensor for path correction.
    PathCorrection = 4,
}

/// `EgmCartesian`: a position, mm.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmCartesian {
    /// x, mm.
    #[prost(double, required, tag = "1")]
    pub x: f64,
    /// y, mm.
    #[prost(double, required, tag = "2")]
    pub y: f64,
    /// z, mm.
    #[prost(double, required, tag = "3")]
    pub z: f64,
}

/// `EgmQuaternion`: `u0` is the scalar.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmQuaternion {
    /// Scalar part.
    #[prost(double, required, tag = "1")]
    pub u0: f64,
    /// x.
    #[prost(double, required, tag = "2")]
    pub u1: f64,
    /// y.
    #[prost(double, required, tag = "3")]
    pub u2: f64,
    /// z.
    #[prost(double, required, tag = "4")]
    pub u3: f64,
}

/// `EgmEuler`: degrees.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmEuler {
    /// About x, degrees.
    #[prost(double, required, tag = "1")]
    pub x: f64,
    /// About y, degrees.
    #[prost(double, required, tag = "2")]
    pub y: f64,
    /// About z, degrees.
    #[prost(double, required, tag = "3")]
    pub z: f64,
}

/// `EgmClock`: since 1 January 1970.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmClock {
    /// Seconds.
    #[prost(uint64, required, tag = "1")]
    pub sec: u64,
    /// Microseconds.
    #[prost(uint64, required, tag = "2")]
    pub usec: u64,
}

/// `EgmPose`: relative to the correction frame `EGMActPose` defines.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmPose {
    /// Position, mm.
    #[prost(message, optional, tag = "1")]
    pub pos: Option<EgmCartesian>,
    /// Orientation as a quaternion.
    #[prost(message, optional, tag = "2")]
    pub orient: Option<EgmQuaternion>,
    /// Orientation as Euler angles (they win when both are sent).
    #[prost(message, optional, tag = "3")]
    pub euler: Option<EgmEuler>,
}

/// `EgmCartesianSpeed`: six speed references, mm/s or °/s.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmCartesianSpeed {
    /// The values.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub value: Vec<f64>,
}

/// `EgmJoints`: six joint values, degrees.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmJoints {
    /// The joints.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub joints: Vec<f64>,
}

/// `EgmPlanned`: a planned position (streamed by the controller, or a sensor's guidance).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmPlanned {
    /// Joints, degrees.
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    /// The TCP pose.
    #[prost(message, optional, tag = "2")]
    pub cartesian: Option<EgmPose>,
    /// Additional axes.
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
    /// When.
    #[prost(message, optional, tag = "4")]
    pub time: Option<EgmClock>,
}

/// `EgmSpeedRef`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmSpeedRef {
    /// Joint speeds.
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    /// Cartesian speeds.
    #[prost(message, optional, tag = "2")]
    pub cartesians: Option<EgmCartesianSpeed>,
    /// Additional axes' speeds.
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
}

/// `EgmFeedBack`: the measured position; the same fields as [`EgmPlanned`], field for field.
pub type EgmFeedBack = EgmPlanned;

/// `EgmMotorState`.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmMotorState {
    /// The state.
    #[prost(enumeration = "MotorStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmMotorState.MotorStateType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MotorStateType {
    /// Undefined.
    MotorsUndefined = 0,
    /// Motors on.
    MotorsOn = 1,
    /// Motors off.
    MotorsOff = 2,
}

/// `EgmMCIState`: EGM's own state.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmMciState {
    /// The state.
    #[prost(enumeration = "MciStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmMCIState.MCIStateType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MciStateType {
    /// Undefined.
    MciUndefined = 0,
    /// Error.
    MciError = 1,
    /// Stopped.
    MciStopped = 2,
    /// Running.
    MciRunning = 3,
}

/// `EgmRapidCtrlExecState`.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmRapidCtrlExecState {
    /// The state.
    #[prost(enumeration = "RapidCtrlExecStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmRapidCtrlExecState.RapidCtrlExecStateType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum RapidCtrlExecStateType {
    /// Undefined.
    RapidUndefined = 0,
    /// Stopped.
    RapidStopped = 1,
    /// Running.
    RapidRunning = 2,
}

/// `EgmTestSignals`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmTestSignals {
    /// The signals.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub signals: Vec<f64>,
}

/// `EgmMeasuredForce`: six force values.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmMeasuredForce {
    /// The forces.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub force: Vec<f64>,
}

/// `EgmRobot`: what the controller sends every cycle.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmRobot {
    /// Header.
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    /// Measured position.
    #[prost(message, optional, tag = "2")]
    pub feed_back: Option<EgmFeedBack>,
    /// Planned position.
    #[prost(message, optional, tag = "3")]
    pub planned: Option<EgmPlanned>,
    /// Motors.
    #[prost(message, optional, tag = "4")]
    pub motor_state: Option<EgmMotorState>,
    /// EGM's state.
    #[prost(message, optional, tag = "5")]
    pub mci_state: Option<EgmMciState>,
    /// The move has converged (EGM's nearest thing to "target reached").
    #[prost(bool, optional, tag = "6")]
    pub mci_convergence_met: Option<bool>,
    /// Test signals.
    #[prost(message, optional, tag = "7")]
    pub test_signals: Option<EgmTestSignals>,
    /// RAPID execution.
    #[prost(message, optional, tag = "8")]
    pub rapid_exec_state: Option<EgmRapidCtrlExecState>,
    /// Measured force.
    #[prost(message, optional, tag = "9")]
    pub measured_force: Option<EgmMeasuredForce>,
}

/// `EgmSensor`: a sensor's reply (position guidance).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmSensor {
    /// Header.
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    /// The guidance.
    #[prost(message, optional, tag = "2")]
    pub planned: Option<EgmPlanned>,
    /// Speed references.
    #[prost(message, optional, tag = "3")]
    pub speed_ref: Option<EgmSpeedRef>,
}

/// `EgmPathCorr`: a path correction and the measurement's age.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmPathCorr {
    /// Sensor measurement relative to the sensor tool frame, mm.
    #[prost(message, required, tag = "1")]
    pub pos: EgmCartesian,
    /// Age of the measurement, ms.
    #[prost(uint32, required, tag = "2")]
    pub age: u32,
}

/// `EgmSensorPathCorr`.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct EgmSensorPathCorr {
    /// Header.
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    /// The correction.
    #[prost(message, optional, tag = "2")]
    pub path_corr: Option<EgmPathCorr>,
}

/// What an `EgmRobot` says about the arm, in tsloc's terms: the TCP pose in metres and a unit
/// quaternion `[w, x, y, z]`, the joints in radians, motors and RAPID.
#[derive(Debug, Clone, PartialEq)]
pub struct EgmFeedback {
    /// The controller's sequence number.
    pub seqno: Option<u32>,
    /// The controller's time stamp, ms.
    pub tm: Option<u32>,
    /// TCP position, metres (EGM's correction frame).
    pub position: [f64; 3],
    /// TCP orientation, unit quaternion w, x, y, z.
    pub orientation: [f64; 4],
    /// Joints, radians.
    pub joints: Vec<f64>,
    /// Motors on.
    pub motors_on: Option<bool>,
    /// RAPID running.
    pub rapid_running: Option<bool>,
    /// EGM's own convergence flag.
    pub converged: Option<bool>,
}

/// Why an `EgmRobot` cannot be read as feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EgmError {
    /// Not a protobuf `EgmRobot`.
    Decode,
    /// Its header says it is not controller data (an `EgmSensor` reads as one: the wire has
    /// no type tag, the header's message type tells them apart).
    NotControllerData {
        /// The header's message type.
        mtype: i32,
    },
    /// No measured TCP pose in it.
    NoPose,
    /// A value is not finite, or the quaternion is not of unit length (within 1e-6).
    BadValue,
}

impl core::fmt::Display for EgmError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            EgmError::Decode => "not an EGM EgmRobot message",
            EgmError::NotControllerData { .. } => {
                "the EGM header's message type is not DATA: not sent by a controller"
            }
            EgmError::NoPose => "the EgmRobot message carries no measured TCP pose",
            EgmError::BadValue => {
                "a value in the EgmRobot message is not finite or the quaternion is not a unit one"
            }
        })
    }
}

impl core::error::Error for EgmError {}

/// Reads a datagram from the controller as feedback, converting EGM's units at the boundary.
pub fn decode_feedback(datagram: &[u8]) -> Result<EgmFeedback, EgmError> {
    use prost::Message as _;
    let robot = EgmRobot::decode(datagram).map_err(|_| EgmError::Decode)?;
    if let Some(mtype) = robot.header.and_then(|h| h.mtype)
        && mtype != MessageType::Data as i32
    {
        return Err(EgmError::NotControllerData { mtype });
    }
    let feed_back = robot.feed_back.as_ref().ok_or(EgmError::NoPose)?;
    let pose = feed_back.cartesian.as_ref().ok_or(EgmError::NoPose)?;
    let (pos, q) = match (pose.pos, pose.orient) {
        (Some(p), Some(q)) => (p, q),
        _ => return Err(EgmError::NoPose),
    };
    let position = [pos.x / 1e3, pos.y / 1e3, pos.z / 1e3];
    let orientation = [q.u0, q.u1, q.u2, q.u3];
    let norm = libm::sqrt(orientation.iter().map(|c| c * c).sum::<f64>());
    let joints: Vec<f64> = feed_back
        .joints
        .as_ref()
        .map(|j| j.joints.iter().map(|d| d.to_radians()).collect())
        .unwrap_or_default();
    let finite = position
        .iter()
        .chain(&orientation)
        .chain(&joints)
        .all(|x| x.is_finite());
    if !finite || (norm - 1.0).abs() > 1e-6 {
        return Err(EgmError::BadValue);
    }
    let header = robot.header.unwrap_or_default();
    Ok(EgmFeedback {
        seqno: header.seqno,
        tm: header.tm,
        position,
        orientation,
        joints,
        motors_on: robot
            .motor_state
            .map(|m| m.state == MotorStateType::MotorsOn as i32),
        rapid_running: robot
            .rapid_exec_state
            .map(|r| r.state == RapidCtrlExecStateType::RapidRunning as i32),
        converged: robot.mci_convergence_met,
    })
}
