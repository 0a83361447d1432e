//! `tsloc sim robot`, `tsloc sim station` and `tsloc sim site`: the simulated devices in the
//! foreground, for any client to talk to.

use crate::exit::{self, fail};
use crate::interrupt::install_signals;
use anyhow::{Context as _, Result};
use std::io::Write as _;
use std::process::ExitCode;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};
use tsloc::choice::Instrument;
use tsloc_robot::stop::StopRequest;
use tsloc_sim::live::{LiveSite, LiveSiteConfig};
use tsloc_sim::site::{ExperimentSite, SiteParams};
use tsloc_sim::station::dialect::{LineDevice, SokkiaDevice, TopconDevice};
use tsloc_sim::station::faults::{Fault, with_fault};
use tsloc_sim::station::pty::serve_bytes;
use tsloc_sim::station::{StaticScene, VirtualStation, VirtualStationConfig};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

/// Waits until `stop` is raised (a signal), polling every 50 ms.
fn until_stopped(stop: &StopRequest) {
    while !stop.is_raised() {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A symlink to a pseudo-terminal that this process made, removed when dropped (if it still
/// points there).
#[derive(Debug)]
pub struct PtyLink {
    link: PathBuf,
    target: PathBuf,
}

impl PtyLink {
    /// Links `link` to `target`. An existing path is replaced only when it is a stale link of
    /// this kind (a symlink to a pseudo-terminal that no longer exists); anything else, a regular
    /// file above all, is refused and left as it is.
    pub fn create(link: &Path, target: &str) -> Result<Self, String> {
        match std::fs::symlink_metadata(link) {
            Ok(meta) if meta.file_type().is_symlink() => {
                let points_to = std::fs::read_link(link)
                    .map_err(|e| format!("cannot read the link {}: {e}", link.display()))?;
                let pty_like = points_to.starts_with("/dev/pts/");
                if !pty_like || points_to.exists() {
                    return Err(format!(
                        "{} already links to {}, which is not a stale pseudo-terminal: choose another --link path or remove it",
                        link.display(),
                        points_to.display()
                    ));
                }
                std::fs::remove_file(link).map_err(|e| {
                    format!("cannot replace the stale link {}: {e}", link.display())
                })?;
            }
            Ok(_) => {
                return Err(format!(
                    "{} exists and is not a link: refusing to replace it (choose another --link path)",
                    link.display()
                ));
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("cannot check {}: {e}", link.display())),
        }
        std::os::unix::fs::symlink(target, link)
            .map_err(|e| format!("cannot link {}: {e}", link.display()))?;
        Ok(Self {
            link: link.to_path_buf(),
            target: PathBuf::from(target),
        })
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.target) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

/// Runs the simulated UR controller until `stop` is raised; `ready` gets the line to print
/// once both ports listen.
pub fn run_simulated_ur(
    config: SimUrConfig,
    stop: &StopRequest,
    ready: &mut dyn FnMut(String),
) -> std::io::Result<()> {
    let host = config.host.clone();
    let sim = SimUrController::start(config)?;
    ready(format!(
        "simulated UR controller: RTDE {host}:{} primary {host}:{}",
        sim.rtde_port(),
        sim.primary_port()
    ));
    until_stopped(stop);
    Ok(())
}

/// Runs a simulated ABB controller until `stop` is raised; `ready` gets its URL (and, for RWS
/// 2.0, the certificate's fingerprint to pin) first.
pub fn run_simulated_abb(
    config: tsloc_sim::abb::SimAbbConfig,
    stop: &StopRequest,
    ready: &mut dyn FnMut(String),
) -> std::io::Result<()> {
    let host = config.host.clone();
    let egm = config.egm_to;
    let version = config.version;
    let sim = tsloc_sim::abb::SimAbbController::start(config)?;
    let mut line = format!(
        "simulated ABB controller: {} RobotWare {} at {}",
        match version {
            tsloc_robot::abb::rws::RwsVersion::V1 => "RWS 1.0",
            tsloc_robot::abb::rws::RwsVersion::V2 => "RWS 2.0",
        },
        tsloc_sim::abb::robotware_version(version),
        sim.url(&host)
    );
    if let Some(f) = sim.fingerprint() {
        line.push_str(&format!(" fingerprint {f}"));
    }
    if let Some(to) = egm {
        line.push_str(&format!(" EGM to {to}"));
    }
    ready(line);
    until_stopped(stop);
    Ok(())
}

/// Which simulated controller carries the prism (`tsloc demo`, `tsloc sim site`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RobotVendor {
    /// Universal Robots: RTDE and the primary interface.
    Ur,
    /// ABB: Robot Web Services and the RAPID move server.
    Abb,
}

/// The simulated robot controller's options.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct SimRobotArgs {
    /// The controller carrying the prism.
    #[arg(long, value_enum, default_value_t = RobotVendor::Ur)]
    pub robot: RobotVendor,
    /// ABB: 1 = RobotWare 6 (HTTP, Digest), 2 = RobotWare 7 (HTTPS, Basic).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub rws_version: u8,
}

impl SimRobotArgs {
    /// The simulated controller these options ask for.
    pub fn sim_robot(&self) -> tsloc_sim::live::SimRobot {
        match self.robot {
            RobotVendor::Ur => tsloc_sim::live::SimRobot::Ur,
            RobotVendor::Abb => tsloc_sim::live::SimRobot::Abb(rws_version(self.rws_version)),
        }
    }
}

/// RWS 1.0 or 2.0 by its number.
pub fn rws_version(n: u8) -> tsloc_robot::abb::rws::RwsVersion {
    if n == 2 {
        tsloc_robot::abb::rws::RwsVersion::V2
    } else {
        tsloc_robot::abb::rws::RwsVersion::V1
    }
}

/// A fault the simulated ABB controller is started with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SimAbbFault {
    /// Motors off.
    MotorsOff,
    /// Manual reduced-speed mode.
    Manual,
    /// Mastership refused to every client.
    MastershipRefused,
    /// Motion supervision (event 50204) halfway through the next move.
    ExecutionError,
    /// The network drops halfway through the next move.
    DropConnection,
}

impl From<SimAbbFault> for tsloc_sim::abb::AbbFault {
    fn from(f: SimAbbFault) -> Self {
        use tsloc_sim::abb::AbbFault as F;
        match f {
            SimAbbFault::MotorsOff => F::MotorsOff,
            SimAbbFault::Manual => F::ManualMode,
            SimAbbFault::MastershipRefused => F::MastershipRefused,
            SimAbbFault::ExecutionError => F::ExecutionErrorMidMove,
            SimAbbFault::DropConnection => F::DropConnectionMidMove,
        }
    }
}

/// The simulated ABB controller's URL on a site, if it has one.
fn abb_url(site: &LiveSite, host: &str) -> Option<String> {
    match site.controller() {
        tsloc_sim::live::SiteController::Abb(c) => Some(c.url(host)),
        tsloc_sim::live::SiteController::Ur(_) => None,
    }
}

/// The simulated ABB controller's certificate fingerprint (RWS 2.0), if any.
fn abb_fingerprint(site: &LiveSite) -> Option<String> {
    match site.controller() {
        tsloc_sim::live::SiteController::Abb(c) => c.fingerprint().map(str::to_string),
        tsloc_sim::live::SiteController::Ur(_) => None,
    }
}

/// Which protocol the virtual station speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SimProtocol {
    /// GeoCOM ASCII.
    Geocom,
    /// GSI Online.
    Gsi,
    /// Sokkia SET (DC1 measurement request).
    Sokkia,
    /// Topcon GTS (GTS-300 series).
    Topcon,
}

