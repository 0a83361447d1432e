//! The site file (`tsloc localize --config`): its schema, the limits every value is read
//! within, and what its sections give the procedures (settings, the guess, the envelope).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use tsloc_robot::controller::{Motion, Settle};
use tsloc_robot::envelope::{EnvelopeError, Limit, SafetyEnvelope};
use tsloc_solver::kinematic::KinematicConfig;
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::plan::{Aabb, PlanMethod, SweepDesign, Workspace};
use tsloc_solver::{Base, InstrumentModel, Method, NoiseModel, Pose, Station};

use crate::choice::{Instrument, LocalizeMethod, LocalizeMode, Protocol, Vendor};
use crate::procedures::{LocalizeSettings, MeasureSettings, Overlap, SweepSettings};
use crate::robot::abb_config;

/// The site file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SessionConfig {
    /// The total station.
    pub station: StationSection,
    /// The robot.
    pub robot: RobotSection,
    /// What to localise for.
    pub task: TaskSection,
    /// The session this run belongs to (`task.method = "network"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkSection>,
    /// How `tsloc monitor` watches the base after the localisation (defaults without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorSection>,
    /// How `tsloc localize` measures (stop and go without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub localize: Option<LocalizeSection>,
}

/// `[localize]`: stop and go (`mode = "static"`, the default) or continuous tracking (`mode =
/// "tracking"`), and how a tracking sweep is made and fitted.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizeSection {
    /// `static` or `tracking`.
    #[serde(default)]
    pub mode: LocalizeMode,
    /// Prism positions a sweep passes through: the plan's first, toured from where the arm
    /// is; the first is measured statically and locked onto.
    #[serde(default = "default_sweep_points")]
    pub sweep_points: usize,
    /// The sweep's speed, m/s, at most `robot.max_speed` (`robot.speed` when not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_speed: Option<f64>,
    /// The sweep's acceleration, m/s², at most `robot.max_acceleration` (`robot.acceleration`
    /// when not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_acceleration: Option<f64>,
    /// The instrument's tracking rate, Hz: a step of more than 1.5 periods is a gap.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Each sample's own error besides the instrument's (the pose stream's noise, the
    /// interpolation), 1σ per axis, mm.
    #[serde(default = "default_sample_sigma_mm")]
    pub sample_sigma_mm: f64,
    /// The error every sample of one straight line shares (the arm's error of that move), 1σ
    /// per axis, mm; `task.point_sigma_mm` when not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line_sigma_mm: Option<f64>,
    /// The 360° prism's cyclic error (period 60° in Hz), RMS per axis, mm; 0 leaves it out.
    #[serde(default)]
    pub prism_cyclic_sigma_mm: f64,
    /// The base's compliance, 1σ of its tilt per metre of reach, mrad/m; 0 leaves it out.
    #[serde(default)]
    pub compliance_mrad_per_m: f64,
    /// Each sample's timing jitter after the clock mapping, 1σ, ms.
    #[serde(default = "default_timing_sigma_ms")]
    pub timing_sigma_ms: f64,
    /// The angle–distance lag (a tracking measurement's angles taken after its distance), 1σ
    /// of its prior, ms: estimated with the pose where the sweep shows it; 0 leaves it out.
    #[serde(default)]
    pub angle_lag_sigma_ms: f64,
    /// Readings taken at the first point before the arm moves (they start the instrument's
    /// clock mapping).
    #[serde(default = "default_readings_at_rest")]
    pub readings_at_rest: usize,
    /// The horizontal distance from the base's vertical axis every sweep line keeps at least
    /// (the column and the arm's links near it), m: a line that comes closer is refused before
    /// the arm moves.
    #[serde(default = "default_column_radius_m")]
    pub column_radius_m: f64,
    /// The nearest to where the rough setup puts the instrument a sweep may bring the prism, m:
    /// LOCK's minimum range to a 360° prism (about 5 m on TS12P-class data; the instrument lets
    /// a nearer prism go) with what the rough setup may be off by. The planner keeps every
    /// line beyond it; 0 for none.
    #[serde(default = "default_lock_min_range_m")]
    pub lock_min_range_m: f64,
    /// The most time the sweep's lines may take in motion, s (the rests at the waypoints and
    /// the lock-on not counted): the planner seeks the smallest predicted error within it.
    /// None for no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_time_budget_s: Option<f64>,
    /// Sweeps at most in one localisation: a failed gate sweeps again (planned from the last
    /// fit, two more waypoints each round), up to this many in all; 1 for none again.
    #[serde(default = "default_max_sweeps")]
    pub max_sweeps: usize,
}

impl Default for LocalizeSection {
    fn default() -> Self {
        Self {
            mode: LocalizeMode::default(),
            sweep_points: default_sweep_points(),
            sweep_speed: None,
            sweep_acceleration: None,
            rate_hz: default_rate_hz(),
            sample_sigma_mm: default_sample_sigma_mm(),
            line_sigma_mm: None,
            prism_cyclic_sigma_mm: 0.0,
            compliance_mrad_per_m: 0.0,
            timing_sigma_ms: default_timing_sigma_ms(),
            angle_lag_sigma_ms: 0.0,
            readings_at_rest: default_readings_at_rest(),
            column_radius_m: default_column_radius_m(),
            lock_min_range_m: default_lock_min_range_m(),
            sweep_time_budget_s: None,
            max_sweeps: default_max_sweeps(),
        }
    }
}

