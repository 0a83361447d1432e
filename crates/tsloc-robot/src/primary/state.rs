//! ROBOT_STATE (type 16): sub-packages `i32 size · u8 subtype · payload`, walked by size so
//! that unknown or longer sub-packages are skipped, never misread.
//!
//! Decoded here: ROBOT_MODE_DATA (0), JOINT_DATA (1), CARTESIAN_INFO (4), KINEMATICS_INFO (5)
//! and CONFIGURATION_DATA (6, robot type only), in the PolyScope 5.x layouts; sub-packages
//! shorter than their layout are errors.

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
    /// A packet announces more than [`MAX_PACKET`] bytes: no controller sends that, and
    /// nothing is allocated for it.
    TooLarge {
        /// The announced size.
        size: usize,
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
            PrimaryError::TooLarge { size } => write!(
                f,
                "a packet of {size} bytes announced, more than the {MAX_PACKET} a controller sends"
            ),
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
    /// Active TCP offset from the flange; `None` from CB3 software before 3.2, whose layout
    /// ends after the pose.
    pub tcp_offset: Option<[f64; 6]>,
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

/// CONFIGURATION_DATA: the trailing identification fields (joint limits, defaults and the DH
/// copy before them are skipped).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConfigurationData {
    /// Masterboard version.
    pub masterboard_version: i32,
    /// Controller box type.
    pub controller_box_type: i32,
    /// Robot type.
    pub robot_type: i32,
    /// Robot sub-type.
    pub robot_sub_type: i32,
}

