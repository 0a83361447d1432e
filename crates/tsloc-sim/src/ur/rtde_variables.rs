//! Every standard RTDE variable URControl 5.x offers, with its type, and a plausible value for
//! each output, so that the common RTDE client libraries, which subscribe to dozens of outputs
//! when they connect, connect and stream. Names and types as the UR client library's
//! `DataPackage::g_type_list` (src/rtde/data_package.cpp) lists them, after UR's RTDE guide;
//! `NOT_FOUND` is left for names a real controller does not know.

use tsloc_robot::rtde::RtdeValue;
use tsloc_robot::ur::recipe::UrSample;

/// Outputs that are not registers, with their RTDE type.
const OUTPUTS: &[(&str, &str)] = &[
    ("timestamp", "DOUBLE"),
    ("target_q", "VECTOR6D"),
    ("target_qd", "VECTOR6D"),
    ("target_qdd", "VECTOR6D"),
    ("target_current", "VECTOR6D"),
    ("target_moment", "VECTOR6D"),
    ("actual_q", "VECTOR6D"),
    ("actual_qd", "VECTOR6D"),
    ("actual_current", "VECTOR6D"),
    ("actual_current_window", "VECTOR6D"),
    ("actual_current_as_torque", "VECTOR6D"),
    ("joint_control_output", "VECTOR6D"),
    ("actual_TCP_pose", "VECTOR6D"),
    ("actual_TCP_speed", "VECTOR6D"),
    ("actual_TCP_force", "VECTOR6D"),
    ("target_TCP_pose", "VECTOR6D"),
    ("target_TCP_speed", "VECTOR6D"),
    ("actual_digital_input_bits", "UINT64"),
    ("joint_temperatures", "VECTOR6D"),
    ("actual_execution_time", "DOUBLE"),
    ("robot_mode", "INT32"),
    ("joint_mode", "VECTOR6INT32"),
    ("safety_mode", "INT32"),
    ("safety_status", "INT32"),
    ("actual_tool_accelerometer", "VECTOR3D"),
    ("speed_scaling", "DOUBLE"),
    ("target_speed_fraction", "DOUBLE"),
    ("actual_momentum", "DOUBLE"),
    ("actual_main_voltage", "DOUBLE"),
    ("actual_robot_voltage", "DOUBLE"),
    ("actual_robot_current", "DOUBLE"),
    ("actual_joint_voltage", "VECTOR6D"),
    ("actual_digital_output_bits", "UINT64"),
    ("runtime_state", "UINT32"),
    ("elbow_position", "VECTOR3D"),
    ("elbow_velocity", "VECTOR3D"),
    ("robot_status_bits", "UINT32"),
    ("safety_status_bits", "UINT32"),
    ("analog_io_types", "UINT32"),
    ("standard_analog_input0", "DOUBLE"),
    ("standard_analog_input1", "DOUBLE"),
    ("standard_analog_output0", "DOUBLE"),
    ("standard_analog_output1", "DOUBLE"),
    ("io_current", "DOUBLE"),
    ("output_bit_registers0_to_31", "UINT32"),
    ("output_bit_registers32_to_63", "UINT32"),
    ("input_bit_registers0_to_31", "UINT32"),
    ("input_bit_registers32_to_63", "UINT32"),
    ("actual_robot_energy_consumed", "DOUBLE"),
    ("actual_robot_braking_energy_dissipated", "DOUBLE"),
    ("encoder0_raw", "INT32"),
    ("encoder1_raw", "INT32"),
    ("euromap67_input_bits", "UINT32"),
    ("euromap67_output_bits", "UINT32"),
    ("euromap67_24V_voltage", "DOUBLE"),
    ("euromap67_24V_current", "DOUBLE"),
    ("tool_mode", "UINT32"),
    ("tool_analog_input_types", "UINT32"),
    ("tool_analog_input0", "DOUBLE"),
    ("tool_analog_input1", "DOUBLE"),
    ("tool_output_voltage", "INT32"),
    ("tool_output_current", "DOUBLE"),
    ("tool_temperature", "DOUBLE"),
    ("tool_output_mode", "UINT8"),
    ("tool_digital_output0_mode", "UINT8"),
    ("tool_digital_output1_mode", "UINT8"),
    ("tcp_force_scalar", "DOUBLE"),
    ("joint_position_deviation_ratio", "DOUBLE"),
    ("collision_detection_ratio", "DOUBLE"),
    ("ft_raw_wrench", "VECTOR6D"),
    ("wrench_calc_from_currents", "VECTOR6D"),
    ("payload", "DOUBLE"),
    ("payload_cog", "VECTOR3D"),
    ("payload_inertia", "VECTOR6D"),
    ("script_control_line", "UINT32"),
    ("time_scale_source", "INT32"),
    ("tcp_offset", "VECTOR6D"),
];

/// Inputs that are not registers, with their RTDE type.
const INPUTS: &[(&str, &str)] = &[
    ("speed_slider_mask", "UINT32"),
    ("speed_slider_fraction", "DOUBLE"),
    ("standard_digital_output_mask", "UINT8"),
    ("configurable_digital_output_mask", "UINT8"),
    ("standard_digital_output", "UINT8"),
    ("configurable_digital_output", "UINT8"),
    ("standard_analog_output_mask", "UINT8"),
    ("standard_analog_output_type", "UINT8"),
    ("standard_analog_output_0", "DOUBLE"),
    ("standard_analog_output_1", "DOUBLE"),
    ("external_force_torque", "VECTOR6D"),
    ("tool_digital_output_mask", "UINT8"),
    ("tool_digital_output", "UINT8"),
    ("input_bit_registers0_to_31", "UINT32"),
    ("input_bit_registers32_to_63", "UINT32"),
];