impl LocalizeSection {
    /// The kinematic fit of a sweep: the tracking programme's noise `tracking` with
    /// `sample_sigma_mm`, each line's shared error (`line_sigma_mm`, else `point_sigma_mm`),
    /// the priors and the timing term.
    pub fn kinematic(&self, tracking: InstrumentModel, point_sigma_mm: f64) -> KinematicConfig {
        let mm = 1e-3;
        KinematicConfig {
            noise: NoiseModel::new(tracking, self.sample_sigma_mm * mm),
            shared_sigma: self.line_sigma_mm.unwrap_or(point_sigma_mm) * mm,
            prism_cyclic_sigma: self.prism_cyclic_sigma_mm * mm,
            compliance_sigma: self.compliance_mrad_per_m * mm,
            timing_sigma: self.timing_sigma_ms * mm,
            angle_lag_sigma: self.angle_lag_sigma_ms * mm,
            ..KinematicConfig::default()
        }
    }

    /// The sweep planner's design: these waypoints, rate, LOCK range, column and time budget, with the
    /// sweep's `speed` and `acceleration` and its fit `kinematic`.
    pub fn sweep_design(
        &self,
        speed: f64,
        acceleration: f64,
        kinematic: KinematicConfig,
    ) -> SweepDesign {
        SweepDesign {
            waypoints: self.sweep_points,
            speed,
            acceleration,
            rate_hz: self.rate_hz,
            min_range: self.lock_min_range_m,
            column_radius: self.column_radius_m,
            time_budget_s: self.sweep_time_budget_s,
            kinematic,
        }
    }
}

fn default_sweep_points() -> usize {
    4
}
fn default_sample_sigma_mm() -> f64 {
    0.5
}
fn default_timing_sigma_ms() -> f64 {
    1.0
}
fn default_readings_at_rest() -> usize {
    5
}
fn default_column_radius_m() -> f64 {
    0.3
}
fn default_lock_min_range_m() -> f64 {
    5.5
}
fn default_max_sweeps() -> usize {
    2
}

/// `[monitor]`: how `tsloc monitor` watches the base while the robot works.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorSection {
    /// The smallest displacement of the base that is an event, mm.
    #[serde(default = "default_shift_mm")]
    pub shift_mm: f64,
    /// `report` (and watch the new place) or `stop` (the arm, and the monitor ends).
    #[serde(default)]
    pub on_shift: crate::procedures::OnShift,
    /// False alarms an hour the test's threshold allows at most.
    #[serde(default = "default_false_alarms")]
    pub false_alarms_per_hour: f64,
    /// The instrument's measurements a second in tracking.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Measurements that set the reference before the base is tested.
    #[serde(default = "default_reference")]
    pub reference_samples: usize,
    /// The arm counts as at rest when its TCP moved less than this between two reads, mm (a
    /// measurement is tested when it rested over the two reads before it).
    #[serde(default = "default_at_rest_mm")]
    pub at_rest_mm: f64,
}

impl Default for MonitorSection {
    fn default() -> Self {
        Self {
            shift_mm: default_shift_mm(),
            on_shift: crate::procedures::OnShift::default(),
            false_alarms_per_hour: default_false_alarms(),
            rate_hz: default_rate_hz(),
            reference_samples: default_reference(),
            at_rest_mm: default_at_rest_mm(),
        }
    }
}

fn default_shift_mm() -> f64 {
    2.0
}
fn default_false_alarms() -> f64 {
    0.01
}
fn default_rate_hz() -> f64 {
    10.0
}
fn default_reference() -> usize {
    100
}
fn default_at_rest_mm() -> f64 {
    0.1
}

/// `[network]`: where this run stands in a network session (the network variant of
/// Procedure A) and the session's tie points. Each run localises the robot at one stop from
/// one setup; a run at a new setup measures the ties too.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSection {
    /// This run's instrument setup (0, the first, is the datum).
    pub setup: usize,
    /// This run's robot stop.
    pub stop: usize,
    /// The journals of the session's earlier runs, in the order they ran (paths as given, or
    /// relative to the working directory).
    #[serde(default, deserialize_with = "at_most::<_, PathBuf, MAX_RUNS>")]
    pub previous: Vec<PathBuf>,
    /// The per-measurement part of `task.point_sigma_mm` (the prism), mm; the rest is the
    /// arm's error, shared by every setup that sees the same configuration.
    pub prism_sigma_mm: f64,
    /// The tie points.
    #[serde(default, deserialize_with = "at_most::<_, TieSection, MAX_TIES>")]
    pub ties: Vec<TieSection>,
    /// The ties this run measures when its setup is new (indices into `ties`; default all):
    /// those the crew set for this setup and its neighbours.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measure_ties: Option<Vec<usize>>,
}

