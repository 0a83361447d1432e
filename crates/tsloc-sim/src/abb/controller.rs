//! The simulated controller's insides: the RAPID move server's loop (as `TslocServer.mod`
//! runs it), the event log, the scripted faults, the EGM stream and the joint angles reported.

use std::collections::HashMap;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::thread::JoinHandle;
use std::time::Duration;

use prost::Message as _;
use tsloc_robot::abb::egm;
use tsloc_robot::abb::rapid;
use tsloc_robot::ur::script::{quaternion_to_rotation_vector, rotation_vector_to_quaternion};
use tsloc_solver::nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{Shared, lock};
use crate::ur::script::{Command, Program};

/// A scripted fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbbFault {
    /// The motors are off (`ctrlstate` motoroff).
    MotorsOff,
    /// Manual reduced speed (`opmode` MANR).
    ManualMode,
    /// Every mastership request is refused (another client holds it).
    MastershipRefused,
    /// Halfway through the next move: motion supervision (event 50204), RAPID stops.
    ExecutionErrorMidMove,
    /// Halfway through the next move the network goes: every connection closes and new ones
    /// are refused.
    DropConnectionMidMove,
}

/// One event log message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ElogMessage {
    /// Sequence number.
    pub seqnum: u32,
    /// 1 information, 2 warning, 3 error.
    pub msgtype: u8,
    /// Event code.
    pub code: u32,
    /// Title.
    pub title: String,
    /// Description.
    pub description: String,
}

/// The log a controller shows after a warm start.
pub fn boot_log() -> Vec<ElogMessage> {
    vec![
        ElogMessage {
            seqnum: 1,
            msgtype: 1,
            code: 10002,
            title: "Program pointer has been reset".into(),
            description: "The program pointer of task T_ROB1 has been reset.".into(),
        },
        ElogMessage {
            seqnum: 2,
            msgtype: 1,
            code: 10011,
            title: "Motors ON state".into(),
            description: "The system is in the Motors ON state.".into(),
        },
    ]
}

fn log(state: &mut super::AbbState, msgtype: u8, code: u32, title: &str, description: &str) {
    let seqnum = state.elog.last().map_or(1, |m| m.seqnum + 1);
    state.elog.push(ElogMessage {
        seqnum,
        msgtype,
        code,
        title: title.into(),
        description: description.into(),
    });
    if state.elog.len() > 200 {
        state.elog.remove(0);
    }
}

/// The `PERS` data of a RAPID module and their initial values, read from its source
/// (`PERS <type> <name> := <value>;`).
pub fn module_defaults(source: &str) -> HashMap<String, String> {
    let mut out = HashMap::new();
    for line in source.lines() {
        let l = line.trim();
        let Some(rest) = l.strip_prefix("PERS ") else {
            continue;
        };
        let Some((decl, value)) = rest.split_once(":=") else {
            continue;
        };
        let Some(name) = decl.split_whitespace().nth(1) else {
            continue;
        };
        let value = value.trim().trim_end_matches(';').trim();
        out.insert(name.to_string(), value.to_string());
    }
    out
}

/// The RAPID type of a module datum, by its initial value's shape.
pub fn data_type(name: &str) -> &'static str {
    match name {
        rapid::TARGET => "robtarget",
        rapid::PRISM_TOOL => "tooldata",
        "tsloc_egm" => "bool",
        _ => "num",
    }
}

/// Whether `value` is a valid literal of `name`'s type.
pub fn valid_literal(name: &str, value: &str) -> bool {
    match data_type(name) {
        "robtarget" => rapid::parse_robtarget(value).is_some(),
        "tooldata" => rapid::parse_tool_frame(value).is_some(),
        "bool" => rapid::parse_bool(value).is_some(),
        _ => rapid::parse_num(value).is_some(),
    }
}

fn num(state: &super::AbbState, name: &str) -> f64 {
    state
        .data
        .get(name)
        .and_then(|v| rapid::parse_num(v))
        .unwrap_or(0.0)
}

/// How fast the simulated IRB accelerates along a MoveL path, m/s² (RAPID gives no
/// acceleration; the controller's path planner does).
pub const PATH_ACCELERATION: f64 = 2.0;