/// How the virtual station's serial line is set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimLine {
    /// The instrument's baud rate: a client whose port is set to another reads (and is read
    /// as) garbage; `None`: any rate works.
    pub baud: Option<u32>,
    /// Sokkia: the instrument's checksum output off (three-field replies).
    pub no_checksum: bool,
    /// How the instrument misbehaves, counted in whole requests.
    pub fault: Fault,
}

/// Runs the virtual station of the demo site's first setup (its control prisms and a prism
/// at the robot's working point in view) on a pseudo-terminal until `stop` is raised. `ready`
/// gets the pty path first; with `link`, a symlink to it is made there (see [`PtyLink`]) and
/// removed on the way out.
pub fn run_simulated_station(
    protocol: SimProtocol,
    line: SimLine,
    instrument: Instrument,
    seed: u64,
    link: Option<&Path>,
    stop: &StopRequest,
    ready: impl FnOnce(String),
) -> Result<(), String> {
    let config = VirtualStationConfig::new(instrument.virtual_name(), instrument.model(), seed);
    let site = ExperimentSite::generate(SiteParams {
        seed,
        ..SiteParams::default()
    });
    let mut prisms = site.control_true.clone();
    let robot_prism = site.robot_true[0].transform_point(&site.working_point);
    prisms.push(robot_prism);
    let scene = Arc::new(StaticScene {
        prisms,
        obstacles: site.obstacles.clone(),
    });
    let placement = Arc::new(Mutex::new(site.stations[0]));
    // The telescope starts on the robot's prism, as an operator would leave it.
    let local = site.stations[0]
        .station_to_site()
        .inverse()
        .transform_point(&robot_prism);
    let mut station = VirtualStation::new(config, placement, scene);
    if let Some(p) = tsloc_solver::PolarObservation::from_cartesian(&local) {
        station.point(p.hz, p.v);
    }
    // A fault counts whole requests, ending as each protocol ends them.
    let fault = line.fault;
    let device = match protocol {
        SimProtocol::Geocom => serve_bytes(
            with_fault(
                LineDevice::new(move |l| station.answer(l).map(String::into_bytes)),
                fault,
                b"\r\n",
            ),
            line.baud,
        ),
        SimProtocol::Gsi => serve_bytes(
            with_fault(
                LineDevice::new(move |l| station.answer_gsi(l).map(String::into_bytes)),
                fault,
                b"\r\n",
            ),
            line.baud,
        ),
        SimProtocol::Sokkia => serve_bytes(
            with_fault(
                SokkiaDevice::new(station, !line.no_checksum),
                fault,
                &[0x11],
            ),
            line.baud,
        ),
        SimProtocol::Topcon => serve_bytes(
            with_fault(TopconDevice::new(station), fault, &[0x03]),
            line.baud,
        ),
    }
    .map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    let _link = link
        .map(|link| PtyLink::create(link, &device.path))
        .transpose()?;
    ready(device.path.clone());
    until_stopped(stop);
    Ok(())
}

