//! The coupled simulated site: the virtual total station (on a pseudo-terminal, optionally
//! also on TCP as a serial-to-network bridge would serve it) and the simulated UR controller
//! over one [`ExperimentSite`], so that the prism the station sees is the one on the simulated
//! arm's TCP, wherever the arm moves and wherever the robot base stands. The instrument can be
//! re-placed and the robot driven to its next stop while both run (Procedure A and B by hand).

use std::io::{self, BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Base, InstrumentModel, Pose, Station};

use crate::abb::{SimAbbConfig, SimAbbController};
use crate::site::PrismCarrier;
use crate::site::{ExperimentSite, LiveScene, RoughSetup, SiteParams};
use crate::station::pty::{PtyDevice, serve_lines};
use crate::station::{Placement, VirtualStation, VirtualStationConfig};
use crate::ur::{ArmMotion, SimUrConfig, SimUrController};
use tsloc_robot::abb::rws::RwsVersion;

/// Which simulated controller carries the prism.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SimRobot {
    /// Universal Robots: RTDE and the primary interface.
    #[default]
    Ur,
    /// ABB: Robot Web Services of this generation.
    Abb(RwsVersion),
}

/// The running controller of a site.
#[derive(Debug, Clone)]
pub enum SiteController {
    /// The simulated UR controller.
    Ur(Arc<SimUrController>),
    /// The simulated ABB controller.
    Abb(Arc<SimAbbController>),
}

/// The virtual station's timing as a tracking instrument shows it: the reply latency and its
/// jitter, its clock's drift against the host's, its rate in rapid tracking, the lag of a
/// tracking measurement's angles behind its distance. The default is the command line's (20 ms,
/// no jitter, 50 ppm, 10 Hz, no lag); a site configured in code starts with
/// [`StationTiming::IDEAL`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationTiming {
    /// Device milliseconds between a request line and its reply.
    pub latency_ms: f64,
    /// Each reply a further 0 to this many device milliseconds late, uniformly (the link's and
    /// the instrument's varying delays: one-sided, never early), drawn for the seed and the
    /// request's number.
    pub jitter_ms: f64,
    /// How much faster the instrument's clock runs, ppm.
    pub clock_drift_ppm: f64,
    /// Measurements a second in rapid tracking.
    pub rate_hz: f64,
    /// A tracking measurement's angles are taken this many device milliseconds after its
    /// distance (negative: before); its stamp is the distance's.
    pub angle_lag_ms: f64,
}

impl Default for StationTiming {
    fn default() -> Self {
        Self {
            latency_ms: 20.0,
            jitter_ms: 0.0,
            clock_drift_ppm: 50.0,
            rate_hz: 10.0,
            angle_lag_ms: 0.0,
        }
    }
}

impl StationTiming {
    /// An ideal link: no latency, no drift, tracking at 10 Hz (what a site is started with
    /// unless its configuration asks for more; `tsloc sim site` and `tsloc demo` ask for
    /// [`StationTiming::default`]).
    pub const IDEAL: StationTiming = StationTiming {
        latency_ms: 0.0,
        jitter_ms: 0.0,
        clock_drift_ppm: 0.0,
        rate_hz: 10.0,
        angle_lag_ms: 0.0,
    };

    /// Checks every number: a latency and a jitter of 0–10 000 ms, a drift within ±10 000 ppm,
    /// a rate in (0, 100] Hz, a lag within ±1 000 ms.
    pub fn check(&self) -> Result<(), StationTimingError> {
        if !(self.latency_ms.is_finite() && (0.0..=10_000.0).contains(&self.latency_ms)) {
            return Err(StationTimingError::Latency(self.latency_ms));
        }
        if !(self.jitter_ms.is_finite() && (0.0..=10_000.0).contains(&self.jitter_ms)) {
            return Err(StationTimingError::Jitter(self.jitter_ms));
        }
        if !(self.clock_drift_ppm.is_finite() && self.clock_drift_ppm.abs() <= 10_000.0) {
            return Err(StationTimingError::Drift(self.clock_drift_ppm));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100.0) {
            return Err(StationTimingError::Rate(self.rate_hz));
        }
        if !(self.angle_lag_ms.is_finite() && self.angle_lag_ms.abs() <= 1_000.0) {
            return Err(StationTimingError::AngleLag(self.angle_lag_ms));
        }
        Ok(())
    }
}

