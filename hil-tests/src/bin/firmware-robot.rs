//! The robot side of the UART firmware example (`examples/firmware-uart`): a host-side helper
//! that plays the robot for firmware that cannot reach the controller itself. It reads a site
//! file, connects to its robot (the simulated UR of `tsloc sim site`, or a real one), plans the
//! setup's points as `tsloc localize` does, and answers the firmware over one TCP connection —
//! QEMU's `-chardev socket` behind the board's second UART — in the line protocol below. Every
//! move and every point the firmware measured is journalled (tsloc's journal) before the next
//! motion, so nothing measured is lost when the firmware or the emulator fails.
//!
//! ```text
//! firmware                              helper
//! PLAN                            ->    GUESS tx ty tz qw qx qy qz   (station <- base, m)
//!                                       SETTINGS w0 w1 g0 g1 a d p s (windows rad, gates m,
//!                                                                     angle σ rad, distance σ m,
//!                                                                     ppm, point σ m)
//!                                       POINT x y z                  (base frame, m; n lines)
//!                                       END n
//! MOVE x y z                      ->    AT x y z                     (reached, base frame)
//! OBS hz v sd                     ->    OK                           (the last point, measured)
//! MISS reason                     ->    OK                           (the last point, missed)
//! POSE tx ty tz qw qx qy qz sx sy n r -> OK                          (the firmware's pose, 1σ
//!                                                                     mm, points, rejected mask)
//! DONE                            ->    BYE
//! ```
//!
//! Any refusal is `ERR text`, and then the arm is stopped and the helper ends with exit 1 (after
//! `DONE`: exit 0): a line longer than 160 bytes, a malformed command, a `MOVE` (or `POSE`,
//! `DONE`) while the last point moved to has no `OBS` or `MISS`, a failed move, no line for
//! `--idle-s`, no connection within 60 s, more than 8 lines sent ahead of their replies. The
//! firmware's `STOP`, its link closing and a signal (SIGINT, SIGTERM) stop a move under way at
//! once (the lines are read on a thread of their own); a second signal ends the helper at once.
//!
//! ```text
//! cargo run -p hil-tests --bin firmware-robot -- --config SITE --listen 127.0.0.1:0 --journal J \
//!     [--rtde-port P --primary-port P] [--idle-s S]
//! ```
//! prints `listening 127.0.0.1:PORT` first, then one JSON line per event.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use serde_json::json;
use tsloc::journal::Journal;
use tsloc::procedures::route;
use tsloc::procedures::{Measured, Record};
use tsloc::site::SessionConfig;
use tsloc_robot::controller::{Pose as RobotPose, RobotController};
use tsloc_robot::stop::StopRequest;
use tsloc_solver::nalgebra::{UnitQuaternion, Vector3};
use tsloc_solver::plan;

/// The longest line either side sends.
const MAX_LINE: usize = 160;

fn main() {
    match run() {
        Ok(()) => {}
        Err(e) => {
            eprintln!("firmware-robot: {e}");
            std::process::exit(1);
        }
    }
}

/// The command line.
struct Args {
    config: PathBuf,
    rtde_port: Option<u16>,
    primary_port: Option<u16>,
    listen: SocketAddr,
    journal: PathBuf,
    idle: Duration,
}

fn parse_args() -> Result<Args, String> {
    let mut config = None;
    let mut listen: SocketAddr = "127.0.0.1:0".parse().map_err(|e| format!("{e}"))?;
    let mut journal = None;
    let mut idle = Duration::from_secs(120);
    let (mut rtde_port, mut primary_port) = (None, None);
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--config" => config = Some(PathBuf::from(value()?)),
            "--listen" => {
                let v = value()?;
                listen = v.parse().map_err(|e| format!("--listen {v}: {e}"))?;
            }
            "--journal" => journal = Some(PathBuf::from(value()?)),
            "--rtde-port" | "--primary-port" => {
                let v = value()?;
                let port: u16 = v.parse().map_err(|e| format!("{flag} {v}: {e}"))?;
                if flag == "--rtde-port" {
                    rtde_port = Some(port);
                } else {
                    primary_port = Some(port);
                }
            }
            "--idle-s" => {
                let v = value()?;
                let s: f64 = v.parse().map_err(|e| format!("--idle-s {v}: {e}"))?;
                if !(s.is_finite() && s > 0.0 && s <= 3600.0) {
                    return Err(format!("--idle-s {v} must be in (0, 3600]"));
                }
                idle = Duration::from_secs_f64(s);
            }
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    if !listen.ip().is_loopback() {
        return Err(format!("--listen {listen}: only a loopback address"));
    }
    Ok(Args {
        config: config.ok_or("--config SITE is required")?,
        rtde_port,
        primary_port,
        listen,
        journal: journal.ok_or("--journal PATH is required")?,
        idle,
    })
}