/// A command to the running simulated site, one per line on its standard input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SiteCommand {
    /// `place K`: re-place the instrument at setup K.
    Place(usize),
    /// `drive K`: drive the robot base to stop K (the arm keeps its pose in the base frame).
    Drive(usize),
    /// `shift DX_MM DY_MM`: the robot base moves by that much (site frame, millimetres) now.
    Shift(f64, f64),
    /// `status`: the setup, the stop, the rough setup for a site file and the truth.
    Status,
    /// `help`: the commands.
    Help,
    /// `quit`: stop the simulated site.
    Quit,
}

/// The commands `tsloc sim site` reads on its standard input.
pub const SITE_COMMANDS: &str = "commands: place K (re-place the instrument at setup K), drive K (drive the robot to stop K), shift DX_MM DY_MM (the robot base slips by that much, site frame), status, help, quit";

impl SiteCommand {
    /// Parses one line; the error says what is wrong.
    pub fn parse(line: &str) -> Result<Self, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        let number = |w: Option<&&str>, what: &str| -> Result<usize, String> {
            w.ok_or_else(|| format!("{what} needs a number"))?
                .parse::<usize>()
                .map_err(|_| format!("{what}: {:?} is not a number", w.copied().unwrap_or("")))
        };
        let millimetres = |w: Option<&&str>, what: &str| -> Result<f64, String> {
            let word = w.ok_or_else(|| format!("shift needs {what}: shift DX_MM DY_MM"))?;
            word.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("shift: {what} {word:?} is not a number of millimetres"))
        };
        let command = match words.first().copied() {
            Some("place") => SiteCommand::Place(number(words.get(1), "place")?),
            Some("drive") => SiteCommand::Drive(number(words.get(1), "drive")?),
            Some("shift") => SiteCommand::Shift(
                millimetres(words.get(1), "DX_MM")?,
                millimetres(words.get(2), "DY_MM")?,
            ),
            Some("status") => SiteCommand::Status,
            Some("help") => SiteCommand::Help,
            Some("quit") => SiteCommand::Quit,
            Some(other) => return Err(format!("unknown command {other:?}; {SITE_COMMANDS}")),
            None => return Err(SITE_COMMANDS.into()),
        };
        let expected = match command {
            SiteCommand::Place(_) | SiteCommand::Drive(_) => 2,
            SiteCommand::Shift(..) => 3,
            _ => 1,
        };
        if words.len() > expected {
            return Err(format!("{:?} takes {} word(s)", words[0], expected));
        }
        Ok(command)
    }
}

