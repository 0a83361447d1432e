//! `tsloc robot pose|move|install` against a Universal Robots or an ABB controller.

use serde_json::{Value, json};
use tsloc::robot::{Robot, RobotConfig, RobotFailure};
use tsloc_robot::controller::{
    ControllerInfo, Motion, MoveReport, Pose, RobotController, RobotStatus, Settle, StampedPose,
};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::ur::{PreparedMove, prepare_move};

use crate::failure::DeviceFailure;

/// Parses `x,y,z,qw,qx,qy,qz` (metres, a quaternion normalised here); the error names the
/// field that is wrong.
pub fn parse_target(text: &str) -> Result<Pose, String> {
    let fields: Vec<&str> = text.split(',').map(str::trim).collect();
    if fields.len() != 7 {
        return Err(format!(
            "--to needs 7 comma-separated numbers x,y,z,qw,qx,qy,qz, got {}",
            fields.len()
        ));
    }
    let names = ["x", "y", "z", "qw", "qx", "qy", "qz"];
    let mut v = [0.0; 7];
    for (i, f) in fields.iter().enumerate() {
        v[i] = f
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("--to field {} ({f:?}) is not a finite number", names[i]))?;
    }
    let n = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
    if !(n > 1e-9) {
        return Err("--to quaternion (qw,qx,qy,qz) is zero".into());
    }
    Ok(Pose {
        translation: [v[0], v[1], v[2]],
        rotation: [v[3] / n, v[4] / n, v[5] / n, v[6] / n],
    })
}

/// The default motion at `speed`: 1.2 m/s² and the default settle rule.
pub fn motion(speed: f64, acceleration: f64) -> Motion {
    Motion {
        speed,
        acceleration,
        settle: Settle::default(),
    }
}

fn pose_json(p: &Pose) -> Value {
    json!({"translation_m": p.translation, "rotation_wxyz": p.rotation})
}

fn stamped_json(p: &StampedPose) -> Value {
    json!({
        "frame": format!("{:?}", p.frame),
        "pose": pose_json(&p.pose),
        "controller_time_s": p.controller_time,
        "host_time_ms": p.host_time_ms,
    })
}

fn info_json(i: &ControllerInfo, s: &RobotStatus) -> Value {
    json!({
        "vendor": i.vendor,
        "model": i.model.as_str(),
        "software": i.software,
        "tcp_offset": i.tcp_offset,
        "arm": s.arm.name(),
        "program_running": s.program_running,
        "safety": s.safety.name(),
    })
}

/// Connects; a controller that cannot be reached is told apart from one that fails the
/// handshake.
fn connect(config: RobotConfig) -> Result<Robot, DeviceFailure> {
    config.connect().map_err(failed)
}

/// A controller's failure as the command's, by its kind and the same for every command: a
/// link that could not be made or was lost is "unreachable" (exit 2), anything else failed
/// or was refused (exit 1).
fn failed(e: RobotFailure) -> DeviceFailure {
    if e.unreachable() {
        DeviceFailure::Unreachable(e.to_string())
    } else {
        DeviceFailure::Failed(e.to_string())
    }
}

/// Reads who the controller is, its status and the TCP pose: JSON and text.
pub fn pose(config: RobotConfig) -> Result<(Value, String), DeviceFailure> {
    let mut robot = connect(config)?;
    let info = robot.info().map_err(failed)?;
    let status = robot.status().map_err(failed)?;
    let p = robot.tcp_pose().map_err(failed)?;
    let j = json!({"controller": info_json(&info, &status), "tcp": stamped_json(&p)});
    let [x, y, z] = p.pose.translation;
    let [qw, qx, qy, qz] = p.pose.rotation;
    let v = info.software;
    let text = format!(
        "{} {} (software {}.{}.{}.{}), arm {}, safety {}\nTCP in base: x {x:.5} y {y:.5} z {z:.5} m, q ({qw:.6}, {qx:.6}, {qy:.6}, {qz:.6})\n",
        info.vendor,
        info.model,
        v[0],
        v[1],
        v[2],
        v[3],
        status.arm.name(),
        status.safety.name()
    );
    Ok((j, text))
}

