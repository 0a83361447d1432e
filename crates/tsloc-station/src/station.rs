//! The `TotalStation` trait: what a localisation needs from any robotic total station, in SI
//! units, blocking, with explicit capabilities.

use tsloc_time::Instant;

/// What the instrument can do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Capabilities {
    /// Motorised: can aim.
    pub motorised: bool,
    /// Automatic target recognition: can fine-adjust onto a prism.
    pub atr: bool,
    /// Reflectorless distance measurement.
    pub reflectorless: bool,
    /// PowerSearch.
    pub power_search: bool,
}

/// A release.version.subversion triple.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Version {
    /// Release.
    pub release: i64,
    /// Version.
    pub version: i64,
    /// Subversion.
    pub subversion: i64,
}

/// Who the instrument is.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct InstrumentInfo {
    /// Instrument name as it reports it (e.g. `TS16 1" R500`), truncated to 48 bytes.
    pub name: heapless::String<48>,
    /// Serial number.
    pub serial: i64,
    /// Firmware version.
    pub firmware: Version,
    /// Protocol (GeoCOM) version.
    pub protocol: Version,
    /// The product family as the vendor names it (Leica: `TPS1200`, `Viva`, …); empty when the
    /// protocol does not tell.
    pub family: &'static str,
    /// Capabilities.
    pub capabilities: Capabilities,
}

impl InstrumentInfo {
    /// An instrument known only by name and serial (protocols without version or capability
    /// queries): versions zero, family unknown, no capabilities.
    pub fn named(name: heapless::String<48>, serial: i64) -> Self {
        Self {
            name,
            serial,
            firmware: Version::default(),
            protocol: Version::default(),
            family: "",
            capabilities: Capabilities::default(),
        }
    }
}

/// What the instrument should measure to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Target {
    /// A reflector.
    Prism(Reflector),
    /// No reflector.
    Reflectorless,
}

/// The kind of reflector measured to, whatever the vendor (each protocol maps these onto its
/// own codes and prism constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Reflector {
    /// A round prism (Leica GPR1; the constant of reference).
    Round,
    /// A mini prism.
    Mini,
    /// A reflective tape target.
    Tape,
    /// A 360° prism (Leica GRZ4), what a robot's end-effector carries.
    Prism360,
    /// A mini 360° prism (Leica GRZ101).
    Mini360,
    /// A vendor's own code, passed to the instrument as it is.
    Other(u8),
}

/// The angular window of an ATR fine-adjust or search, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SearchWindow {
    /// Horizontal half-width.
    pub hz: f64,
    /// Vertical half-width.
    pub v: f64,
}

/// How good a measurement is, whatever the protocol (GeoCOM maps its warnings 1283–1289 onto
/// these; a protocol without such codes reports `Full`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Quality {
    /// Fully corrected, accuracy guaranteed.
    Full,
    /// Not all corrections applied (e.g. not levelled); full data valid (GeoCOM 1283).
    NotFullyCorrected,
    /// Accuracy not guaranteed; full data valid (GeoCOM 1284).
    AccuracyNotGuaranteed,
    /// Angles valid, no distance (GeoCOM 1285, 1288, 1289).
    AnglesOnly,
}

/// One measurement: angles always, distance when the instrument had one.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Observation {
    /// Horizontal direction, radians.
    pub hz: f64,
    /// Zenith angle, radians.
    pub v: f64,
    /// Slope distance, metres; `None` when only angles were measured.
    pub sd: Option<f64>,
    /// The quality the instrument attached.
    pub quality: Quality,
    /// The instrument's own time stamp of the distance measurement, milliseconds on its clock
    /// (GeoCOM TMC_GetFullMeas, TPS1200 on); `None` where the protocol gives none.
    pub instrument_time_ms: Option<i64>,
    /// The host's clock when the reply arrived, milliseconds, from the clock given to the driver
    /// ([`HostClock`]); `None` without one.
    pub host_time_ms: Option<u64>,
}

