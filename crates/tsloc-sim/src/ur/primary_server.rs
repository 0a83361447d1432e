//! The simulated controller's primary interface: ROBOT_STATE at 10 Hz (mode, Cartesian info,
//! configuration), robot messages (KEY program start/stop, runtime exceptions) as they happen,
//! and URScript programs received and run.

use std::io::{ErrorKind, Read};
use std::net::TcpStream;
use std::time::Duration;

use tsloc_robot::primary::{
    CartesianInfo, ConfigurationData, RobotModeData, RobotState, write_robot_state,
};

use crate::ur::rtde_server::write_all;
use crate::ur::script::{parse_program, take_programs};
use crate::ur::{Controller, lock};

/// Longest unfinished program text kept for a client, bytes; past it the connection is closed.
const MAX_PENDING_SCRIPT: usize = 1 << 20;

/// Serves one primary connection until it closes, the controller shuts down, or a scripted
/// disconnect.
pub(crate) fn serve(mut stream: TcpStream, controller: Controller) {
    let _ = stream.set_nonblocking(true);
    let _ = stream.set_nodelay(true);
    let (generation, mut cursor) = {
        let c = lock(&controller);
        (c.arm.disconnect_generation, c.arm.message_cursor())
    };
    let mut text = String::new();
    let mut next_state = 0.0;
    let mut out = vec![0u8; 4096];
    loop {
        let mut chunk = [0u8; 4096];
        match stream.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => {
                text.push_str(&String::from_utf8_lossy(&chunk[..n]));
                // A client that never ends its program cannot grow the simulator without bound.
                if text.len() > MAX_PENDING_SCRIPT {
                    break;
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                std::thread::sleep(Duration::from_micros(500));
            }
            Err(_) => break,
        }
        let mut c = lock(&controller);
        if c.shutdown || c.arm.disconnect_generation != generation {
            break;
        }
        let now = c.now();
        let host = c.host_now();
        for program in take_programs(&mut text) {
            match parse_program(&program) {
                Ok(p) => c.arm.submit(now, p, program),
                Err((line, why)) => c.arm.reject(now, line, &why),
            }
        }
        let (messages, next) = c.arm.messages_since(cursor);
        cursor = next;
        // ROBOT_STATE at 10 Hz of host time, as the client sees a real controller.
        let state = (host >= next_state).then(|| {
            next_state = host + 0.1;
            let s = c.arm.sample(now);
            RobotState {
                sub_packages: 3,
                mode: Some(RobotModeData {
                    timestamp: (now * 1e6) as u64,
                    real_robot_connected: false,
                    real_robot_enabled: true,
                    power_on: true,
                    emergency_stopped: false,
                    protective_stopped: s.safety_status_bits & (1 << 2) != 0,
                    program_running: s.program_running(),
                    program_paused: false,
                    robot_mode: s.robot_mode as i8,
                    control_mode: 0,
                    target_speed_fraction: 1.0,
                    speed_scaling: 1.0,
                    target_speed_fraction_limit: 1.0,
                }),
                joints: None,
                cartesian: Some(CartesianInfo {
                    tcp_pose: s.actual_tcp_pose,
                    tcp_offset: Some(s.tcp_offset),
                }),
                kinematics: None,
                configuration: Some(ConfigurationData {
                    masterboard_version: 6,
                    controller_box_type: 4,
                    robot_type: 1,
                    robot_sub_type: 3,
                }),
                skipped_short: 0,
            }
        });
        drop(c);
        for m in messages {
            if !write_all(&mut stream, &m) {
                return;
            }
        }
        let packet = state.and_then(|s| write_robot_state(&s, &mut out));
        if let Some(n) = packet
            && !write_all(&mut stream, &out[..n])
        {
            return;
        }
    }
    let _ = stream.shutdown(std::net::Shutdown::Both);
}
