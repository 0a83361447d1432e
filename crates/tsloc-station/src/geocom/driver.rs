//! The GeoCOM driver: a short loop around the codec, generic over `embedded_io::{Read, Write}`.
//!
//! Every request carries a fresh transaction id; a reply with another id (a late answer to an
//! earlier, timed-out request) is drained, never taken as the answer. Lines that are not GeoCOM
//! replies (noise on the line, also before a reply on its line) are skipped. A transport read that fails with
//! `ErrorKind::TimedOut` is [`DriverError::Timeout`]; the driver stays usable afterwards.

use embedded_io::{Read, Write};

use crate::geocom::codes::{Quality, Severity, lookup, quality_of, severity};
use crate::geocom::reply::{Reply, ReplyError, ReplyErrorKind, Token, parse_reply};
use crate::geocom::request::{EncodeError, Framing, Param, Request, TransactionId, encode_request};
use crate::geocom::rpc::{rpc_info, supports};
use crate::link::{LineLink, LinkError, MAX_LINE, SetTimeout};
use crate::station::{
    Capabilities, Generation, HostClock, InstrumentInfo, LockStatus, Observation, SearchWindow,
    Target, TotalStation, Version,
};

/// Per-command read timeouts, milliseconds (positioning and search take seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Timeouts {
    /// Ordinary queries.
    pub default_ms: u32,
    /// Motorised positioning.
    pub positioning_ms: u32,
    /// ATR fine-adjust (the instrument's own limit is 5 s).
    pub fine_adjust_ms: u32,
    /// Distance measurement.
    pub measure_ms: u32,
}

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            default_ms: 3_000,
            positioning_ms: 30_000,
            fine_adjust_ms: 12_000,
            measure_ms: 15_000,
        }
    }
}

/// What went wrong talking GeoCOM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DriverError<E> {
    /// The transport failed.
    Io(E),
    /// No reply within the command's timeout.
    Timeout {
        /// The RPC waited for.
        rpc: u16,
    },
    /// The transport was closed.
    Closed,
    /// The request could not be encoded.
    Encode(EncodeError),
    /// A reply was malformed (what, and at which byte).
    Reply(ReplyError),
    /// A reply line was longer than [`MAX_LINE`].
    LineTooLong,
    /// The communication layer reported an error (COM_RC).
    Com {
        /// The RPC.
        rpc: u16,
        /// The COM return code.
        code: u16,
    },
    /// The instrument's generation does not have this RPC (checked before sending).
    Unsupported {
        /// The RPC.
        rpc: u16,
        /// The instrument's generation.
        generation: Generation,
    },
    /// The instrument refused the call (an error return code).
    Instrument {
        /// The RPC.
        rpc: u16,
        /// The return code.
        code: u16,
    },
}

/// The return codes that mean no prism was found where one was searched for.
const NO_TARGET_CODES: [u16; 4] = [
    517,  // ATA_NO_TARGETS
    8710, // AUT_NO_TARGET
    8711, // AUT_MULTIPLE_TARGETS
    8725, // AUT_NO_LOCK
];

impl<E: embedded_io::Error> crate::station::StationError for DriverError<E> {
    fn kind(&self) -> crate::station::FailureKind {
        use crate::station::FailureKind;
        match self {
            DriverError::Timeout { .. } => FailureKind::Timeout,
            DriverError::Io(_) | DriverError::Closed | DriverError::Com { .. } => FailureKind::Link,
            DriverError::Reply(_) | DriverError::LineTooLong => FailureKind::Garbled,
            DriverError::Encode(_) | DriverError::Unsupported { .. } => FailureKind::Unsupported,
            DriverError::Instrument { code, .. } if NO_TARGET_CODES.contains(code) => {
                FailureKind::NoTarget
            }
            DriverError::Instrument { code, .. } => FailureKind::Refused { code: *code },
        }
    }
}