/// What kind of failure a station error is, whatever the protocol: what generic code (the
/// procedures) acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FailureKind {
    /// No reply within the command's deadline.
    Timeout,
    /// The transport failed or closed, or the instrument's communication layer reported an
    /// error: the link is gone or unreliable.
    Link,
    /// A reply could not be read (malformed, overlong, wrong checksum).
    Garbled,
    /// The instrument refused the command with this code.
    Refused {
        /// The instrument's return or error code (0 when the protocol gives none).
        code: u16,
    },
    /// No target was found where one was searched for: a genuine miss.
    NoTarget,
    /// The instrument or protocol has no such command.
    Unsupported,
}

/// A station driver's error that tells its [`FailureKind`].
pub trait StationError: core::fmt::Display {
    /// The kind of failure.
    fn kind(&self) -> FailureKind;
}

/// The clock a shell time-stamps replies with and holds deadlines to: any `fn` giving the
/// current [`Instant`]. By convention the wall clock in Unix milliseconds
/// (`tsloc_time::host::unix_now`), so that [`Observation::host_time_ms`] is Unix time; the
/// deadlines then follow a step of the wall clock, the transport's own deadline does not.
pub type HostClock = fn() -> Instant;

/// `clock`'s current instant, or [`Instant::ZERO`] for a shell without one (whose exchange
/// then neither stamps replies nor holds deadlines to it).
pub(crate) fn read_clock(clock: Option<HostClock>) -> Instant {
    clock.map_or(Instant::ZERO, |clock| clock())
}

/// How a lock-capable instrument is following its prism (GeoCOM MOT_ReadLockStatus).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LockStatus {
    /// Not locked.
    LockedOut,
    /// Locked onto the prism.
    LockedIn,
    /// Lost it; predicting its motion.
    Prediction,
}

/// A robotic total station.
pub trait TotalStation {
    /// The driver's error, which tells its [`FailureKind`] (bound here once, as embedded-hal's
    /// `ErrorType` bounds its `Error`).
    type Error: StationError;
    /// Name, serial, firmware, generation, capabilities.
    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error>;
    /// Sets the target (prism type or reflectorless).
    fn set_target(&mut self, target: Target) -> Result<(), Self::Error>;
    /// Turns the telescope to Hz, V (radians); blocks until positioned.
    fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error>;
    /// ATR fine-adjust onto the prism within `window`.
    fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error>;
    /// Lock (track) the prism on or off: on, the instrument follows the prism it has just
    /// acquired as it moves.
    fn set_lock(&mut self, on: bool) -> Result<(), Self::Error>;
    /// Whether the instrument is following its prism now.
    fn lock_status(&mut self) -> Result<LockStatus, Self::Error>;
    /// Measures angles and distance once.
    fn measure(&mut self) -> Result<Observation, Self::Error>;
    /// Stops a running motion or measurement.
    fn abort(&mut self) -> Result<(), Self::Error>;
}

/// A robotic total station driven from async code (embassy and other async firmware, async
/// hosts): the same operations as [`TotalStation`], each a future.
#[cfg(feature = "async")]
#[allow(async_fn_in_trait)] // firmware executors are single-threaded; no `Send` bound wanted
pub trait AsyncTotalStation {
    /// The driver's error, which tells its [`FailureKind`].
    type Error: StationError;
    /// Name, serial, firmware, generation, capabilities.
    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error>;
    /// Sets the target (prism type or reflectorless).
    async fn set_target(&mut self, target: Target) -> Result<(), Self::Error>;
    /// Turns the telescope to Hz, V (radians); completes once positioned.
    async fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error>;
    /// ATR fine-adjust onto the prism within `window`.
    async fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error>;
    /// Lock (track) the prism on or off.
    async fn set_lock(&mut self, on: bool) -> Result<(), Self::Error>;
    /// Whether the instrument is following its prism now.
    async fn lock_status(&mut self) -> Result<LockStatus, Self::Error>;
    /// Measures angles and distance once.
    async fn measure(&mut self) -> Result<Observation, Self::Error>;
    /// Stops a running motion or measurement.
    async fn abort(&mut self) -> Result<(), Self::Error>;
}
