//! The `RobotController` trait: what the localisation loop needs from a robot controller —
//! blocking, SI units, orientation as a unit quaternion, frames named — and the settle
//! statistics every implementation reports.

use core::fmt;

use tsloc_time::{Duration, Instant};

/// A pose of the TCP in the controller's base frame: metres and a unit quaternion (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pose {
    /// Position, metres.
    pub translation: [f64; 3],
    /// Orientation, unit quaternion (w, x, y, z).
    pub rotation: [f64; 4],
}

/// Which frame a controller reports poses in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FrameId {
    /// The controller's own base frame, in which it takes and reports TCP poses (UR: the Base
    /// feature, ROS `base`, not `base_link`, which is turned 180° about z).
    ControllerBase,
}

/// A pose with where and when it was observed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StampedPose {
    /// The frame the pose is in.
    pub frame: FrameId,
    /// The pose.
    pub pose: Pose,
    /// The controller's clock, seconds (RTDE `timestamp`).
    pub controller_time: Option<f64>,
    /// The host's clock, milliseconds.
    pub host_time_ms: Option<u64>,
}

/// When a finished move counts as settled.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Settle {
    /// Largest linear TCP speed, m/s.
    pub max_speed: f64,
    /// Largest angular TCP speed, rad/s.
    pub max_angular_speed: f64,
    /// Time the TCP must stay below both, milliseconds.
    pub dwell_ms: u32,
    /// Pose samples averaged after the dwell.
    pub samples: u16,
}

impl Default for Settle {
    fn default() -> Self {
        Self {
            max_speed: 1e-4,
            max_angular_speed: 1e-3,
            dwell_ms: 500,
            samples: 10,
        }
    }
}

/// How to move.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Motion {
    /// Linear TCP speed, m/s.
    pub speed: f64,
    /// Linear TCP acceleration, m/s².
    pub acceleration: f64,
    /// The settle rule.
    pub settle: Settle,
}

/// What a move reached.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MoveReport {
    /// The target asked for.
    pub commanded: Pose,
    /// The mean of the settle samples.
    pub reached: StampedPose,
    /// Standard deviation of the samples: x, y, z (m) and rotation about x, y, z (rad).
    pub spread: [f64; 6],
    /// Samples averaged.
    pub samples: u16,
}

/// The farthest a settled pose may lie from its target before the move counts as failed,
/// metres: a linear move to a fine point ends within the arm's repeatability (tens of
/// micrometres), so millimetres off means the feedback or the motion is not what was asked.
pub const REACH_TOLERANCE_M: f64 = 0.002;

/// The distance between two points, metres.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    libm::sqrt((0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum::<f64>())
}

impl MoveReport {
    /// Distance between the reached and the commanded position, metres.
    pub fn distance_from_target(&self) -> f64 {
        distance(self.reached.pose.translation, self.commanded.translation)
    }

    /// The report when the reached position is within [`REACH_TOLERANCE_M`] of the target
    /// (and finite), else the distance it is off by.
    pub fn within_reach_tolerance(self) -> Result<Self, f64> {
        let off = self.distance_from_target();
        if off <= REACH_TOLERANCE_M {
            Ok(self)
        } else {
            Err(off)
        }
    }
}

/// Who the controller is.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerInfo {
    /// Vendor, e.g. "Universal Robots".
    pub vendor: &'static str,
    /// Model, e.g. "UR5e".
    pub model: heapless::String<32>,
    /// Software version (major, minor, bugfix, build).
    pub software: [u32; 4],
    /// The TCP offset in use (x, y, z, rx, ry, rz), applied by the controller.
    pub tcp_offset: [f64; 6],
}

/// Whether the arm is powered and free to move, whatever the vendor (each vendor module maps its
/// own modes onto these).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ArmState {
    /// No controller, or it is not connected to the arm.
    Disconnected,
    /// The arm's power is off.
    PoweredOff,
    /// Booting, powering on, or powered with the brakes on.
    Starting,
    /// Powered, brakes released: it can move.
    Running,
    /// Backdrive, a firmware update or another state in which it must not be commanded.
    Unavailable,
}

impl ArmState {
    /// A stable kebab-case name (`running`, `powered-off`, …).
    pub const fn name(self) -> &'static str {
        match self {
            ArmState::Disconnected => "disconnected",
            ArmState::PoweredOff => "powered-off",
            ArmState::Starting => "starting",
            ArmState::Running => "running",
            ArmState::Unavailable => "unavailable",
        }
    }
}