/// Which number of a [`StationTiming`] is out of its range, and its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StationTimingError {
    /// The latency, ms (0–10 000).
    Latency(f64),
    /// The jitter, ms (0–10 000).
    Jitter(f64),
    /// The clock drift, ppm (within ±10 000).
    Drift(f64),
    /// The tracking rate, Hz ((0, 100]).
    Rate(f64),
    /// The angle–distance lag, ms (within ±1 000).
    AngleLag(f64),
}

impl std::fmt::Display for StationTimingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StationTimingError::Latency(v) => {
                write!(f, "station latency {v} ms must be in 0..=10000")
            }
            StationTimingError::Jitter(v) => {
                write!(f, "station jitter {v} ms must be in 0..=10000")
            }
            StationTimingError::Drift(v) => {
                write!(f, "station clock drift {v} ppm must be within ±10000")
            }
            StationTimingError::Rate(v) => write!(f, "station rate {v} Hz must be in (0, 100]"),
            StationTimingError::AngleLag(v) => {
                write!(f, "station angle lag {v} ms must be within ±1000")
            }
        }
    }
}

impl std::error::Error for StationTimingError {}

/// How the coupled site is started.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveSiteConfig {
    /// The site and its errors (seed, stops, placements).
    pub site: SiteParams,
    /// Name the instrument reports and its noise.
    pub instrument: (String, InstrumentModel),
    /// Device seconds per real second for every duration (1 = real time: the instrument's
    /// positioning, ATR and measurement and the arm's motion at their real speeds).
    pub speed: f64,
    /// Address the controller (and the station's TCP bridge) listen on.
    pub host: String,
    /// RTDE port (0 picks a free one).
    pub rtde_port: u16,
    /// Primary-interface port (0 picks a free one).
    pub primary_port: u16,
    /// Also serve the station on this TCP port (0 picks a free one), one client at a time.
    pub station_tcp: Option<u16>,
    /// The controller (ABB's RWS port is `rtde_port`, 0 for a free one).
    pub robot: SimRobot,
    /// ABB: stream EGM feedback here.
    pub egm_to: Option<std::net::SocketAddr>,
    /// The station's timing as a tracking instrument: latency, jitter, clock drift, tracking
    /// rate, angle–distance lag.
    pub station_timing: StationTiming,
    /// The shortest distance the station's LOCK holds the prism at, m (LOCK's minimum range
    /// to a 360° prism, [`crate::station::instrument::LOCK_MIN_RANGE`], by default).
    pub lock_min_range: f64,
}

impl LiveSiteConfig {
    /// The default site with `instrument` at real time, on the standard UR ports of loopback.
    pub fn new(instrument: (String, InstrumentModel)) -> Self {
        Self {
            site: SiteParams::default(),
            instrument,
            speed: 1.0,
            host: "127.0.0.1".into(),
            rtde_port: 30004,
            primary_port: 30001,
            station_tcp: None,
            robot: SimRobot::Ur,
            egm_to: None,
            station_timing: StationTiming::IDEAL,
            lock_min_range: crate::station::instrument::LOCK_MIN_RANGE,
        }
    }
}

/// A running coupled site; dropping it stops the devices.
pub struct LiveSite {
    /// The site's truths and what the crew knows.
    pub site: Arc<ExperimentSite>,
    stop: Arc<Mutex<usize>>,
    base_shift: Arc<Mutex<Vector3<f64>>>,
    setup: Mutex<usize>,
    placement: Arc<Mutex<Placement>>,
    controller: SiteController,
    arm: Arc<dyn PrismCarrier>,
    station: Arc<Mutex<VirtualStation>>,
    pty: PtyDevice,
    bridge: Option<TcpBridge>,
    _tracker: Worker,
    started: std::time::Instant,
    speed: f64,
}

impl std::fmt::Debug for LiveSite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSite")
            .field("pty", &self.pty.path)
            .field("controller", &self.controller)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Where the simulated arm starts: 1.2 m in front of the base, 1.5 m up, pointing down.
pub const ARM_START_POSE: [f64; 6] = [1.2, 0.0, 1.5, 0.0, std::f64::consts::PI, 0.0];