/// Prints one JSON line and flushes it.
fn say(value: &serde_json::Value) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{value}");
    let _ = out.flush();
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    // Capped while it is read: from_toml refuses anything past the cap.
    let mut text = String::new();
    std::fs::File::open(&args.config)
        .and_then(|f| {
            f.take(tsloc::site::MAX_SITE_FILE_BYTES as u64 + 1)
                .read_to_string(&mut text)
        })
        .map_err(|e| format!("{}: {e}", args.config.display()))?;
    let mut config =
        SessionConfig::from_toml(&text).map_err(|e| format!("{}: {e}", args.config.display()))?;
    // The ports of a controller started on free ones, as `tsloc localize` takes them.
    if let Some(port) = args.rtde_port {
        config.robot.rtde_port = port;
    }
    if let Some(port) = args.primary_port {
        config.robot.primary_port = port;
    }
    // A signal raises the arm's stop request and `signalled`; a second one ends the process.
    let stop_flag: Arc<AtomicBool> = Arc::new(AtomicBool::new(false));
    let signalled: Arc<AtomicBool> = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let register = |flag: &Arc<AtomicBool>| {
            signal_hook::flag::register(signal, flag.clone()).map_err(|e| format!("signal: {e}"))
        };
        signal_hook::flag::register_conditional_shutdown(signal, 1, signalled.clone())
            .map_err(|e| format!("signal: {e}"))?;
        register(&signalled)?;
        register(&stop_flag)?;
    }
    let watched = StopRequest::from_flag(stop_flag);
    let mut journal = Journal::create(&args.journal, true).map_err(|e| format!("journal: {e}"))?;
    let mut robot = tsloc::devices::robot_config(&config)
        .map_err(|e| format!("robot: {e}"))?
        .with_stop(Some(watched.clone()))
        .connect()
        .map_err(|e| format!("robot {}: {e}", config.robot.host))?;

    // The setup's points, planned from the rough placement as `tsloc localize` plans its first
    // round, in its measuring order.
    let guess = config.guess();
    let settings = config.localize_settings();
    let site = settings.plan_site(&guess, config.noise());
    let planned = plan::plan(&site, settings.plan_method, settings.points)
        .map_err(|e| format!("plan: {e}"))?;
    let points = route(&planned.points, None, 3);
    journal
        .append(&Record::Planned {
            round: 1,
            remeasure: false,
            points: points.iter().map(|p| [p.x, p.y, p.z]).collect(),
        })
        .map_err(|e| format!("journal: {e}"))?;

    let listener = TcpListener::bind(args.listen).map_err(|e| format!("{}: {e}", args.listen))?;
    let at = listener.local_addr().map_err(|e| format!("{e}"))?;
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening {at}");
        let _ = out.flush();
    }
    let measure = config.measure_settings();
    let served = Served {
        guess: &guess,
        points: &points,
        config: &config,
        measure: &measure,
    };
    let outcome = accept_loopback(&listener, &watched).and_then(|stream| {
        let mut writer = stream.try_clone().map_err(|e| format!("{e}"))?;
        let mut lines = Lines::start(stream, watched.clone(), signalled.clone(), args.idle)?;
        let mut session = Session { last_move: None };
        serve(
            &mut lines,
            &mut writer,
            &mut robot,
            &mut journal,
            &mut session,
            &served,
        )
    });
    if outcome.is_err()
        && let Err(e) = robot.stop()
    {
        eprintln!("firmware-robot: the arm's stop failed: {e}");
    }
    outcome
}