/// What the controller's safety system says, whatever the vendor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SafetyState {
    /// Normal or reduced mode: free to move.
    Normal,
    /// A protective stop.
    ProtectiveStop,
    /// An emergency stop.
    EmergencyStop,
    /// Another stop: safeguard, violation, fault or stopped for safety.
    OtherStop,
}

impl SafetyState {
    /// A stable kebab-case name (`normal`, `protective-stop`, …).
    pub const fn name(self) -> &'static str {
        match self {
            SafetyState::Normal => "normal",
            SafetyState::ProtectiveStop => "protective-stop",
            SafetyState::EmergencyStop => "emergency-stop",
            SafetyState::OtherStop => "other-stop",
        }
    }
}

/// The controller's state, in vendor-neutral terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RobotStatus {
    /// Whether the arm is powered and free to move.
    pub arm: ArmState,
    /// A program is running.
    pub program_running: bool,
    /// The safety system's state.
    pub safety: SafetyState,
}

/// A phase of a move, each with its own timeout and error, in the order they happen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Phase {
    /// Connecting.
    Connect,
    /// Protocol handshake and recipe setup.
    Handshake,
    /// Waiting for the controller to start the program.
    Started,
    /// Waiting for the controller to report the program finished.
    Finished,
    /// Waiting for the TCP to be still.
    Settled,
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Phase::Connect => "connect",
            Phase::Handshake => "handshake",
            Phase::Started => "program start",
            Phase::Finished => "program finish",
            Phase::Settled => "settle",
        })
    }
}

/// What kind of failure a controller error is, whatever the vendor: what generic code acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum RobotFailureKind {
    /// A phase passed its deadline.
    Timeout,
    /// A connection could not be made or was lost.
    Link,
    /// The controller sent something that does not fit its protocol.
    Garbled,
    /// Refused before anything moved: the envelope, or the robot not ready.
    Refused,
    /// A protective, emergency or other safety stop.
    SafetyStop,
    /// The controller or the program faulted (an error code, a runtime exception).
    Fault,
    /// The controller lacks what was asked (a protocol version, an output, a frequency).
    Unsupported,
    /// Stopped on request (a signal).
    Interrupted,
}

/// A controller client's error that tells its [`RobotFailureKind`].
pub trait RobotError: fmt::Display {
    /// The kind of failure.
    fn kind(&self) -> RobotFailureKind;
}

/// A robot controller.
pub trait RobotController {
    /// The client's error, which tells its [`RobotFailureKind`] (bound here once).
    type Error: RobotError;
    /// Vendor, model, software version, TCP offset in use.
    fn info(&mut self) -> Result<ControllerInfo, Self::Error>;
    /// Mode, program state, safety flags.
    fn status(&mut self) -> Result<RobotStatus, Self::Error>;
    /// The current TCP pose, stamped.
    fn tcp_pose(&mut self) -> Result<StampedPose, Self::Error>;
    /// Moves linearly to `target`, blocking until the controller reports the move finished and
    /// the TCP has settled; returns the reached pose averaged over the settle samples.
    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, Self::Error>;
    /// Stops any motion (best effort, idempotent).
    fn stop(&mut self) -> Result<(), Self::Error>;
}

