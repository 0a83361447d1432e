//! ABB's Externally Guided Motion messages, as `egm.proto` defines them (ABB sensor interface
//! V1.1, proto2, package `abb.egm`, the file RobotWare ships and `ros-industrial/abb_libegm`
//! carries): the controller sends [`EgmRobot`] every cycle (up to 250 Hz) to a UDP address it is
//! configured with; a sensor answers [`EgmSensor`]. Written with prost's derive, field numbers
//! and types as in the file; `required` fields are plain, `optional` ones `Option`s, and the
//! repeated doubles are *not* packed on the wire (proto2's default; decoding takes both).
//! Units as EGM has them: millimetres, degrees, quaternion `u0` scalar first.

extern crate alloc;

use alloc::vec::Vec;

use crate::controller::Pose;
use crate::stream::MotionSample;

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

/// A feedback and its stamp in seconds on a clock that does not wrap ([`StampUnwrapper`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StampedFeedback {
    /// The controller's time, seconds.
    pub time: f64,
    /// The feedback.
    pub feedback: EgmFeedback,
}

/// The controller's `tm` (ms, wrapping at 2³², every 49.7 days) as seconds that keep
/// increasing: a stamp far below the one before is the counter's wrap. Stamps come in the
/// order they were sent (the listener refuses one that runs backwards).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StampUnwrapper {
    last: Option<u32>,
    wraps: u64,
}

impl StampUnwrapper {
    /// `feedback` with its stamp unwrapped; `None` when it carries none.
    pub fn stamp(&mut self, feedback: EgmFeedback) -> Option<StampedFeedback> {
        let tm = feedback.tm?;
        if let Some(last) = self.last
            && tm < last
            && last - tm > u32::MAX / 2
        {
            self.wraps += 1;
        }
        self.last = Some(tm);
        let ms = self.wraps * (1u64 << 32) + u64::from(tm);
        Some(StampedFeedback {
            time: ms as f64 / 1e3,
            feedback,
        })
    }
}

/// A feedback as one sample of the pose stream, its velocity from the feedback before it:
/// EGM's feedback carries no velocity, so the linear and angular velocity are the pose's change
/// over the cycle between the two stamps (the mean over that cycle: half a cycle, 2 ms at
/// 250 Hz, behind the sample's own instant; at rest, the pose's jitter over one cycle). `None`
/// when `current` is not after `previous` (the same stamp again, or an earlier one).
pub fn motion_sample(
    previous: &StampedFeedback,
    current: &StampedFeedback,
) -> Option<MotionSample> {
    let dt = current.time - previous.time;
    if !(dt > 0.0) {
        return None;
    }
    let (now, before) = (&current.feedback, &previous.feedback);
    let p = now.position;
    let q = before.position;
    let linear = [(p[0] - q[0]) / dt, (p[1] - q[1]) / dt, (p[2] - q[2]) / dt];
    let angular = rotation_vector(&now.orientation, &before.orientation).map(|w| w / dt);
    Some(MotionSample {
        controller_time: current.time,
        pose: Pose {
            translation: now.position,
            rotation: now.orientation,
        },
        velocity: [
            linear[0], linear[1], linear[2], angular[0], angular[1], angular[2],
        ],
    })
}

/// The rotation from `from` to `to` (unit quaternions w, x, y, z), base frame, as axis × angle
/// (the shorter way round), radians.
fn rotation_vector(to: &[f64; 4], from: &[f64; 4]) -> [f64; 3] {
    // d = to ⊗ from⁻¹ (the conjugate, both of unit length).
    let [aw, ax, ay, az] = *to;
    let [bw, bx, by, bz] = [from[0], -from[1], -from[2], -from[3]];
    let mut d = [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ];
    if d[0] < 0.0 {
        d = d.map(|c| -c);
    }
    let sin_half = libm::sqrt(d[1] * d[1] + d[2] * d[2] + d[3] * d[3]);
    if sin_half < 1e-15 {
        // Small angles: the angle is twice the vector part.
        return [2.0 * d[1], 2.0 * d[2], 2.0 * d[3]];
    }
    let angle = 2.0 * libm::atan2(sin_half, d[0]);
    [
        d[1] / sin_half * angle,
        d[2] / sin_half * angle,
        d[3] / sin_half * angle,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feedback(tm: u32, position: [f64; 3], orientation: [f64; 4]) -> EgmFeedback {
        EgmFeedback {
            seqno: None,
            tm: Some(tm),
            position,
            orientation,
            joints: Vec::new(),
            motors_on: None,
            rapid_running: None,
            converged: None,
        }
    }

    #[test]
    fn a_feedback_after_another_is_a_sample_with_their_velocity() {
        let down = [0.0, 1.0, 0.0, 0.0];
        // 4 mm along x in 4 ms, and a turn of 0.004 rad about z.
        let half = 0.002f64;
        let turned = [0.0, half.cos(), half.sin(), 0.0];
        let mut clock = StampUnwrapper::default();
        let a = clock.stamp(feedback(1000, [0.5, 0.0, 1.0], down)).unwrap();
        let b = clock
            .stamp(feedback(1004, [0.504, 0.0, 1.0], turned))
            .unwrap();
        let s = motion_sample(&a, &b).unwrap();
        assert_eq!(s.controller_time, 1.004);
        assert_eq!(s.pose.translation, [0.504, 0.0, 1.0]);
        let expected = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for (v, e) in s.velocity.iter().zip(expected) {
            assert!((v - e).abs() < 1e-9, "{:?}", s.velocity);
        }
    }

    #[test]
    fn stamps_keep_increasing_across_the_counter_s_wrap() {
        let down = [0.0, 1.0, 0.0, 0.0];
        let mut clock = StampUnwrapper::default();
        let c = clock
            .stamp(feedback(u32::MAX - 1, [0.5, 0.0, 1.0], down))
            .unwrap();
        let d = clock.stamp(feedback(2, [0.5, 0.0, 1.004], down)).unwrap();
        let wrap_s = (1u64 << 32) as f64 / 1e3;
        assert_eq!(d.time, wrap_s + 0.002);
        assert!(d.time > c.time);
        let s = motion_sample(&c, &d).unwrap();
        assert!((s.velocity[2] - 1.0).abs() < 1e-6, "{:?}", s.velocity);
        assert_eq!(s.controller_time, d.time);
        // Later stamps stay on the unwrapped clock.
        let e = clock.stamp(feedback(6, [0.5, 0.0, 1.008], down)).unwrap();
        assert_eq!(e.time, wrap_s + 0.006);
    }

    #[test]
    fn a_feedback_not_after_the_one_before_is_no_sample() {
        let down = [0.0, 1.0, 0.0, 0.0];
        let mut clock = StampUnwrapper::default();
        let a = clock.stamp(feedback(1000, [0.5, 0.0, 1.0], down)).unwrap();
        let again = clock.stamp(feedback(1000, [0.5, 0.0, 1.0], down)).unwrap();
        assert_eq!(motion_sample(&a, &again), None);
        let earlier = clock.stamp(feedback(996, [0.5, 0.0, 1.0], down)).unwrap();
        assert_eq!(motion_sample(&a, &earlier), None);
        let unstamped = EgmFeedback {
            tm: None,
            ..a.feedback.clone()
        };
        assert_eq!(clock.stamp(unstamped), None);
    }
}