/// How long the helper waits for the firmware to connect.
const ACCEPT_WITHIN: Duration = Duration::from_secs(60);
/// How often a wait looks at the stop request.
const POLL: Duration = Duration::from_millis(50);

/// Accepts the first connection from a loopback peer within [`ACCEPT_WITHIN`] (others are closed
/// unread); a signal ends the wait.
fn accept_loopback(listener: &TcpListener, watched: &StopRequest) -> Result<TcpStream, String> {
    listener
        .set_nonblocking(true)
        .map_err(|e| format!("listen: {e}"))?;
    let until = Instant::now() + ACCEPT_WITHIN;
    loop {
        if watched.is_raised() {
            return Err("stopped by a signal before the firmware connected".into());
        }
        match listener.accept() {
            Ok((stream, peer)) if peer.ip().is_loopback() => {
                stream
                    .set_nonblocking(false)
                    .map_err(|e| format!("accept: {e}"))?;
                say(&json!({"event": "connected", "peer": peer.to_string()}));
                return Ok(stream);
            }
            Ok((_, peer)) => say(&json!({"event": "refused", "peer": peer.to_string()})),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if Instant::now() > until {
                    return Err(format!(
                        "the firmware did not connect within {} s",
                        ACCEPT_WITHIN.as_secs()
                    ));
                }
                std::thread::sleep(POLL);
            }
            Err(e) => return Err(format!("accept: {e}")),
        }
    }
}

/// Lines read ahead of the one being answered before the firmware is taken to be flooding the
/// link (it sends one request and waits for its reply).
const MAX_AHEAD: usize = 8;

/// The firmware's lines, read on a thread of their own so that a `STOP`, the link closing or
/// failing reach the arm at once — the stop request is raised while a move is under way — and
/// the main loop waits with its eye on signals and the idle limit.
struct Lines {
    received: std::sync::mpsc::Receiver<Result<String, String>>,
    ahead: Arc<AtomicUsize>,
    signalled: Arc<AtomicBool>,
    idle: Duration,
}

/// Why [`Lines::next`] has no line.
enum NoLine {
    /// The link ended or failed: nobody to answer.
    Ended(String),
    /// A line the helper refuses, a signal, the idle limit: the firmware is told.
    Refused(String),
}

impl Lines {
    fn start(
        stream: TcpStream,
        watched: StopRequest,
        signalled: Arc<AtomicBool>,
        idle: Duration,
    ) -> Result<Self, String> {
        let (sender, received) = std::sync::mpsc::channel();
        let ahead = Arc::new(AtomicUsize::new(0));
        let counted = ahead.clone();
        std::thread::Builder::new()
            .name("firmware-lines".into())
            .spawn(move || {
                let mut reader = BufReader::new(stream);
                loop {
                    let mut line = read_line(&mut reader);
                    if counted.fetch_add(1, Ordering::AcqRel) >= MAX_AHEAD {
                        line = Err(format!("more than {MAX_AHEAD} lines ahead of the replies"));
                    }
                    let ends = match &line {
                        Ok(text) => text.split_ascii_whitespace().next() == Some("STOP"),
                        Err(_) => true,
                    };
                    // Queued first, so the main loop sees why the stop came.
                    let sent = sender.send(line);
                    if ends {
                        watched.raise();
                    }
                    if sent.is_err() || ends {
                        return;
                    }
                }
            })
            .map_err(|e| format!("reader thread: {e}"))?;
        Ok(Self {
            received,
            ahead,
            signalled,
            idle,
        })
    }