/// Mean and spread of settle samples: mean translation, sign-aligned normalised mean
/// quaternion, and per-axis standard deviations (translation in m; rotation as the small-angle
/// vector of each sample relative to the mean, rad). `None` for no samples or a degenerate mean.
pub fn settle_statistics(samples: &[Pose]) -> Option<(Pose, [f64; 6])> {
    let first = samples.first()?;
    let n = samples.len() as f64;
    let mut t = [0.0; 3];
    let mut q = [0.0; 4];
    for s in samples {
        for (tk, sk) in t.iter_mut().zip(s.translation) {
            *tk += sk / n;
        }
        // Align the sign with the first sample: q and −q are the same rotation.
        let dot: f64 = (0..4).map(|k| s.rotation[k] * first.rotation[k]).sum();
        let sign = if dot < 0.0 { -1.0 } else { 1.0 };
        for (qk, sk) in q.iter_mut().zip(s.rotation) {
            *qk += sign * sk;
        }
    }
    let norm = libm::sqrt(q.iter().map(|c| c * c).sum::<f64>());
    if !(norm > 0.0) {
        return None;
    }
    let mean_q = q.map(|c| c / norm);
    let mut var = [0.0; 6];
    for s in samples {
        for ((vk, sk), tk) in var.iter_mut().zip(s.translation).zip(t) {
            let d = sk - tk;
            *vk += d * d / n;
        }
        // Relative rotation mean⁻¹ ∘ sample ≈ (1, δθ/2): δθ = 2·vector part.
        let [w0, x0, y0, z0] = mean_q;
        let [w1, x1, y1, z1] = s.rotation;
        let w = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1;
        let sign = if w < 0.0 { -1.0 } else { 1.0 };
        let v = [
            w0 * x1 - x0 * w1 - y0 * z1 + z0 * y1,
            w0 * y1 + x0 * z1 - y0 * w1 - z0 * x1,
            w0 * z1 - x0 * y1 + y0 * x1 - z0 * w1,
        ];
        for (vk, dk) in var.iter_mut().skip(3).zip(v) {
            let d = 2.0 * sign * dk;
            *vk += d * d / n;
        }
    }
    Some((
        Pose {
            translation: t,
            rotation: mean_q,
        },
        var.map(libm::sqrt),
    ))
}

/// Host-time limits of the phases of a move, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseTimeouts {
    /// From sending the program to its `PROGRAM_XXX_STARTED`.
    pub started_ms: u64,
    /// Added to the move's expected duration (path length, speed, ramps) for its finish.
    pub finish_margin_ms: u64,
    /// From the finish to the last settle sample, on top of the dwell.
    pub settle_ms: u64,
}

impl Default for PhaseTimeouts {
    fn default() -> Self {
        Self {
            started_ms: 3_000,
            finish_margin_ms: 5_000,
            settle_ms: 5_000,
        }
    }
}

/// Expected duration of a linear move of `length` m at `speed` m/s with `acceleration` m/s²
/// (trapezoidal profile, or triangular when it never reaches `speed`), rounded up to whole
/// milliseconds.
pub fn expected_duration(length: f64, speed: f64, acceleration: f64) -> Duration {
    let ramp_length = speed * speed / acceleration;
    let seconds = if length >= ramp_length {
        length / speed + speed / acceleration
    } else {
        2.0 * libm::sqrt(length / acceleration)
    };
    Duration::from_millis(libm::ceil(seconds * 1000.0) as u64)
}

/// The phases of one move on the host's clock: the one waited for, since when, and when it
/// times out (started: its own limit; finished: the expected duration plus a margin; settled:
/// the dwell plus a margin). Both vendors' trackers keep one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseClock {
    timeouts: PhaseTimeouts,
    expected: Duration,
    dwell_ms: u32,
    phase: Phase,
    since: Instant,
}

impl PhaseClock {
    /// Waiting for the start from host time `now`, the move expected to take `expected` and to
    /// settle over `dwell_ms`.
    pub fn new(timeouts: PhaseTimeouts, expected: Duration, dwell_ms: u32, now: Instant) -> Self {
        Self {
            timeouts,
            expected,
            dwell_ms,
            phase: Phase::Started,
            since: now,
        }
    }

    /// The phase waited for.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Waits for `phase` from host time `now`.
    pub fn enter(&mut self, phase: Phase, now: Instant) {
        self.phase = phase;
        self.since = now;
    }

    fn limit(&self) -> Duration {
        let ms = Duration::from_millis;
        match self.phase {
            Phase::Finished => self.expected + ms(self.timeouts.finish_margin_ms),
            Phase::Settled => ms(self.timeouts.settle_ms) + ms(u64::from(self.dwell_ms)),
            _ => ms(self.timeouts.started_ms),
        }
    }

    /// The host time from which [`PhaseClock::check`] fails.
    pub fn deadline(&self) -> Instant {
        self.since + self.limit() + Duration::from_micros(1)
    }

    /// The phase still waited for at host time `now`, or the phase and the time waited in it
    /// once its limit has passed.
    pub fn check(&self, now: Instant) -> Result<Phase, (Phase, Duration)> {
        let waited = now - self.since;
        if waited > self.limit() {
            Err((self.phase, waited))
        } else {
            Ok(self.phase)
        }
    }
}

/// As much of `text` as fits in `N` bytes, cut at a character boundary (model names, event
/// titles).
pub fn truncated<const N: usize>(text: &str) -> heapless::String<N> {
    let mut out = heapless::String::new();
    for c in text.chars() {
        if out.push(c).is_err() {
            break;
        }
    }
    out
}

