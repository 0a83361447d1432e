//! The UR primary/secondary interface (TCP 30001/30002): packets `i32 size · u8 type`; a
//! ROBOT_STATE packet (type 16) holds sub-packages `i32 size · u8 subtype · payload`, walked by
//! size so that unknown or longer sub-packages are skipped, never misread.
//!
//! Decoded here: ROBOT_MODE_DATA (0), JOINT_DATA (1), CARTESIAN_INFO (4) and KINEMATICS_INFO
//! (5), in the PolyScope 5.x layouts; sub-packages shorter than their layout are errors.

use core::fmt;

/// Top-level packet type of robot state.
pub const ROBOT_STATE: u8 = 16;

/// What was wrong, and at which byte of the packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PrimaryError {
    /// Fewer bytes than the size field says.
    Incomplete {
        /// Bytes needed.
        needed: usize,
    },
    /// A size field is negative or below its header, at this offset.
    BadSize {
        /// Byte offset of the size field.
        offset: usize,
    },
    /// A known sub-package is shorter than its layout.
    ShortSubPackage {
        /// Its subtype.
        subtype: u8,
        /// Byte offset of the sub-package.
        offset: usize,
    },
}

impl fmt::Display for PrimaryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PrimaryError::Incomplete { needed } => {
                write!(f, "incomplete packet: {needed} bytes needed")
            }
            PrimaryError::BadSize { offset } => write!(f, "bad size field at byte {offset}"),
            PrimaryError::ShortSubPackage { subtype, offset } => {
                write!(
                    f,
                    "sub-package {subtype} at byte {offset} is shorter than its layout"
                )
            }
        }
    }
}

impl core::error::Error for PrimaryError {}

/// ROBOT_MODE_DATA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModeData {
    /// Controller timestamp (raw field).
    pub timestamp: u64,
    /// A real robot is connected.
    pub real_robot_connected: bool,
    /// The real robot is enabled.
    pub real_robot_enabled: bool,
    /// Powered on.
    pub power_on: bool,
    /// Emergency stopped.
    pub emergency_stopped: bool,
    /// Protective stopped.
    pub protective_stopped: bool,
    /// A program is running.
    pub program_running: bool,
    /// The program is paused.
    pub program_paused: bool,
    /// Robot mode (7 = running).
    pub robot_mode: i8,
    /// Control mode.
    pub control_mode: u8,
    /// Target speed fraction.
    pub target_speed_fraction: f64,
    /// Speed scaling.
    pub speed_scaling: f64,
    /// Target speed fraction limit.
    pub target_speed_fraction_limit: f64,
}

/// One joint of JOINT_DATA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// Actual position, radians.
    pub q_actual: f64,
    /// Target position, radians.
    pub q_target: f64,
    /// Actual velocity, rad/s.
    pub qd_actual: f64,
    /// Joint mode (253 = running).
    pub mode: u8,
}

/// CARTESIAN_INFO: TCP pose and TCP offset as (x, y, z, rx, ry, rz), metres and rotation vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianInfo {
    /// TCP pose in the controller base.
    pub tcp_pose: [f64; 6],
    /// Active TCP offset from the flange.
    pub tcp_offset: [f64; 6],
}

/// KINEMATICS_INFO: the DH parameters the controller uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicsInfo {
    /// Per-joint checksums.
    pub checksum: [u32; 6],
    /// DH θ, radians.
    pub dh_theta: [f64; 6],
    /// DH a, metres.
    pub dh_a: [f64; 6],
    /// DH d, metres.
    pub dh_d: [f64; 6],
    /// DH α, radians.
    pub dh_alpha: [f64; 6],
    /// Calibration status.
    pub calibration_status: u32,
}

/// The decoded parts of one ROBOT_STATE packet.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Sub-packages walked.
    pub sub_packages: usize,
    /// ROBOT_MODE_DATA, if present.
    pub mode: Option<RobotModeData>,
    /// JOINT_DATA, if present.
    pub joints: Option<[Joint; 6]>,
    /// CARTESIAN_INFO, if present.
    pub cartesian: Option<CartesianInfo>,
    /// KINEMATICS_INFO, if present.
    pub kinematics: Option<KinematicsInfo>,
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        if let Some(s) = self.b.get(self.at..self.at + N) {
            a.copy_from_slice(s);
        }
        self.at += N;
        a
    }
    fn f64(&mut self) -> f64 {
        f64::from_be_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_be_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_be_bytes(self.take())
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn bool(&mut self) -> bool {
        self.u8() != 0
    }
    fn f64x6(&mut self) -> [f64; 6] {
        [
            self.f64(),
            self.f64(),
            self.f64(),
            self.f64(),
            self.f64(),
            self.f64(),
        ]
    }
}