    /// The next line.
    fn next(&mut self) -> Result<String, NoLine> {
        let until = Instant::now() + self.idle;
        loop {
            if self.signalled.load(Ordering::Acquire) {
                return Err(NoLine::Refused("stopped by a signal".into()));
            }
            match self.received.recv_timeout(POLL) {
                Ok(line) => {
                    self.ahead.fetch_sub(1, Ordering::AcqRel);
                    return line.map_err(|e| {
                        if e.starts_with("the firmware's link") {
                            NoLine::Ended(e)
                        } else {
                            NoLine::Refused(e)
                        }
                    });
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(NoLine::Ended("the firmware's link ended".into()));
                }
            }
            if Instant::now() > until {
                return Err(NoLine::Refused(format!(
                    "no line from the firmware in {} s",
                    self.idle.as_secs_f64()
                )));
            }
        }
    }
}

/// What the helper serves, fixed for the session.
struct Served<'a> {
    guess: &'a tsloc_solver::Pose<tsloc_solver::Base, tsloc_solver::Station>,
    points: &'a [Vector3<f64>],
    config: &'a SessionConfig,
    measure: &'a tsloc::procedures::MeasureSettings,
}

/// What the next `OBS` or `MISS` refers to: the last move, commanded and reached, until its
/// outcome is journalled.
struct Session {
    last_move: Option<([f64; 3], [f64; 3])>,
}

/// Reads one line of at most [`MAX_LINE`] bytes (capped while it is read).
fn read_line(reader: &mut impl BufRead) -> Result<String, String> {
    let mut line = Vec::new();
    let n = reader
        .take(MAX_LINE as u64 + 1)
        .read_until(b'\n', &mut line)
        .map_err(|e| format!("the firmware's link: {e}"))?;
    if n == 0 {
        return Err("the firmware's link closed".into());
    }
    if line.last() != Some(&b'\n') {
        return Err(format!("a line longer than {MAX_LINE} bytes"));
    }
    String::from_utf8(line)
        .map(|s| s.trim_end().to_string())
        .map_err(|_| "a line that is not UTF-8".into())
}

/// `n` finite numbers after the command word.
fn numbers<const N: usize>(words: &[&str]) -> Result<[f64; N], String> {
    if words.len() != N {
        return Err(format!("{N} numbers expected, {} given", words.len()));
    }
    let mut out = [0.0; N];
    for (slot, word) in out.iter_mut().zip(words) {
        *slot = word
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{word:?} is not a finite number"))?;
    }
    Ok(out)
}

fn serve(
    lines: &mut Lines,
    writer: &mut impl Write,
    robot: &mut impl RobotController,
    journal: &mut Journal,
    session: &mut Session,
    served: &Served<'_>,
) -> Result<(), String> {
    let mut send = |text: &str| -> Result<(), String> {
        writer
            .write_all(text.as_bytes())
            .and_then(|()| writer.flush())
            .map_err(|e| format!("the firmware's link: {e}"))
    };
    // An `ERR` line within the protocol's length.
    let refusal = |why: &str| {
        let mut text: String = format!("ERR {}", why.replace('\n', " "));
        while text.len() > MAX_LINE - 1 {
            text.pop();
        }
        text + "\n"
    };
    loop {
        let line = match lines.next() {
            Ok(line) => line,
            Err(NoLine::Ended(why)) => return Err(why),
            Err(NoLine::Refused(why)) => {
                let _ = send(&refusal(&why));
                return Err(why);
            }
        };
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        let Some((command, rest)) = words.split_first() else {
            continue;
        };
        match answer(command, rest, robot, journal, session, served) {
            Ok(Answer::Reply(text)) => send(&text)?,
            Ok(Answer::Done) => {
                send("BYE\n")?;
                say(&json!({"event": "done"}));
                return Ok(());
            }
            Err(why) => {
                // The firmware hears why before the helper stops the arm and ends.
                let _ = send(&refusal(&why));
                return Err(format!("{command}: {why}"));
            }
        }
    }
}

/// What a command is answered with.
enum Answer {
    /// These lines.
    Reply(String),
    /// `BYE`, and the session is over.
    Done,
}