/// Checks a move against the envelope and writes what would be sent (the URScript program,
/// or the RAPID values for ABB's move server), sending nothing.
pub fn dry_run(
    envelope: &SafetyEnvelope,
    abb: bool,
    target: &Pose,
    motion: &Motion,
) -> Result<(Value, String), DeviceFailure> {
    if abb {
        let m = tsloc_robot::abb::rapid::prepare_rapid_move(envelope, target, motion)
            .map_err(|e| DeviceFailure::Failed(e.to_string()))?;
        let j = json!({"dry_run": true, "rapid": {
                           tsloc_robot::abb::rapid::TARGET: m.target,
                           tsloc_robot::abb::rapid::SPEED: m.speed},
                       "target": pose_json(target), "speed": motion.speed});
        let text = format!(
            "dry run: within the envelope; would write\n  {} := {}\n  {} := {}\nthen the next {}\n",
            tsloc_robot::abb::rapid::TARGET,
            m.target,
            tsloc_robot::abb::rapid::SPEED,
            m.speed,
            tsloc_robot::abb::rapid::REQUEST
        );
        return Ok((j, text));
    }
    let PreparedMove { name, script } = prepare_move(envelope, 0, target, motion)
        .map_err(|e| DeviceFailure::Failed(e.to_string()))?;
    let j = json!({"dry_run": true, "program": name.as_str(), "script": script.as_str(),
                   "target": pose_json(target), "speed": motion.speed});
    let text = format!("dry run: within the envelope; would send\n{script}");
    Ok((j, text))
}

/// Installs the RAPID move server on an ABB controller (file service, load into T_ROB1).
pub fn install(
    config: tsloc_robot::abb::client::AbbConfig,
) -> Result<(Value, String), DeviceFailure> {
    let Robot::Abb(mut abb) = connect(RobotConfig::Abb(config))? else {
        return Err(DeviceFailure::Failed("not an ABB controller".into()));
    };
    abb.install_server()
        .map_err(|e| failed(RobotFailure::Abb(e)))?;
    let j = json!({"installed": tsloc_robot::abb::rapid::MODULE_FILE,
                   "task": tsloc_robot::abb::rapid::TASK,
                   "bytes": tsloc_robot::abb::rapid::MODULE_SOURCE.len()});
    let text = format!(
        "installed {} in {} ({} bytes); RAPID is stopped, a move starts it\n",
        tsloc_robot::abb::rapid::MODULE_FILE,
        tsloc_robot::abb::rapid::TASK,
        tsloc_robot::abb::rapid::MODULE_SOURCE.len()
    );
    Ok((j, text))
}

/// Moves, waits for the controller's finish and the settle, and reports the reached pose.
pub fn move_to(
    config: RobotConfig,
    target: &Pose,
    motion: &Motion,
) -> Result<(Value, String), DeviceFailure> {
    let mut robot = connect(config)?;
    let r: MoveReport = robot.move_linear(target, motion).map_err(failed)?;
    let miss = r.distance_from_target();
    let j = json!({
        "commanded": pose_json(&r.commanded),
        "reached": stamped_json(&r.reached),
        "spread": {"translation_m": &r.spread[..3], "rotation_rad": &r.spread[3..]},
        "samples": r.samples,
        "distance_from_target_m": miss,
    });
    let [x, y, z] = r.reached.pose.translation;
    let text = format!(
        "reached x {x:.5} y {y:.5} z {z:.5} m ({:.3} mm from the target), spread {:.3}/{:.3}/{:.3} mm over {} samples\n",
        miss * 1e3,
        r.spread[0] * 1e3,
        r.spread[1] * 1e3,
        r.spread[2] * 1e3,
        r.samples
    );
    Ok((j, text))
}
