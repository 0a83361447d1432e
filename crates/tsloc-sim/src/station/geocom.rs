//! The virtual station's GeoCOM: identity, positioning, ATR fine adjust, distance measurement
//! and the full measurement, with durations scaled by a time factor.

use std::sync::Arc;
use std::time::Duration;

use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{InstrumentModel, PolarObservation};
use tsloc_station::geocom::driver::rpc;
use tsloc_station::geocom::{ReplyError, ReplyErrorKind, crc16_arc, parse_request};

use crate::SimRng;
use crate::station::{Reflector, Scene, SharedPlacement};

/// GeoCOM AUT_NO_TARGET: no prism in the ATR search window.
pub const NO_TARGET: u16 = 8710;
/// GeoCOM TMC_ANGLE_OK: angles only, no distance.
pub const ANGLES_ONLY: u16 = 1285;
/// GeoCOM AUT_NOT_ENABLED: AUT_Search, AUT_FineAdjust or AUT_LockIn while the mode they need
/// is off (GeoComPy `geo/aut.py` lists it among the three calls' codes).
pub const NOT_ENABLED: u16 = 8714;
/// GeoCOM IVPARAM: a parameter missing, of the wrong type or out of its range.
pub const INVALID_PARAMETER: u16 = 2;
/// GeoCOM COM_PROC_UNAVAIL: an RPC the instrument does not have (GeoComPy issue #75 saw it for
/// TMC_SetHandDist); carried in the reply's COM field, as GeoComPy reads it.
pub const PROC_UNAVAILABLE: u16 = 3081;
/// GeoCOM COM_SRVR_RX_CHECKSUM_ERROR: the request's CRC field does not match its text.
pub const REQUEST_CHECKSUM_ERROR: u16 = 3101;
/// COM_SwitchOnTPS on an instrument that is on (DMPACK; rvermeiren `GeoCom.py`).
const ALREADY_ON: u16 = 5;

/// The aiming calls (TPS1100 on; GeoComPy `geo/aus.py`, `geo/aut.py`, `geo/mot.py`; the
/// TPS1200/TS30 GeoCOM reference manual): AUS_Set/GetUserAtrState, AUS_Set/GetUserLockState,
/// AUT_LockIn, MOT_ReadLockStatus, AUT_SetTimeout, AUT_ChangeFace, TMC_QuickDist, BAP_SetTarget-
/// Type, BAP_SetPrismType, COM_NullProc.
const SET_USER_ATR_STATE: u16 = 18005;
const GET_USER_ATR_STATE: u16 = 18006;
const SET_USER_LOCK_STATE: u16 = 18007;
const GET_USER_LOCK_STATE: u16 = 18008;
const LOCK_IN: u16 = 9013;
const READ_LOCK_STATUS: u16 = 6021;
const SET_TIMEOUT: u16 = 9011;
const CHANGE_FACE: u16 = 9028;
const QUICK_DIST: u16 = 2117;
const SET_TARGET_TYPE: u16 = 17021;
const SET_PRISM_TYPE: u16 = 17008;
const NULL_PROC: u16 = 0;
const SWITCH_ON: u16 = 111;
const SET_SEARCH_AREA: u16 = 9043;
const POWER_SEARCH_WINDOW: u16 = 9052;
/// AUT_NO_WORKING_AREA: PowerSearch without a search window (GeoComPy `geo/aut.py`).
const NO_WORKING_AREA: u16 = 8720;
/// The half-width of the ATR's view, radians, within which AUT_MakePositioning and
/// AUT_ChangeFace with ATR mode "target" fine-adjust onto a prism (an assumption of the
/// model, of the order of an ATR's field of view).
const ATR_VIEW: f64 = 0.01;

/// The instrument's aiming mode: one of the three a Leica instrument offers (its keyboard shows
/// them as one choice). GeoComPy `geo/aus.py`: switching ATR on with LOCK on changes LOCK to ATR,
/// switching ATR off leaves LOCK as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AimMode {
    /// Neither: positioning only; the ATR calls answer AUT_NOT_ENABLED.
    Off,
    /// ATR: search and fine adjustment.
    Atr,
    /// LOCK: ATR, and following the prism after AUT_LockIn.
    Lock,
}

/// Fastest the modelled instrument follows a locked prism, rad/s of telescope turn (an
/// assumption of the model, of the order of the tangential lock speeds data sheets give at
/// 20 m); a prism that moves faster, or out of sight, is lost.
pub const MAX_TRACK_RATE: f64 = 0.45;

/// Settings of the virtual instrument.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualStationConfig {
    /// Name reported by CSV_GetInstrumentName.
    pub name: String,
    /// Angle and distance noise.
    pub instrument: InstrumentModel,
    /// 1σ per axis of the prism centre as the instrument sees it (360° prism error), metres,
    /// drawn per measurement.
    pub prism_sigma: f64,
    /// ATR range, metres.
    pub atr_range: (f64, f64),
    /// Real seconds per simulated second of instrument work (1 = real time).
    pub time_scale: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl VirtualStationConfig {
    /// An instrument reporting `name`, with `instrument`'s noise, no prism error, an ATR
    /// range of 1.5–1000 m, at real time.
    pub fn new(name: impl Into<String>, instrument: InstrumentModel, seed: u64) -> Self {
        Self {
            name: name.into(),
            instrument,
            prism_sigma: 0.0,
            atr_range: (1.5, 1000.0),
            time_scale: 1.0,
            seed,
        }
    }
}