/// The number of a register name `<prefix><n>` in `range`.
fn register(name: &str, prefix: &str, range: std::ops::Range<u32>) -> Option<u32> {
    name.strip_prefix(prefix)?
        .parse::<u32>()
        .ok()
        .filter(|n| range.contains(n))
}

/// The general-purpose registers' type, inputs or outputs: bits 64–127 one by one (0–63 only
/// as the two packed `*_bit_registers0_to_31` / `32_to_63` words; the RTDE guide's tables),
/// 48 ints, 48 doubles.
fn register_type(name: &str, side: &str) -> Option<&'static str> {
    if register(name, &format!("{side}_bit_register_"), 64..128).is_some() {
        Some("BOOL")
    } else if register(name, &format!("{side}_int_register_"), 0..48).is_some() {
        Some("INT32")
    } else if register(name, &format!("{side}_double_register_"), 0..48).is_some() {
        Some("DOUBLE")
    } else {
        None
    }
}

/// The type of an output variable, `None` when the controller does not know it. The input
/// registers can be read back as outputs too.
pub fn output_type(name: &str) -> Option<&'static str> {
    OUTPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name, "output"))
        .or_else(|| register_type(name, "input"))
}

/// The type of an input variable, `None` when the controller does not know it.
pub fn input_type(name: &str) -> Option<&'static str> {
    INPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name, "input"))
}

/// Every non-register output name, for clients and tests that subscribe to all of them.
pub fn output_names() -> impl Iterator<Item = &'static str> {
    OUTPUTS.iter().map(|(n, _)| *n)
}

/// A joint configuration of a UR5e at work (rad), for the joint-space outputs.
const JOINTS: [f64; 6] = [-1.6007, -1.7271, -2.2030, -0.8080, 1.5951, -0.0310];

/// A plausible value of output `name` at `sample` (the motion-related ones from the arm,
/// the electrical and thermal ones at their usual magnitudes).
pub fn output_value(name: &str, s: &UrSample) -> RtdeValue {
    let speed = (s.actual_tcp_speed[..3].iter().map(|v| v * v).sum::<f64>()).sqrt();
    match name {
        "timestamp" | "actual_execution_time" => RtdeValue::Double(s.timestamp),
        "actual_TCP_pose" => RtdeValue::Vector6(s.actual_tcp_pose),
        "target_TCP_pose" => RtdeValue::Vector6(s.target_tcp_pose),
        "actual_TCP_speed" | "target_TCP_speed" => RtdeValue::Vector6(s.actual_tcp_speed),
        "tcp_offset" => RtdeValue::Vector6(s.tcp_offset),
        "robot_mode" => RtdeValue::Int(s.robot_mode),
        "safety_status_bits" => RtdeValue::Unsigned(u64::from(s.safety_status_bits)),
        "robot_status_bits" => RtdeValue::Unsigned(u64::from(s.robot_status_bits)),
        "runtime_state" => RtdeValue::Unsigned(u64::from(s.runtime_state)),
        // 1 = normal.
        "safety_mode" | "safety_status" => RtdeValue::Int(1),
        "speed_scaling" | "target_speed_fraction" => RtdeValue::Double(1.0),
        "target_q" | "actual_q" => RtdeValue::Vector6(JOINTS),
        // 253 = JOINT_RUNNING_MODE.
        "joint_mode" => RtdeValue::Int6([253; 6]),
        "actual_current" | "target_current" | "actual_current_window" => {
            RtdeValue::Vector6([0.45, 1.9, 1.1, 0.3, 0.25, 0.05])
        }
        "target_moment" | "actual_current_as_torque" | "joint_control_output" => {
            RtdeValue::Vector6([0.4, 12.0, 6.5, 1.0, 0.8, 0.1])
        }
        "joint_temperatures" => RtdeValue::Vector6([34.5, 36.0, 35.2, 38.1, 37.6, 36.9]),
        "actual_joint_voltage" => RtdeValue::Vector6([47.8; 6]),
        "actual_main_voltage" | "actual_robot_voltage" => RtdeValue::Double(48.0),
        "actual_robot_current" => RtdeValue::Double(1.2 + 4.0 * speed),
        "actual_momentum" => RtdeValue::Double(20.0 * speed),
        "actual_tool_accelerometer" => RtdeValue::Vector3([0.0, 0.0, 9.81]),
        "elbow_position" => RtdeValue::Vector3([-0.01, -0.34, 0.60]),
        "payload" => RtdeValue::Double(0.5),
        "payload_cog" => RtdeValue::Vector3([0.0, 0.0, 0.05]),
        "payload_inertia" => RtdeValue::Vector6([0.0; 6]),
        "tool_output_voltage" => RtdeValue::Int(24),
        "tool_temperature" => RtdeValue::Double(33.0),
        "euromap67_24V_voltage" => RtdeValue::Double(24.0),
        "tool_mode" => RtdeValue::Unsigned(0),
        n => match output_type(n) {
            Some("BOOL") => RtdeValue::Bool(false),
            Some("INT32") => RtdeValue::Int(0),
            Some("DOUBLE") => RtdeValue::Double(0.0),
            Some("VECTOR3D") => RtdeValue::Vector3([0.0; 3]),
            Some("VECTOR6INT32") => RtdeValue::Int6([0; 6]),
            Some("VECTOR6D") => RtdeValue::Vector6([0.0; 6]),
            _ => RtdeValue::Unsigned(0),
        },
    }
}