/// `[[network.ties]]`: a tie point the crew set.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TieSection {
    /// Its rough position in the robot's base frame at stop 0 (taped from the robot), m.
    pub position_in_base: [f64; 3],
    /// `mini-prism`, `magnetic-prism` or `tape`.
    pub kind: tsloc_solver::network::ties::TieKind,
}

/// `[station]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StationSection {
    /// Serial device or `tcp:HOST:PORT`.
    pub port: String,
    /// `geocom` (ATR, motorised) — the procedure aims the instrument.
    #[serde(default = "default_protocol")]
    pub protocol: Protocol,
    /// Baud rate.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Noise preset: `pos150` or `ts16`.
    pub instrument: Instrument,
    /// Where the instrument roughly is in the robot base frame (m), for aiming only.
    pub position_in_base: [f64; 3],
    /// The Hz reading (degrees) at which the instrument sees the robot's +x direction, roughly.
    pub base_x_hz_deg: f64,
    /// ATR search half-width before three points are in, degrees.
    #[serde(default = "default_window")]
    pub search_window_deg: f64,
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// `ur` or `abb`.
    pub vendor: Vendor,
    /// Controller host (UR), or the Robot Web Services URL (ABB: `http://HOST[:PORT]` for
    /// RobotWare 6, `https://HOST[:PORT]` for RobotWare 7).
    pub host: String,
    /// ABB: the RWS user.
    #[serde(default = "default_abb_user")]
    pub user: String,
    /// ABB: its password.
    #[serde(default = "default_abb_password")]
    pub password: String,
    /// ABB, RWS 2.0: the SHA-256 fingerprint of the controller's certificate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<String>,
    /// ABB: listen for EGM feedback on this UDP port.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub egm_port: Option<u16>,
    /// RTDE port.
    #[serde(default = "default_rtde")]
    pub rtde_port: u16,
    /// Primary-interface port.
    #[serde(default = "default_primary")]
    pub primary_port: u16,
    /// TCP speed, m/s.
    pub speed: f64,
    /// TCP acceleration, m/s².
    #[serde(default = "default_acceleration")]
    pub acceleration: f64,
    /// Tool orientation for every point: unit quaternion w, x, y, z in the base frame.
    #[serde(default = "default_tool")]
    pub tool_orientation: [f64; 4],
    /// The arm's reach for planning.
    pub workspace: WorkspaceSection,
    /// Highest speed the envelope allows, m/s.
    #[serde(default = "default_max_speed")]
    pub max_speed: f64,
    /// Highest acceleration the envelope allows, m/s².
    #[serde(default = "default_max_acceleration")]
    pub max_acceleration: f64,
}

/// `[robot.workspace]`: reach sphere about (0, 0, h).
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceSection {
    /// Arm base height, m.
    pub h: f64,
    /// Reach, m.
    pub r: f64,
    /// Lowest TCP height, m.
    pub z_min: f64,
}

/// `[task]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// Target points in the base frame, m.
    #[serde(deserialize_with = "at_most::<_, [f64; 3], { tsloc_solver::plan::MAX_TARGETS }>")]
    pub targets: Vec<[f64; 3]>,
    /// Largest predicted horizontal 1σ at any target, mm.
    pub tolerance_mm: f64,
    /// Prism + arm error, 1σ per axis, mm.
    pub point_sigma_mm: f64,
    /// Points in the first round.
    #[serde(default = "default_points")]
    pub points: usize,
    /// Most points.
    #[serde(default = "default_max_points")]
    pub max_points: usize,
    /// Structure boxes in the base frame.
    #[serde(
        default,
        deserialize_with = "at_most::<_, BoxSection, { tsloc_solver::plan::MAX_OBSTACLES }>"
    )]
    pub obstacles: Vec<BoxSection>,
    /// `single` (the default) or `network` (needs `[network]`).
    #[serde(default)]
    pub method: LocalizeMethod,
}

/// An obstacle box.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSection {
    /// Smallest corner, m.
    pub min: [f64; 3],
    /// Largest corner, m.
    pub max: [f64; 3],
}

fn default_protocol() -> Protocol {
    Protocol::Geocom
}
fn default_baud() -> u32 {
    19_200
}
fn default_window() -> f64 {
    10.0
}
fn default_rtde() -> u16 {
    30004
}
fn default_primary() -> u16 {
    30001
}
fn default_acceleration() -> f64 {
    1.2
}
fn default_tool() -> [f64; 4] {
    [0.0, 0.0, 1.0, 0.0]
}
fn default_max_speed() -> f64 {
    0.25
}
fn default_max_acceleration() -> f64 {
    1.2
}
fn default_abb_user() -> String {
    tsloc_robot::abb::client::DEFAULT_USER.into()
}
fn default_abb_password() -> String {
    tsloc_robot::abb::client::DEFAULT_PASSWORD.into()
}
fn default_points() -> usize {
    6
}
fn default_max_points() -> usize {
    12
}

/// Most tie points a network session takes.
pub const MAX_TIES: usize = 64;

/// Most earlier runs a network run names.
pub const MAX_RUNS: usize = 256;

/// Most sweeps one tracking localisation makes (`[localize] max_sweeps`): the kinematic fit
/// thins a longer record to its capacity.
pub const MAX_SWEEPS: usize = 4;