/// A target the instrument can see now.
#[derive(Debug, Clone, Copy)]
struct Sighting {
    /// Its number: the scene's prisms first, then its reflectors.
    index: usize,
    /// Where it is, station frame.
    local: Vector3<f64>,
    /// Its exact direction and distance.
    polar: PolarObservation,
    /// Its own error, 1σ per axis per measurement, metres.
    sigma: f64,
}

/// The instrument's state.
pub struct VirtualStation {
    config: VirtualStationConfig,
    placement: SharedPlacement,
    scene: Arc<dyn Scene>,
    hz: f64,
    v: f64,
    locked: Option<usize>,
    aim_mode: AimMode,
    /// The prism the instrument follows (LOCK), and the device time it last saw it.
    tracking: Option<(usize, f64)>,
    pending: Option<PolarObservation>,
    /// The PowerSearch window (AUT_SetSearchArea): centre Hz, V, width, height, radians.
    search_area: Option<[f64; 4]>,
    switched_on: std::time::Instant,
    /// Requests answered.
    pub answered: u64,
}

impl std::fmt::Debug for VirtualStation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualStation")
            .field("config", &self.config)
            .field("hz", &self.hz)
            .field("v", &self.v)
            .field("locked", &self.locked)
            .finish_non_exhaustive()
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl VirtualStation {
    /// An instrument at `placement` looking at `scene`.
    pub fn new(
        config: VirtualStationConfig,
        placement: SharedPlacement,
        scene: Arc<dyn Scene>,
    ) -> Self {
        Self {
            config,
            placement,
            scene,
            hz: 0.0,
            v: std::f64::consts::FRAC_PI_2,
            locked: None,
            // An instrument keeps the mode its last user chose; the strict case is off.
            aim_mode: AimMode::Off,
            tracking: None,
            pending: None,
            search_area: None,
            switched_on: std::time::Instant::now(),
            answered: 0,
        }
    }

    /// The instrument's clock: milliseconds since it was switched on, as its time stamps are.
    fn clock_ms(&self) -> f64 {
        self.switched_on.elapsed().as_secs_f64() * 1e3
    }

    /// The instrument's own time, seconds (real time divided by the time scale).
    fn device_s(&self) -> f64 {
        let real = self.switched_on.elapsed().as_secs_f64();
        if self.config.time_scale > 0.0 {
            real / self.config.time_scale
        } else {
            f64::INFINITY
        }
    }

    /// LOCK: the telescope follows the locked prism to where it is now, when it is in sight
    /// and has not moved faster than [`MAX_TRACK_RATE`] since it was last seen; otherwise the
    /// lock is lost. Called on every request and, by a running site, many times a second.
    pub fn track(&mut self) {
        let Some((i, seen_at)) = self.tracking else {
            return;
        };
        let now = self.device_s();
        let found = self.visible().into_iter().find(|s| s.index == i);
        let Some(Sighting { polar: p, .. }) = found else {
            self.tracking = None;
            self.locked = None;
            return;
        };
        let turn = wrap(p.hz - self.hz).abs().max((p.v - self.v).abs());
        // An instrument without durations (time scale 0) follows anything.
        let allowed = if now.is_finite() {
            MAX_TRACK_RATE * (now - seen_at) + 1e-6
        } else {
            f64::INFINITY
        };
        if turn <= allowed {
            self.hz = p.hz.rem_euclid(std::f64::consts::TAU);
            self.v = p.v;
            self.tracking = Some((i, now));
        } else {
            self.tracking = None;
            self.locked = None;
        }
    }

    /// Whether the instrument is following a prism (MOT_ReadLockStatus 1).
    pub fn is_tracking(&self) -> bool {
        self.tracking.is_some()
    }

    fn work(&self, seconds: f64) {
        let s = seconds * self.config.time_scale;
        if s > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(s));
        }
    }

    /// Every target the scene has: its prisms with the configured prism error and the ATR's
    /// full range, then its other reflectors.
    fn targets(&self) -> Vec<Reflector> {
        let prisms = self.scene.prisms().into_iter().map(|position| Reflector {
            position,
            sigma: self.config.prism_sigma,
            max_range: self.config.atr_range.1,
            facing: None,
        });
        prisms.chain(self.scene.reflectors()).collect()
    }

    /// Targets in the station frame with their exact polar direction, visible ones only: in
    /// the ATR's range and the target's own, within its acceptance angle, and no obstacle in
    /// the line of sight.
    fn visible(&self) -> Vec<Sighting> {
        let place = *self.placement.lock().unwrap_or_else(|p| p.into_inner());
        let to_station = place.station_to_site().inverse();
        let obstacles = self.scene.obstacles();
        let (near, far) = self.config.atr_range;
        self.targets()
            .iter()
            .enumerate()
            .filter(|(_, t)| {
                let facing_ok = t.facing.is_none_or(|(normal, limit)| {
                    let line = place.position - t.position;
                    normal.angle(&line) <= limit
                });
                facing_ok
                    && !obstacles
                        .iter()
                        .any(|b| b.intersects_segment(&place.position, &t.position))
            })
            .filter_map(|(i, t)| {
                let local = to_station.transform_point(&t.position);
                let polar = PolarObservation::from_cartesian(&local)?;
                (polar.sd >= near && polar.sd <= far.min(t.max_range)).then_some(Sighting {
                    index: i,
                    local,
                    polar,
                    sigma: t.sigma,
                })
            })
            .collect()
    }

    /// The visible prism nearest the telescope's direction among those `inside` accepts.
    fn nearest_visible(&self, inside: impl Fn(&PolarObservation) -> bool) -> Option<Sighting> {
        let (hz, v) = (self.hz, self.v);
        let off = |p: &PolarObservation| wrap(p.hz - hz).hypot(p.v - v);
        self.visible()
            .into_iter()
            .filter(|s| inside(&s.polar))
            .min_by(|a, b| off(&a.polar).total_cmp(&off(&b.polar)))
    }

    /// AUT_Search: turns the telescope onto the visible prism nearest the current direction
    /// within ± the search ranges (the ATR then sees it; fine adjustment comes next), or
    /// returns to where it was with AUT_NO_TARGET.
    fn search(&mut self, half_hz: f64, half_v: f64) -> u16 {
        self.search_around((self.hz, self.v), half_hz, half_v)
    }

    /// A search for the visible prism nearest the current direction within ± the half-widths
    /// around `(hz, v)` (AUT_Search around the current direction, PowerSearch in its window).
    fn search_around(&mut self, (hz, v): (f64, f64), half_hz: f64, half_v: f64) -> u16 {
        let best =
            self.nearest_visible(|p| wrap(p.hz - hz).abs() <= half_hz && (p.v - v).abs() <= half_v);
        let (hz, v) = (self.hz, self.v);
        let turn = best.as_ref().map_or(half_hz.max(half_v), |s| {
            wrap(s.polar.hz - hz).abs().max((s.polar.v - v).abs())
        });
        self.work(0.5 + turn / 0.5);
        match best {
            Some(Sighting { polar: p, .. }) => {
                self.hz = p.hz;
                self.v = p.v;
                0
            }
            None => NO_TARGET,
        }
    }

    /// ATR: the visible prism nearest the current direction within ± the half-widths.
    fn fine_adjust(&mut self, half_hz: f64, half_v: f64) -> u16 {
        self.work(1.0);
        let (hz, v) = (self.hz, self.v);
        let best =
            self.nearest_visible(|p| wrap(p.hz - hz).abs() <= half_hz && (p.v - v).abs() <= half_v);
        match best {
            Some(Sighting {
                index: i, polar: p, ..
            }) => {
                self.locked = Some(i);
                self.hz = p.hz;
                self.v = p.v;
                // With the LOCK mode on, the instrument follows the prism from here.
                if self.aim_mode == AimMode::Lock {
                    self.tracking = Some((i, self.device_s()));
                }
                0
            }
            None => {
                self.locked = None;
                self.tracking = None;
                NO_TARGET
            }
        }
    }

    /// Turns the telescope to Hz, V; with ATR mode 1 fine-adjusts onto the prism in view after
    /// the turn, which needs the ATR (or LOCK) on. A turn ends a lock.
    fn position(&mut self, hz: f64, v: f64, atr_mode: i64) -> u16 {
        if atr_mode == 1 && self.aim_mode == AimMode::Off {
            return NOT_ENABLED;
        }
        let turn = wrap(hz - self.hz).abs().max((v - self.v).abs());
        self.work(0.3 + turn / 1.5);
        self.hz = hz.rem_euclid(std::f64::consts::TAU);
        self.v = v;
        self.locked = None;
        self.tracking = None;
        if atr_mode == 1 {
            return self.fine_adjust(ATR_VIEW, ATR_VIEW);
        }
        0
    }

    /// A distance measurement of the locked prism where it is now.
    fn do_measure(&mut self) -> u16 {
        self.work(1.5);
        self.pending = None;
        let Some(i) = self.locked else {
            return NO_TARGET;
        };
        let Some(Sighting { local, sigma, .. }) = self.visible().into_iter().find(|s| s.index == i)
        else {
            self.locked = None;
            return NO_TARGET;
        };
        // The noise of a measurement depends on what is measured from where (the prism's place
        // and the setup), not on how many measurements came before.
        let place = *self.placement.lock().unwrap_or_else(|p| p.into_inner());
        let mut rng = SimRng::keyed(
            self.config.seed,
            &[
                local.x,
                local.y,
                local.z,
                place.position.x,
                place.position.y,
                place.yaw,
            ],
        );
        let seen = local + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
        let Some(exact) = PolarObservation::from_cartesian(&seen) else {
            return NO_TARGET;
        };
        let inst = self.config.instrument;
        let obs = PolarObservation::new(
            (exact.hz + rng.normal() * inst.angle_sigma).rem_euclid(std::f64::consts::TAU),
            exact.v + rng.normal() * inst.angle_sigma,
            exact.sd + rng.normal() * inst.distance_sigma(exact.sd),
        );
        self.hz = obs.hz;
        self.v = obs.v;
        self.pending = Some(obs);
        0
    }

    /// The GSI Online reply (with CR LF) to one command line: `GET/I/WI13` (name), `GET/I/WI12`
    /// (serial), `GET/M/WI21/WI22/WI31` (measure the prism nearest the telescope's direction,
    /// within 1°), `c` (clear); `@E` codes for anything else.
    pub fn answer_gsi(&mut self, line: &[u8]) -> Option<String> {
        use tsloc_station::gsi::{UnitCode, WordSpec, WordValue, write_block};
        let text = std::str::from_utf8(line).ok()?.trim();
        if text.is_empty() {
            return None;
        }
        self.answered += 1;
        let mut buf = [0u8; 256];
        let one = |wi: u16, value: WordValue<'_>, buf: &mut [u8]| {
            let words = [WordSpec {
                wi,
                block: None,
                flags: *b"..",
                value,
            }];
            write_block(&words, true, buf).ok()
        };
        let n = match text {
            "c" => return Some("?\r\n".into()),
            "GET/I/WI13" => one(13, WordValue::Text("VIRTUAL"), &mut buf),
            "GET/I/WI12" => one(12, WordValue::Text("4711"), &mut buf),
            "GET/M/WI21/WI22/WI31" => {
                let (hz, v) = (self.hz, self.v);
                let near =
                    self.nearest_visible(|p| wrap(p.hz - hz).hypot(p.v - v) < 1f64.to_radians());
                match near {
                    Some(Sighting { index: i, .. }) => {
                        self.locked = Some(i);
                        self.do_measure();
                    }
                    None => self.locked = None,
                }
                let Some(o) = self.pending.take() else {
                    return Some("@W127\r\n".into());
                };
                let words = [
                    WordSpec {
                        wi: 21,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Angle {
                            radians: o.hz,
                            unit: UnitCode::Gon,
                        },
                    },
                    WordSpec {
                        wi: 22,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Angle {
                            radians: o.v,
                            unit: UnitCode::Gon,
                        },
                    },
                    WordSpec {
                        wi: 31,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Length {
                            metres: o.sd,
                            unit: UnitCode::MetreMm,
                        },
                    },
                ];
                write_block(&words, true, &mut buf).ok()
            }
            _ => return Some("@E127\r\n".into()),
        }?;
        String::from_utf8(buf.get(..n)?.to_vec()).ok()
    }

    /// Turns the telescope (for clients without motorised positioning, e.g. GSI Online).
    pub fn point(&mut self, hz: f64, v: f64) {
        self.hz = hz;
        self.v = v;
    }

    /// The reply line (with CR LF) to one request line, or `None` for a line that is not a
    /// GeoCOM request. A reply carries a CRC field when its request did; a request whose CRC
    /// does not match is answered COM_SRVR_RX_CHECKSUM_ERROR, an RPC the model does not have
    /// COM_PROC_UNAVAIL, a missing or out-of-range parameter IVPARAM.
    pub fn answer(&mut self, line: &[u8]) -> Option<String> {
        let req = match parse_request(line) {
            Ok(req) => req,
            Err(ReplyError {
                kind: ReplyErrorKind::CrcMismatch { .. },
                ..
            }) => {
                self.answered += 1;
                let transaction = request_transaction(line).unwrap_or(0);
                return Some(reply(REQUEST_CHECKSUM_ERROR, transaction, false, "0"));
            }
            Err(_) => return None,
        };
        self.track();
        let params: Vec<_> = req.tokens().filter_map(Result::ok).collect();
        let double = |i: usize| {
            params
                .get(i)
                .and_then(|t| t.double().ok())
                .filter(|x| x.is_finite())
        };
        let long = |i: usize| params.get(i).and_then(|t| t.long().ok());
        // A positioning mode (0 normal, 1 precise) and an ATR mode (0 position, 1 target) from
        // parameter `i` on, each 0 when absent: the ATR mode, or `None` for another value.
        let modes = |i: usize| {
            let mode = |k: usize| match params.get(k) {
                None => Some(0),
                Some(t) => t.long().ok().filter(|m| matches!(m, 0 | 1)),
            };
            mode(i).and(mode(i + 1))
        };
        let invalid = || INVALID_PARAMETER.to_string();
        let escaped = self.config.name.replace('\\', "\\\\").replace('"', "\\\"");
        let mut com = 0;
        let body = match req.rpc {
            NULL_PROC => "0".into(),
            SWITCH_ON => ALREADY_ON.to_string(),
            rpc::GET_INSTRUMENT_NAME => format!("0,\"{escaped}\""),
            rpc::GET_INSTRUMENT_NO => "0,4711".into(),
            rpc::GET_GEOCOM_VERSION => "0,1,50,0".into(),
            rpc::GET_FIRMWARE_VERSION => "0,7,20,1".into(),
            rpc::GET_DEVICE_CONFIG => "0,600,3084".into(),
            // AUT_MakePositioning(Hz, V, positioning mode, ATR mode, dummy): a TS16 takes the
            // two angles alone (reference §2.2); ATR mode 1 ("target") fine-adjusts after the
            // turn and needs the ATR (GeoComPy `geo/aut.py`: AUT_NOT_ENABLED).
            rpc::MAKE_POSITIONING => match (double(0), double(1), modes(2)) {
                (Some(hz), Some(v), Some(atr)) => self.position(hz, v, atr).to_string(),
                _ => invalid(),
            },
            // AUT_ChangeFace(positioning mode, ATR mode, dummy).
            CHANGE_FACE => match (params.len() >= 2, modes(0)) {
                (true, Some(atr)) => {
                    let hz = self.hz + std::f64::consts::PI;
                    let v = std::f64::consts::TAU - self.v;
                    self.position(hz, v, atr).to_string()
                }
                _ => invalid(),
            },
            // AUT_SetSearchArea(centre Hz, centre V, width, height, enabled).
            SET_SEARCH_AREA => match (double(0), double(1), double(2), double(3), long(4)) {
                (Some(hz), Some(v), Some(w), Some(h), Some(on @ (0 | 1))) if w > 0.0 && h > 0.0 => {
                    self.search_area = (on == 1).then_some([hz, v, w, h]);
                    "0".into()
                }
                _ => invalid(),
            },
            // AUT_PS_SearchWindow: PowerSearch in the window AUT_SetSearchArea set.
            POWER_SEARCH_WINDOW => match self.search_area {
                None => NO_WORKING_AREA.to_string(),
                Some([hz, v, w, h]) => self.search_around((hz, v), w / 2.0, h / 2.0).to_string(),
            },
            // AUT_SetTimeout: GeoComPy `geo/aut.py`, IVPARAM outside 7..60 s.
            SET_TIMEOUT => match (double(0), double(1)) {
                (Some(hz), Some(v)) if [hz, v].iter().all(|t| (7.0..=60.0).contains(t)) => {
                    "0".into()
                }
                _ => invalid(),
            },
            rpc::GET_DOUBLE_PRECISION => "0,15".into(),
            // BAP_SetTargetType: 0 reflector, 1 reflectorless; BAP_SetPrismType: GeoComPy's
            // `Prism` enumeration, 0..=12 (`geo/gcdata.py`).
            SET_TARGET_TYPE => match long(0) {
                Some(0 | 1) => "0".into(),
                _ => invalid(),
            },
            SET_PRISM_TYPE => match long(0) {
                Some(0..=12) => "0".into(),
                _ => invalid(),
            },
            SET_USER_ATR_STATE => match long(0) {
                Some(1) => {
                    if self.aim_mode == AimMode::Lock {
                        self.tracking = None;
                    }
                    self.aim_mode = AimMode::Atr;
                    "0".into()
                }
                Some(0) => {
                    if self.aim_mode == AimMode::Atr {
                        self.aim_mode = AimMode::Off;
                    }
                    "0".into()
                }
                _ => invalid(),
            },
            GET_USER_ATR_STATE => format!("0,{}", i32::from(self.aim_mode == AimMode::Atr)),
            SET_USER_LOCK_STATE => match long(0) {
                Some(1) => {
                    self.aim_mode = AimMode::Lock;
                    "0".into()
                }
                Some(0) => {
                    if self.aim_mode == AimMode::Lock {
                        self.aim_mode = AimMode::Off;
                    }
                    self.tracking = None;
                    "0".into()
                }
                _ => invalid(),
            },
            GET_USER_LOCK_STATE => format!("0,{}", i32::from(self.aim_mode == AimMode::Lock)),
            LOCK_IN => {
                self.work(0.2);
                match (self.aim_mode, self.locked) {
                    (AimMode::Off | AimMode::Atr, _) => NOT_ENABLED.to_string(),
                    (AimMode::Lock, None) => NO_TARGET.to_string(),
                    (AimMode::Lock, Some(i)) => {
                        self.tracking = Some((i, self.device_s()));
                        "0".into()
                    }
                }
            }
            READ_LOCK_STATUS => format!("0,{}", i32::from(self.tracking.is_some())),
            // TMC_GetAngle5: Hz, V where the telescope points.
            rpc::GET_ANGLE5 => format!("0,{:.10},{:.10}", self.hz, self.v),
            rpc::SEARCH | rpc::FINE_ADJUST if self.aim_mode == AimMode::Off => {
                NOT_ENABLED.to_string()
            }
            rpc::SEARCH | rpc::FINE_ADJUST => match (double(0), double(1)) {
                (Some(h), Some(v)) if h > 0.0 && v > 0.0 => if req.rpc == rpc::SEARCH {
                    self.search(h, v)
                } else {
                    self.fine_adjust(h, v)
                }
                .to_string(),
                _ => invalid(),
            },
            rpc::DO_MEASURE => {
                // TMC_DoMeasure(command, inclination mode) starts the measurement program and
                // answers RC_OK whether or not a prism is in view; a failure shows in the next
                // TMC_GetSimpleMea / TMC_GetFullMeas. TMC_STOP (0) stops a running program,
                // TMC_CLEAR (3) clears the data; the distance programmes are DEF_DIST (1),
                // DO_MEASURE (6), RTRK_DIST (8) and RED_TRK_DIST (10); SIGNAL (4) and FREQUENCY
                // (11) measure no distance (GeoComPy `geo/gcdata.py`, `Measurement`). TRK_DIST
                // (2) went with TPS1200: this Viva-class instrument answers it IVPARAM.
                match (long(0), long(1)) {
                    (Some(command), Some(0..=2)) => match command {
                        0 => "0".into(),
                        3 | 4 | 11 => {
                            self.pending = None;
                            "0".into()
                        }
                        1 | 6 | 8 | 10 => {
                            self.do_measure();
                            "0".into()
                        }
                        _ => invalid(),
                    },
                    _ => invalid(),
                }
            }
            QUICK_DIST => {
                self.do_measure();
                match self.pending {
                    Some(o) => format!("0,{:.10},{:.10},{:.4}", o.hz, o.v, o.sd),
                    None => format!("{ANGLES_ONLY},{:.10},{:.10},0.0000", self.hz, self.v),
                }
            }
            // TMC_GetSimpleMea / TMC_GetFullMeas(wait time ms, inclination mode).
            rpc::GET_SIMPLE_MEA | rpc::GET_FULL_MEAS
                if !matches!((long(0), long(1)), (Some(0..), Some(0..=2))) =>
            {
                invalid()
            }
            rpc::GET_SIMPLE_MEA | rpc::GET_FULL_MEAS => match self.pending {
                Some(o) if req.rpc == rpc::GET_SIMPLE_MEA => {
                    format!("0,{:.10},{:.10},{:.4}", o.hz, o.v, o.sd)
                }
                // TMC_GetFullMeas: Hz, V, angle accuracy, cross and length inclination, their
                // accuracy, slope distance, and the distance time in ms as a double.
                Some(o) => format!(
                    "0,{:.10},{:.10},0.0000048,0.0000012,-0.0000007,0.0000048,{:.4},{:.1}",
                    o.hz,
                    o.v,
                    o.sd,
                    self.clock_ms()
                ),
                None if req.rpc == rpc::GET_SIMPLE_MEA => {
                    format!("{ANGLES_ONLY},{:.10},{:.10},0.0000", self.hz, self.v)
                }
                None => format!(
                    "{ANGLES_ONLY},{:.10},{:.10},0.0000048,0.0000012,-0.0000007,0.0000048,0.0000,0.0",
                    self.hz, self.v
                ),
            },
            _ => {
                com = PROC_UNAVAILABLE;
                "0".into()
            }
        };
        self.answered += 1;
        Some(reply(
            com,
            req.transaction.unwrap_or(0),
            req.crc.is_some(),
            &body,
        ))
    }
}

