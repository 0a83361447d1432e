//! The virtual instrument itself: where it points, what it sees (range, acceptance angle, line
//! of sight), its ATR, LOCK and distance measurement with the polar noise model, and its time.
//! The protocols it speaks are the dialects beside it ([`super::geocom`], [`super::gsi`]).

use std::sync::Arc;
use std::time::Duration;

use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{InstrumentModel, PolarObservation};

use crate::SimRng;
use crate::station::{Reflector, Scene, SharedPlacement};

/// GeoCOM AUT_NO_TARGET: no prism in the ATR search window.
pub const NO_TARGET: u16 = 8710;
/// GeoCOM TMC_ANGLE_OK: angles only, no distance.
pub const ANGLES_ONLY: u16 = 1285;
/// GeoCOM AUT_NOT_ENABLED: AUT_Search, AUT_FineAdjust or AUT_LockIn while the mode they need
/// is off (GeoComPy `geo/aut.py` lists it among the three calls' codes).
pub const NOT_ENABLED: u16 = 8714;
/// The half-width of the ATR's view, radians, within which AUT_MakePositioning and
/// AUT_ChangeFace with ATR mode "target" fine-adjust onto a prism (an assumption of the
/// model, of the order of an ATR's field of view).
pub(super) const ATR_VIEW: f64 = 0.01;

/// The instrument's aiming mode: one of the three a Leica instrument offers (its keyboard shows
/// them as one choice). GeoComPy `geo/aus.py`: switching ATR on with LOCK on changes LOCK to ATR,
/// switching ATR off leaves LOCK as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum AimMode {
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

/// How far off the telescope's direction a locked prism may be and still be held, rad: the
/// tracker's field (an assumption of the model, about a third of the 0.5–1.5° ATR fields data
/// sheets give). A prism at rest is never lost for the noise of a reading.
pub const LOCK_FIELD: f64 = 0.005;

/// The shortest distance LOCK holds a 360° prism at, metres (TS12P technical data: 5 m for
/// LOCK, 1.5 m for ATR).
pub const LOCK_MIN_RANGE: f64 = 5.0;

/// Settings of the virtual instrument.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualStationConfig {
    /// Name reported by CSV_GetInstrumentName.
    pub name: String,
    /// Angle and distance noise.
    pub instrument: InstrumentModel,
    /// RMS per axis of the 360° prism's cyclic error over the directions it is seen from
    /// ([`prism_error`]), metres.
    pub prism_sigma: f64,
    /// ATR range, metres.
    pub atr_range: (f64, f64),
    /// Real seconds per simulated second of instrument work (1 = real time).
    pub time_scale: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Measurements a second in rapid tracking (TMC_DoMeasure RTRK_DIST), on the instrument's
    /// clock.
    pub tracking_rate_hz: f64,
    /// The noise of a tracking measurement: the angles' class, a distance of 3 mm + 1.5 ppm.
    pub tracking_instrument: InstrumentModel,
    /// The instrument clock's offset from the host's start, ms (its time stamps' zero).
    pub clock_offset_ms: f64,
    /// How much faster the instrument's clock runs than the host's, ppm.
    pub clock_drift_ppm: f64,
    /// The angle–distance lag of a tracking measurement: its angles are taken this many device
    /// milliseconds after its distance (negative: before), and its stamp is the distance's (as
    /// TMC_GetFullMeas's dDistTime is).
    pub angle_lag_ms: f64,
    /// The shortest distance LOCK holds a 360° prism at, metres; nearer, the lock is lost (5 m
    /// in the TS12P's technical data, against 1.5 m for ATR).
    pub lock_min_range: f64,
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
            tracking_rate_hz: 10.0,
            tracking_instrument: InstrumentModel {
                distance_sigma_constant: 0.003,
                distance_sigma_ppm: 1.5,
                ..instrument
            },
            clock_offset_ms: 0.0,
            clock_drift_ppm: 0.0,
            angle_lag_ms: 0.0,
            lock_min_range: LOCK_MIN_RANGE,
        }
    }
}

/// The real instants a tracking measurement takes its angles and its distance at (`None`:
/// now, when the prism is sighted).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Instants {
    /// The angles' instant.
    pub(super) angles: Option<std::time::Instant>,
    /// The distance's instant.
    pub(super) distance: Option<std::time::Instant>,
}