/// Most settle samples a move can average.
pub const MAX_SETTLE_SAMPLES: usize = 256;

/// The settle rule applied to a stream of samples, whatever the vendor: the TCP must stay
/// below both speed limits for the dwell, then the poses of the next samples are kept; any
/// faster sample starts the wait again.
#[derive(Debug, Clone)]
pub struct SettleWindow {
    settle: Settle,
    still_since: Option<f64>,
    samples: heapless::Vec<Pose, MAX_SETTLE_SAMPLES>,
}

impl SettleWindow {
    /// A window for `settle`; `None` unless it asks for 1 to [`MAX_SETTLE_SAMPLES`] samples.
    pub fn new(settle: Settle) -> Option<Self> {
        (settle.samples > 0 && usize::from(settle.samples) <= MAX_SETTLE_SAMPLES).then_some(Self {
            settle,
            still_since: None,
            samples: heapless::Vec::new(),
        })
    }

    /// Feeds a sample taken at `time` (s, any clock that only moves forward) with the TCP's
    /// linear (m/s) and angular (rad/s) speed; true once the rule's samples are all in.
    pub fn feed(&mut self, time: f64, pose: Pose, linear: f64, angular: f64) -> bool {
        // NaN speeds are not still.
        if !(linear <= self.settle.max_speed && angular <= self.settle.max_angular_speed) {
            self.still_since = None;
            self.samples.clear();
            return false;
        }
        let since = *self.still_since.get_or_insert(time);
        if (time - since) * 1000.0 >= f64::from(self.settle.dwell_ms) {
            // Capacity is checked in `new`; the window is done once it holds the samples.
            let _ = self.samples.push(pose);
        }
        self.samples.len() >= usize::from(self.settle.samples)
    }

    /// Forgets the dwell and the samples kept: the next sample starts the rule again (as
    /// when the samples' clock changes: times of two clocks are not compared).
    pub fn restart(&mut self) {
        self.still_since = None;
        self.samples.clear();
    }

    /// Mean and spread of the samples kept (see [`settle_statistics`]).
    pub fn statistics(&self) -> Option<(Pose, [f64; 6])> {
        settle_statistics(&self.samples)
    }

    /// Samples kept so far.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether none is kept yet.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

/// A robot controller driven from async code: the same operations as [`RobotController`],
/// each a future. Firmware with an async controller link implements it directly; [`Blocking`]
/// lends it to any blocking controller.
#[cfg(feature = "async")]
#[allow(async_fn_in_trait)] // firmware executors are single-threaded; no `Send` bound wanted
pub trait AsyncRobotController {
    /// The controller's error, which tells its [`RobotFailureKind`].
    type Error: RobotError;
    /// Who the controller is.
    async fn info(&mut self) -> Result<ControllerInfo, Self::Error>;
    /// Its state.
    async fn status(&mut self) -> Result<RobotStatus, Self::Error>;
    /// The TCP pose now.
    async fn tcp_pose(&mut self) -> Result<StampedPose, Self::Error>;
    /// Moves linearly to `target`; completes once settled.
    async fn move_linear(
        &mut self,
        target: &Pose,
        motion: &Motion,
    ) -> Result<MoveReport, Self::Error>;
    /// Stops the arm.
    async fn stop(&mut self) -> Result<(), Self::Error>;
}

/// A blocking controller behind the async trait: each future runs the blocking call to its end
/// when first polled (it holds up the executor meanwhile — fine on a thread of its own, not
/// among other tasks).
#[cfg(feature = "async")]
#[derive(Debug)]
pub struct Blocking<C>(pub C);

#[cfg(feature = "async")]
impl<C: RobotController> AsyncRobotController for Blocking<C> {
    type Error = C::Error;

    async fn info(&mut self) -> Result<ControllerInfo, Self::Error> {
        self.0.info()
    }

    async fn status(&mut self) -> Result<RobotStatus, Self::Error> {
        self.0.status()
    }

    async fn tcp_pose(&mut self) -> Result<StampedPose, Self::Error> {
        self.0.tcp_pose()
    }

    async fn move_linear(
        &mut self,
        target: &Pose,
        motion: &Motion,
    ) -> Result<MoveReport, Self::Error> {
        self.0.move_linear(target, motion)
    }

    async fn stop(&mut self) -> Result<(), Self::Error> {
        self.0.stop()
    }
}