impl LiveSite {
    /// Generates the site and starts the controller and the instrument (setup 0, stop 0).
    pub fn start(config: &LiveSiteConfig) -> io::Result<Self> {
        if !(config.speed.is_finite() && config.speed > 0.0) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("time scale {} must be a positive number", config.speed),
            ));
        }
        let timing = config.station_timing;
        timing
            .check()
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        // The reply latency and jitter in real time: device milliseconds over the site's speed.
        let real = |ms: f64| {
            Duration::try_from_secs_f64(ms * 1e-3 / config.speed)
                .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))
        };
        let latency = ReplyDelay {
            latency: real(timing.latency_ms)?,
            jitter: real(timing.jitter_ms)?,
            seed: config.site.seed ^ 0x0717_7e55,
        };
        let site = Arc::new(ExperimentSite::generate(config.site.clone()));
        let p = &site.params;
        let motion = ArmMotion {
            calibration_sigma: p.arm_sigma,
            kinematic_sigma: p.kinematic_sigma,
            ..ArmMotion::default()
        };
        let controller = match config.robot {
            SimRobot::Ur => SiteController::Ur(Arc::new(SimUrController::start(SimUrConfig {
                host: config.host.clone(),
                rtde_port: config.rtde_port,
                primary_port: config.primary_port,
                motion,
                start_pose: ARM_START_POSE,
                seed: p.seed,
                time_scale: config.speed,
                ..SimUrConfig::default()
            })?)),
            SimRobot::Abb(version) => {
                SiteController::Abb(Arc::new(SimAbbController::start(SimAbbConfig {
                    host: config.host.clone(),
                    rws_port: config.rtde_port,
                    version,
                    egm_to: config.egm_to,
                    motion: ArmMotion {
                        settle_noise: SimAbbConfig::default().motion.settle_noise,
                        ..motion
                    },
                    start_pose: ARM_START_POSE,
                    seed: p.seed,
                    time_scale: config.speed,
                    ..SimAbbConfig::default()
                })?))
            }
        };
        let arm: Arc<dyn PrismCarrier> = match &controller {
            SiteController::Ur(c) => c.clone(),
            SiteController::Abb(c) => c.clone(),
        };
        let stop = Arc::new(Mutex::new(0usize));
        let base_shift = Arc::new(Mutex::new(Vector3::zeros()));
        let placement = Arc::new(Mutex::new(site.stations[0]));
        let scene = Arc::new(LiveScene {
            site: site.clone(),
            stop: stop.clone(),
            arm: arm.clone(),
            base_shift: base_shift.clone(),
        });
        let (name, instrument) = config.instrument.clone();
        let station_config = VirtualStationConfig {
            prism_sigma: p.prism_sigma,
            time_scale: 1.0 / config.speed,
            tracking_rate_hz: timing.rate_hz,
            clock_drift_ppm: timing.clock_drift_ppm,
            angle_lag_ms: timing.angle_lag_ms,
            lock_min_range: config.lock_min_range,
            ..VirtualStationConfig::new(name, instrument, p.seed ^ 0x5eed)
        };
        let station = Arc::new(Mutex::new(VirtualStation::new(
            station_config,
            placement.clone(),
            scene,
        )));
        let on_pty = station.clone();
        let pty =
            serve_lines(move |line| answer_after(&on_pty, line, latency).map(String::into_bytes))?;
        let tracker = start_tracker(station.clone());
        let bridge = config
            .station_tcp
            .map(|port| TcpBridge::start(&config.host, port, station.clone(), latency))
            .transpose()?;
        Ok(Self {
            site,
            stop,
            base_shift,
            setup: Mutex::new(0),
            placement,
            controller,
            arm,
            station,
            pty,
            bridge,
            _tracker: tracker,
            started: std::time::Instant::now(),
            speed: config.speed,
        })
    }

    /// The station's pseudo-terminal (its slave end, for the client).
    pub fn station_path(&self) -> &str {
        &self.pty.path
    }

    /// The station's TCP port, when it is bridged to TCP.
    pub fn station_tcp_port(&self) -> Option<u16> {
        self.bridge.as_ref().map(|b| b.port)
    }

    /// The UR controller's RTDE port (0 for an ABB controller).
    pub fn rtde_port(&self) -> u16 {
        match &self.controller {
            SiteController::Ur(c) => c.rtde_port(),
            SiteController::Abb(_) => 0,
        }
    }

    /// The UR controller's primary-interface port (0 for an ABB controller).
    pub fn primary_port(&self) -> u16 {
        match &self.controller {
            SiteController::Ur(c) => c.primary_port(),
            SiteController::Abb(_) => 0,
        }
    }

    /// The simulated controller (for its truth and its faults).
    pub fn controller(&self) -> &SiteController {
        &self.controller
    }

    /// Requests the virtual station answered, on any link.
    pub fn station_requests(&self) -> u64 {
        lock(&self.station).answered
    }

    /// Stops (0..=cycles): where the robot can stand.
    pub fn stops(&self) -> usize {
        self.site.robot_nominal.len()
    }

    /// The instrument setup now.
    pub fn setup(&self) -> usize {
        *lock(&self.setup)
    }

    /// The robot's stop now.
    pub fn stop(&self) -> usize {
        *lock(&self.stop)
    }

    /// Re-places the instrument at setup `k` (its true placement for that setup).
    pub fn place_station(&self, k: usize) -> Result<(), String> {
        let place = *self.site.stations.get(k).ok_or_else(|| {
            format!(
                "setup {k} does not exist: the site has setups 0..={}",
                self.site.stations.len() - 1
            )
        })?;
        *lock(&self.placement) = place;
        *lock(&self.setup) = k;
        Ok(())
    }

    /// Drives the robot base to stop `k` (the arm keeps its pose in the base frame).
    pub fn drive_robot(&self, k: usize) -> Result<(), String> {
        if k >= self.stops() {
            return Err(format!(
                "stop {k} does not exist: the robot has stops 0..={}",
                self.stops() - 1
            ));
        }
        *lock(&self.stop) = k;
        *lock(&self.base_shift) = Vector3::zeros();
        Ok(())
    }

    /// Moves the robot base by `dx`, `dy` metres in the site frame from where it stands now
    /// (a slip while it works; driving to a stop puts it at that stop's true place again).
    /// Refused unless both are finite and under 10 m.
    pub fn shift_base(&self, dx: f64, dy: f64) -> Result<(), String> {
        if !(dx.is_finite() && dy.is_finite() && dx.abs() < 10.0 && dy.abs() < 10.0) {
            return Err(format!(
                "a shift of ({dx}, {dy}) m: both must be finite and under 10 m"
            ));
        }
        *lock(&self.base_shift) += Vector3::new(dx, dy, 0.0);
        Ok(())
    }

    /// How far the base has moved from its true place at the stop, site frame, metres.
    pub fn base_shift(&self) -> Vector3<f64> {
        *lock(&self.base_shift)
    }

    /// The instrument's clock now, ms (the clock its time stamps are on).
    pub fn station_clock_ms(&self) -> f64 {
        lock(&self.station).clock_ms()
    }

    /// The rough setup of the current instrument setup and robot stop, as a crew would write
    /// it into a site file (see [`ExperimentSite::rough_setup`]).
    pub fn rough_setup(&self) -> RoughSetup {
        // The setup and the stop are always ones the site has.
        self.site
            .rough_setup(self.setup(), self.stop())
            .unwrap_or_default()
    }

    /// The true pose station ← base now (the answer a localisation should give, without the
    /// base compliance, which bends the arm's points rather than moving the base).
    pub fn true_pose(&self) -> Pose<Base, Station> {
        let station = self.site.stations[self.setup()].station_to_site();
        let base = &self.site.robot_true[self.stop()];
        let shifted = Pose::new(*base.rotation(), base.translation() + self.base_shift());
        station.inverse().compose(&shifted)
    }

    /// Device seconds since the site started: the time its devices have worked at their own
    /// speed (real time × the site's speed), the clock a localisation's duration is told in.
    pub fn device_seconds(&self) -> f64 {
        self.started.elapsed().as_secs_f64() * self.speed
    }

    /// The truth of a time mapping: the controller's clock (UR's RTDE `timestamp`, ABB's EGM
    /// `tm` before its rounding to ms; seconds) at the instant the instrument's clock read
    /// `station_ms`; `None` when the instrument's clock never read it.
    pub fn controller_time_of_station_clock(&self, station_ms: f64) -> Option<f64> {
        let at = lock(&self.station).instant_of_clock(station_ms)?;
        match &self.controller {
            SiteController::Ur(c) => Some(c.controller_time_at(at)),
            SiteController::Abb(c) => Some(c.controller_time_at(at)),
        }
    }

    /// The prism's true position now, site frame.
    pub fn prism_in_site(&self) -> Vector3<f64> {
        let tcp = self.arm.true_tcp_position_at(Instant::now());
        self.site
            .prism_in_site(self.stop(), &Vector3::new(tcp[0], tcp[1], tcp[2]))
            + self.base_shift()
    }
}

