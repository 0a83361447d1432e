//! The virtual station's GeoCOM dialect: each RPC a request line names, answered from the
//! instrument's state ([`super::instrument`]) with the codes a Leica instrument gives, and the
//! refusals it makes (unknown RPCs, bad parameters, a wrong CRC).

use tsloc_station::geocom::blocking::rpc;
use tsloc_station::geocom::{ReplyError, ReplyErrorKind, crc16_arc, parse_request};

use crate::station::instrument::{ANGLES_ONLY, AimMode, NO_TARGET, NOT_ENABLED, VirtualStation};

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

impl VirtualStation {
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
                // RTRK_DIST (8) starts rapid tracking: a new measurement at each tick of the
                // tracking rate until STOP or CLEAR (reference §2.15).
                match (long(0), long(1)) {
                    (Some(command), Some(0..=2)) => match command {
                        0 => {
                            self.rapid = None;
                            "0".into()
                        }
                        3 | 4 | 11 => {
                            self.rapid = None;
                            self.pending = None;
                            "0".into()
                        }
                        8 => {
                            self.rapid = Some(None);
                            self.tracking_measurement();
                            "0".into()
                        }
                        1 | 6 | 10 => {
                            self.rapid = None;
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
            rpc::GET_SIMPLE_MEA | rpc::GET_FULL_MEAS => match self.latest_measurement() {
                Some(o) if req.rpc == rpc::GET_SIMPLE_MEA => {
                    format!("0,{:.10},{:.10},{:.4}", o.hz, o.v, o.sd)
                }
                // TMC_GetFullMeas: Hz, V, angle accuracy, cross and length inclination, their
                // accuracy, slope distance, and the distance time in ms as a double.
                Some(o) => format!(
                    "0,{:.10},{:.10},0.0000048,0.0000012,-0.0000007,0.0000048,{:.4},{:.1}",
                    o.hz, o.v, o.sd, self.pending_ms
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
    use std::sync::Arc;
    use std::time::Duration;

    use tsloc_solver::nalgebra::Vector3;
    use tsloc_solver::{InstrumentModel, PolarObservation};

    use super::*;
    use crate::station::Scene;
    use crate::station::instrument::{VirtualStationConfig, wrap};
    use crate::station::{Placement, Reflector};

    use crate::station::one_prism_station as station;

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

    /// An instrument levelled at the origin, Hz 0 along +y, looking at `scene`.
    fn at_origin(config: VirtualStationConfig, scene: Arc<dyn Scene>) -> VirtualStation {
        let place = Arc::new(std::sync::Mutex::new(Placement {
            position: Vector3::zeros(),
            yaw: 0.0,
        }));
        VirtualStation::new(config, place, scene)
    }

    /// LOCK on, the prism in view fine-adjusted onto and locked in.
    fn lock_on(s: &mut VirtualStation) {
        assert_eq!(ask(s, "%R1Q,18007,1:1\r\n"), ["0"]);
        assert_eq!(ask(s, "%R1Q,9037,2:0.01,0.01,0\r\n"), ["0"]);
        assert_eq!(ask(s, "%R1Q,9013,3:\r\n"), ["0"]);
    }

    #[test]
    fn a_locked_instrument_follows_its_prism_and_loses_one_that_moves_too_fast() {
        let prism = Arc::new(MovingPrism(std::sync::Mutex::new(Vector3::new(
            0.0, 10.0, 0.0,
        ))));
        let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 1);
        // A thousand instrument seconds per real second.
        config.time_scale = 1e-3;
        let mut s = at_origin(config, prism.clone());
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

    #[test]
    fn a_locked_prism_nearer_than_the_lock_minimum_range_is_lost() {
        let prism = Arc::new(MovingPrism(std::sync::Mutex::new(Vector3::new(
            0.0, 10.0, 0.0,
        ))));
        let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 1);
        config.time_scale = 1e-3;
        assert_eq!(config.lock_min_range, 5.0);
        let mut s = at_origin(config, prism.clone());
        lock_on(&mut s);
        // The prism walks towards the instrument along the line of sight, 0.1 m a step: held
        // down to 5 m, lost below it.
        let mut lost_at = None;
        for step in 1..=60 {
            std::thread::sleep(Duration::from_millis(1));
            let y = 10.0 - 0.1 * f64::from(step);
            *prism.0.lock().unwrap() = Vector3::new(0.0, y, 0.0);
            s.track();
            if !s.is_tracking() {
                lost_at = Some(y);
                break;
            }
        }
        let y = lost_at.expect("the lock was held to 4 m");
        assert!((4.85..5.0).contains(&y), "lost at {y} m");
        assert_eq!(ask(&mut s, "%R1Q,6021,4:\r\n"), ["0", "0"]);
        // ATR still finds it there (1.5 m) and it is measured, but LOCK lets go at once.
        assert_eq!(ask(&mut s, "%R1Q,9037,5:0.01,0.01,0\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,6021,6:\r\n"), ["0", "0"]);
        assert_eq!(ask(&mut s, "%R1Q,2008,7:1,1\r\n"), ["0"]);
        let full = ask(&mut s, "%R1Q,2167,8:0,1\r\n");
        assert_eq!(full[0], "0", "{full:?}");
        let sd: f64 = full[7].parse().unwrap();
        assert!((sd - y).abs() < 0.02, "{sd} m at {y} m");
        // In rapid tracking without the lock the telescope stays: the prism still there is
        // measured, one that walked out of the ATR's view gives angles only.
        assert_eq!(ask(&mut s, "%R1Q,2008,9:8,1\r\n"), ["0"]);
        assert_eq!(ask(&mut s, "%R1Q,2167,10:0,1\r\n")[0], "0");
        *prism.0.lock().unwrap() = Vector3::new(0.5, y, 0.0);
        std::thread::sleep(Duration::from_millis(1));
        assert_eq!(ask(&mut s, "%R1Q,2167,11:0,1\r\n")[0], "1285");
    }

    /// One prism at rest until it is started, then moving at a constant velocity (real time).
    struct SteadyPrism {
        start: std::sync::Mutex<Option<std::time::Instant>>,
        from: Vector3<f64>,
        velocity: Vector3<f64>,
    }

    impl SteadyPrism {
        fn at(&self, at: std::time::Instant) -> Vector3<f64> {
            let moving = match *self.start.lock().unwrap() {
                Some(start) => crate::seconds_between(start, at).max(0.0),
                None => 0.0,
            };
            self.from + self.velocity * moving
        }
    }

    impl Scene for SteadyPrism {
        fn prisms(&self) -> Vec<Vector3<f64>> {
            vec![self.at(std::time::Instant::now())]
        }
        fn prisms_at(&self, at: std::time::Instant) -> Vec<Vector3<f64>> {
            vec![self.at(at)]
        }
        fn obstacles(&self) -> Vec<tsloc_solver::plan::Aabb> {
            Vec::new()
        }
    }

    #[test]
    fn a_tracking_measurement_takes_its_angles_the_lag_after_its_stamped_distance() {
        for lag_ms in [80.0, -80.0, 0.0] {
            // A hundred instrument seconds per real second; the prism still while the
            // instrument locks on, then 1 m/s of the instrument's time away from it and across
            // its line of sight at 10 m. No noise.
            let scale = 0.01;
            let prism = Arc::new(SteadyPrism {
                start: std::sync::Mutex::new(None),
                from: Vector3::new(0.0, 10.0, 0.0),
                velocity: Vector3::new(0.7, 0.7, 0.0) / scale,
            });
            let mut config = VirtualStationConfig::new("Virtual TS16", InstrumentModel::TS16, 1);
            config.time_scale = scale;
            config.angle_lag_ms = lag_ms;
            config.tracking_rate_hz = 50.0;
            config.tracking_instrument = InstrumentModel {
                angle_sigma: 0.0,
                distance_sigma_constant: 0.0,
                distance_sigma_ppm: 0.0,
            };
            let mut s = at_origin(config, prism.clone());
            lock_on(&mut s);
            assert_eq!(ask(&mut s, "%R1Q,2008,4:8,1\r\n"), ["0"]);
            *prism.start.lock().unwrap() = Some(std::time::Instant::now());
            std::thread::sleep(Duration::from_millis(5));
            let full = ask(&mut s, "%R1Q,2167,5:0,1\r\n");
            assert_eq!(full[0], "0", "{full:?}");
            let number = |k: usize| full[k].parse::<f64>().unwrap();
            let (hz, v, sd, stamp) = (number(1), number(2), number(7), number(8));
            // The stamp is the distance's instant: the prism was that far then.
            let distance_at = s.instant_of_clock(stamp).unwrap();
            let there = prism.at(distance_at);
            // The stamp is written to 0.1 ms (0.1 mm at 1 m/s), the scene read a few real
            // microseconds after the clock (a few tenths of a millimetre at this speed).
            assert!((there.norm() - sd).abs() < 2e-3, "lag {lag_ms}: distance");
            // The angles are of where it was the lag after.
            let lag_real = Duration::from_secs_f64(lag_ms.abs() * 1e-3 * scale);
            let angles_at = if lag_ms >= 0.0 {
                distance_at + lag_real
            } else {
                distance_at - lag_real
            };
            let seen = PolarObservation::from_cartesian(&prism.at(angles_at)).unwrap();
            let off = (wrap(seen.hz - hz) * sd).hypot((seen.v - v) * sd);
            assert!(off < 2e-3, "lag {lag_ms}: angles {off} m off");
            // And not those of the distance's instant: the prism's move over the lag across the
            // line of sight (about 50 mm at 80 ms).
            let unlagged = PolarObservation::from_cartesian(&there).unwrap();
            let across = wrap(unlagged.hz - hz) * sd;
            let moved = prism.at(angles_at) - there;
            let line = there.normalize();
            let expected = (moved - line * line.dot(&moved)).norm();
            assert!(
                (across.abs() - expected).abs() < 3e-3 && (lag_ms == 0.0 || expected > 0.04),
                "lag {lag_ms}: {across} m across, {expected} expected"
            );
        }
    }
}