/// One step of the controller at its time `now`: the arm, the move server's loop, faults.
fn tick(state: &mut super::AbbState) {
    let now = state.now();
    state.arm.advance(now);
    if let Some(request) = state.moving {
        let progress = state.arm.move_progress(now);
        match (state.fault, progress) {
            (Some(super::AbbFault::ExecutionErrorMidMove), Some(p)) if p >= 0.5 => {
                state.fault = None;
                halt(state);
                log(
                    state,
                    3,
                    50204,
                    "Motion supervision",
                    "Motion supervision triggered for axis 2 on mechanical unit ROB_1.",
                );
                return;
            }
            (Some(super::AbbFault::DropConnectionMidMove), Some(p)) if p >= 0.5 => {
                state.fault = None;
                state.dropped = true;
            }
            _ => {}
        }
        if !state.arm.is_moving() {
            state.moving = None;
            state.data.insert(rapid::DONE.into(), format_num(request));
        }
        return;
    }
    if state.serving()
        && state.egm_stream.is_none()
        && state
            .data
            .get("tsloc_egm")
            .and_then(|v| rapid::parse_bool(v))
            == Some(true)
    {
        // The module's first lines: its EGM setup, in the frame it asks for.
        state.egm_stream = state
            .server_module
            .as_ref()
            .map(|m| m.egm)
            .filter(|f| *f != super::program::EgmFrame::None);
    }
    if !state.serving() || state.controller_state != tsloc_robot::abb::rws::ControllerState::MotorOn
    {
        return;
    }
    let request = num(state, rapid::REQUEST);
    if request <= num(state, rapid::DONE) {
        return;
    }
    // WaitUntil tsloc_request > tsloc_done; tsloc_started := tsloc_request; MoveL ... fine.
    state
        .data
        .insert(rapid::STARTED.into(), format_num(request));
    state.data.insert(rapid::ERROR.into(), "0".into());
    let target = state
        .data
        .get(rapid::TARGET)
        .and_then(|t| rapid::parse_robtarget(t));
    let Some(target) = target else {
        state.running = false;
        log(
            state,
            3,
            40223,
            "Execution error",
            "tsloc_target is not a robtarget.",
        );
        return;
    };
    let speed = num(state, rapid::SPEED) / 1e3;
    let r = quaternion_to_rotation_vector(target.rotation).unwrap_or([0.0; 3]);
    let t = target.translation;
    let program = Program {
        name: Some(format!("tsloc_{request}")),
        commands: vec![Command::MoveLinear {
            pose: [t[0], t[1], t[2], r[0], r[1], r[2]],
            acceleration: PATH_ACCELERATION,
            speed: speed.max(1e-4),
        }],
    };
    state.arm.submit(now, program, "MoveL".into());
    state.moving = Some(request);
}

/// Stops RAPID, braking a move under way along its path (at 5 m/s², as a program stop does
/// on the simulated IRB).
pub fn halt(state: &mut super::AbbState) {
    state.running = false;
    if state.moving.take().is_some() {
        let stop = Program {
            name: Some("stop".into()),
            commands: vec![Command::Stop { deceleration: 5.0 }],
        };
        let now = state.now();
        state.arm.submit(now, stop, "stop".into());
    }
}

/// A num as RAPID prints it (integers without decimals).
pub fn format_num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