/// A thread that runs until its owner is dropped: it gets the stop flag to poll, and the drop
/// raises the flag and joins it.
struct Worker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    fn spawn(body: impl FnOnce(&AtomicBool) + Send + 'static) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || body(&flag));
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// How often a locked instrument looks for its prism, real time.
const TRACK_PERIOD: Duration = Duration::from_millis(20);

/// Lets a locked instrument follow its prism while the arm moves: the station's LOCK is
/// updated every [`TRACK_PERIOD`] of real time.
fn start_tracker(station: Arc<Mutex<VirtualStation>>) -> Worker {
    Worker::spawn(move |stop| {
        while !stop.load(Ordering::Relaxed) {
            lock(&station).track();
            std::thread::sleep(TRACK_PERIOD);
        }
    })
}

/// The station served on TCP, one client at a time, as a serial-to-network bridge does.
struct TcpBridge {
    port: u16,
    _worker: Worker,
}

/// Longest request line kept while waiting for its line end, bytes.
const MAX_TCP_LINE: usize = 4096;

impl TcpBridge {
    fn start(
        host: &str,
        port: u16,
        station: Arc<Mutex<VirtualStation>>,
        latency: ReplyDelay,
    ) -> io::Result<Self> {
        let listener = TcpListener::bind((host, port))?;
        let port = listener.local_addr()?.port();
        listener.set_nonblocking(true)?;
        let worker = Worker::spawn(move |stop| {
            while !stop.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((stream, _)) => serve_client(stream, &station, stop, latency),
                    Err(_) => std::thread::sleep(Duration::from_millis(10)),
                }
            }
        });
        Ok(Self {
            port,
            _worker: worker,
        })
    }
}