impl<E: embedded_io::Error> core::fmt::Display for DriverError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = |code: u16| lookup(code).map_or("unknown code", |c| c.name);
        match self {
            DriverError::Io(e) => write!(
                f,
                "transport error: {}",
                crate::link::transport_error_text(e.kind())
            ),
            DriverError::Timeout { rpc } => write!(f, "no reply to RPC {rpc} within the timeout"),
            DriverError::Closed => write!(f, "transport closed"),
            DriverError::Encode(e) => write!(f, "{e}"),
            DriverError::Reply(e) => write!(f, "malformed reply: {e}"),
            DriverError::LineTooLong => write!(f, "reply line longer than {MAX_LINE} bytes"),
            DriverError::Com { rpc, code } => {
                write!(f, "RPC {rpc}: communication error {code} ({})", name(*code))
            }
            DriverError::Unsupported { rpc, generation } => write!(
                f,
                "RPC {rpc} ({}) does not exist on {generation:?} instruments",
                rpc_info(*rpc).map_or("unknown", |r| r.name)
            ),
            DriverError::Instrument { rpc, code } => {
                write!(f, "RPC {rpc}: instrument error {code} ({})", name(*code))
            }
        }
    }
}

impl<E: embedded_io::Error> core::error::Error for DriverError<E> {}

impl<E> DriverError<E> {
    fn from_link(e: LinkError<E>, rpc: u16) -> Self {
        match e {
            LinkError::Io(e) => DriverError::Io(e),
            LinkError::Timeout => DriverError::Timeout { rpc },
            LinkError::Closed => DriverError::Closed,
            LinkError::LineTooLong => DriverError::LineTooLong,
        }
    }
}

/// A GeoCOM instrument on a transport.
#[derive(Debug)]
pub struct GeoCom<T> {
    link: LineLink<T>,
    last_id: TransactionId,
    framing: Framing,
    timeouts: Timeouts,
    drained: u32,
    generation: Generation,
}

/// RPC numbers used by the driver.
pub mod rpc {
    /// COM_NullProc.
    pub const NULL_PROC: u16 = 0;
    /// COM_GetSWVersion.
    pub const GET_GEOCOM_VERSION: u16 = 110;
    /// CSV_GetInstrumentNo.
    pub const GET_INSTRUMENT_NO: u16 = 5003;
    /// CSV_GetInstrumentName.
    pub const GET_INSTRUMENT_NAME: u16 = 5004;
    /// CSV_GetSWVersion.
    pub const GET_FIRMWARE_VERSION: u16 = 5034;
    /// CSV_GetDeviceConfig.
    pub const GET_DEVICE_CONFIG: u16 = 5035;
    /// TMC_DoMeasure.
    pub const DO_MEASURE: u16 = 2008;
    /// TMC_GetSimpleMea.
    pub const GET_SIMPLE_MEA: u16 = 2108;
    /// COM_GetDoublePrecision.
    pub const GET_DOUBLE_PRECISION: u16 = 108;
    /// COM_SwitchOnTPS.
    pub const SWITCH_ON: u16 = 111;
    /// TMC_GetAngle5.
    pub const GET_ANGLE5: u16 = 2107;
    /// TMC_QuickDist.
    pub const QUICK_DIST: u16 = 2117;
    /// MOT_ReadLockStatus.
    pub const READ_LOCK_STATUS: u16 = 6021;
    /// AUT_SetTimeout.
    pub const SET_TIMEOUT: u16 = 9011;
    /// AUT_SetATRStatus (TPS1000 only).
    pub const SET_ATR_STATUS_TPS1000: u16 = 9018;
    /// AUT_ChangeFace.
    pub const CHANGE_FACE: u16 = 9028;
    /// AUT_Search.
    pub const SEARCH: u16 = 9029;
    /// AUT_PS_SearchWindow (TPS1200 on).
    pub const PS_SEARCH_WINDOW: u16 = 9052;
    /// AUS_SetUserAtrState (TPS1100 on).
    pub const SET_USER_ATR_STATE: u16 = 18005;
    /// TMC_GetFullMeas (TPS1200 on).
    pub const GET_FULL_MEAS: u16 = 2167;
    /// AUT_MakePositioning.
    pub const MAKE_POSITIONING: u16 = 9027;
    /// AUT_FineAdjust.
    pub const FINE_ADJUST: u16 = 9037;
    /// AUT_LockIn.
    pub const LOCK_IN: u16 = 9013;
    /// AUS_SetUserLockState (TPS1100 on).
    pub const SET_USER_LOCK_STATE: u16 = 18007;
    /// AUT_SetLockStatus (TPS1000 only).
    pub const SET_LOCK_STATUS_TPS1000: u16 = 9020;
    /// BAP_SetPrismType.
    pub const SET_PRISM_TYPE: u16 = 17008;
    /// BAP_SetTargetType.
    pub const SET_TARGET_TYPE: u16 = 17021;
}