/// A reply line `%R1P,<com>,<transaction>[,<crc>]:<body>` with CR LF; the CRC (CRC-16/ARC, in
/// decimal) covers the line without its CRC field, as GeoComPy's `docs/connections.rst`
/// example `%R1P,0,11,22896:0` shows.
fn reply(com: u16, transaction: u16, with_crc: bool, body: &str) -> String {
    let plain = format!("%R1P,{com},{transaction}:{body}");
    if !with_crc {
        return plain + "\r\n";
    }
    let crc = crc16_arc(plain.as_bytes());
    format!("%R1P,{com},{transaction},{crc}:{body}\r\n")
}

/// The transaction id of a request line whose header is readable (`%R1Q,<rpc>,<id>…:`).
fn request_transaction(line: &[u8]) -> Option<u16> {
    let text = std::str::from_utf8(line).ok()?;
    let head = text.trim_start_matches('\n').strip_prefix("%R1Q,")?;
    let head = head.split(':').next()?;
    head.split(',').nth(1)?.trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::{Placement, Reflector, StaticScene};

    /// A station at the origin with one prism 10 m along +y (Hz 0, V 90°).
    fn station() -> VirtualStation {
        let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 1);
        config.time_scale = 0.0;
        let scene = Arc::new(StaticScene {
            prisms: vec![Vector3::new(0.0, 10.0, 0.0)],
            obstacles: Vec::new(),
        });
        let placement = Arc::new(std::sync::Mutex::new(Placement {
            position: Vector3::zeros(),
            yaw: 0.0,
        }));
        VirtualStation::new(config, placement, scene)
    }

    fn ask(s: &mut VirtualStation, request: &str) -> Vec<String> {
        let reply = s.answer(request.as_bytes()).unwrap();
        let body = reply.trim_end().split_once(':').unwrap().1.to_string();
        body.split(',').map(str::to_string).collect()
    }

    #[test]
    fn do_measure_starts_without_a_prism_and_the_failure_shows_in_the_result() {
        let mut s = station();
        // Pointing away from the prism: TMC_DoMeasure still answers RC_OK.
        assert_eq!(ask(&mut s, "%R1Q,9027,1:3.14159,1.5708,0,0,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,2008,2:1,1\r\n"), ["0"]);
        // TMC_GetFullMeas: 1285 (angles only) with all eight parameters.
        let full = ask(&mut s, "%R1Q,2167,3:5000,1\r\n");
        assert_eq!(full[0], "1285");
        assert_eq!(full.len(), 9, "{full:?}");
        let simple = ask(&mut s, "%R1Q,2108,4:5000,1\r\n");
        assert_eq!((simple[0].as_str(), simple.len()), ("1285", 4));
    }

    #[test]
    fn the_atr_calls_are_refused_until_the_atr_mode_is_on() {
        let mut s = station();
        // Hz 0, V 90° is the prism; an instrument left with ATR off neither searches nor
        // fine-adjusts (GeoComPy `geo/aut.py`: AUT_NOT_ENABLED).
        assert_eq!(ask(&mut s, "%R1Q,9027,1:0.01,1.5708,0,0,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9037,2:0.05,0.05,0\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,9029,3:0.05,0.05,0\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,18006,4:\r\n"), ["0", "0"]);
        // Positioning with ATR mode "target" needs the ATR too; PowerSearch needs its window.
        assert_eq!(ask(&mut s, "%R1Q,9027,40:0.01,1.5708,0,1,0\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,9028,41:0,1,0\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,9052,42:\r\n"), ["8720"]);
        assert_eq!(ask(&mut s, "%R1Q,9043,43:0,1.5708,0.2,0.2,1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9052,44:\r\n"), ["0"]);
        let at = ask(&mut s, "%R1Q,2107,45:1\r\n");
        assert!(at[1].parse::<f64>().unwrap().abs() < 1e-9, "{at:?}");
        assert_eq!(ask(&mut s, "%R1Q,9027,46:0.01,1.5708,0,0,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,18005,5:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,18006,6:\r\n"), ["0", "1"]);
        assert_eq!(ask(&mut s, "%R1Q,9037,7:0.05,0.05,0\r\n"), ["0"]);
        // AUT_LockIn needs LOCK, not ATR; LOCK on, then ATR on again ends LOCK.
        assert_eq!(ask(&mut s, "%R1Q,9013,8:\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,18007,9:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9013,10:\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,6021,11:\r\n"), ["0", "1"]);
        assert_eq!(ask(&mut s, "%R1Q,18005,12:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,18008,13:\r\n"), ["0", "0"]);
        assert_eq!(ask(&mut s, "%R1Q,6021,14:\r\n"), ["0", "0"]);
    }

    #[test]
    fn missing_or_out_of_range_parameters_are_invalid_and_unknown_calls_unavailable() {
        let mut s = station();
        ask(&mut s, "%R1Q,18005,1:1\r\n");
        for request in [
            "%R1Q,9037,2:\r\n",
            "%R1Q,9029,3:0.1\r\n",
            "%R1Q,9037,4:-0.1,0.1,0\r\n",
            "%R1Q,9027,5:0.1\r\n",
            "%R1Q,2008,6:\r\n",
            "%R1Q,2008,7:7,1\r\n",
            "%R1Q,2108,8:\r\n",
            "%R1Q,9011,9:90,2\r\n",
            "%R1Q,17008,10:13\r\n",
            "%R1Q,18007,11:2\r\n",
            "%R1Q,9028,12:\r\n",
            "%R1Q,9027,13:0.1,1.5,0,2,0\r\n",
            "%R1Q,9043,14:0,1.5,-0.2,0.2,1\r\n",
        ] {
            assert_eq!(ask(&mut s, request), ["2"], "{request}");
        }
        // AUT_SetATRStatus went with TPS1100; this is a Viva-class instrument.
        let reply = s.answer(b"%R1Q,9018,12:1\r\n").unwrap();
        assert_eq!(reply, "%R1P,3081,12:0\r\n");
    }

    #[test]
    fn a_request_with_a_crc_gets_a_reply_with_one_and_a_wrong_crc_is_refused() {
        let mut s = station();
        // GeoComPy `docs/connections.rst`: `%R1Q,0,11,<crc>:` → `%R1P,0,11,22896:0`.
        let crc = crc16_arc(b"%R1Q,0,11:");
        let request = format!("%R1Q,0,11,{crc}:\r\n");
        assert_eq!(
            s.answer(request.as_bytes()).unwrap(),
            "%R1P,0,11,22896:0\r\n"
        );
        let wrong = format!("%R1Q,0,12,{}:\r\n", crc16_arc(b"%R1Q,0,11:"));
        assert_eq!(s.answer(wrong.as_bytes()).unwrap(), "%R1P,3101,12:0\r\n");
    }

    #[test]
    fn the_full_measurement_writes_the_distance_time_as_a_double() {
        let mut s = station();
        assert_eq!(ask(&mut s, "%R1Q,18005,1:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9027,1:0,1.5708,0,0,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9037,2:0.01,0.01,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,2008,3:1,1\r\n"), ["0"]);
        let full = ask(&mut s, "%R1Q,2167,4:5000,1\r\n");
        assert_eq!(full[0], "0");
        assert_eq!(full.len(), 9);
        let sd: f64 = full[7].parse().unwrap();
        assert!((sd - 10.0).abs() < 0.01, "{sd}");
        assert!(full[8].contains('.'), "distance time {}", full[8]);
        full[8].parse::<f64>().unwrap();
    }

    /// A 360° prism and tie reflectors, fixed.
    struct WithReflectors(Vec<Reflector>);

    impl Scene for WithReflectors {
        fn prisms(&self) -> Vec<Vector3<f64>> {
            vec![Vector3::new(0.0, 10.0, 0.0)]
        }
        fn obstacles(&self) -> Vec<tsloc_solver::plan::Aabb> {
            vec![tsloc_solver::plan::Aabb::new(
                Vector3::new(-1.0, -20.5, -1.0),
                Vector3::new(1.0, -19.5, 1.0),
            )]
        }
        fn reflectors(&self) -> Vec<Reflector> {
            self.0.clone()
        }
    }

    /// Aims at the site-frame point `p` from the origin (yaw 0) and reports whether ATR found
    /// a target there and the measured Cartesian point.
    fn sight(s: &mut VirtualStation, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        let polar = PolarObservation::from_cartesian(p).unwrap();
        ask(s, "%R1Q,18005,1:1\r\n");
        ask(
            s,
            &format!("%R1Q,9027,1:{},{},0,0,0\r\n", polar.hz, polar.v),
        );
        if ask(s, "%R1Q,9037,2:0.01,0.01,0\r\n") != ["0"] {
            return None;
        }
        ask(s, "%R1Q,2008,3:1,1\r\n");
        let full = ask(s, "%R1Q,2167,4:5000,1\r\n");
        let x: Vec<f64> = [1, 2, 7]
            .iter()
            .map(|&i| full[i].parse().unwrap())
            .collect();
        Some(PolarObservation::new(x[0], x[1], x[2]).to_cartesian())
    }

    #[test]
    fn tie_reflectors_have_their_own_range_acceptance_angle_line_of_sight_and_noise() {
        let toward = |p: Vector3<f64>| -p.normalize();
        let tape = |p: Vector3<f64>, facing: Vector3<f64>| Reflector {
            position: p,
            sigma: 1.5e-3,
            max_range: 45.0,
            facing: Some((facing, std::f64::consts::FRAC_PI_4)),
        };
        let near_tape = Vector3::new(44.0, 0.0, 0.0);
        let far_tape = Vector3::new(0.0, 46.0, 1.0);
        let oblique = Vector3::new(-20.0, 0.0, 0.0);
        let hidden = Vector3::new(0.0, -30.0, 0.0);
        let mini = Vector3::new(15.0, 15.0, 0.0);
        let reflectors = vec![
            tape(near_tape, toward(near_tape)),
            tape(far_tape, toward(far_tape)),
            // Seen at 50° from its facing direction.
            tape(
                oblique,
                Vector3::new(50f64.to_radians().cos(), 50f64.to_radians().sin(), 0.0),
            ),
            Reflector {
                position: hidden,
                sigma: 1e-3,
                max_range: 500.0,
                facing: None,
            },
            Reflector {
                position: mini,
                sigma: 1e-3,
                max_range: 500.0,
                facing: None,
            },
        ];
        let placement = Arc::new(std::sync::Mutex::new(Placement {
            position: Vector3::zeros(),
            yaw: 0.0,
        }));
        let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 7);
        config.time_scale = 0.0;
        config.prism_sigma = 5e-3;
        let mut s = VirtualStation::new(
            config,
            placement.clone(),
            Arc::new(WithReflectors(reflectors)),
        );
        assert!(sight(&mut s, &near_tape).is_some(), "tape at 44 m");
        assert!(sight(&mut s, &far_tape).is_none(), "tape at 46 m");
        assert!(sight(&mut s, &oblique).is_none(), "tape at 50° incidence");
        assert!(sight(&mut s, &hidden).is_none(), "behind the box");
        // Each target's own error: the mini prism's spread is its 1 mm (and the TS16's), the
        // 360° prism's its 5 mm, over 400 placements around the origin.
        let spread = |s: &mut VirtualStation, target: Vector3<f64>| {
            let mut sum = 0.0;
            for i in 0..400 {
                let at = Vector3::new(0.01 * f64::from(i % 20), 0.01 * f64::from(i / 20), 0.0);
                placement.lock().unwrap().position = at;
                let seen = sight(s, &(target - at)).unwrap() + at;
                sum += (seen - target).norm_squared();
            }
            (sum / 1200.0).sqrt()
        };
        let mini_sigma = spread(&mut s, mini);
        let prism_sigma = spread(&mut s, Vector3::new(0.0, 10.0, 0.0));
        assert!(
            (0.8e-3..1.3e-3).contains(&mini_sigma),
            "mini prism {mini_sigma}"
        );
        assert!(
            (4.4e-3..5.6e-3).contains(&prism_sigma),
            "360° prism {prism_sigma}"
        );
    }

    /// One prism that a test moves.
    struct MovingPrism(std::sync::Mutex<Vector3<f64>>);

    impl Scene for MovingPrism {
        fn prisms(&self) -> Vec<Vector3<f64>> {
            vec![*self.0.lock().unwrap()]
        }
        fn obstacles(&self) -> Vec<tsloc_solver::plan::Aabb> {
            Vec::new()
        }
    }

    #[test]
    fn a_locked_instrument_follows_its_prism_and_loses_one_that_moves_too_fast() {
        let prism = Arc::new(MovingPrism(std::sync::Mutex::new(Vector3::new(
            0.0, 10.0, 0.0,
        ))));
        let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 1);
        // A thousand instrument seconds per real second.
        config.time_scale = 1e-3;
        let place = Arc::new(std::sync::Mutex::new(Placement {
            position: Vector3::zeros(),
            yaw: 0.0,
        }));
        let mut s = VirtualStation::new(config, place, prism.clone());
        // LOCK off: AUT_LockIn is refused.
        assert_eq!(ask(&mut s, "%R1Q,18005,1:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9037,1:0.01,0.01,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,9013,2:\r\n"), ["8714"]);
        assert_eq!(ask(&mut s, "%R1Q,18007,3:1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,18008,4:\r\n"), ["0", "1"]);
        assert_eq!(ask(&mut s, "%R1Q,9013,5:\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,6021,6:\r\n"), ["0", "1"]);
        // The prism walks 1 m sideways at 10 m (0.1 rad) over about 5 instrument seconds:
        // slower than the lock follows, so the telescope comes along.
        for step in 1..=10 {
            std::thread::sleep(Duration::from_millis(1));
            *prism.0.lock().unwrap() = Vector3::new(0.1 * f64::from(step), 10.0, 0.0);
            s.track();
        }
        assert!(s.is_tracking());
        let angles = ask(&mut s, "%R1Q,2107,7:1\r\n");
        let hz: f64 = angles[1].parse().unwrap();
        assert!((hz - 0.1f64.atan()).abs() < 1e-3, "Hz {hz}");
        // A jump of a quarter turn at once is lost.
        *prism.0.lock().unwrap() = Vector3::new(10.0, 0.0, 0.0);
        s.track();
        assert!(!s.is_tracking());
        assert_eq!(ask(&mut s, "%R1Q,6021,8:\r\n"), ["0", "0"]);
    }
}