/// A target the instrument can see now.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sighting {
    /// Its number: the scene's prisms first, then its reflectors.
    pub(super) index: usize,
    /// Where it is, station frame.
    pub(super) local: Vector3<f64>,
    /// Its exact direction and distance.
    pub(super) polar: PolarObservation,
    /// Its own error, 1σ per axis per measurement, metres.
    pub(super) sigma: f64,
    /// One of the scene's 360° prisms (its error the cyclic [`prism_error`] of the direction it
    /// is seen from), not a reflector (its error drawn for its place).
    pub(super) cyclic: bool,
}

/// The instrument's state.
pub struct VirtualStation {
    pub(super) config: VirtualStationConfig,
    pub(super) placement: SharedPlacement,
    pub(super) scene: Arc<dyn Scene>,
    pub(super) hz: f64,
    pub(super) v: f64,
    pub(super) locked: Option<usize>,
    pub(super) aim_mode: AimMode,
    /// The prism the instrument follows (LOCK), and the device time it last saw it.
    pub(super) tracking: Option<(usize, f64)>,
    pub(super) pending: Option<PolarObservation>,
    /// Rapid tracking on (TMC_DoMeasure RTRK_DIST), and the instrument's time (s since
    /// switched on) of its last measurement.
    pub(super) rapid: Option<Option<f64>>,
    /// The instrument clock's time of the pending measurement, ms.
    pub(super) pending_ms: f64,
    /// The PowerSearch window (AUT_SetSearchArea): centre Hz, V, width, height, radians.
    pub(super) search_area: Option<[f64; 4]>,
    pub(super) switched_on: std::time::Instant,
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

pub(super) fn wrap(a: f64) -> f64 {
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
            rapid: None,
            pending_ms: 0.0,
            search_area: None,
            switched_on: std::time::Instant::now(),
            answered: 0,
        }
    }

    /// Seconds of the instrument's own time since it was switched on: real time over the time
    /// scale (real time itself for an instrument without durations, time scale 0).
    fn seconds_on(&self) -> f64 {
        self.seconds_on_at(std::time::Instant::now())
    }

    /// [`Self::seconds_on`] at the real instant `at` (0 before it was switched on).
    fn seconds_on_at(&self, at: std::time::Instant) -> f64 {
        let real = at.saturating_duration_since(self.switched_on).as_secs_f64();
        if self.config.time_scale > 0.0 {
            real / self.config.time_scale
        } else {
            real
        }
    }

    /// The instrument's clock, ms: its own time since it was switched on, with its offset and
    /// drift, as its time stamps are.
    pub fn clock_ms(&self) -> f64 {
        self.clock_ms_at(std::time::Instant::now())
    }

    /// The instrument's clock at the real instant `at`, ms.
    fn clock_ms_at(&self, at: std::time::Instant) -> f64 {
        self.config.clock_offset_ms
            + self.seconds_on_at(at) * 1e3 * (1.0 + self.config.clock_drift_ppm * 1e-6)
    }

    /// Where the instrument stands now.
    fn placement(&self) -> super::Placement {
        *self.placement.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The real instant the instrument's clock read `clock_ms` (the inverse of its clock, for
    /// scoring a time mapping against the truth); `None` for an instrument without durations
    /// or a reading before it was switched on.
    pub fn instant_of_clock(&self, clock_ms: f64) -> Option<std::time::Instant> {
        let own_s = (clock_ms - self.config.clock_offset_ms)
            / 1e3
            / (1.0 + self.config.clock_drift_ppm * 1e-6);
        let real = own_s * self.config.time_scale;
        if !(self.config.time_scale > 0.0 && real.is_finite() && real >= 0.0) {
            return None;
        }
        self.switched_on.checked_add(Duration::from_secs_f64(real))
    }

    /// The instrument's own time, seconds (real time divided by the time scale); infinite for
    /// an instrument without durations.
    pub(super) fn device_s(&self) -> f64 {
        if self.config.time_scale > 0.0 {
            self.seconds_on()
        } else {
            f64::INFINITY
        }
    }

    /// LOCK: the telescope follows the locked prism to where it is now, when it is in sight,
    /// no nearer than the configured minimum range and has not moved faster than
    /// [`MAX_TRACK_RATE`] since it was last seen; otherwise the lock is lost. Called on every
    /// request and, by a running site, many times a second.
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
        // Nearer than LOCK's minimum range the tracker lets go; the ATR still sees the prism
        // where the telescope points, so a measurement there is still made.
        if p.sd < self.config.lock_min_range {
            self.tracking = None;
            return;
        }
        let turn = wrap(p.hz - self.hz).abs().max((p.v - self.v).abs());
        // An instrument without durations (time scale 0) follows anything.
        let allowed = if now.is_finite() {
            MAX_TRACK_RATE * (now - seen_at) + LOCK_FIELD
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

    pub(super) fn work(&self, seconds: f64) {
        let s = seconds * self.config.time_scale;
        if s > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(s));
        }
    }

    /// Every target the scene has: its prisms with the configured prism error and the ATR's
    /// full range (marked `true`: 360° prisms), then its other reflectors.
    pub(super) fn targets(&self) -> Vec<(Reflector, bool)> {
        let prisms = self.scene.prisms().into_iter().map(|position| {
            let prism = Reflector {
                position,
                sigma: self.config.prism_sigma,
                max_range: self.config.atr_range.1,
                facing: None,
            };
            (prism, true)
        });
        let reflectors = self.scene.reflectors().into_iter().map(|r| (r, false));
        prisms.chain(reflectors).collect()
    }

    /// Targets in the station frame with their exact polar direction, visible ones only: in
    /// the ATR's range and the target's own, within its acceptance angle, and no obstacle in
    /// the line of sight.
    pub(super) fn visible(&self) -> Vec<Sighting> {
        let place = self.placement();
        let to_station = place.station_to_site().inverse();
        let obstacles = self.scene.obstacles();
        let (near, far) = self.config.atr_range;
        self.targets()
            .iter()
            .enumerate()
            .filter(|(_, (t, _))| {
                let facing_ok = t.facing.is_none_or(|(normal, limit)| {
                    let line = place.position - t.position;
                    normal.angle(&line) <= limit
                });
                facing_ok
                    && !obstacles
                        .iter()
                        .any(|b| b.intersects_segment(&place.position, &t.position))
            })
            .filter_map(|(i, (t, cyclic))| {
                let local = to_station.transform_point(&t.position);
                let polar = PolarObservation::from_cartesian(&local)?;
                (polar.sd >= near && polar.sd <= far.min(t.max_range)).then_some(Sighting {
                    index: i,
                    local,
                    polar,
                    sigma: t.sigma,
                    cyclic: *cyclic,
                })
            })
            .collect()
    }

    /// The visible prism nearest the telescope's direction among those `inside` accepts.
    pub(super) fn nearest_visible(
        &self,
        inside: impl Fn(&PolarObservation) -> bool,
    ) -> Option<Sighting> {
        let (hz, v) = (self.hz, self.v);
        let off = |p: &PolarObservation| wrap(p.hz - hz).hypot(p.v - v);
        self.visible()
            .into_iter()
            .filter(|s| inside(&s.polar))
            .min_by(|a, b| off(&a.polar).total_cmp(&off(&b.polar)))
    }

    /// The visible prism nearest the telescope's direction within ± the half-widths around
    /// `(hz, v)`.
    fn nearest_in_window(
        &self,
        (hz, v): (f64, f64),
        half_hz: f64,
        half_v: f64,
    ) -> Option<Sighting> {
        self.nearest_visible(|p| wrap(p.hz - hz).abs() <= half_hz && (p.v - v).abs() <= half_v)
    }

    /// AUT_Search: turns the telescope onto the visible prism nearest the current direction
    /// within ± the search ranges (the ATR then sees it; fine adjustment comes next), or
    /// returns to where it was with AUT_NO_TARGET.
    pub(super) fn search(&mut self, half_hz: f64, half_v: f64) -> u16 {
        self.search_around((self.hz, self.v), half_hz, half_v)
    }

    /// A search for the visible prism nearest the current direction within ± the half-widths
    /// around `(hz, v)` (AUT_Search around the current direction, PowerSearch in its window).
    pub(super) fn search_around(&mut self, centre: (f64, f64), half_hz: f64, half_v: f64) -> u16 {
        let best = self.nearest_in_window(centre, half_hz, half_v);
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
    pub(super) fn fine_adjust(&mut self, half_hz: f64, half_v: f64) -> u16 {
        self.work(1.0);
        let best = self.nearest_in_window((self.hz, self.v), half_hz, half_v);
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
    pub(super) fn position(&mut self, hz: f64, v: f64, atr_mode: i64) -> u16 {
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

    /// A measurement as an instrument without ATR makes it: of the prism nearest where the
    /// telescope points (within 1°), or `None` when no prism is there.
    pub(super) fn measure_where_pointed(&mut self) -> Option<PolarObservation> {
        let (hz, v) = (self.hz, self.v);
        let near = self.nearest_visible(|p| wrap(p.hz - hz).hypot(p.v - v) < 1f64.to_radians());
        match near {
            Some(Sighting { index, .. }) => {
                self.locked = Some(index);
                self.do_measure();
            }
            None => self.locked = None,
        }
        self.pending.take()
    }

    /// A distance measurement of the locked prism where it is now.
    pub(super) fn do_measure(&mut self) -> u16 {
        self.work(1.5);
        let rc = self.measure_locked(self.config.instrument, None);
        self.pending_ms = self.clock_ms();
        rc
    }

    /// In rapid tracking, the latest measurement: a new one of the locked prism once
    /// `1 / tracking_rate_hz` of the instrument's time has passed since the last (never more often than
    /// the rate), with the tracking programme's noise, where the prism is then — its angles
    /// [`VirtualStationConfig::angle_lag_ms`] after its distance — stamped with the
    /// instrument's clock when the distance is taken; until then the same one again.
    pub(super) fn tracking_measurement(&mut self) {
        let Some(last) = self.rapid else {
            return;
        };
        let period = 1.0 / self.config.tracking_rate_hz.max(1e-3);
        let now = self.seconds_on();
        if last.is_some_and(|at| now - at < period) {
            return;
        }
        self.rapid = Some(Some(now));
        // Without LOCK following it the telescope stays where it was: a prism that has left the
        // ATR's view there gives angles only.
        if self.tracking.is_none() && !self.locked_in_view() {
            self.pending = None;
            return;
        }
        // The noise is keyed by the measurement's number in the programme as well.
        let number = (now / period).floor() as u64;
        // Stamped when the prism is seen: the scene is read right after the clock (reading it
        // after the measurement's work put the stamp late by that work, 200 times over at the
        // demo's speed). The later of the angles and the distance is now, the other the lag
        // before it.
        let at = std::time::Instant::now();
        let seen_ms = self.clock_ms_at(at);
        // Both instants from `at` when there is a lag (an instrument without durations has
        // none: its clock is real time, its work takes none).
        let lag_ms = self.config.angle_lag_ms;
        let earlier = (lag_ms != 0.0 && self.config.time_scale > 0.0)
            .then(|| Duration::try_from_secs_f64(lag_ms.abs() * 1e-3 * self.config.time_scale))
            .and_then(Result::ok)
            .and_then(|d| at.checked_sub(d));
        let (lag, stamp_ms) = match earlier {
            None => (Instants::default(), seen_ms),
            Some(earlier) if lag_ms > 0.0 => (
                Instants {
                    angles: Some(at),
                    distance: Some(earlier),
                },
                self.clock_ms_at(earlier),
            ),
            Some(earlier) => (
                Instants {
                    angles: Some(earlier),
                    distance: Some(at),
                },
                seen_ms,
            ),
        };
        self.measure_locked(self.config.tracking_instrument, Some((number, lag)));
        self.pending_ms = stamp_ms;
    }

    /// Whether the prism ATR last found is in sight within the ATR's view of where the
    /// telescope points.
    fn locked_in_view(&self) -> bool {
        let (hz, v) = (self.hz, self.v);
        self.locked.is_some_and(|i| {
            self.visible().into_iter().any(|s| {
                s.index == i
                    && wrap(s.polar.hz - hz).abs() <= ATR_VIEW
                    && (s.polar.v - v).abs() <= ATR_VIEW
            })
        })
    }

    /// The measurement a reading gets: in rapid tracking the latest tick's, else the pending
    /// one.
    pub(super) fn latest_measurement(&mut self) -> Option<PolarObservation> {
        self.tracking_measurement();
        self.pending
    }

    /// Where the scene's prism `index` was at the real instant `at`, station frame (`None` for a
    /// reflector, which does not move).
    fn prism_at(&self, index: usize, at: std::time::Instant) -> Option<Vector3<f64>> {
        let place = self.placement();
        let site = *self.scene.prisms_at(at).get(index)?;
        Some(place.station_to_site().inverse().transform_point(&site))
    }

    /// Measures the locked prism with `model`'s noise (keyed by what is measured from where,
    /// and by the tracking tick when there is one); a tracking measurement takes its angles and
    /// its distance of where the prism was at their own instants.
    fn measure_locked(&mut self, model: InstrumentModel, tick: Option<(u64, Instants)>) -> u16 {
        self.pending = None;
        let Some(i) = self.locked else {
            return NO_TARGET;
        };
        let Some(Sighting {
            local,
            sigma,
            cyclic,
            ..
        }) = self.visible().into_iter().find(|s| s.index == i)
        else {
            self.locked = None;
            return NO_TARGET;
        };
        // The noise of a measurement depends on what is measured from where (the prism's place
        // and the setup), not on how many measurements came before. The 360° prism on the arm
        // has its error as a smooth function of the direction it is seen from ([`prism_error`]:
        // the same for a prism at rest, slowly changing as it moves), static or tracking alike:
        // a real prism's cyclic error does not know how it is measured. A reflector (a control
        // prism, a tie, never tracked) has its own error drawn for its place. The instrument's
        // own noise is keyed by what is measured from where, and a tracking one by its number
        // in the programme as well.
        let place = self.placement();
        let what = [
            local.x,
            local.y,
            local.z,
            place.position.x,
            place.position.y,
            place.yaw,
        ];
        let setup = [place.position.x, place.position.y, place.yaw];
        let mut rng = match tick {
            None => SimRng::keyed(self.config.seed, &what),
            Some((t, _)) => {
                let mut keyed = [0.0; 7];
                keyed[..6].copy_from_slice(&what);
                keyed[6] = t as f64;
                SimRng::keyed(self.config.seed, &keyed)
            }
        };
        // A reflector's error is drawn for its place; the prism's is the cyclic function of
        // the direction it is seen from, wherever it was at the instant asked for (`None`: where
        // the sighting put it now).
        let drawn =
            (!cyclic).then(|| Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma);
        let seen = |at: Option<std::time::Instant>| {
            let there = at.and_then(|at| self.prism_at(i, at)).unwrap_or(local);
            let error =
                drawn.unwrap_or_else(|| prism_error(self.config.seed, &setup, &there, sigma));
            PolarObservation::from_cartesian(&(there + error))
        };
        let instants = tick.map(|(_, instants)| instants).unwrap_or_default();
        let (Some(angles), Some(distance)) = (seen(instants.angles), seen(instants.distance))
        else {
            return NO_TARGET;
        };
        let exact = PolarObservation::new(angles.hz, angles.v, distance.sd);
        let inst = model;
        let obs = PolarObservation::new(
            (exact.hz + rng.normal() * inst.angle_sigma).rem_euclid(std::f64::consts::TAU),
            exact.v + rng.normal() * inst.angle_sigma,
            exact.sd + rng.normal() * inst.distance_sigma(exact.sd),
        );
        // A static measurement leaves the telescope where ATR put it (its reading); in LOCK
        // the telescope follows the prism and a reading does not turn it.
        if tick.is_none() {
            self.hz = obs.hz;
            self.v = obs.v;
        }
        self.pending = Some(obs);
        0
    }

    /// Turns the telescope (for clients without motorised positioning, e.g. GSI Online).
    pub fn point(&mut self, hz: f64, v: f64) {
        self.hz = hz;
        self.v = v;
    }
}

/// The 360° prism's error, station frame, for every measurement of a scene's prism (static or
/// tracking; a scene's prisms share the function — the live site has the one on the arm): each
/// axis `σ √2 sin(6α + φ)`, `α` the horizontal direction the prism is seen in — the six corner
/// cubes' 60° period, an RMS of `σ` per axis over the directions, the phases `φ` fixed for the
/// seed and the setup. A prism at rest keeps its error; a moving one changes it slowly.
pub fn prism_error(seed: u64, setup: &[f64; 3], local: &Vector3<f64>, sigma: f64) -> Vector3<f64> {
    let alpha = local.y.atan2(local.x);
    let mut phases = SimRng::keyed(seed ^ 0x0360_0360, setup);
    let amplitude = sigma * std::f64::consts::SQRT_2;
    Vector3::from_fn(|_, _| {
        amplitude * (6.0 * alpha + phases.uniform() * std::f64::consts::TAU).sin()
    })
}