/// Payload lengths of the decoded layouts (without the 5-byte sub-header).
const MODE_LEN: usize = 8 + 7 + 1 + 1 + 24;
const JOINT_LEN: usize = 6 * (3 * 8 + 4 * 4 + 1);
const CARTESIAN_LEN: usize = 12 * 8;
const KINEMATICS_LEN: usize = 6 * 4 + 4 * 48 + 4;

fn size_at(buf: &[u8], offset: usize) -> Result<usize, PrimaryError> {
    let b = buf
        .get(offset..offset + 4)
        .ok_or(PrimaryError::Incomplete { needed: offset + 4 })?;
    let size = i32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    usize::try_from(size)
        .ok()
        .filter(|s| *s >= 5)
        .ok_or(PrimaryError::BadSize { offset })
}

/// Reads a packet header: its total size and type.
pub fn packet_header(buf: &[u8]) -> Result<(usize, u8), PrimaryError> {
    let size = size_at(buf, 0)?;
    let kind = *buf.get(4).ok_or(PrimaryError::Incomplete { needed: 5 })?;
    Ok((size, kind))
}

/// Decodes a ROBOT_STATE packet (`buf` starts at its size field).
pub fn decode_robot_state(buf: &[u8]) -> Result<RobotState, PrimaryError> {
    let (size, _) = packet_header(buf)?;
    let packet = buf
        .get(..size)
        .ok_or(PrimaryError::Incomplete { needed: size })?;
    let mut state = RobotState::default();
    let mut offset = 5;
    while offset < packet.len() {
        let sub_size = size_at(packet, offset)?;
        let sub = packet
            .get(offset..offset + sub_size)
            .ok_or(PrimaryError::BadSize { offset })?;
        let subtype = *sub.get(4).ok_or(PrimaryError::BadSize { offset })?;
        let payload = sub.get(5..).unwrap_or(&[]);
        let short = |need: usize| {
            (payload.len() < need).then_some(PrimaryError::ShortSubPackage { subtype, offset })
        };
        let mut r = Reader { b: payload, at: 0 };
        match subtype {
            0 => {
                if let Some(e) = short(MODE_LEN) {
                    return Err(e);
                }
                state.mode = Some(RobotModeData {
                    timestamp: u64::from_be_bytes(r.take()),
                    real_robot_connected: r.bool(),
                    real_robot_enabled: r.bool(),
                    power_on: r.bool(),
                    emergency_stopped: r.bool(),
                    protective_stopped: r.bool(),
                    program_running: r.bool(),
                    program_paused: r.bool(),
                    robot_mode: r.u8() as i8,
                    control_mode: r.u8(),
                    target_speed_fraction: r.f64(),
                    speed_scaling: r.f64(),
                    target_speed_fraction_limit: r.f64(),
                });
            }
            1 => {
                if let Some(e) = short(JOINT_LEN) {
                    return Err(e);
                }
                state.joints = Some(core::array::from_fn(|_| {
                    let (q_actual, q_target, qd_actual) = (r.f64(), r.f64(), r.f64());
                    let _currents_voltage_temperatures = [r.f32(), r.f32(), r.f32(), r.f32()];
                    Joint {
                        q_actual,
                        q_target,
                        qd_actual,
                        mode: r.u8(),
                    }
                }));
            }
            4 => {
                if let Some(e) = short(CARTESIAN_LEN) {
                    return Err(e);
                }
                state.cartesian = Some(CartesianInfo {
                    tcp_pose: r.f64x6(),
                    tcp_offset: r.f64x6(),
                });
            }
            5 => {
                if let Some(e) = short(KINEMATICS_LEN) {
                    return Err(e);
                }
                state.kinematics = Some(KinematicsInfo {
                    checksum: [r.u32(), r.u32(), r.u32(), r.u32(), r.u32(), r.u32()],
                    dh_theta: r.f64x6(),
                    dh_a: r.f64x6(),
                    dh_d: r.f64x6(),
                    dh_alpha: r.f64x6(),
                    calibration_status: r.u32(),
                });
            }
            _ => {}
        }
        state.sub_packages += 1;
        offset += sub_size;
    }
    Ok(state)
}