/// The site's state for `status` and after every change: the setup and stop, the rough setup
/// a site file for them would hold, and the truth a localisation should find.
pub fn site_status(site: &LiveSite) -> Value {
    let rough = site.rough_setup();
    let truth = site.true_pose();
    let t = truth.translation();
    let (roll, pitch, yaw) = truth.rotation().euler_angles();
    let prism = site.prism_in_site();
    let station = site.site.stations[site.setup()].position;
    // The ties as a crew tapes them from the robot at its planned stop (for [[network.ties]]).
    let to_base = site.site.robot_nominal[site.stop()].inverse();
    let ties: Vec<Value> = site
        .site
        .ties
        .iter()
        .map(|t| {
            let p = to_base.transform_point(&t.planned);
            json!({"position_in_base": [p.x, p.y, p.z], "kind": t.kind.name()})
        })
        .collect();
    json!({
        "setup": site.setup(),
        "stop": site.stop(),
        "setups": site.site.stations.len(),
        "stops": site.stops(),
        "site_file": {
            "position_in_base": rough.position_in_base,
            "base_x_hz_deg": rough.base_x_hz_deg,
            "ties": ties,
            "tie_pairs": site.site.tie_pairs,
        },
        "truth_station_from_base": {
            "translation_m": [t.x, t.y, t.z],
            "rotation_rpy_rad": [roll, pitch, yaw],
        },
        "prism_site_m": [prism.x, prism.y, prism.z],
        "station_site_m": [station.x, station.y, station.z],
        "base_shift_mm": [site.base_shift().x * 1e3, site.base_shift().y * 1e3],
        "station_requests": site.station_requests(),
    })
}