/// Starts the thread that runs the controller every 2 ms.
pub fn spawn_ticker(state: Shared) -> JoinHandle<()> {
    std::thread::spawn(move || {
        loop {
            {
                let mut c = lock(&state);
                if c.shutdown {
                    break;
                }
                tick(&mut c);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    })
}

/// The TCP pose the controller reports now: metres and a quaternion (w, x, y, z).
pub fn reported_pose(state: &mut super::AbbState) -> ([f64; 3], [f64; 4]) {
    let now = state.now();
    reported_pose_at(state, now)
}

/// The TCP pose the controller reports at its time `at`, seconds.
fn reported_pose_at(state: &mut super::AbbState, at: f64) -> ([f64; 3], [f64; 4]) {
    let s = state.arm.sample(at);
    let p = s.actual_tcp_pose;
    (
        [p[0], p[1], p[2]],
        rotation_vector_to_quaternion([p[3], p[4], p[5]]),
    )
}

/// Joint angles (degrees) of an IRB 4600-40/2.55-like arm for a pose: axes 1–3 from the wrist
/// centre by the arm's link lengths (0.175 m shoulder offset, 0.495 m base height, 1.095 m
/// upper arm, 1.270 m forearm, 0.135 m flange), axes 4–6 from the orientation's ZYZ angles.
/// An approximation for a plausible joint target, not ABB's kinematics.
pub fn approximate_joints(position: [f64; 3], q: [f64; 4]) -> [f64; 6] {
    let [w, x, y, z] = q;
    // Tool z axis (third column of the rotation).
    let zx = 2.0 * (x * z + w * y);
    let zy = 2.0 * (y * z - w * x);
    let zz = 1.0 - 2.0 * (x * x + y * y);
    let wc = [
        position[0] - 0.135 * zx,
        position[1] - 0.135 * zy,
        position[2] - 0.135 * zz,
    ];
    let a1 = wc[1].atan2(wc[0]);
    let r = (wc[0] * wc[0] + wc[1] * wc[1]).sqrt() - 0.175;
    let h = wc[2] - 0.495;
    let (l2, l3) = (1.095_f64, 1.270_f64);
    let d = ((r * r + h * h - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)).clamp(-1.0, 1.0);
    let elbow = d.acos();
    let a2 = std::f64::consts::FRAC_PI_2
        - (h.atan2(r) + (l3 * elbow.sin()).atan2(l2 + l3 * elbow.cos()));
    let a3 = elbow - std::f64::consts::FRAC_PI_2;
    let a5 = zz.clamp(-1.0, 1.0).acos();
    let a4 = zy.atan2(zx) - a1;
    let a6 = (2.0 * (y * z + w * x)).atan2(-(2.0 * (x * z - w * y)));
    [a1, a2, a3, a4, a5, a6].map(|a| {
        let deg = a.to_degrees();
        // Into (−180°, 180°].
        let wrapped = (deg + 180.0).rem_euclid(360.0) - 180.0;
        (wrapped * 1e4).round() / 1e4
    })
}

/// Sends the module's EGM stream to `to` once the module has started one: an `EgmRobot`
/// every 4 ms on a fixed schedule (the controller's cycle, "independently of when data is sent
/// from the sensor", ABB's EGM manual), of the prism or the flange as the module set it up;
/// `tm` the controller's milliseconds, wrapping at 2³².
pub fn spawn_egm(state: Shared, to: SocketAddr) -> io::Result<JoinHandle<()>> {
    let bind: SocketAddr = if to.is_ipv4() {
        "0.0.0.0:0".parse().map_err(io::Error::other)?
    } else {
        "[::]:0".parse().map_err(io::Error::other)?
    };
    let socket = UdpSocket::bind(bind)?;
    Ok(std::thread::spawn(move || {
        let mut seqno: u32 = 0;
        let period = Duration::from_millis(4);
        let mut next = std::time::Instant::now();
        loop {
            let datagram = {
                let mut c = lock(&state);
                if c.shutdown {
                    break;
                }
                c.egm_stream.map(|frame| {
                    // The pose at the instant its stamp says (`tm` in whole milliseconds).
                    let now_ms = (c.now() * 1e3).floor();
                    let (p, q) = match frame {
                        super::program::EgmFrame::Flange => flange_pose_at(&mut c, now_ms / 1e3),
                        _ => reported_pose_at(&mut c, now_ms / 1e3),
                    };
                    let tm = now_ms as u64 as u32;
                    let motors_on =
                        c.controller_state == tsloc_robot::abb::rws::ControllerState::MotorOn;
                    seqno = seqno.wrapping_add(1);
                    egm_robot(seqno, tm, p, q, motors_on, c.running).encode_to_vec()
                })
            };
            if let Some(d) = datagram {
                let _ = socket.send_to(&d, to);
            }
            next += period;
            let now = std::time::Instant::now();
            match next.checked_duration_since(now) {
                Some(wait) => std::thread::sleep(wait),
                // Late by more than a cycle: the next tick is the next one due.
                None => next = now,
            }
        }
    }))
}

/// The flange's pose: the prism TCP with the tool frame of `tsloc_prism` taken off.
pub fn flange_pose(state: &mut super::AbbState) -> ([f64; 3], [f64; 4]) {
    let now = state.now();
    flange_pose_at(state, now)
}

/// The flange's pose at the controller's time `at`, seconds.
fn flange_pose_at(state: &mut super::AbbState, at: f64) -> ([f64; 3], [f64; 4]) {
    let (p, q) = reported_pose_at(state, at);
    let tool = state
        .data
        .get(rapid::PRISM_TOOL)
        .and_then(|t| rapid::parse_tool_frame(t))
        .unwrap_or(tsloc_robot::controller::Pose {
            translation: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
        });
    // flange = tcp ∘ tool⁻¹: q_f = q ⊗ q_t⁻¹, p_f = p − R(q_f) t.
    let unit =
        |[w, x, y, z]: [f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
    let qf = unit(q) * unit(tool.rotation).inverse();
    let pf = Vector3::from(p) - qf * Vector3::from(tool.translation);
    let c = qf.into_inner();
    ([pf.x, pf.y, pf.z], [c.w, c.i, c.j, c.k])
}

/// The `EgmRobot` a controller sends for a pose (mm, quaternion) and its state.
pub fn egm_robot(
    seqno: u32,
    tm: u32,
    position: [f64; 3],
    q: [f64; 4],
    motors_on: bool,
    running: bool,
) -> egm::EgmRobot {
    let joints = approximate_joints(position, q);
    let pose = egm::EgmPose {
        pos: Some(egm::EgmCartesian {
            x: position[0] * 1e3,
            y: position[1] * 1e3,
            z: position[2] * 1e3,
        }),
        orient: Some(egm::EgmQuaternion {
            u0: q[0],
            u1: q[1],
            u2: q[2],
            u3: q[3],
        }),
        euler: None,
    };
    let planned = egm::EgmPlanned {
        joints: Some(egm::EgmJoints {
            joints: joints.to_vec(),
        }),
        cartesian: Some(pose),
        external_joints: None,
        time: Some(egm::EgmClock {
            sec: u64::from(tm / 1000),
            usec: u64::from(tm % 1000) * 1000,
        }),
    };
    egm::EgmRobot {
        header: Some(egm::EgmHeader {
            seqno: Some(seqno),
            tm: Some(tm),
            mtype: Some(egm::MessageType::Data as i32),
        }),
        feed_back: Some(planned.clone()),
        planned: Some(planned),
        motor_state: Some(egm::EgmMotorState {
            state: if motors_on {
                egm::MotorStateType::MotorsOn
            } else {
                egm::MotorStateType::MotorsOff
            } as i32,
        }),
        mci_state: None,
        mci_convergence_met: None,
        test_signals: None,
        rapid_exec_state: Some(egm::EgmRapidCtrlExecState {
            state: if running {
                egm::RapidCtrlExecStateType::RapidRunning
            } else {
                egm::RapidCtrlExecStateType::RapidStopped
            } as i32,
        }),
        measured_force: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_module_source_gives_its_data() {
        let d = module_defaults(rapid::MODULE_SOURCE);
        assert_eq!(d.get(rapid::DONE).map(String::as_str), Some("0"));
        assert!(rapid::parse_robtarget(&d[rapid::TARGET]).is_some());
        assert!(rapid::parse_tool_frame(&d[rapid::PRISM_TOOL]).is_some());
        for (k, v) in &d {
            assert!(valid_literal(k, v), "{k} = {v}");
        }
    }

    #[test]
    fn an_egm_message_decodes_as_feedback() {
        let q = [0.0, 1.0, 0.0, 0.0];
        let m = egm_robot(7, 1234, [0.6, 0.1, 0.8], q, true, true).encode_to_vec();
        let f = egm::decode_feedback(&m).unwrap();
        assert_eq!((f.seqno, f.tm), (Some(7), Some(1234)));
        assert!((f.position[0] - 0.6).abs() < 1e-12);
        assert_eq!(f.motors_on, Some(true));
        assert_eq!(f.joints.len(), 6);
    }
}
