//! The RTDE output recipe the UR client streams, one decoded sample of it, and what its safety
//! and status bits mean.

use crate::controller::{ArmState, Pose, SafetyState};
use crate::rtde::{FrameError, RtdeValue, read_values};
use crate::ur::script::rotation_vector_to_quaternion;

/// The output variables, in recipe order.
pub const OUTPUT_NAMES: &str = "timestamp,actual_TCP_pose,target_TCP_pose,actual_TCP_speed,tcp_offset,robot_mode,safety_status_bits,robot_status_bits,runtime_state";
/// Their types, as a controller answers the setup.
pub const OUTPUT_TYPES: &str =
    "DOUBLE,VECTOR6D,VECTOR6D,VECTOR6D,VECTOR6D,INT32,UINT32,UINT32,UINT32";
/// The input variable the client claims so that two clients cannot drive one arm: a
/// controller answers `IN_USE` to the second (registers 24–47 belong to external clients).
pub const INPUT_NAMES: &str = "input_int_register_24";
/// Its type.
pub const INPUT_TYPES: &str = "INT32";

/// `robot_mode` RUNNING.
pub const ROBOT_MODE_RUNNING: i32 = 7;
/// `runtime_state` STOPPED.
pub const RUNTIME_STOPPED: u32 = 1;
/// `runtime_state` PLAYING.
pub const RUNTIME_PLAYING: u32 = 2;
/// `robot_status_bits` bit 1: a program is running.
pub const STATUS_PROGRAM_RUNNING: u32 = 1 << 1;
/// `safety_status_bits` bit 0: normal mode.
pub const SAFETY_NORMAL: u32 = 1 << 0;
/// `safety_status_bits` bit 2: protective stop.
pub const SAFETY_PROTECTIVE_STOP: u32 = 1 << 2;
/// `safety_status_bits` bits 5–7: system, robot and (any) emergency stop.
pub const SAFETY_EMERGENCY_STOP: u32 = 0b111 << 5;
/// `safety_status_bits` bits that stop the robot: safeguard stop (4), violation (8), fault (9),
/// stopped due to safety (10).
pub const SAFETY_OTHER_STOP: u32 = (1 << 4) | (1 << 8) | (1 << 9) | (1 << 10);

/// Classifies raw `safety_status_bits`.
pub fn safety_state(bits: u32) -> SafetyState {
    if bits & SAFETY_EMERGENCY_STOP != 0 {
        SafetyState::EmergencyStop
    } else if bits & SAFETY_PROTECTIVE_STOP != 0 {
        SafetyState::ProtectiveStop
    } else if bits & SAFETY_OTHER_STOP != 0 {
        SafetyState::OtherStop
    } else {
        SafetyState::Normal
    }
}

/// Classifies `robot_mode`: −1 NO_CONTROLLER, 0 DISCONNECTED, 1 CONFIRM_SAFETY, 2 BOOTING,
/// 3 POWER_OFF, 4 POWER_ON, 5 IDLE, 6 BACKDRIVE, 7 RUNNING, 8 UPDATING_FIRMWARE.
pub fn arm_state(robot_mode: i32) -> ArmState {
    match robot_mode {
        ROBOT_MODE_RUNNING => ArmState::Running,
        3 => ArmState::PoweredOff,
        1 | 2 | 4 | 5 => ArmState::Starting,
        -1 | 0 => ArmState::Disconnected,
        _ => ArmState::Unavailable,
    }
}

/// One output data package of the recipe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UrSample {
    /// Controller time, s.
    pub timestamp: f64,
    /// Actual TCP pose (x, y, z m; rotation vector rad) in Base.
    pub actual_tcp_pose: [f64; 6],
    /// Target TCP pose.
    pub target_tcp_pose: [f64; 6],
    /// Actual TCP speed (m/s, rad/s).
    pub actual_tcp_speed: [f64; 6],
    /// Active TCP offset from the flange.
    pub tcp_offset: [f64; 6],
    /// Robot mode.
    pub robot_mode: i32,
    /// Safety status bits.
    pub safety_status_bits: u32,
    /// Robot status bits.
    pub robot_status_bits: u32,
    /// Runtime state.
    pub runtime_state: u32,
}

impl UrSample {
    /// Decodes the values of a data package whose recipe was answered with `types`, which must
    /// be [`OUTPUT_TYPES`].
    pub fn decode(types: &str, values: &[u8]) -> Result<Self, FrameError> {
        if types != OUTPUT_TYPES {
            return Err(FrameError::BadPayload { offset: 0 });
        }
        let mut s = UrSample::default();
        read_values(types, values, |i, v| match (i, v) {
            (0, RtdeValue::Double(t)) => s.timestamp = t,
            (1, RtdeValue::Vector6(p)) => s.actual_tcp_pose = p,
            (2, RtdeValue::Vector6(p)) => s.target_tcp_pose = p,
            (3, RtdeValue::Vector6(p)) => s.actual_tcp_speed = p,
            (4, RtdeValue::Vector6(p)) => s.tcp_offset = p,
            (5, RtdeValue::Int(m)) => s.robot_mode = m,
            (6, RtdeValue::Unsigned(b)) => s.safety_status_bits = b as u32,
            (7, RtdeValue::Unsigned(b)) => s.robot_status_bits = b as u32,
            (8, RtdeValue::Unsigned(r)) => s.runtime_state = r as u32,
            _ => {}
        })?;
        Ok(s)
    }

    /// The values in recipe order (the controller's side).
    pub fn values(&self) -> [RtdeValue; 9] {
        [
            RtdeValue::Double(self.timestamp),
            RtdeValue::Vector6(self.actual_tcp_pose),
            RtdeValue::Vector6(self.target_tcp_pose),
            RtdeValue::Vector6(self.actual_tcp_speed),
            RtdeValue::Vector6(self.tcp_offset),
            RtdeValue::Int(self.robot_mode),
            RtdeValue::Unsigned(u64::from(self.safety_status_bits)),
            RtdeValue::Unsigned(u64::from(self.robot_status_bits)),
            RtdeValue::Unsigned(u64::from(self.runtime_state)),
        ]
    }

    /// The actual TCP pose with a unit quaternion.
    pub fn pose(&self) -> Pose {
        ur_pose_to_pose(&self.actual_tcp_pose)
    }

    /// Linear and angular TCP speed, m/s and rad/s.
    pub fn speeds(&self) -> (f64, f64) {
        let n = |v: &[f64]| libm::sqrt(v.iter().map(|c| c * c).sum());
        (
            n(&self.actual_tcp_speed[..3]),
            n(&self.actual_tcp_speed[3..]),
        )
    }

    /// Whether a program is running, by the status bits or the runtime state.
    pub fn program_running(&self) -> bool {
        self.robot_status_bits & STATUS_PROGRAM_RUNNING != 0
            || self.runtime_state == RUNTIME_PLAYING
    }
}

/// A UR pose (x, y, z, rx, ry, rz) as a [`Pose`] with a unit quaternion.
pub fn ur_pose_to_pose(p: &[f64; 6]) -> Pose {
    Pose {
        translation: [p[0], p[1], p[2]],
        rotation: rotation_vector_to_quaternion([p[3], p[4], p[5]]),
    }
}