/// The status for people.
pub fn site_status_text(status: &Value) -> String {
    let f = |v: &Value| {
        v.as_array()
            .into_iter()
            .flatten()
            .map(|x| format!("{:.4}", x.as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "setup {} of 0..{}, robot at stop {} of 0..{}\n  site file: position_in_base = [{}], base_x_hz_deg = {:.3}\n  truth (station <- base): t = [{}] m, rpy = [{}] rad",
        status["setup"],
        status["setups"].as_u64().unwrap_or(1).saturating_sub(1),
        status["stop"],
        status["stops"].as_u64().unwrap_or(1).saturating_sub(1),
        f(&status["site_file"]["position_in_base"]),
        status["site_file"]["base_x_hz_deg"]
            .as_f64()
            .unwrap_or(f64::NAN),
        f(&status["truth_station_from_base"]["translation_m"]),
        f(&status["truth_station_from_base"]["rotation_rpy_rad"]),
    )
}

/// Applies one command line to the site: the reply (JSON) and whether to quit.
pub fn apply_site_command(site: &LiveSite, line: &str) -> (Value, bool) {
    let outcome = SiteCommand::parse(line).and_then(|command| match command {
        SiteCommand::Place(k) => site.place_station(k).map(|()| (command, false)),
        SiteCommand::Drive(k) => site.drive_robot(k).map(|()| (command, false)),
        SiteCommand::Shift(dx, dy) => site
            .shift_base(dx * 1e-3, dy * 1e-3)
            .map(|()| (command, false)),
        SiteCommand::Status | SiteCommand::Help => Ok((command, false)),
        SiteCommand::Quit => Ok((command, true)),
    });
    match outcome {
        Ok((SiteCommand::Help, _)) => (json!({"ok": true, "help": SITE_COMMANDS}), false),
        Ok((SiteCommand::Quit, _)) => (json!({"ok": true, "quit": true}), true),
        // When, on the instrument's clock and in device time, for scoring a monitor.
        Ok((SiteCommand::Shift(dx, dy), _)) => {
            let total = site.base_shift() * 1e3;
            (
                json!({
                    "ok": true,
                    "shifted": {
                        "by_mm": [dx, dy],
                        "base_shift_mm": [total.x, total.y],
                        "station_clock_ms": site.station_clock_ms(),
                        "device_s": site.device_seconds(),
                    },
                    "status": site_status(site),
                }),
                false,
            )
        }
        Ok(_) => (json!({"ok": true, "status": site_status(site)}), false),
        Err(e) => (json!({"ok": false, "error": e}), false),
    }
}

/// A reply for people.
pub fn site_reply_text(reply: &Value) -> String {
    if let Some(e) = reply["error"].as_str() {
        return format!("error: {e}");
    }
    if let Some(h) = reply["help"].as_str() {
        return h.to_string();
    }
    if reply["quit"] == true {
        return "stopping".into();
    }
    if let Some(shifted) = reply.get("shifted") {
        let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
        return format!(
            "base shifted by ({:.3}, {:.3}) mm (now ({:.3}, {:.3}) mm from its place) at station clock {:.1} ms, device time {:.3} s\n{}",
            f(&shifted["by_mm"][0]),
            f(&shifted["by_mm"][1]),
            f(&shifted["base_shift_mm"][0]),
            f(&shifted["base_shift_mm"][1]),
            f(&shifted["station_clock_ms"]),
            f(&shifted["device_s"]),
            site_status_text(&reply["status"])
        );
    }
    site_status_text(&reply["status"])
}

/// Where `tsloc sim site` listens and what it prints.
#[derive(Debug, Clone)]
pub struct SimSiteOptions {
    /// The site's configuration.
    pub config: LiveSiteConfig,
    /// A symlink to the station's pty.
    pub link: Option<PathBuf>,
    /// Replies as JSON lines.
    pub json: bool,
}

/// Runs the coupled simulated site until `stop` is raised or `quit` is read: prints the
/// station's pty path first, then where everything listens and the status; reads
/// [`SiteCommand`]s on stdin and answers each on stdout.
pub fn run_simulated_site(options: &SimSiteOptions, stop: &StopRequest) -> Result<(), String> {
    use std::io::Write;
    let site = Arc::new(
        LiveSite::start(&options.config)
            .map_err(|e| format!("cannot start the simulated site: {e}"))?,
    );
    let _link = options
        .link
        .as_deref()
        .map(|link| PtyLink::create(link, site.station_path()))
        .transpose()?;
    let json = options.json;
    let say = move |v: &Value, text: String| {
        let mut out = std::io::stdout().lock();
        let _ = if json {
            writeln!(out, "{v}")
        } else {
            writeln!(out, "{text}")
        };
        let _ = out.flush();
    };
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{}", site.station_path());
        let _ = out.flush();
    }
    let host = &options.config.host;
    let listening = json!({
        "station_pty": site.station_path(),
        "station_link": options.link.as_ref().map(|l| l.display().to_string()),
        "station_tcp": site.station_tcp_port().map(|p| format!("{host}:{p}")),
        "rtde": (site.rtde_port() != 0).then(|| format!("{host}:{}", site.rtde_port())),
        "primary": (site.primary_port() != 0).then(|| format!("{host}:{}", site.primary_port())),
        "rws": abb_url(&site, host),
        "fingerprint": abb_fingerprint(&site),
        "egm_to": options.config.egm_to.map(|a| a.to_string()),
        "speed": options.config.speed,
        "seed": options.config.site.seed,
    });
    let controller = match abb_url(&site, host) {
        Some(url) => format!(
            "ABB controller {url}{}",
            abb_fingerprint(&site)
                .map(|f| format!(" fingerprint {f}"))
                .unwrap_or_default()
        ),
        None => format!(
            "UR controller RTDE {host}:{} primary {host}:{}",
            site.rtde_port(),
            site.primary_port()
        ),
    };
    let mut text = format!(
        "simulated site (seed {}, time scale {}): station on {}{}{}, {controller}",
        options.config.site.seed,
        options.config.speed,
        site.station_path(),
        options
            .link
            .as_ref()
            .map(|l| format!(" (link {})", l.display()))
            .unwrap_or_default(),
        site.station_tcp_port()
            .map(|p| format!(" and tcp:{host}:{p}"))
            .unwrap_or_default(),
    );
    if let Some(to) = options.config.egm_to {
        text += &format!(", EGM to {to}");
    }
    text += &format!(
        "\n{SITE_COMMANDS}\n{}",
        site_status_text(&site_status(&site))
    );
    say(
        &json!({"listening": listening, "status": site_status(&site)}),
        text,
    );
    let quit = stop.clone();
    let control = site.clone();
    // Standard input ends (a background job, /dev/null): the site keeps running until stopped.
    std::thread::spawn(move || {
        let mut line = String::new();
        let stdin = std::io::stdin();
        loop {
            line.clear();
            match stdin.read_line(&mut line) {
                Ok(0) | Err(_) => return,
                Ok(_) if line.trim().is_empty() => continue,
                Ok(_) => {}
            }
            let (reply, done) = apply_site_command(&control, &line);
            say(&reply, site_reply_text(&reply));
            if done {
                quit.raise();
                return;
            }
        }
    });
    until_stopped(stop);
    Ok(())
}

/// The virtual station's timing as a tracking instrument (`tsloc sim site`, `tsloc demo`).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct StationTimingArgs {
    /// The virtual station's reply latency, device milliseconds.
    #[arg(long, default_value_t = 20.0)]
    pub station_latency_ms: f64,
    /// Each of its replies a further 0 to this many device milliseconds late, uniformly.
    #[arg(long, default_value_t = 0.0)]
    pub station_jitter_ms: f64,
    /// How much faster the virtual station's clock runs than the host's, ppm.
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true)]
    pub station_clock_drift_ppm: f64,
    /// The virtual station's measurements a second in rapid tracking.
    #[arg(long, default_value_t = 10.0)]
    pub station_rate_hz: f64,
    /// A tracking measurement's angles this many device milliseconds after its distance
    /// (negative: before; its stamp is the distance's).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub station_angle_lag_ms: f64,
}