/// Answers one command, journalling what it brought before the next motion.
fn answer(
    command: &str,
    rest: &[&str],
    robot: &mut impl RobotController,
    journal: &mut Journal,
    session: &mut Session,
    served: &Served<'_>,
) -> Result<Answer, String> {
    let open_move = |session: &Session| match session.last_move {
        Some((p, _)) => Err(format!(
            "the point moved to at {p:?} has no OBS or MISS yet"
        )),
        None => Ok(()),
    };
    let reply = |text: &str| Ok(Answer::Reply(text.to_string()));
    match command {
        "PLAN" => {
            let t = served.guess.translation();
            let q = UnitQuaternion::from_rotation_matrix(served.guess.rotation());
            let mut text = format!(
                "GUESS {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9}\n",
                t.x, t.y, t.z, q.w, q.i, q.j, q.k
            );
            let noise = served.config.noise();
            text += &format!(
                "SETTINGS {:.9} {:.9} {:.4} {:.4} {:.9e} {:.6} {:.3} {:.6}\n",
                served.measure.initial_window,
                served.measure.refined_window,
                served.measure.initial_distance_gate,
                served.measure.distance_gate,
                noise.instrument.angle_sigma,
                noise.instrument.distance_sigma_constant,
                noise.instrument.distance_sigma_ppm,
                noise.point_sigma,
            );
            for p in served.points {
                text += &format!("POINT {:.6} {:.6} {:.6}\n", p.x, p.y, p.z);
            }
            text += &format!("END {}\n", served.points.len());
            say(&json!({"event": "plan", "points": served.points.len()}));
            Ok(Answer::Reply(text))
        }
        "MOVE" => {
            // The previous point's outcome is in the journal before the arm moves again.
            open_move(session)?;
            let target = numbers::<3>(rest)?;
            let planned = Vector3::new(target[0], target[1], target[2]);
            if !served.points.iter().any(|p| (p - planned).norm() < 1e-5) {
                return Err(format!("{target:?} is not a planned point"));
            }
            let pose = RobotPose {
                translation: target,
                rotation: served.measure.tool_orientation,
            };
            let report = robot
                .move_linear(&pose, &served.measure.motion)
                .map_err(|e| format!("the move to {target:?}: {e}"))?;
            journal
                .append(&Record::moved(target, &report))
                .map_err(|e| format!("journal: {e}"))?;
            let r = report.reached.pose.translation;
            session.last_move = Some((target, r));
            say(&json!({"event": "moved", "commanded": target, "reached": r}));
            reply(&format!("AT {:.6} {:.6} {:.6}\n", r[0], r[1], r[2]))
        }
        "OBS" => {
            let observation = numbers::<3>(rest)?;
            let Some((commanded, reached)) = session.last_move else {
                return Err("OBS without a move before it".into());
            };
            journal
                .append(&Record::Observed(Measured {
                    commanded,
                    reached,
                    observation,
                }))
                .map_err(|e| format!("journal: {e}"))?;
            session.last_move = None;
            say(&json!({"event": "observed", "reached": reached, "observation": observation}));
            reply("OK\n")
        }
        "MISS" => {
            let Some((commanded, _)) = session.last_move else {
                return Err("MISS without a move before it".into());
            };
            let reason = rest.join(" ");
            journal
                .append(&Record::Missed {
                    commanded,
                    reason: reason.clone(),
                })
                .map_err(|e| format!("journal: {e}"))?;
            session.last_move = None;
            say(&json!({"event": "missed", "commanded": commanded, "reason": reason}));
            reply("OK\n")
        }
        "POSE" => {
            open_move(session)?;
            let v = numbers::<11>(rest)?;
            let rotation = UnitQuaternion::from_quaternion(
                tsloc_solver::nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]),
            );
            let (roll, pitch, yaw) = rotation.euler_angles();
            say(&json!({
                "event": "pose",
                "translation_m": [v[0], v[1], v[2]],
                "rotation_rpy_rad": [roll, pitch, yaw],
                "sigma_mm": [v[7], v[8]],
                "points": v[9],
                "rejected_mask": v[10],
            }));
            reply("OK\n")
        }
        "DONE" => {
            open_move(session)?;
            Ok(Answer::Done)
        }
        "STOP" => Err(format!("the firmware stopped: {}", rest.join(" "))),
        other => Err(format!("unknown command {other:?}")),
    }
}