/// Largest site file, bytes (the shipped ones are a few kB): larger is refused before it
/// is parsed.
pub const MAX_SITE_FILE_BYTES: usize = 1 << 20;

/// Largest coordinate of a point in the robot's base frame, m: a site far larger than the
/// arm's reach, yet a number that cannot turn the aiming or the plan into nonsense.
pub const MAX_COORDINATE_M: f64 = 10_000.0;

/// Longest host name (DNS allows 253) or device path taken.
pub const MAX_ADDRESS_BYTES: usize = 512;

/// A list of at most `N` items, refused while it is read (the item after the `N`th is an
/// error), never collected whole first.
fn at_most<'de, D, T, const N: usize>(d: D) -> Result<Vec<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct Bounded<T, const N: usize>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de>, const N: usize> serde::de::Visitor<'de> for Bounded<T, N> {
        type Value = Vec<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "a list of at most {N} items")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let mut out = Vec::new();
            while let Some(item) = seq.next_element()? {
                if out.len() == N {
                    return Err(serde::de::Error::custom(format!(
                        "more than {N} items, the most this list takes"
                    )));
                }
                out.push(item);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(Bounded::<T, N>(std::marker::PhantomData))
}

fn v(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// What is wrong with a site file: the kind of problem, the field's key, and the problem in
/// words (which name the key, as the messages always have).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiteError {
    /// The kind of problem.
    pub kind: SiteErrorKind,
    /// The field's key as the file writes it (`station.baud`, `task.targets[2]`, `network`);
    /// empty for the file as a whole.
    pub key: String,
    /// The problem in words.
    pub message: String,
}

/// The kinds of problem a site file can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SiteErrorKind {
    /// Larger than a site file may be.
    TooLarge,
    /// Not TOML, or not the site file's schema (an unknown key, a wrong type, a list too long).
    Syntax,
    /// A number that is not finite or lies outside its range, or more items than allowed.
    OutOfRange,
    /// An address that is empty or too long.
    BadAddress,
    /// Fields that do not fit together (a section for another method, a tie not in the list,
    /// a run that adds neither a setup nor a stop).
    Inconsistent,
    /// Something tsloc does not do with this site (localisation with a non-GeoCOM instrument).
    Unsupported,
    /// An earlier run's journal that the site file names cannot be used.
    EarlierRun,
}