impl StationTimingArgs {
    /// The timing, its numbers checked (a usage error names the flag's range).
    pub fn timing(&self) -> anyhow::Result<tsloc_sim::live::StationTiming> {
        let timing = tsloc_sim::live::StationTiming {
            latency_ms: self.station_latency_ms,
            jitter_ms: self.station_jitter_ms,
            clock_drift_ppm: self.station_clock_drift_ppm,
            rate_hz: self.station_rate_hz,
            angle_lag_ms: self.station_angle_lag_ms,
        };
        timing.check().map_err(|e| {
            anyhow::anyhow!(
                "--station-latency-ms/--station-jitter-ms/--station-clock-drift-ppm/--station-rate-hz/--station-angle-lag-ms: {e}"
            )
        })?;
        Ok(timing)
    }
}

/// Where a simulated controller listens (the standard UR ports by default).
#[derive(clap::Args)]
pub struct ControllerListen {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// RTDE port (0 picks a free one).
    #[arg(long, default_value_t = 30004)]
    pub rtde_port: u16,
    /// Primary-interface port (0 picks a free one).
    #[arg(long, default_value_t = 30001)]
    pub primary_port: u16,
}

/// `tsloc sim`'s devices.
#[derive(clap::Subcommand)]
pub enum SimAction {
    /// A simulated robot controller: Universal Robots (RTDE and the primary interface on TCP)
    /// or ABB (Robot Web Services 1.0 or 2.0, EGM).
    #[command(group = clap::ArgGroup::new("vendor").required(true).args(["ur", "abb"]))]
    Robot {
        /// Simulate a Universal Robots controller.
        #[arg(long)]
        ur: bool,
        /// Simulate an ABB controller (RWS 1.0 over HTTP with Digest by default).
        #[arg(long)]
        abb: bool,
        /// Where the UR interfaces listen.
        #[command(flatten)]
        listen: ControllerListen,
        /// ABB: the RWS port (0 picks a free one; the URL is printed).
        #[arg(long, default_value_t = 8080, requires = "abb")]
        rws_port: u16,
        /// ABB: 1 = RobotWare 6 (HTTP, Digest), 2 = RobotWare 7 (HTTPS with a certificate made
        /// at start, its fingerprint printed; Basic).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2), requires = "abb")]
        rws_version: u8,
        /// ABB: stream EGM feedback (250 Hz) to this UDP HOST:PORT.
        #[arg(long, requires = "abb")]
        egm_to: Option<std::net::SocketAddr>,
        /// ABB: start with this fault.
        #[arg(long, value_enum, requires = "abb")]
        fault: Option<crate::sim_command::SimAbbFault>,
        /// ABB: start without the RAPID move server loaded (install it with `tsloc robot install`).
        #[arg(long, requires = "abb")]
        no_server: bool,
        /// Seed of the arm's errors.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A virtual total station on a pseudo-terminal (its path is the first line printed).
    Station {
        /// Protocol.
        #[arg(long, value_enum, default_value_t = SimProtocol::Geocom)]
        protocol: SimProtocol,
        /// The instrument's baud rate: a client whose port is set to another rate reads garbage,
        /// as from a real line (default: any rate works).
        #[arg(long, value_parser = clap::value_parser!(u32).range(50..=4_000_000))]
        baud: Option<u32>,
        /// Sokkia: the instrument's checksum output off (three-field replies).
        #[arg(long)]
        no_checksum: bool,
        /// Also make a symlink to the pty here.
        #[arg(long)]
        link: Option<PathBuf>,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Seed of the noise and of the site.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Misbehave, counting whole requests: none, silent (every reply lost), silent-once
        /// (the first request's), late:N:MS (the N-th request's replies MS ms late, nothing
        /// read meanwhile), trickle:MS (a `0` every 100 ms for MS ms at the first request,
        /// never a reply's end, then the line closed).
        #[arg(long, default_value = "none", value_parser = clap::value_parser!(Fault))]
        fault: Fault,
    },
    /// The coupled simulated site `tsloc localize` runs against: the virtual station (on a
    /// pseudo-terminal, its path the first line printed) and the simulated UR controller over
    /// one site, the prism on the arm's TCP the one the station sees. Reads commands on stdin:
    /// place K, drive K, shift DX_MM DY_MM, status, help, quit.
    Site {
        /// Seed of the site (placements, the robot's errors, the noise).
        #[arg(long, default_value_t = tsloc_sim::site::SiteParams::default().seed)]
        seed: u64,
        /// Instrument preset.
        #[arg(long, value_enum, default_value_t = Instrument::Pos150)]
        instrument: Instrument,
        /// Device seconds per real second (1 = real time: positioning, ATR, measurement and
        /// the arm's motion at their real speeds; 10 runs every duration ten times faster).
        #[arg(long, default_value_t = 1.0)]
        time_scale: f64,
        /// Also make a symlink to the station's pty here.
        #[arg(long)]
        link: Option<PathBuf>,
        /// Also serve the station on this TCP port, as a serial-to-network bridge would (0 picks
        /// a free one).
        #[arg(long)]
        station_tcp: Option<u16>,
        /// Where the UR interfaces listen.
        #[command(flatten)]
        listen: ControllerListen,
        /// Which simulated controller.
        #[command(flatten)]
        robot: SimRobotArgs,
        /// ABB: the RWS port (0 picks a free one).
        #[arg(long, default_value_t = 8080)]
        rws_port: u16,
        /// ABB: stream EGM feedback (every 4 ms of real time whatever --time-scale, the
        /// prism's pose) to this UDP HOST:PORT, the site file's robot.egm_port (moves settle on
        /// it; tracking needs it).
        #[arg(long)]
        egm_to: Option<std::net::SocketAddr>,
        /// The virtual station's timing: latency, jitter, clock drift, tracking rate, angle–distance lag.
        #[command(flatten)]
        station: StationTimingArgs,
        /// Print JSON lines instead of text (after the first line, the pty path).
        #[arg(long)]
        json: bool,
    },
}

/// Runs a simulated controller until a signal: `run` gets the stop request and prints its
/// ready line (where it listens) through the callback, flushed at once for a waiting client.
pub fn run_simulated_controller(
    run: impl FnOnce(&tsloc_robot::stop::StopRequest, &mut dyn FnMut(String)) -> std::io::Result<()>,
) -> Result<ExitCode> {
    let stop = install_signals()?;
    let mut ready = |line: String| {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{line}");
        let _ = out.flush();
    };
    run(&stop.request(), &mut ready).context("cannot start the simulated controller")?;
    Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
}

/// Runs `tsloc sim robot`, `sim station` or `sim site` until a signal.
pub fn execute(action: SimAction) -> Result<ExitCode> {
    match action {
        SimAction::Robot {
            abb: true,
            listen: ControllerListen { host, .. },
            rws_port,
            rws_version,
            egm_to,
            fault,
            no_server,
            seed,
            ..
        } => {
            let config = tsloc_sim::abb::SimAbbConfig {
                host,
                rws_port,
                version: crate::sim_command::rws_version(rws_version),
                egm_to,
                fault: fault.map(Into::into),
                server_loaded: !no_server,
                seed,
                ..Default::default()
            };
            run_simulated_controller(|stop, ready| {
                crate::sim_command::run_simulated_abb(config, stop, ready)
            })
        }
        SimAction::Robot {
            listen:
                ControllerListen {
                    host,
                    rtde_port,
                    primary_port,
                },
            seed,
            ..
        } => {
            let config = tsloc_sim::ur::SimUrConfig {
                host,
                rtde_port,
                primary_port,
                seed,
                ..Default::default()
            };
            run_simulated_controller(|stop, ready| {
                crate::sim_command::run_simulated_ur(config, stop, ready)
            })
        }
        SimAction::Station {
            protocol,
            baud,
            no_checksum,
            link,
            instrument,
            seed,
            fault,
        } => {
            let stop = install_signals()?;
            crate::sim_command::run_simulated_station(
                protocol,
                crate::sim_command::SimLine {
                    baud,
                    no_checksum,
                    fault,
                },
                instrument,
                seed,
                link.as_deref(),
                &stop.request(),
                |path| {
                    let mut out = std::io::stdout().lock();
                    let _ = writeln!(out, "{path}");
                    let _ = out.flush();
                },
            )
            .map_err(anyhow::Error::msg)?;
            Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
        }
        SimAction::Site {
            seed,
            instrument,
            time_scale,
            link,
            station_tcp,
            listen:
                ControllerListen {
                    host,
                    rtde_port,
                    primary_port,
                },
            robot,
            rws_port,
            egm_to,
            station,
            json,
        } => {
            let station_timing = station.timing()?;
            let sim_robot = robot.sim_robot();
            anyhow::ensure!(
                egm_to.is_none() || robot.robot == RobotVendor::Abb,
                "--egm-to is for --robot abb: a UR controller streams over RTDE"
            );
            let rtde_port = match sim_robot {
                tsloc_sim::live::SimRobot::Ur => rtde_port,
                tsloc_sim::live::SimRobot::Abb(_) => rws_port,
            };
            anyhow::ensure!(
                time_scale.is_finite() && time_scale > 0.0 && time_scale <= 1000.0,
                "--time-scale {time_scale} must be in (0, 1000]"
            );
            let options = crate::sim_command::SimSiteOptions {
                config: tsloc_sim::live::LiveSiteConfig {
                    site: tsloc_sim::site::SiteParams {
                        seed,
                        ..Default::default()
                    },
                    speed: time_scale,
                    host,
                    rtde_port,
                    primary_port,
                    station_tcp,
                    robot: sim_robot,
                    egm_to,
                    station_timing,
                    ..tsloc_sim::live::LiveSiteConfig::new((
                        instrument.virtual_name().into(),
                        instrument.model(),
                    ))
                },
                link,
                json,
            };
            let stop = install_signals()?;
            crate::sim_command::run_simulated_site(&options, &stop.request())
                .map_err(|e| fail(exit::USAGE_OR_IO, anyhow::Error::msg(e)))?;
            Ok(ExitCode::from(stop.exit_code().unwrap_or(0)))
        }
    }
}
