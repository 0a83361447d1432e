//! One total station, whatever its protocol: the GeoCOM, GSI Online, Sokkia SET or a described
//! instrument's driver (Topcon GTS, or a description file's) on any
//! transport (a host port, a recorder around one), behind one [`TotalStation`] — the one way
//! `tsloc localize`, `tsloc demo` and `tsloc station` open an instrument.

use std::time::Duration;

use tsloc_station::described::{Described, Description, Invalid};
use tsloc_station::geocom::{DriverError, Framing, GeoCom, Timeouts};
use tsloc_station::gsi::{GsiOnline, OnlineTimeouts};
use tsloc_station::host::{Explain, HostPort, SerialSettings};
use tsloc_station::sokkia::SokkiaSet;
use tsloc_station::station::HostClock;
use tsloc_station::tracking::TrackingStation;
use tsloc_station::{
    FailureKind, InstrumentInfo, LockStatus, Observation, ProtocolError, SearchWindow, SetTimeout,
    StationError, Target, TotalStation,
};

use crate::choice::Protocol;

/// How to talk to the instrument.
#[derive(Debug, Clone, Copy)]
pub struct StationSettings {
    /// The protocol.
    pub protocol: Protocol,
    /// The ordinary command timeout, ms (`None`: each driver's default).
    pub timeout_ms: Option<u32>,
    /// GeoCOM: send a line feed before each request (clears a half-received line on the
    /// instrument after a dropped connection).
    pub leading_lf: bool,
    /// Time-stamp every measurement on this host clock.
    pub clock: Option<HostClock>,
}

impl StationSettings {
    /// `protocol` with its drivers' defaults: no leading line feed, no clock.
    pub const fn new(protocol: Protocol) -> Self {
        Self {
            protocol,
            timeout_ms: None,
            leading_lf: false,
            clock: None,
        }
    }
}

/// The instrument, by protocol.
#[derive(Debug)]
pub enum StationDriver<T> {
    /// Leica GeoCOM.
    Geocom(GeoCom<T>),
    /// Leica GSI Online.
    Gsi(GsiOnline<T>),
    /// Sokkia SET.
    Sokkia(SokkiaSet<T>),
    /// A described instrument (Topcon GTS, a description file's).
    Described(Described<T>),
}

/// A station driver's error, by protocol family.
#[derive(Debug)]
pub enum StationFailure<E> {
    /// GeoCOM.
    Geocom(DriverError<E>),
    /// A line protocol (GSI Online, Sokkia SET).
    Line(ProtocolError<E>),
}

impl<E: embedded_io::Error> StationError for StationFailure<E> {
    fn kind(&self) -> FailureKind {
        match self {
            StationFailure::Geocom(e) => e.kind(),
            StationFailure::Line(e) => e.kind(),
        }
    }
}

impl<E: embedded_io::Error> std::fmt::Display for StationFailure<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StationFailure::Geocom(e) => write!(f, "{e}"),
            StationFailure::Line(e) => write!(f, "{e}"),
        }
    }
}

impl<E: embedded_io::Error + std::fmt::Debug> std::error::Error for StationFailure<E> {}

impl Explain for StationFailure<std::io::Error> {
    fn explain(&self) -> String {
        match self {
            StationFailure::Geocom(e) => e.explain(),
            StationFailure::Line(e) => e.explain(),
        }
    }
}