/// The model for a configuration's robot type and sub-type. Robot types as the UR client
/// library maps them from the wire (`ur/datatypes.h`, `robotTypeFromWire`): 1 UR5, 2 UR10,
/// 3 UR3, 4 UR16, 5 UR18, 6 UR8 Long, 7 UR20, 8 UR30, 9 UR15, 12 UR10g-1750, 13 UR17g-1300,
/// 14 UR18g-950. Sub-type 3 marks the e-Series (the recorded URSim 5.8 UR5e reports (1, 3)),
/// so UR3/UR5/UR10 with it are the e models, and a UR16 is always a UR16e. `None` for a type
/// not in that table.
pub fn model_name(config: &ConfigurationData) -> Option<&'static str> {
    let e_series = config.robot_sub_type == 3;
    Some(match (config.robot_type, e_series) {
        (1, true) => "UR5e",
        (1, false) => "UR5",
        (2, true) => "UR10e",
        (2, false) => "UR10",
        (3, true) => "UR3e",
        (3, false) => "UR3",
        (4, _) => "UR16e",
        (5, _) => "UR18",
        (6, _) => "UR8 Long",
        (7, _) => "UR20",
        (8, _) => "UR30",
        (9, _) => "UR15",
        (12, _) => "UR10g-1750",
        (13, _) => "UR17g-1300",
        (14, _) => "UR18g-950",
        _ => return None,
    })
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
    /// CONFIGURATION_DATA, if present.
    pub configuration: Option<ConfigurationData>,
    /// Known sub-packages shorter than the layout decoded here (older software, or a sub-type
    /// number that meant something else then), skipped rather than failing the packet.
    pub skipped_short: usize,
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
    fn i32(&mut self) -> i32 {
        i32::from_be_bytes(self.take())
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
const CARTESIAN_POSE_LEN: usize = 6 * 8;
const KINEMATICS_LEN: usize = 6 * 4 + 4 * 48 + 4;
/// Joint limits (6 × 2 f64), joint speed/acceleration limits (6 × 2 f64), five defaults, DH
/// a, d, α, θ (4 × 6 f64), then four i32.
const CONFIGURATION_SKIP: usize = 12 * 8 + 12 * 8 + 5 * 8 + 24 * 8;
const CONFIGURATION_LEN: usize = CONFIGURATION_SKIP + 16;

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

/// Largest primary-interface packet accepted, bytes. ROBOT_STATE is about 1.1–1.5 kB (the
/// recorded URSim 5.8 packet: see fixtures/), and ur_modern_driver reads every packet into a
/// 4 kB buffer; global-variable and text messages are longer, so 16× that leaves room.
pub const MAX_PACKET: usize = 64 * 1024;

/// Reads a packet header: its total size (at most [`MAX_PACKET`]) and type.
pub fn packet_header(buf: &[u8]) -> Result<(usize, u8), PrimaryError> {
    let size = size_at(buf, 0)?;
    if size > MAX_PACKET {
        return Err(PrimaryError::TooLarge { size });
    }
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
        let long_enough = |need: usize| payload.len() >= need;
        let mut r = Reader { b: payload, at: 0 };
        match subtype {
            0 if long_enough(MODE_LEN) => {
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
            1 if long_enough(JOINT_LEN) => {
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
            // CB3 before 3.2: the pose without the TCP offset.
            4 if long_enough(CARTESIAN_POSE_LEN) => {
                let tcp_pose = r.f64x6();
                let tcp_offset = long_enough(CARTESIAN_LEN).then(|| r.f64x6());
                state.cartesian = Some(CartesianInfo {
                    tcp_pose,
                    tcp_offset,
                });
            }
            5 if long_enough(KINEMATICS_LEN) => {
                state.kinematics = Some(KinematicsInfo {
                    checksum: [r.u32(), r.u32(), r.u32(), r.u32(), r.u32(), r.u32()],
                    dh_theta: r.f64x6(),
                    dh_a: r.f64x6(),
                    dh_d: r.f64x6(),
                    dh_alpha: r.f64x6(),
                    calibration_status: r.u32(),
                });
            }
            6 if long_enough(CONFIGURATION_LEN) => {
                r.at = CONFIGURATION_SKIP;
                state.configuration = Some(ConfigurationData {
                    masterboard_version: r.i32(),
                    controller_box_type: r.i32(),
                    robot_type: r.i32(),
                    robot_sub_type: r.i32(),
                });
            }
            // A known sub-package in a shorter, older layout (before 3.6 sub-type 5 was not
            // KINEMATICS_INFO): skipped, the rest of the packet still read.
            0 | 1 | 4 | 5 | 6 => state.skipped_short += 1,
            _ => {}
        }
        state.sub_packages += 1;
        offset += sub_size;
    }
    Ok(state)
}

/// A bounded big-endian writer over a caller's buffer; `None` once it is full.
pub(crate) struct Writer<'b> {
    out: &'b mut [u8],
    len: usize,
}

impl<'b> Writer<'b> {
    pub(crate) fn new(out: &'b mut [u8]) -> Self {
        Self { out, len: 0 }
    }

    pub(crate) fn put(&mut self, bytes: &[u8]) -> Option<()> {
        self.out
            .get_mut(self.len..self.len + bytes.len())?
            .copy_from_slice(bytes);
        self.len += bytes.len();
        Some(())
    }

    fn f64s(&mut self, values: &[f64]) -> Option<()> {
        values.iter().try_for_each(|v| self.put(&v.to_be_bytes()))
    }

    /// Patches the leading `i32` size with the length written, and returns the length.
    pub(crate) fn finish(self) -> Option<usize> {
        let size = i32::try_from(self.len).ok()?.to_be_bytes();
        self.out.get_mut(..4)?.copy_from_slice(&size);
        Some(self.len)
    }

    fn sub_package(
        &mut self,
        subtype: u8,
        body: impl FnOnce(&mut Self) -> Option<()>,
    ) -> Option<()> {
        let start = self.len;
        self.put(&[0, 0, 0, 0, subtype])?;
        body(self)?;
        let size = i32::try_from(self.len - start).ok()?.to_be_bytes();
        self.out.get_mut(start..start + 4)?.copy_from_slice(&size);
        Some(())
    }
}

/// Writes a ROBOT_STATE packet with the sub-packages present in `state` (the controller's side,
/// for simulators and tests), in the layouts `decode_robot_state` reads; skipped fields are
/// zero. Returns its length, `None` when `out` is too small.
pub fn write_robot_state(state: &RobotState, out: &mut [u8]) -> Option<usize> {
    let mut w = Writer::new(out);
    w.put(&[0, 0, 0, 0, ROBOT_STATE])?;
    if let Some(m) = &state.mode {
        w.sub_package(0, |w| {
            w.put(&m.timestamp.to_be_bytes())?;
            let flags = [
                m.real_robot_connected,
                m.real_robot_enabled,
                m.power_on,
                m.emergency_stopped,
                m.protective_stopped,
                m.program_running,
                m.program_paused,
            ];
            w.put(&flags.map(u8::from))?;
            w.put(&[m.robot_mode as u8, m.control_mode])?;
            w.f64s(&[
                m.target_speed_fraction,
                m.speed_scaling,
                m.target_speed_fraction_limit,
            ])
        })?;
    }
    if let Some(joints) = &state.joints {
        w.sub_package(1, |w| {
            joints.iter().try_for_each(|j| {
                w.f64s(&[j.q_actual, j.q_target, j.qd_actual])?;
                w.put(&[0; 16])?;
                w.put(&[j.mode])
            })
        })?;
    }
    if let Some(c) = &state.cartesian {
        w.sub_package(4, |w| {
            w.f64s(&c.tcp_pose)?;
            c.tcp_offset.map_or(Some(()), |o| w.f64s(&o))
        })?;
    }
    if let Some(k) = &state.kinematics {
        w.sub_package(5, |w| {
            k.checksum
                .iter()
                .try_for_each(|c| w.put(&c.to_be_bytes()))?;
            w.f64s(&k.dh_theta)?;
            w.f64s(&k.dh_a)?;
            w.f64s(&k.dh_d)?;
            w.f64s(&k.dh_alpha)?;
            w.put(&k.calibration_status.to_be_bytes())
        })?;
    }
    if let Some(c) = &state.configuration {
        w.sub_package(6, |w| {
            w.f64s(&[0.0; CONFIGURATION_SKIP / 8])?;
            [
                c.masterboard_version,
                c.controller_box_type,
                c.robot_type,
                c.robot_sub_type,
            ]
            .iter()
            .try_for_each(|v| w.put(&v.to_be_bytes()))
        })?;
    }
    w.finish()
}