impl<T, E> GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io` with the given framing and timeouts.
    pub fn new(io: T, framing: Framing, timeouts: Timeouts) -> Self {
        Self {
            link: LineLink::new(io),
            last_id: TransactionId::MAX_ID,
            framing,
            timeouts,
            drained: 0,
            generation: Generation::Unknown,
        }
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.link.into_inner()
    }

    /// The generation found by the last `identify` (unknown before): RPCs it lacks are refused
    /// before anything is sent.
    pub fn generation(&self) -> Generation {
        self.generation
    }

    /// Time-stamps every measurement with `clock` when its reply arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.link.set_clock(clock);
    }

    /// `preferred`, unless the RPC table says the identified generation lacks it (TPS1000's
    /// AUT_SetATRStatus / AUT_SetLockStatus stand in for the later AUS_* calls).
    fn rpc_or(&self, preferred: u16, fallback: u16) -> u16 {
        if supports(self.generation, preferred) == Some(false) {
            fallback
        } else {
            preferred
        }
    }

    /// Late replies with a stale transaction id dropped so far.
    pub fn drained(&self) -> u32 {
        self.drained
    }

    /// Sends one request and waits for its reply; `decode` reads the parameters whatever the
    /// return code, which is returned beside them. COM errors and error return codes are errors;
    /// warnings (with data) are not.
    pub fn call<R>(
        &mut self,
        rpc: u16,
        params: &[Param<'_>],
        timeout_ms: u32,
        decode: impl FnOnce(&Reply<'_>) -> Result<R, ReplyError>,
    ) -> Result<(u16, R), DriverError<E>> {
        if supports(self.generation, rpc) == Some(false) {
            return Err(DriverError::Unsupported {
                rpc,
                generation: self.generation,
            });
        }
        let id = self.last_id.next();
        self.last_id = id;
        let mut out = [0u8; 256];
        let request = Request {
            rpc,
            transaction: Some(id),
            params,
        };
        let n = encode_request(&request, &self.framing, &mut out).map_err(DriverError::Encode)?;
        self.link
            .send(out.get(..n).unwrap_or(&[]), timeout_ms)
            .map_err(|e| DriverError::from_link(e, rpc))?;
        loop {
            let line = self
                .link
                .read_line()
                .map_err(|e| DriverError::from_link(e, rpc))?;
            // Line noise before the reply on the same line (a glitch, XON/XOFF) is dropped: the
            // reply starts at its last `%R1P,`; errors count bytes from there.
            let Some(start) = line.windows(5).rposition(|w| w == b"%R1P,") else {
                continue; // noise
            };
            let reply = match parse_reply(line.get(start..).unwrap_or(&[])) {
                Ok(r) => r,
                Err(ReplyError {
                    kind: ReplyErrorKind::WrongPrefix,
                    ..
                }) => continue, // noise
                Err(e) => return Err(DriverError::Reply(e)),
            };
            if reply.transaction != id.get() {
                self.drained = self.drained.saturating_add(1);
                continue;
            }
            if reply.com_rc != 0 {
                return Err(DriverError::Com {
                    rpc,
                    code: reply.com_rc,
                });
            }
            let value = decode(&reply);
            return match severity(reply.rc) {
                Severity::Ok | Severity::Data(_) => {
                    value.map(|v| (reply.rc, v)).map_err(DriverError::Reply)
                }
                Severity::Retry | Severity::Error => Err(DriverError::Instrument {
                    rpc,
                    code: reply.rc,
                }),
            };
        }
    }

    fn simple(
        &mut self,
        rpc: u16,
        params: &[Param<'_>],
        timeout_ms: u32,
    ) -> Result<(), DriverError<E>> {
        self.call(rpc, params, timeout_ms, |_| Ok(())).map(|_| ())
    }

    fn version(&mut self, rpc: u16) -> Result<Version, DriverError<E>> {
        let t = self.timeouts.default_ms;
        self.call(rpc, &[], t, |r| {
            Ok(Version {
                release: r.param(0)?.long()?,
                version: r.param(1)?.long()?,
                subversion: r.param(2)?.long()?,
            })
        })
        .map(|(_, v)| v)
    }
}

/// Typed calls beyond the `TotalStation` trait, for tracking and set-up workflows.
impl<T, E> GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// COM_SwitchOnTPS in remote mode; "already on" (RC 5) counts as success.
    pub fn switch_on(&mut self) -> Result<(), DriverError<E>> {
        match self.simple(
            rpc::SWITCH_ON,
            &[Param::Long(1)],
            self.timeouts.positioning_ms,
        ) {
            Err(DriverError::Instrument { code: 5, .. }) => Ok(()),
            other => other,
        }
    }

    /// COM_GetDoublePrecision: the decimals the instrument writes doubles with; the driver
    /// encodes its own doubles with the same precision from then on.
    pub fn read_double_precision(&mut self) -> Result<u8, DriverError<E>> {
        let (_, digits) = self.call(
            rpc::GET_DOUBLE_PRECISION,
            &[],
            self.timeouts.default_ms,
            |r| r.param(0)?.long(),
        )?;
        let digits = u8::try_from(digits.clamp(0, 15)).unwrap_or(15);
        self.framing.double_digits = digits;
        Ok(digits)
    }

    /// AUT_Search: search for a prism in a window around the current direction (returns to the
    /// start if nothing is found; then [`DriverError::Instrument`] with AUT_NO_TARGET).
    pub fn search(&mut self, window: SearchWindow) -> Result<(), DriverError<E>> {
        let p = [
            Param::Double(window.hz),
            Param::Double(window.v),
            Param::Long(0),
        ];
        self.simple(rpc::SEARCH, &p, self.timeouts.positioning_ms)
    }

    /// AUT_PS_SearchWindow: PowerSearch in the configured window (TPS1200 on).
    pub fn power_search(&mut self) -> Result<(), DriverError<E>> {
        self.simple(rpc::PS_SEARCH_WINDOW, &[], self.timeouts.positioning_ms)
    }

    /// AUT_ChangeFace: turns the telescope to the other face.
    pub fn change_face(&mut self) -> Result<(), DriverError<E>> {
        let p = [Param::Long(0), Param::Long(0), Param::Long(0)];
        self.simple(rpc::CHANGE_FACE, &p, self.timeouts.positioning_ms)
    }

    /// AUS_SetUserAtrState (AUT_SetATRStatus on TPS1000).
    pub fn set_atr(&mut self, on: bool) -> Result<(), DriverError<E>> {
        let set = self.rpc_or(rpc::SET_USER_ATR_STATE, rpc::SET_ATR_STATUS_TPS1000);
        self.simple(set, &[Param::Long(i64::from(on))], self.timeouts.default_ms)
    }

    /// AUT_SetTimeout: the instrument's own positioning timeout per axis, seconds (7..60).
    pub fn set_positioning_timeout(&mut self, hz_s: f64, v_s: f64) -> Result<(), DriverError<E>> {
        let p = [
            Param::Double(hz_s.clamp(7.0, 60.0)),
            Param::Double(v_s.clamp(7.0, 60.0)),
        ];
        self.simple(rpc::SET_TIMEOUT, &p, self.timeouts.default_ms)
    }

    /// TMC_GetAngle5: Hz and V without a distance (radians), with the call's quality.
    pub fn angles(&mut self) -> Result<(f64, f64, Quality), DriverError<E>> {
        let (rc, (hz, v)) = self.call(
            rpc::GET_ANGLE5,
            &[Param::Long(1)],
            self.timeouts.default_ms,
            |r| Ok((r.param(0)?.double()?, r.param(1)?.double()?)),
        )?;
        let quality = quality_of(rc);
        Ok((hz, v, quality))
    }

    /// TMC_QuickDist: starts tracking and waits for a distance; Hz, V (radians), slope
    /// distance (metres).
    pub fn quick_distance(&mut self) -> Result<(f64, f64, f64), DriverError<E>> {
        let (_, v) = self.call(rpc::QUICK_DIST, &[], self.timeouts.measure_ms, |r| {
            Ok((
                r.param(0)?.double()?,
                r.param(1)?.double()?,
                r.param(2)?.double()?,
            ))
        })?;
        Ok(v)
    }
}

/// TMC_GetFullMeas's `dDistTime`, the instrument's time of the distance measurement in ms: a
/// double on the wire (GeoComPy types it float, DMPACK REAL64), written as an integer, a decimal
/// or with an exponent; rounded to whole milliseconds.
fn distance_time_ms(token: &Token<'_>) -> Result<i64, ReplyError> {
    let ms = token.double()?;
    if ms.abs() < 9.0e15 {
        Ok(libm::round(ms) as i64)
    } else {
        Err(ReplyError {
            kind: ReplyErrorKind::BadParameter,
            offset: token.offset,
        })
    }
}

/// The family from CSV_GetDeviceConfig's device class (GeoComPy's `DeviceClass` numbering).
pub fn generation_of(device_class: i64) -> Generation {
    match device_class {
        0..=8 => Generation::Tps1000,
        100..=103 => Generation::Tps1100,
        200..=203 => Generation::Tps1200,
        // 350: TDRA6000 (GeoComPy's CLASS_TDRA, 0.5"), built on the TS30 platform.
        300 | 301 | 350 => Generation::Ts30,
        500..=506 | 600..=604 | 650 | 651 => Generation::Viva,
        _ => Generation::Unknown,
    }
}

/// Capabilities from CSV_GetDeviceConfig's bitmask.
pub fn capabilities_of(mask: i64) -> Capabilities {
    Capabilities {
        motorised: mask & 0x4 != 0,
        atr: mask & 0x8 != 0,
        reflectorless: mask & 0x400 != 0,
        power_search: mask & 0x800 != 0,
    }
}

impl<T, E> TotalStation for GeoCom<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = DriverError<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        let t = self.timeouts.default_ms;
        let (_, name) = self.call(rpc::GET_INSTRUMENT_NAME, &[], t, |r| {
            let mut buf = [0u8; 128];
            let s = r.param(0)?.string(&mut buf)?;
            let mut name = heapless::String::<48>::new();
            for ch in s.chars() {
                if name.push(ch).is_err() {
                    break;
                }
            }
            Ok(name)
        })?;
        let (_, serial) = self.call(rpc::GET_INSTRUMENT_NO, &[], t, |r| r.param(0)?.long())?;
        let protocol = self.version(rpc::GET_GEOCOM_VERSION)?;
        let firmware = self.version(rpc::GET_FIRMWARE_VERSION)?;
        let (_, (class, mask)) = self.call(rpc::GET_DEVICE_CONFIG, &[], t, |r| {
            Ok((r.param(0)?.long()?, r.param(1)?.long()?))
        })?;
        self.generation = generation_of(class);
        Ok(InstrumentInfo {
            name,
            serial,
            firmware,
            protocol,
            generation: self.generation,
            capabilities: capabilities_of(mask),
        })
    }

    fn set_target(&mut self, target: Target) -> Result<(), Self::Error> {
        let t = self.timeouts.default_ms;
        match target {
            Target::Prism(kind) => {
                self.simple(rpc::SET_TARGET_TYPE, &[Param::Long(0)], t)?;
                self.simple(rpc::SET_PRISM_TYPE, &[Param::Long(i64::from(kind))], t)
            }
            Target::Reflectorless => self.simple(rpc::SET_TARGET_TYPE, &[Param::Long(1)], t),
        }
    }

    fn aim(&mut self, hz: f64, v: f64) -> Result<(), Self::Error> {
        // Hz, V, positioning mode 0 (normal), ATR mode 0 (position only), dummy 0.
        let p = [
            Param::Double(hz),
            Param::Double(v),
            Param::Long(0),
            Param::Long(0),
            Param::Long(0),
        ];
        self.simple(rpc::MAKE_POSITIONING, &p, self.timeouts.positioning_ms)
    }

    fn acquire(&mut self, window: SearchWindow) -> Result<(), Self::Error> {
        let p = [
            Param::Double(window.hz),
            Param::Double(window.v),
            Param::Long(0),
        ];
        self.simple(rpc::FINE_ADJUST, &p, self.timeouts.fine_adjust_ms)
    }

    fn set_lock(&mut self, on: bool) -> Result<(), Self::Error> {
        let t = self.timeouts.default_ms;
        let set = self.rpc_or(rpc::SET_USER_LOCK_STATE, rpc::SET_LOCK_STATUS_TPS1000);
        self.simple(set, &[Param::Long(i64::from(on))], t)?;
        if on {
            self.simple(rpc::LOCK_IN, &[], self.timeouts.fine_adjust_ms)
        } else {
            Ok(())
        }
    }

    /// MOT_ReadLockStatus: 0 locked out, 1 locked in, 2 prediction; any other value is read as
    /// locked out (never as locked).
    fn lock_status(&mut self) -> Result<LockStatus, Self::Error> {
        let (_, status) = self.call(rpc::READ_LOCK_STATUS, &[], self.timeouts.default_ms, |r| {
            r.param(0)?.long()
        })?;
        Ok(match status {
            1 => LockStatus::LockedIn,
            2 => LockStatus::Prediction,
            _ => LockStatus::LockedOut,
        })
    }

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        let t = self.timeouts.measure_ms;
        // TMC_DoMeasure(TMC_DEF_DIST = 1, TMC_AUTO_INC = 1), then TMC_GetSimpleMea(wait, TMC_AUTO_INC).
        self.simple(rpc::DO_MEASURE, &[Param::Long(1), Param::Long(1)], t)?;
        let wait = i64::from(t.saturating_sub(1000));
        let params = [Param::Long(wait), Param::Long(1)];
        // TMC_GetFullMeas (TPS1200 on) adds the instrument's time stamp of the distance.
        let full = supports(self.generation, rpc::GET_FULL_MEAS) == Some(true);
        let (rc, (hz, v, sd, instrument_time_ms)) = if full {
            self.call(rpc::GET_FULL_MEAS, &params, t, |r| {
                Ok((
                    r.param(0)?.double()?,
                    r.param(1)?.double()?,
                    r.param(6)?.double()?,
                    Some(distance_time_ms(&r.param(7)?)?),
                ))
            })?
        } else {
            self.call(rpc::GET_SIMPLE_MEA, &params, t, |r| {
                Ok((
                    r.param(0)?.double()?,
                    r.param(1)?.double()?,
                    r.param(2)?.double()?,
                    None,
                ))
            })?
        };
        let quality = quality_of(rc);
        // An angles-only result never carries a (stale) distance or its time.
        let angles_only = quality == Quality::AnglesOnly;
        Ok(Observation {
            hz,
            v,
            sd: (!angles_only).then_some(sd),
            quality,
            instrument_time_ms: instrument_time_ms.filter(|_| !angles_only),
            host_time_ms: self.link.line_time(),
        })
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        // TMC_DoMeasure(TMC_STOP = 0) stops a running measurement program (TMC_CLEAR = 3 only
        // clears the data; GeoComPy's TMC_MEASURE_PRG).
        self.simple(
            rpc::DO_MEASURE,
            &[Param::Long(0), Param::Long(1)],
            self.timeouts.default_ms,
        )
    }
}