impl<T, E> StationDriver<T>
where
    T: embedded_io::Read<Error = E> + embedded_io::Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// The driver of `settings.protocol` on `io`.
    pub fn new(io: T, settings: &StationSettings) -> Self {
        match settings.protocol {
            Protocol::Geocom => {
                let timeouts = Timeouts {
                    default_ms: settings
                        .timeout_ms
                        .unwrap_or(Timeouts::default().default_ms),
                    ..Timeouts::default()
                };
                let framing = Framing {
                    leading_lf: settings.leading_lf,
                    ..Framing::default()
                };
                let mut d = GeoCom::new(io, framing, timeouts);
                if let Some(clock) = settings.clock {
                    d.set_clock(clock);
                }
                StationDriver::Geocom(d)
            }
            Protocol::Gsi => {
                let timeouts = OnlineTimeouts {
                    default_ms: settings
                        .timeout_ms
                        .unwrap_or(OnlineTimeouts::default().default_ms),
                    ..OnlineTimeouts::default()
                };
                let mut d = GsiOnline::new(io, timeouts);
                if let Some(clock) = settings.clock {
                    d.set_clock(clock);
                }
                StationDriver::Gsi(d)
            }
            Protocol::Sokkia => {
                // A Sokkia measurement takes seconds: never under 10 s.
                let ms = settings.timeout_ms.unwrap_or(0).max(10_000);
                let mut d = SokkiaSet::new(io, ms);
                if let Some(clock) = settings.clock {
                    d.set_clock(clock);
                }
                StationDriver::Sokkia(d)
            }
            Protocol::Topcon => {
                let mut d = Described::topcon_gts(io);
                Self::configure(&mut d, settings);
                StationDriver::Described(d)
            }
        }
    }

    /// A described instrument's measurement waits its description's timeout, or
    /// `settings.timeout_ms` when longer; its records are stamped with `settings.clock`.
    fn configure(d: &mut Described<T>, settings: &StationSettings) {
        let timeout = d
            .description()
            .measure
            .timeout_ms
            .max(settings.timeout_ms.unwrap_or(0));
        d.set_measure_timeout_ms(timeout);
        if let Some(clock) = settings.clock {
            d.set_clock(clock);
        }
    }

    /// The generic driver of `description` on `io` (its measurement waits at least its own
    /// timeout, or `settings.timeout_ms` when longer); an invalid description is refused with
    /// the transport given back.
    pub fn described(
        io: T,
        description: Description,
        settings: &StationSettings,
    ) -> Result<Self, (Invalid, T)> {
        let mut d = Described::new(io, description)?;
        Self::configure(&mut d, settings);
        Ok(StationDriver::Described(d))
    }
}

impl StationDriver<HostPort> {
    /// Opens `port` (a serial device or `tcp:HOST:PORT`) with `serial` and `open_timeout` for
    /// the port itself, the driver of `settings.protocol` on it.
    pub fn open(
        port: &str,
        serial: &SerialSettings,
        open_timeout: Duration,
        settings: &StationSettings,
    ) -> std::io::Result<Self> {
        Ok(Self::new(
            HostPort::open(port, serial, open_timeout)?,
            settings,
        ))
    }
}

/// Runs `$call` on whichever driver it is, its error wrapped by family.
macro_rules! dispatch {
    ($self:ident, $d:ident => $call:expr) => {
        match $self {
            StationDriver::Geocom($d) => $call.map_err(StationFailure::Geocom),
            StationDriver::Gsi($d) => $call.map_err(StationFailure::Line),
            StationDriver::Sokkia($d) => $call.map_err(StationFailure::Line),
            StationDriver::Described($d) => $call.map_err(StationFailure::Line),
        }
    };
}

impl<T, E> TotalStation for StationDriver<T>
where
    T: embedded_io::Read<Error = E> + embedded_io::Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = StationFailure<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        dispatch!(self, d => d.identify())
    }

    fn set_target(&mut self, target: Target) -> Result<(), Self::Error> {
        dispatch!(self, d => d.set_target(target))
    }

    fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error> {
        dispatch!(self, d => d.aim(hz, v))
    }

    fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error> {
        dispatch!(self, d => d.acquire(window))
    }

    fn set_lock(&mut self, on: bool) -> Result<(), Self::Error> {
        dispatch!(self, d => d.set_lock(on))
    }

    fn lock_status(&mut self) -> Result<LockStatus, Self::Error> {
        dispatch!(self, d => d.lock_status())
    }

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        dispatch!(self, d => d.measure())
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        dispatch!(self, d => d.abort())
    }
}

/// Tracking with the GeoCOM driver; GSI Online and Sokkia SET have no tracking programme and
/// refuse it with `ProtocolError::Unsupported`.
impl<T, E> TrackingStation for StationDriver<T>
where
    T: embedded_io::Read<Error = E> + embedded_io::Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    fn start_tracking(&mut self) -> Result<(), Self::Error> {
        self.tracking(|d| d.start_tracking())
    }

    fn tracking_reading(&mut self) -> Result<Observation, Self::Error> {
        self.tracking(|d| d.tracking_reading())
    }

    fn stop_tracking(&mut self) -> Result<(), Self::Error> {
        self.tracking(|d| d.stop_tracking())
    }
}

impl<T, E> StationDriver<T>
where
    T: embedded_io::Read<Error = E> + embedded_io::Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// Runs a tracking call on the GeoCOM driver; the line protocols refuse it.
    fn tracking<R>(
        &mut self,
        call: impl FnOnce(&mut GeoCom<T>) -> Result<R, DriverError<E>>,
    ) -> Result<R, StationFailure<E>> {
        match self {
            StationDriver::Geocom(d) => call(d).map_err(StationFailure::Geocom),
            StationDriver::Gsi(_) | StationDriver::Sokkia(_) | StationDriver::Described(_) => {
                Err(StationFailure::Line(ProtocolError::Unsupported {
                    operation: "track a moving prism",
                }))
            }
        }
    }
}
