//! Every GeoCOM operation the drivers offer, as a [`Sequence`] of calls: written once, run by
//! the blocking and the async shell alike.

use crate::geocom::codes::{AUT_NOT_ENABLED, Quality, quality_of};
use crate::geocom::exchange::{Call, Exchange, Sequence, Wait};
use crate::geocom::reply::{Reply, ReplyError, ReplyErrorKind, Token};
use crate::geocom::request::Param;
use crate::geocom::rpc::{Generation, supports};
use crate::station::{
    Capabilities, InstrumentInfo, LockStatus, Observation, Reflector, SearchWindow, Target, Version,
};

/// RPC numbers used by the drivers.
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

/// Parameters a [`Single`] owns or borrows.
pub trait Params {
    /// The parameters.
    fn as_params(&self) -> &[Param<'_>];
}

impl<const N: usize> Params for [Param<'static>; N] {
    fn as_params(&self) -> &[Param<'_>] {
        self
    }
}

impl<'p> Params for &'p [Param<'p>] {
    fn as_params(&self) -> &[Param<'_>] {
        self
    }
}

/// One call whose reply `decode` reads; gives the return code beside the value.
#[derive(Debug)]
pub struct Single<P, F, R> {
    rpc: u16,
    params: P,
    wait: Wait,
    success_codes: &'static [u16],
    decode: Option<F>,
    value: Option<(u16, R)>,
}

/// A call of `rpc` with `params`, its reply read by `decode`.
pub fn single<P, F, R>(rpc: u16, params: P, wait: Wait, decode: F) -> Single<P, F, R>
where
    P: Params,
    F: FnOnce(&Reply<'_>) -> Result<R, ReplyError>,
{
    Single {
        rpc,
        params,
        wait,
        success_codes: &[],
        decode: Some(decode),
        value: None,
    }
}

/// The decoder of a reply whose parameters do not matter.
pub type Ignore = fn(&Reply<'_>) -> Result<(), ReplyError>;

/// A call of `rpc` with `params` whose reply carries nothing of interest.
pub fn simple<P: Params>(rpc: u16, params: P, wait: Wait) -> Single<P, Ignore, ()> {
    single(rpc, params, wait, |_| Ok(()))
}

impl<P, F, R> Sequence for Single<P, F, R>
where
    P: Params,
    F: FnOnce(&Reply<'_>) -> Result<R, ReplyError>,
{
    type Output = (u16, R);

    fn next_call(&mut self, _exchange: &Exchange) -> Option<Call<'_>> {
        self.decode.is_some().then(|| Call {
            sets_atr: None,
            rpc: self.rpc,
            params: self.params.as_params(),
            wait: self.wait,
            success_codes: self.success_codes,
        })
    }

    fn accept(&mut self, rc: u16, reply: &Reply<'_>) -> Result<(), ReplyError> {
        if let Some(decode) = self.decode.take() {
            self.value = Some((rc, decode(reply)?));
        }
        Ok(())
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(u16, R), ReplyError> {
        self.value.ok_or(ReplyError {
            kind: ReplyErrorKind::MissingParameter,
            offset: 0,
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

fn version(r: &Reply<'_>) -> Result<Version, ReplyError> {
    Ok(Version {
        release: r.param(0)?.long()?,
        version: r.param(1)?.long()?,
        subversion: r.param(2)?.long()?,
    })
}

/// Identification: name, serial, GeoCOM and firmware versions, device class and capabilities;
/// the exchange takes the generation found.
#[derive(Debug, Clone)]
pub struct Identify {
    step: u8,
    generation: Generation,
    info: InstrumentInfo,
}

/// See [`Identify`].
pub fn identify() -> Identify {
    Identify {
        step: 0,
        generation: Generation::Unknown,
        info: InstrumentInfo::named(heapless::String::new(), 0),
    }
}

impl Sequence for Identify {
    type Output = InstrumentInfo;

    fn next_call(&mut self, _exchange: &Exchange) -> Option<Call<'_>> {
        let rpc = match self.step {
            0 => rpc::GET_INSTRUMENT_NAME,
            1 => rpc::GET_INSTRUMENT_NO,
            2 => rpc::GET_GEOCOM_VERSION,
            3 => rpc::GET_FIRMWARE_VERSION,
            4 => rpc::GET_DEVICE_CONFIG,
            _ => return None,
        };
        Some(Call::new(rpc, &[], Wait::Default))
    }

    fn accept(&mut self, _rc: u16, r: &Reply<'_>) -> Result<(), ReplyError> {
        match self.step {
            0 => {
                let mut buf = [0u8; 128];
                let name = r.param(0)?.string(&mut buf)?;
                self.info.name.clear();
                for ch in name.chars() {
                    if self.info.name.push(ch).is_err() {
                        break;
                    }
                }
            }
            1 => self.info.serial = r.param(0)?.long()?,
            2 => self.info.protocol = version(r)?,
            3 => self.info.firmware = version(r)?,
            _ => {
                self.generation = generation_of(r.param(0)?.long()?);
                self.info.family = self.generation.name();
                self.info.capabilities = capabilities_of(r.param(1)?.long()?);
            }
        }
        self.step += 1;
        Ok(())
    }

    fn finish(self, exchange: &mut Exchange) -> Result<InstrumentInfo, ReplyError> {
        exchange.set_generation(self.generation);
        // Identified again, the instrument may have been restarted or its mode changed.
        exchange.forget_atr();
        Ok(self.info)
    }
}

/// TMC_GetFullMeas's `dDistTime`, the instrument's time of the distance measurement in ms: a
/// double on the wire (GeoComPy types it float, DMPACK REAL64), written as an integer, a decimal
/// or with an exponent; rounded to whole milliseconds.
pub(crate) fn distance_time_ms(token: &Token<'_>) -> Result<i64, ReplyError> {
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

/// A distance measurement: TMC_DoMeasure(TMC_DEF_DIST = 1, TMC_AUTO_INC = 1), then
/// TMC_GetFullMeas (TPS1200 on, with the instrument's time of the distance) or
/// TMC_GetSimpleMea, waiting up to a second less than the measurement timeout.
#[derive(Debug, Clone)]
pub struct Measure {
    step: u8,
    full: bool,
    full_only: bool,
    params: [Param<'static>; 2],
    rc: u16,
    hz: f64,
    v: f64,
    sd: f64,
    instrument_time_ms: Option<i64>,
}

/// See [`Measure`]; `measure_timeout_ms` is the driver's measurement timeout.
pub fn measure(measure_timeout_ms: u32) -> Measure {
    let wait = i64::from(measure_timeout_ms.saturating_sub(1000));
    Measure {
        step: 0,
        full: false,
        full_only: false,
        params: [Param::Long(wait), Param::Long(1)],
        rc: 0,
        hz: 0.0,
        v: 0.0,
        sd: 0.0,
        instrument_time_ms: None,
    }
}

/// The latest measurement of a running distance programme (tracking): TMC_GetFullMeas alone,
/// without starting a measurement, waiting at most `wait_ms` for a distance; read as
/// [`Measure`] reads it (angles only come without a distance or a time).
pub fn latest_full_measurement(wait_ms: u32) -> Measure {
    Measure {
        step: 1,
        full: true,
        full_only: true,
        params: [Param::Long(i64::from(wait_ms)), Param::Long(1)],
        rc: 0,
        hz: 0.0,
        v: 0.0,
        sd: 0.0,
        instrument_time_ms: None,
    }
}

impl Sequence for Measure {
    type Output = Observation;

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        const DEFAULT_DISTANCE: [Param<'static>; 2] = [Param::Long(1), Param::Long(1)];
        match self.step {
            0 => Some(Call::new(rpc::DO_MEASURE, &DEFAULT_DISTANCE, Wait::Measure)),
            1 => {
                self.full = self.full_only
                    || supports(exchange.generation(), rpc::GET_FULL_MEAS) == Some(true);
                let rpc = if self.full {
                    rpc::GET_FULL_MEAS
                } else {
                    rpc::GET_SIMPLE_MEA
                };
                Some(Call::new(rpc, &self.params, Wait::Measure))
            }
            _ => None,
        }
    }

    fn accept(&mut self, rc: u16, r: &Reply<'_>) -> Result<(), ReplyError> {
        if self.step == 1 {
            self.rc = rc;
            self.hz = r.param(0)?.double()?;
            self.v = r.param(1)?.double()?;
            // GetFullMeas: Hz, V, accuracy, cross and length incline, their accuracy, slope
            // distance, distance time; GetSimpleMea: Hz, V, slope distance.
            if self.full {
                self.sd = r.param(6)?.double()?;
                self.instrument_time_ms = Some(distance_time_ms(&r.param(7)?)?);
            } else {
                self.sd = r.param(2)?.double()?;
            }
        }
        self.step += 1;
        Ok(())
    }

    fn finish(self, exchange: &mut Exchange) -> Result<Observation, ReplyError> {
        let quality = quality_of(self.rc);
        // An angles-only result never carries a (stale) distance or its time.
        let angles_only = quality == Quality::AnglesOnly;
        Ok(Observation {
            hz: self.hz,
            v: self.v,
            sd: (!angles_only).then_some(self.sd),
            quality,
            instrument_time_ms: self.instrument_time_ms.filter(|_| !angles_only),
            host_time_ms: exchange.reply_time().map(tsloc_time::Instant::as_millis),
        })
    }
}

/// Leica's BAP_PRISMTYPE of a reflector (DMPACK, GeoComPy and JGeoCOM agree): 0 round, 1 mini,
/// 2 tape, 3 360°, 7 mini 360°.
pub const fn prism_type(reflector: Reflector) -> u8 {
    match reflector {
        Reflector::Round => 0,
        Reflector::Mini => 1,
        Reflector::Tape => 2,
        Reflector::Prism360 => 3,
        Reflector::Mini360 => 7,
        Reflector::Other(code) => code,
    }
}

/// The target: BAP_SetTargetType (0 prism, 1 reflectorless), then BAP_SetPrismType for a
/// prism.
#[derive(Debug, Clone)]
pub struct SetTarget {
    step: u8,
    params: [Param<'static>; 1],
    prism: Option<[Param<'static>; 1]>,
}

/// See [`SetTarget`].
pub fn set_target(target: Target) -> SetTarget {
    match target {
        Target::Prism(kind) => SetTarget {
            step: 0,
            params: [Param::Long(0)],
            prism: Some([Param::Long(i64::from(prism_type(kind)))]),
        },
        Target::Reflectorless => SetTarget {
            step: 0,
            params: [Param::Long(1)],
            prism: None,
        },
    }
}

impl Sequence for SetTarget {
    type Output = ();

    fn next_call(&mut self, _exchange: &Exchange) -> Option<Call<'_>> {
        match (self.step, &self.prism) {
            (0, _) => Some(Call::new(rpc::SET_TARGET_TYPE, &self.params, Wait::Default)),
            (1, Some(prism)) => Some(Call::new(rpc::SET_PRISM_TYPE, prism, Wait::Default)),
            _ => None,
        }
    }

    fn accept(&mut self, _rc: u16, _reply: &Reply<'_>) -> Result<(), ReplyError> {
        self.step += 1;
        Ok(())
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}

/// The LOCK mode: AUS_SetUserLockState (AUT_SetLockStatus on TPS1000), then AUT_LockIn when
/// switching it on.
#[derive(Debug, Clone)]
pub struct SetLock {
    step: u8,
    params: [Param<'static>; 1],
    on: bool,
}

/// See [`SetLock`].
pub fn set_lock(on: bool) -> SetLock {
    SetLock {
        step: 0,
        params: [Param::Long(i64::from(on))],
        on,
    }
}

impl Sequence for SetLock {
    type Output = ();

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        match self.step {
            0 => Some(
                Call::new(
                    exchange.rpc_or(rpc::SET_USER_LOCK_STATE, rpc::SET_LOCK_STATUS_TPS1000),
                    &self.params,
                    Wait::Default,
                )
                // LOCK includes the ATR; once it is off, the next aim switches ATR on again.
                .setting_atr(self.on),
            ),
            1 if self.on => Some(Call::new(rpc::LOCK_IN, &[], Wait::FineAdjust)),
            _ => None,
        }
    }

    fn accept(&mut self, _rc: u16, _reply: &Reply<'_>) -> Result<(), ReplyError> {
        self.step += 1;
        Ok(())
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}

/// AUT_MakePositioning to Hz, V (radians): positioning mode 0 (normal), ATR mode 0 (position
/// only), dummy 0.
pub fn aim(hz: f64, v: f64) -> Single<[Param<'static>; 5], Ignore, ()> {
    let p = [
        Param::Double(hz),
        Param::Double(v),
        Param::Long(0),
        Param::Long(0),
        Param::Long(0),
    ];
    simple(rpc::MAKE_POSITIONING, p, Wait::Positioning)
}

/// A search window's half-widths and the dummy 0 that AUT_FineAdjust and AUT_Search take.
fn window_params(window: SearchWindow) -> [Param<'static>; 3] {
    [
        Param::Double(window.hz),
        Param::Double(window.v),
        Param::Long(0),
    ]
}

/// An ATR call (AUT_FineAdjust, AUT_Search) in a search window, the ATR switched on first
/// unless the exchange knows it is on: an instrument starts in whatever mode its last user left
/// it, and refuses these calls with AUT_NOT_ENABLED while neither ATR nor LOCK is on (GeoComPy
/// `geo/aut.py`, `geo/aus.py`). Switching ATR on while LOCK is on would end the LOCK mode, so it
/// is sent only when the exchange has not seen either switched on. An AUT_NOT_ENABLED reply
/// (the mode switched off behind the driver's back) switches it on and tries once more.
#[derive(Debug, Clone)]
pub struct Aimed {
    rpc: u16,
    wait: Wait,
    window: [Param<'static>; 3],
    /// The last call made was the ATR's switch (the exchange records the mode it set).
    switching: bool,
    retried: bool,
    done: bool,
}

/// The ATR call `rpc` in `window`, see [`Aimed`].
fn aimed(rpc: u16, window: SearchWindow, wait: Wait) -> Aimed {
    Aimed {
        rpc,
        wait,
        window: window_params(window),
        switching: false,
        retried: false,
        done: false,
    }
}

/// AUS_SetUserAtrState (AUT_SetATRStatus on TPS1000) with `params` (`[Long(0 | 1)]`),
/// recorded by the exchange as switching the ATR `on`.
fn atr_call<'a>(exchange: &Exchange, params: &'a [Param<'a>], on: bool) -> Call<'a> {
    Call::new(
        exchange.rpc_or(rpc::SET_USER_ATR_STATE, rpc::SET_ATR_STATUS_TPS1000),
        params,
        Wait::Default,
    )
    .setting_atr(on)
}

/// ATR on, as [`atr_call`] takes it.
const ATR_ON: [Param<'static>; 1] = [Param::Long(1)];

/// AUT_FineAdjust within the search window (see [`Aimed`]).
pub fn acquire(window: SearchWindow) -> Aimed {
    aimed(rpc::FINE_ADJUST, window, Wait::FineAdjust)
}

/// AUT_Search in a window around the current direction (see [`Aimed`]).
pub fn search(window: SearchWindow) -> Aimed {
    aimed(rpc::SEARCH, window, Wait::Positioning)
}

impl Sequence for Aimed {
    type Output = ();

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        if self.done {
            return None;
        }
        // Off as far as the exchange knows (never seen on, or refused since): switch it on.
        self.switching = !exchange.atr_enabled();
        if self.switching {
            return Some(atr_call(exchange, &ATR_ON, true));
        }
        let mut call = Call::new(self.rpc, &self.window, self.wait);
        if !self.retried {
            call.success_codes = &[AUT_NOT_ENABLED];
        }
        Some(call)
    }

    fn accept(&mut self, rc: u16, _reply: &Reply<'_>) -> Result<(), ReplyError> {
        if self.switching {
            return Ok(());
        }
        if rc == AUT_NOT_ENABLED {
            // The exchange forgot the ATR on this reply: it is switched on, then once more.
            self.retried = true;
        } else {
            self.done = true;
        }
        Ok(())
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}

/// The decoder of MOT_ReadLockStatus.
pub type LockDecoder = fn(&Reply<'_>) -> Result<LockStatus, ReplyError>;

/// MOT_ReadLockStatus: 0 locked out, 1 locked in, 2 prediction; any other value is read as
/// locked out (never as locked).
pub fn lock_status() -> Single<[Param<'static>; 0], LockDecoder, LockStatus> {
    single(rpc::READ_LOCK_STATUS, [], Wait::Default, |r| {
        Ok(match r.param(0)?.long()? {
            1 => LockStatus::LockedIn,
            2 => LockStatus::Prediction,
            _ => LockStatus::LockedOut,
        })
    })
}

/// TMC_DoMeasure(TMC_STOP = 0): stops a running measurement program (TMC_CLEAR = 3 only
/// clears the data; GeoComPy's TMC_MEASURE_PRG).
pub fn abort() -> Single<[Param<'static>; 2], Ignore, ()> {
    simple(
        rpc::DO_MEASURE,
        [Param::Long(0), Param::Long(1)],
        Wait::Default,
    )
}

/// COM_SwitchOnTPS in remote mode; "already on" (RC 5) counts as success.
pub fn switch_on() -> Single<[Param<'static>; 1], Ignore, ()> {
    let mut call = simple(rpc::SWITCH_ON, [Param::Long(1)], Wait::Positioning);
    call.success_codes = &[5];
    call
}

/// AUT_ChangeFace: turns the telescope to the other face.
pub fn change_face() -> Single<[Param<'static>; 3], Ignore, ()> {
    let p = [Param::Long(0), Param::Long(0), Param::Long(0)];
    simple(rpc::CHANGE_FACE, p, Wait::Positioning)
}

/// COM_GetDoublePrecision; the exchange encodes its own doubles with the same precision from
/// then on.
#[derive(Debug, Clone, Default)]
pub struct DoublePrecision {
    digits: Option<u8>,
}

/// See [`DoublePrecision`].
pub fn double_precision() -> DoublePrecision {
    DoublePrecision::default()
}

impl Sequence for DoublePrecision {
    type Output = u8;

    fn next_call(&mut self, _exchange: &Exchange) -> Option<Call<'_>> {
        self.digits
            .is_none()
            .then(|| Call::new(rpc::GET_DOUBLE_PRECISION, &[], Wait::Default))
    }

    fn accept(&mut self, _rc: u16, r: &Reply<'_>) -> Result<(), ReplyError> {
        let digits = r.param(0)?.long()?;
        self.digits = Some(u8::try_from(digits.clamp(0, 15)).unwrap_or(15));
        Ok(())
    }

    fn finish(self, exchange: &mut Exchange) -> Result<u8, ReplyError> {
        let digits = self.digits.unwrap_or(exchange.framing_mut().double_digits);
        exchange.framing_mut().double_digits = digits;
        Ok(digits)
    }
}

/// AUS_SetUserAtrState (AUT_SetATRStatus on TPS1000).
#[derive(Debug, Clone)]
pub struct SetAtr {
    done: bool,
    on: bool,
    params: [Param<'static>; 1],
}

/// See [`SetAtr`].
pub fn set_atr(on: bool) -> SetAtr {
    SetAtr {
        done: false,
        on,
        params: [Param::Long(i64::from(on))],
    }
}

impl Sequence for SetAtr {
    type Output = ();

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        (!self.done).then(|| atr_call(exchange, &self.params, self.on))
    }

    fn accept(&mut self, _rc: u16, _reply: &Reply<'_>) -> Result<(), ReplyError> {
        self.done = true;
        Ok(())
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}

/// AUT_PS_SearchWindow: PowerSearch in the configured window (TPS1200 on).
pub fn power_search() -> Single<[Param<'static>; 0], Ignore, ()> {
    simple(rpc::PS_SEARCH_WINDOW, [], Wait::Positioning)
}

/// AUT_SetTimeout: the instrument's own positioning timeout per axis, seconds (7..60).
pub fn positioning_timeout(hz_s: f64, v_s: f64) -> Single<[Param<'static>; 2], Ignore, ()> {
    let p = [
        Param::Double(hz_s.clamp(7.0, 60.0)),
        Param::Double(v_s.clamp(7.0, 60.0)),
    ];
    simple(rpc::SET_TIMEOUT, p, Wait::Default)
}

/// The decoder of two doubles.
pub type PairDecoder = fn(&Reply<'_>) -> Result<(f64, f64), ReplyError>;

/// TMC_GetAngle5: Hz and V without a distance (radians); the quality is that of the return
/// code ([`quality_of`]).
pub fn angles() -> Single<[Param<'static>; 1], PairDecoder, (f64, f64)> {
    single(rpc::GET_ANGLE5, [Param::Long(1)], Wait::Default, |r| {
        Ok((r.param(0)?.double()?, r.param(1)?.double()?))
    })
}

/// The decoder of three doubles.
pub type TripleDecoder = fn(&Reply<'_>) -> Result<(f64, f64, f64), ReplyError>;

/// TMC_QuickDist: starts tracking and waits for a distance; Hz, V (radians), slope distance
/// (metres).
pub fn quick_distance() -> Single<[Param<'static>; 0], TripleDecoder, (f64, f64, f64)> {
    single(rpc::QUICK_DIST, [], Wait::Measure, |r| {
        Ok((
            r.param(0)?.double()?,
            r.param(1)?.double()?,
            r.param(2)?.double()?,
        ))
    })
}
