//! `tsloc robot pose|move|install` against a Universal Robots or an ABB controller.

use crate::exit::{self, device_code, fail, fail_or_interrupted};
use crate::interrupt::{SignalStop, install_signals};
use anyhow::Result;
use std::io::Write as _;
use std::process::ExitCode;

use serde_json::{Value, json};
use tsloc::robot::{Robot, RobotConfig, RobotFailure};
use tsloc_robot::controller::{
    ControllerInfo, Motion, MoveReport, Pose, RobotController, RobotError as _, RobotFailureKind,
    RobotStatus, Settle, StampedPose,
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
        DeviceFailure::robot(e.kind(), e.to_string())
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
            .map_err(|e| DeviceFailure::robot(RobotFailureKind::Refused, e.to_string()))?;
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
        .map_err(|e| DeviceFailure::robot(RobotFailureKind::Refused, e.to_string()))?;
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
        return Err(DeviceFailure::robot(
            RobotFailureKind::Unsupported,
            "not an ABB controller",
        ));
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

/// `tsloc robot`'s actions.
#[derive(clap::Subcommand)]
pub enum RobotAction {
    /// Controller identity, status and the TCP pose in the base frame.
    Pose {
        /// The controller and the envelope.
        #[command(flatten)]
        robot: RobotArgs,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// ABB: upload tsloc's RAPID move server (TslocServer.mod) and load it into T_ROB1.
    Install {
        /// The controller and the envelope.
        #[command(flatten)]
        robot: RobotArgs,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Move the TCP linearly, wait for the controller's finish and the settle, report the pose.
    Move {
        /// The controller and the envelope.
        #[command(flatten)]
        robot: RobotArgs,
        /// Target in the base frame: x,y,z (m),qw,qx,qy,qz.
        #[arg(long, allow_hyphen_values = true)]
        to: String,
        /// TCP speed, m/s.
        #[arg(long)]
        speed: f64,
        /// TCP acceleration, m/s².
        #[arg(long, default_value_t = 1.2)]
        acceleration: f64,
        /// Check against the envelope and print the program; send nothing.
        #[arg(long)]
        dry_run: bool,
        /// Write JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Which controller: exactly one of `--ur` and `--abb`.
// The help text is the doc comments verbatim: its `[:PORT]` is not a link.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(clap::Args)]
#[group(required = true, multiple = false)]
pub struct ControllerChoice {
    /// Universal Robots controller host.
    #[arg(long)]
    pub ur: Option<String>,
    /// ABB controller's Robot Web Services URL: http://HOST[:PORT] (RobotWare 6, RWS 1.0) or
    /// https://HOST[:PORT] (RobotWare 7, RWS 2.0, with --fingerprint).
    #[arg(long)]
    pub abb: Option<String>,
}

/// The controller to talk to and the safety envelope every move is checked against.
#[derive(clap::Args)]
pub struct RobotArgs {
    /// Which controller.
    #[command(flatten)]
    pub controller: ControllerChoice,
    /// ABB: RWS user.
    #[arg(long, default_value = tsloc_robot::abb::client::DEFAULT_USER, requires = "abb")]
    pub user: String,
    /// ABB: RWS password.
    #[arg(long, default_value = tsloc_robot::abb::client::DEFAULT_PASSWORD, requires = "abb")]
    pub password: String,
    /// ABB, RWS 2.0: the SHA-256 fingerprint of the controller's certificate (the only one
    /// accepted; without it the error shows the certificate's).
    #[arg(long, requires = "abb")]
    pub fingerprint: Option<String>,
    /// ABB: listen for EGM feedback on this UDP port (settles moves from it at up to 250 Hz).
    #[arg(long, requires = "abb")]
    pub egm_port: Option<u16>,
    /// RTDE port.
    #[arg(long, default_value_t = 30004)]
    pub rtde_port: u16,
    /// Primary-interface port (30001: the one that reports program start and stop).
    #[arg(long, default_value_t = 30001)]
    pub primary_port: u16,
    /// Reach of the envelope about the arm base, metres.
    #[arg(long, default_value_t = 0.85)]
    pub reach: f64,
    /// Lowest TCP height allowed, metres.
    #[arg(long, default_value_t = 0.0)]
    pub min_z: f64,
    /// Highest TCP speed allowed, m/s.
    #[arg(long, default_value_t = 0.25)]
    pub max_speed: f64,
    /// Highest TCP acceleration allowed, m/s².
    #[arg(long, default_value_t = 1.2)]
    pub max_acceleration: f64,
}

impl RobotArgs {
    /// The controller as named on the command line.
    pub fn address(&self) -> &str {
        self.controller
            .ur
            .as_deref()
            .or(self.controller.abb.as_deref())
            .unwrap_or("")
    }

    /// The envelope of the command line, refused (a usage error) when a limit is not finite
    /// or outside its documented range.
    pub fn envelope(&self) -> Result<tsloc_robot::envelope::SafetyEnvelope> {
        let envelope = tsloc_robot::envelope::SafetyEnvelope {
            reach_radius: self.reach,
            min_z: self.min_z,
            max_speed: self.max_speed,
            max_acceleration: self.max_acceleration,
            ..Default::default()
        };
        envelope
            .validate()
            .map_err(|e| anyhow::anyhow!("--reach/--min-z/--max-speed/--max-acceleration: {e}"))?;
        Ok(envelope)
    }
}

/// The controller of the command line configured, with `envelope` and the signal stop (for
/// a move).
pub fn robot_config(
    r: &RobotArgs,
    envelope: tsloc_robot::envelope::SafetyEnvelope,
    stop: Option<&SignalStop>,
) -> Result<tsloc::robot::RobotConfig> {
    let config = match (&r.controller.ur, &r.controller.abb) {
        (Some(host), _) => tsloc::robot::RobotConfig::Ur(tsloc::robot::ur_config(
            host,
            r.rtde_port,
            r.primary_port,
            envelope,
        )),
        (None, Some(url)) => tsloc::robot::RobotConfig::Abb(
            tsloc::robot::abb_config(
                url,
                &r.user,
                &r.password,
                r.fingerprint.as_deref(),
                r.egm_port,
                envelope,
            )
            .map_err(|e| {
                fail(
                    exit::USAGE_OR_IO,
                    anyhow::anyhow!("--abb/--fingerprint: {e}"),
                )
            })?,
        ),
        (None, None) => anyhow::bail!("give --ur HOST or --abb URL"),
    };
    Ok(config.with_stop(stop.map(SignalStop::request)))
}

/// Runs `tsloc robot pose`, `install` or `move`.
pub fn execute(action: RobotAction) -> Result<ExitCode> {
    let (robot, json, stop, result) = match &action {
        RobotAction::Pose { robot, json } => (
            robot,
            *json,
            None,
            crate::robot_command::pose(robot_config(robot, robot.envelope()?, None)?),
        ),
        RobotAction::Install { robot, json } => {
            let result = match robot_config(robot, robot.envelope()?, None)? {
                tsloc::robot::RobotConfig::Abb(c) => crate::robot_command::install(c),
                tsloc::robot::RobotConfig::Ur(_) => {
                    return Err(fail(
                        exit::USAGE_OR_IO,
                        anyhow::anyhow!(
                            "install is for ABB controllers (--abb URL): a UR controller takes tsloc's programs as they are sent"
                        ),
                    ));
                }
            };
            (robot, *json, None, result)
        }
        RobotAction::Move {
            robot,
            to,
            speed,
            acceleration,
            dry_run,
            json,
        } => {
            let target = crate::robot_command::parse_target(to).map_err(anyhow::Error::msg)?;
            let envelope = robot.envelope()?;
            let motion = crate::robot_command::motion(*speed, *acceleration);
            if *dry_run {
                let result = crate::robot_command::dry_run(
                    &envelope,
                    robot.controller.abb.is_some(),
                    &target,
                    &motion,
                );
                (robot, *json, None, result)
            } else {
                let stop = install_signals()?;
                let config = robot_config(robot, envelope, Some(&stop))?;
                let result = crate::robot_command::move_to(config, &target, &motion);
                (robot, *json, Some(stop), result)
            }
        }
    };
    let mut out = std::io::stdout().lock();
    match result {
        Ok((j, _)) if json => writeln!(out, "{j}")?,
        Ok((_, text)) => write!(out, "{text}")?,
        Err(e) => {
            let code = device_code(&e);
            let error = anyhow::anyhow!("{}: {e}", robot.address());
            return Err(match &stop {
                Some(stop) => fail_or_interrupted(stop, code, error),
                None => fail(code, error),
            });
        }
    }
    Ok(ExitCode::SUCCESS)
}