fn serve_client(
    stream: TcpStream,
    station: &Mutex<VirtualStation>,
    stop: &AtomicBool,
    latency: ReplyDelay,
) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
    let Ok(mut writer) = stream.try_clone() else {
        return;
    };
    let mut reader = BufReader::new(stream);
    let mut line = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match reader.read_until(b'\n', &mut line) {
            Ok(0) => return,
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                if line.len() > MAX_TCP_LINE {
                    line.clear();
                }
                continue;
            }
            Err(_) => return,
        }
        if !line.ends_with(b"\n") {
            continue;
        }
        let reply = answer_after(station, &line, latency);
        line.clear();
        if let Some(reply) = reply
            && writer.write_all(reply.as_bytes()).is_err()
        {
            return;
        }
    }
}

/// How late the station's replies reach the client, real time.
#[derive(Debug, Clone, Copy)]
struct ReplyDelay {
    /// Every reply's.
    latency: Duration,
    /// Up to this much more, uniformly, drawn for the seed and the request's number.
    jitter: Duration,
    seed: u64,
}

/// The station's answer to `line`, given its delay after it (the instrument is free meanwhile:
/// the lock is not held while the reply is on its way).
fn answer_after(station: &Mutex<VirtualStation>, line: &[u8], delay: ReplyDelay) -> Option<String> {
    let (reply, number) = {
        let mut s = lock(station);
        let reply = s.answer(line);
        (reply, s.answered)
    };
    let wait = delay.of(number);
    if reply.is_some() && !wait.is_zero() {
        std::thread::sleep(wait);
    }
    reply
}

impl ReplyDelay {
    /// The delay of the reply to request `number`.
    fn of(&self, number: u64) -> Duration {
        if self.jitter.is_zero() {
            return self.latency;
        }
        let u = crate::rng::SimRng::keyed(self.seed, &[number as f64]).uniform();
        self.latency + self.jitter.mul_f64(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reply_is_late_by_the_latency_and_up_to_the_jitter_more() {
        let delay = ReplyDelay {
            latency: Duration::from_millis(20),
            jitter: Duration::from_millis(10),
            seed: 7,
        };
        let waits: Vec<Duration> = (0..1000).map(|n| delay.of(n)).collect();
        let ms: Vec<f64> = waits.iter().map(|w| w.as_secs_f64() * 1e3).collect();
        assert!(ms.iter().all(|m| (20.0..30.0).contains(m)), "{ms:?}");
        // Spread over the whole range, about evenly (the mean of a uniform 0–10 ms is 5).
        let mean = ms.iter().sum::<f64>() / ms.len() as f64;
        assert!((mean - 25.0).abs() < 0.5, "mean {mean} ms");
        assert!(ms.iter().any(|m| *m < 21.0) && ms.iter().any(|m| *m > 29.0));
        // The same request, the same delay; without jitter, the latency alone.
        assert_eq!(delay.of(5), delay.of(5));
        let steady = ReplyDelay {
            jitter: Duration::ZERO,
            ..delay
        };
        assert!((0..10).all(|n| steady.of(n) == Duration::from_millis(20)));
        let bad = StationTiming {
            jitter_ms: -1.0,
            ..StationTiming::default()
        };
        assert_eq!(bad.check(), Err(StationTimingError::Jitter(-1.0)));
    }
}