impl SiteError {
    /// A problem of `kind` with the field `key`, in words.
    pub fn new(kind: SiteErrorKind, key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            kind,
            key: key.into(),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for SiteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for SiteError {}

impl SessionConfig {
    /// Parses and checks a site file; errors name the field.
    pub fn from_toml(text: &str) -> Result<Self, SiteError> {
        if text.len() > MAX_SITE_FILE_BYTES {
            return Err(SiteError::new(
                SiteErrorKind::TooLarge,
                "",
                format!(
                    "{} bytes, more than the {MAX_SITE_FILE_BYTES} a site file may have",
                    text.len()
                ),
            ));
        }
        let c: SessionConfig = toml::from_str(text)
            .map_err(|e| SiteError::new(SiteErrorKind::Syntax, "", e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field a site file must get right; the first problem [`Self::problems`]
    /// finds, which names the field.
    pub fn validate(&self) -> Result<(), SiteError> {
        match self.problems().into_iter().next() {
            Some(problem) => Err(problem),
            None => Ok(()),
        }
    }

    /// Every problem of the fields a site file must get right, in the order the file's
    /// sections are checked; each names its field.
    pub fn problems(&self) -> Vec<SiteError> {
        let mut found = Vec::new();
        macro_rules! check {
            ($result:expr) => {
                if let Err(problem) = $result {
                    found.push(problem);
                }
            };
        }
        // A check that builds on a field already refused is not made: its problem would only
        // repeat that one's.
        let refused = |found: &[SiteError], key: &str| {
            found
                .iter()
                .any(|p| p.key == key || p.key.starts_with(&format!("{key}.")))
        };
        use SiteErrorKind::{BadAddress, Inconsistent, OutOfRange, Unsupported};
        let finite = |name: &str, xs: &[f64]| {
            if xs.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(SiteError::new(
                    OutOfRange,
                    name,
                    format!("{name} must be finite numbers"),
                ))
            }
        };
        // Every number that decides a motion (the aiming, the plan, the envelope) is checked
        // here, before any device is opened.
        let within = |name: &str, xs: &[f64], limit: f64, unit: &str| {
            finite(name, xs)?;
            match xs.iter().find(|x| x.abs() > limit) {
                Some(x) if x.abs() >= 1e6 => Err(SiteError::new(
                    OutOfRange,
                    name,
                    format!("{name}: {x:e} is beyond ±{limit} {unit}"),
                )),
                Some(x) => Err(SiteError::new(
                    OutOfRange,
                    name,
                    format!("{name}: {x} is beyond ±{limit} {unit}"),
                )),
                None => Ok(()),
            }
        };
        let address = |name: &str, text: &str| {
            if text.trim().is_empty() {
                Err(SiteError::new(BadAddress, name, format!("{name} is empty")))
            } else if text.len() > MAX_ADDRESS_BYTES {
                Err(SiteError::new(
                    BadAddress,
                    name,
                    format!(
                        "{name}: {} bytes, longer than an address can be ({MAX_ADDRESS_BYTES})",
                        text.len()
                    ),
                ))
            } else {
                Ok(())
            }
        };
        check!(address("station.port", &self.station.port));
        check!(address("robot.host", &self.robot.host));
        let serial = tsloc_station::host::SerialSettings {
            baud: self.station.baud,
            ..tsloc_station::host::SerialSettings::default()
        };
        check!(serial.check().map_err(|e| {
            SiteError::new(OutOfRange, "station.baud", format!("station.baud: {e}"))
        }));
        check!(within(
            "station.position_in_base",
            &self.station.position_in_base,
            MAX_COORDINATE_M,
            "m",
        ));
        check!(within(
            "station.base_x_hz_deg",
            &[self.station.base_x_hz_deg],
            360.0,
            "degrees",
        ));
        check!(finite(
            "robot.tool_orientation",
            &self.robot.tool_orientation
        ));
        if !refused(&found, "robot.host") {
            check!(check_robot_section(&self.robot));
        }
        if self.station.protocol != Protocol::Geocom {
            found.push(SiteError::new(
                Unsupported,
                "station.protocol",
                format!(
                    "station.protocol {:?}: localisation needs a motorised GeoCOM instrument",
                    self.station.protocol.name()
                ),
            ));
        }
        if self.task.targets.is_empty() {
            found.push(SiteError::new(
                OutOfRange,
                "task.targets",
                "task.targets: at least one target",
            ));
        }
        for (i, t) in self.task.targets.iter().enumerate() {
            check!(within(
                &format!("task.targets[{i}]"),
                t,
                MAX_COORDINATE_M,
                "m"
            ));
        }
        use tsloc_solver::plan::{MAX_OBSTACLES, MAX_PLAN_POINTS, MAX_TARGETS};
        if self.task.targets.len() > MAX_TARGETS {
            found.push(SiteError::new(
                OutOfRange,
                "task.targets",
                format!(
                    "task.targets: {} targets, the planner takes at most {MAX_TARGETS}",
                    self.task.targets.len()
                ),
            ));
        }
        if self.task.obstacles.len() > MAX_OBSTACLES {
            found.push(SiteError::new(
                OutOfRange,
                "task.obstacles",
                format!(
                    "task.obstacles: {} boxes, the planner takes at most {MAX_OBSTACLES}",
                    self.task.obstacles.len()
                ),
            ));
        }
        for (i, b) in self.task.obstacles.iter().enumerate() {
            check!(within(
                &format!("task.obstacles[{i}].min"),
                &b.min,
                MAX_COORDINATE_M,
                "m",
            ));
            check!(within(
                &format!("task.obstacles[{i}].max"),
                &b.max,
                MAX_COORDINATE_M,
                "m",
            ));
        }
        if !(self.task.tolerance_mm > 0.0 && self.task.tolerance_mm <= 1000.0) {
            found.push(SiteError::new(
                OutOfRange,
                "task.tolerance_mm",
                format!(
                    "task.tolerance_mm {} must be a positive number of millimetres up to 1000",
                    self.task.tolerance_mm
                ),
            ));
        }
        if !(self.task.point_sigma_mm >= 0.0 && self.task.point_sigma_mm <= 1000.0) {
            found.push(SiteError::new(
                OutOfRange,
                "task.point_sigma_mm",
                format!(
                    "task.point_sigma_mm {} must be a non-negative number of millimetres up to 1000",
                    self.task.point_sigma_mm
                ),
            ));
        }
        if !(3..=MAX_PLAN_POINTS).contains(&self.task.points) {
            found.push(SiteError::new(
                OutOfRange,
                "task.points",
                format!(
                    "task.points {} must be 3..={MAX_PLAN_POINTS} (the planner's capacity)",
                    self.task.points
                ),
            ));
        }
        if !refused(&found, "task.points")
            && !(self.task.points..=MAX_PLAN_POINTS).contains(&self.task.max_points)
        {
            found.push(SiteError::new(
                OutOfRange,
                "task.max_points",
                format!(
                    "task.max_points {} must be task.points ({})..={MAX_PLAN_POINTS}",
                    self.task.max_points, self.task.points
                ),
            ));
        }
        let window = self.station.search_window_deg;
        if !(window.is_finite() && window > 0.0 && window <= 180.0) {
            found.push(SiteError::new(
                OutOfRange,
                "station.search_window_deg",
                format!("station.search_window_deg {window} must be in (0, 180] degrees"),
            ));
        }
        let q = self.robot.tool_orientation;
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !refused(&found, "robot.tool_orientation") && (norm - 1.0).abs() > 1e-3 {
            found.push(SiteError::new(
                OutOfRange,
                "robot.tool_orientation",
                format!(
                    "robot.tool_orientation has norm {norm:.6}: it must be a unit quaternion w, x, y, z"
                ),
            ));
        }
        match (self.task.method, &self.network) {
            (LocalizeMethod::Network, None) => {
                found.push(SiteError::new(
                    Inconsistent,
                    "network",
                    "task.method = \"network\" needs a [network] section",
                ));
            }
            (LocalizeMethod::Single, Some(_)) => {
                found.push(SiteError::new(
                    Inconsistent,
                    "network",
                    "[network] is for task.method = \"network\"",
                ));
            }
            (LocalizeMethod::Network, Some(n)) => {
                let prism_fits = n.prism_sigma_mm.is_finite()
                    && n.prism_sigma_mm > 0.0
                    && n.prism_sigma_mm < self.task.point_sigma_mm;
                if !prism_fits && !refused(&found, "task.point_sigma_mm") {
                    found.push(SiteError::new(
                        OutOfRange,
                        "network.prism_sigma_mm",
                        format!(
                            "network.prism_sigma_mm {} must be positive and below task.point_sigma_mm ({})",
                            n.prism_sigma_mm, self.task.point_sigma_mm
                        ),
                    ));
                }
                for (i, t) in n.ties.iter().enumerate() {
                    check!(within(
                        &format!("network.ties[{i}].position_in_base"),
                        &t.position_in_base,
                        MAX_COORDINATE_M,
                        "m",
                    ));
                }
                if let Some(bad) = n
                    .measure_ties
                    .iter()
                    .flatten()
                    .find(|&&t| t >= n.ties.len())
                {
                    found.push(SiteError::new(
                        Inconsistent,
                        "network.measure_ties",
                        format!(
                            "network.measure_ties: tie {bad} is not in network.ties (0..{})",
                            n.ties.len()
                        ),
                    ));
                }
                if n.ties.len() > MAX_TIES {
                    found.push(SiteError::new(
                        OutOfRange,
                        "network.ties",
                        format!("network.ties: {} ties, at most {MAX_TIES}", n.ties.len()),
                    ));
                }
                if n.setup > n.previous.len() || n.stop > n.previous.len() {
                    found.push(SiteError::new(
                        Inconsistent,
                        "network",
                        format!(
                            "network: setup {} and stop {} cannot both follow {} earlier run(s): a run adds at most one setup or one stop",
                            n.setup,
                            n.stop,
                            n.previous.len()
                        ),
                    ));
                }
            }
            (LocalizeMethod::Single, None) => {}
        }
        let ranged = |name: &str, x: f64, lo: f64, hi: f64, unit: &str| {
            if x.is_finite() && x > lo && x <= hi {
                Ok(())
            } else {
                Err(SiteError::new(
                    OutOfRange,
                    name,
                    format!("{name} {x} must be above {lo} and at most {hi} {unit}"),
                ))
            }
        };
        if let Some(m) = &self.monitor {
            check!(ranged("monitor.shift_mm", m.shift_mm, 0.0, 1000.0, "mm"));
            check!(ranged(
                "monitor.false_alarms_per_hour",
                m.false_alarms_per_hour,
                0.0,
                100.0,
                "an hour",
            ));
            check!(ranged("monitor.rate_hz", m.rate_hz, 0.0, 100.0, "Hz"));
            check!(ranged("monitor.at_rest_mm", m.at_rest_mm, 0.0, 100.0, "mm"));
            if !(1..=10_000).contains(&m.reference_samples) {
                found.push(SiteError::new(
                    OutOfRange,
                    "monitor.reference_samples",
                    format!(
                        "monitor.reference_samples {} must be 1 to 10000",
                        m.reference_samples
                    ),
                ));
            }
            // The numbers together: a false-alarm rate the rate cannot give is refused here,
            // before anything moves.
            if !refused(&found, "monitor") {
                check!(
                    tsloc_solver::shift::shift_threshold(&self.monitor_settings(None).test)
                        .map_err(|e| {
                            SiteError::new(
                                Inconsistent,
                                "monitor",
                                format!("monitor: {e} (false_alarms_per_hour against rate_hz)"),
                            )
                        },)
                );
            }
        }
        if let Some(l) = &self.localize {
            let sigma = |name: &str, x: f64, hi: f64, unit: &str| {
                if x.is_finite() && (0.0..=hi).contains(&x) {
                    Ok(())
                } else {
                    Err(SiteError::new(
                        OutOfRange,
                        name,
                        format!("{name} {x} must be 0 to {hi} {unit}"),
                    ))
                }
            };
            // A count in `lo..=hi`, its reason for the bounds said.
            let counted = |name: &str, n: usize, lo: usize, hi: usize, why: &str| {
                if (lo..=hi).contains(&n) {
                    Ok(())
                } else {
                    Err(SiteError::new(
                        OutOfRange,
                        name,
                        format!("{name} {n} must be {lo} to {hi}{why}"),
                    ))
                }
            };
            check!(counted(
                "localize.sweep_points",
                l.sweep_points,
                3,
                MAX_PLAN_POINTS,
                " (the planner's range)"
            ));
            check!(counted(
                "localize.max_sweeps",
                l.max_sweeps,
                1,
                MAX_SWEEPS,
                ""
            ));
            check!(counted(
                "localize.readings_at_rest",
                l.readings_at_rest,
                0,
                1000,
                ""
            ));
            check!(ranged("localize.rate_hz", l.rate_hz, 0.0, 100.0, "Hz"));
            check!(ranged(
                "localize.sample_sigma_mm",
                l.sample_sigma_mm,
                0.0,
                100.0,
                "mm"
            ));
            check!(ranged(
                "localize.timing_sigma_ms",
                l.timing_sigma_ms,
                0.0,
                1000.0,
                "ms"
            ));
            check!(sigma(
                "localize.angle_lag_sigma_ms",
                l.angle_lag_sigma_ms,
                1000.0,
                "ms"
            ));
            if let Some(line) = l.line_sigma_mm {
                check!(sigma("localize.line_sigma_mm", line, 1000.0, "mm"));
            }
            check!(sigma(
                "localize.prism_cyclic_sigma_mm",
                l.prism_cyclic_sigma_mm,
                100.0,
                "mm"
            ));
            check!(sigma(
                "localize.compliance_mrad_per_m",
                l.compliance_mrad_per_m,
                100.0,
                "mrad/m"
            ));
            check!(sigma(
                "localize.column_radius_m",
                l.column_radius_m,
                100.0,
                "m"
            ));
            check!(sigma(
                "localize.lock_min_range_m",
                l.lock_min_range_m,
                1000.0,
                "m"
            ));
            if let Some(budget) = l.sweep_time_budget_s {
                check!(ranged(
                    "localize.sweep_time_budget_s",
                    budget,
                    0.0,
                    3600.0,
                    "s"
                ));
            }
            if l.mode == LocalizeMode::Tracking {
                if self.task.method != LocalizeMethod::Single {
                    found.push(SiteError::new(
                        Inconsistent,
                        "localize.mode",
                        "localize.mode = \"tracking\" is for task.method = \"single\": a network run measures its points stopping",
                    ));
                }
                if self.robot.vendor == Vendor::Abb && self.robot.egm_port.is_none() {
                    found.push(SiteError::new(
                        Unsupported,
                        "localize.mode",
                        "localize.mode = \"tracking\" needs the controller's pose stream, which an ABB controller sends over EGM: set robot.egm_port (and tsloc_egm := TRUE in the RAPID server)",
                    ));
                }
            }
        }
        let w = self.robot.workspace;
        check!(finite("robot.workspace", &[w.h, w.r, w.z_min]));
        let r = &self.robot;
        if !refused(&found, "robot.workspace") {
            check!(
                self.envelope()
                    .check_motion(r.speed, r.acceleration)
                    .map_err(|e| {
                        let field = match e {
                            EnvelopeError::InvalidLimit { limit, .. } => match limit {
                                Limit::ReachCentre => "robot.workspace.h",
                                Limit::ReachRadius => "robot.workspace.r",
                                Limit::MinZ => "robot.workspace.z_min",
                                Limit::MaxSpeed => "robot.max_speed",
                                Limit::MaxAcceleration => "robot.max_acceleration",
                            },
                            EnvelopeError::Speed { .. } => "robot.speed",
                            EnvelopeError::Acceleration { .. } => "robot.acceleration",
                            _ => "robot.workspace.z_min",
                        };
                        SiteError::new(OutOfRange, field, format!("{field}: {e}"))
                    })
            );
        }
        if let Some(l) = self.localize
            && !refused(&found, "robot")
        {
            // Each against its limit, with the robot's own (checked above) for the other.
            let (speed, acceleration) = self.sweep_motion(&l);
            let envelope = self.envelope();
            for (key, checked) in [
                (
                    "localize.sweep_speed",
                    envelope.check_motion(speed, self.robot.acceleration),
                ),
                (
                    "localize.sweep_acceleration",
                    envelope.check_motion(self.robot.speed, acceleration),
                ),
            ] {
                if let Err(e @ (EnvelopeError::Speed { .. } | EnvelopeError::Acceleration { .. })) =
                    checked
                {
                    found.push(SiteError::new(OutOfRange, key, format!("{key}: {e}")));
                }
            }
        }
        found
    }

    /// The sweep's speed and acceleration: `[localize]`'s, or the robot's between points.
    fn sweep_motion(&self, l: &LocalizeSection) -> (f64, f64) {
        (
            l.sweep_speed.unwrap_or(self.robot.speed),
            l.sweep_acceleration.unwrap_or(self.robot.acceleration),
        )
    }

    /// Whether `tsloc localize` tracks the prism while the arm sweeps (`[localize] mode`).
    pub fn tracking(&self) -> bool {
        self.localize
            .is_some_and(|l| l.mode == LocalizeMode::Tracking)
    }

    /// How a sweep through `waypoints` (base frame, m) is made and fitted (`[localize]`, or
    /// its defaults): the instrument's tracking noise with the stated errors.
    pub fn sweep_settings(&self, waypoints: Vec<Vector3<f64>>) -> SweepSettings {
        let l = self.localize.unwrap_or_default();
        let (speed, acceleration) = self.sweep_motion(&l);
        SweepSettings {
            refine: true,
            waypoints,
            motion: Motion {
                speed,
                acceleration,
                settle: crate::procedures::SWEEP_SETTLE,
            },
            rate_hz: l.rate_hz,
            kinematic: l.kinematic(
                self.station.instrument.tracking_model(),
                self.task.point_sigma_mm,
            ),
            readings_at_rest: l.readings_at_rest,
        }
    }

    /// What the sweep planner plans for: `[localize]`'s waypoints, the sweep's motion and rate,
    /// LOCK's range, the column, and the fit [`Self::sweep_settings`] makes.
    pub fn sweep_design(&self) -> SweepDesign {
        let l = self.localize.unwrap_or_default();
        let (speed, acceleration) = self.sweep_motion(&l);
        l.sweep_design(
            speed,
            acceleration,
            l.kinematic(
                self.station.instrument.tracking_model(),
                self.task.point_sigma_mm,
            ),
        )
    }

    /// The instrument's noise with the task's point error.
    pub fn noise(&self) -> NoiseModel {
        NoiseModel::new(
            self.station.instrument.model(),
            self.task.point_sigma_mm * 1e-3,
        )
    }

    /// The aiming guess station ← base from the rough placement.
    pub fn guess(&self) -> Pose<Base, Station> {
        // Hz is clockwise from the station's +y: the base x axis is seen along
        // (sin Hz, cos Hz), a rotation about z by π/2 − Hz.
        let phi = std::f64::consts::FRAC_PI_2 - self.station.base_x_hz_deg.to_radians();
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), phi);
        Pose::new(r, -(r * v(&self.station.position_in_base)))
    }

    /// The procedure's settings.
    pub fn localize_settings(&self) -> LocalizeSettings {
        let w = self.robot.workspace;
        LocalizeSettings {
            workspace: Workspace {
                h: w.h,
                r: w.r,
                z_min: w.z_min,
            },
            targets: self.task.targets.iter().map(v).collect(),
            obstacles: self
                .task
                .obstacles
                .iter()
                .map(|b| Aabb::new(v(&b.min), v(&b.max)))
                .collect(),
            end_effector: None,
            plan_method: PlanMethod::TargetOptimal,
            method: Method::Ml,
            points: self.task.points,
            max_points: self.task.max_points,
            tolerance: self.task.tolerance_mm * 1e-3,
            gate: true,
            reuse_points: Vec::new(),
        }
    }

    /// How points are moved to and measured.
    pub fn measure_settings(&self) -> MeasureSettings {
        MeasureSettings {
            tool_orientation: self.robot.tool_orientation,
            motion: Motion {
                speed: self.robot.speed,
                acceleration: self.robot.acceleration,
                settle: Settle::default(),
            },
            initial_window: self.station.search_window_deg.to_radians(),
            refined_window: 0.5f64.to_radians(),
            distance_gate: 0.05,
            initial_distance_gate: 1.5,
            overlap: Overlap::default(),
        }
    }

    /// How `tsloc monitor` watches the base (`[monitor]`, or its defaults), for `duration`
    /// of host time (`None`: until stopped).
    pub fn monitor_settings(
        &self,
        duration: Option<tsloc_time::Duration>,
    ) -> crate::procedures::MonitorSettings {
        let m = self.monitor.unwrap_or_default();
        crate::procedures::MonitorSettings {
            test: tsloc_solver::shift::ShiftConfig {
                shift: m.shift_mm * 1e-3,
                false_alarms_per_hour: m.false_alarms_per_hour,
                rate_hz: m.rate_hz,
                reference: m.reference_samples,
            },
            on_shift: m.on_shift,
            duration,
            at_rest: m.at_rest_mm * 1e-3,
            tracking: self.station.instrument.tracking_model(),
            window: 0.5f64.to_radians(),
            relock_every: tsloc_time::Duration::from_secs(1),
        }
    }

    /// The safety envelope of the robot section.
    pub fn envelope(&self) -> SafetyEnvelope {
        let w = self.robot.workspace;
        SafetyEnvelope {
            reach_centre: [0.0, 0.0, w.h],
            reach_radius: w.r + 1e-3,
            min_z: w.z_min - 1e-3,
            max_speed: self.robot.max_speed,
            max_acceleration: self.robot.max_acceleration,
        }
    }
}

/// Checks the vendor's part of `[robot]`: a UR host, or an ABB URL and fingerprint that parse.
pub fn check_robot_section(r: &RobotSection) -> Result<(), SiteError> {
    match r.vendor {
        Vendor::Ur if r.host.trim().is_empty() => Err(SiteError::new(
            SiteErrorKind::BadAddress,
            "robot.host",
            "robot.host: the controller's host",
        )),
        Vendor::Ur => Ok(()),
        Vendor::Abb => abb_config(
            &r.host,
            &r.user,
            &r.password,
            r.fingerprint.as_deref(),
            r.egm_port,
            SafetyEnvelope::default(),
        )
        .map(|_| ())
        .map_err(|e| {
            // The URL, the fingerprint or the credentials: the section is what is known.
            SiteError::new(
                SiteErrorKind::BadAddress,
                "robot",
                format!("robot.host / robot.fingerprint: {e}"),
            )
        }),
    }
}
