//! The GeoCOM driver against the scripted wire-protocol transport of `common`.

mod common;

use common::{Script, Step, reply};
use tsloc_station::geocom::{
    DriverError, Framing, Generation, GeoCom, Quality, Timeouts, crc16_arc,
};
use tsloc_station::{Reflector, SearchWindow, Target, TotalStation};

fn driver(steps: Vec<Step>) -> GeoCom<Script> {
    GeoCom::new(Script::new(steps), Framing::default(), Timeouts::default())
}

#[test]
fn identify_reads_name_serial_versions_and_device_config() {
    let mut ts = driver(identify_viva(
        "%R1P,0,1:0,\"TS16 1\\\" R500\"",
        "%R1P,0,2:0,1234567",
    ));
    let info = ts.identify().unwrap();
    assert_eq!(info.name.as_str(), "TS16 1\" R500");
    assert_eq!(info.serial, 1234567);
    assert_eq!((info.protocol.release, info.protocol.version), (1, 50));
    assert_eq!(
        (
            info.firmware.release,
            info.firmware.version,
            info.firmware.subversion
        ),
        (7, 20, 1)
    );
    assert_eq!((info.family, ts.generation()), ("Viva", Generation::Viva));
    // 3084 = 0x0C0C: motorised, ATR, reflectorless, PowerSearch.
    assert!(info.capabilities.motorised && info.capabilities.atr);
    assert!(info.capabilities.reflectorless && info.capabilities.power_search);
}

#[test]
fn measurement_keeps_the_quality_and_drops_a_stale_distance() {
    let mut ts = driver(vec![
        Step::Expect("%R1Q,2008,1:1,1\r\n"),
        reply("%R1P,0,1:0"),
        Step::Expect("%R1Q,2108,2:14000,1\r\n"),
        reply("%R1P,0,2:1283,1.25,1.5,10.3"),
        Step::Expect("%R1Q,2008,3:1,1\r\n"),
        reply("%R1P,0,3:0"),
        Step::Expect("%R1Q,2108,4:14000,1\r\n"),
        reply("%R1P,0,4:1285,1.25,1.5,10.3"),
    ]);
    fn host_clock() -> tsloc_station::Instant {
        tsloc_station::Instant::from_millis(1_700_000_000_123)
    }
    ts.set_clock(host_clock);
    let full = ts.measure().unwrap();
    assert_eq!(
        (full.host_time_ms, full.instrument_time_ms),
        (Some(1_700_000_000_123), None)
    );
    assert_eq!(
        (full.hz, full.v, full.sd, full.quality),
        (1.25, 1.5, Some(10.3), Quality::NotFullyCorrected)
    );
    let angles = ts.measure().unwrap();
    assert_eq!((angles.sd, angles.quality), (None, Quality::AnglesOnly));
    assert_eq!(ts.into_inner().timeouts.as_slice(), [15_000; 4]);
}

#[test]
fn a_late_reply_is_drained_and_noise_is_skipped() {
    let mut ts = driver(vec![
        Step::Expect("%R1Q,9027,1:1.5,1.6,0,0,0\r\n"),
        Step::Timeout,
        Step::Expect("%R1Q,0,2:\r\n"),
        // The late answer to request 1, then noise, then the answer to request 2.
        Step::Reply(b"%R1P,0,1:0\r\n\x00\x13garbage\r\n%R1P,0,2:0\r\n".to_vec()),
    ]);
    assert_eq!(ts.aim(1.5, 1.6), Err(DriverError::Timeout { rpc: 9027 }));
    ts.call(0, &[], 1000, |_| Ok(())).unwrap();
    assert_eq!(ts.drained(), 1);
    assert_eq!(ts.into_inner().timeouts.as_slice(), [30_000, 1000]);
}

#[test]
fn instrument_errors_com_errors_and_bad_crc_are_typed() {
    let mut ts = driver(vec![
        Step::Expect("%R1Q,18005,1:1\r\n"),
        reply("%R1P,0,1:0"),
        Step::Expect("%R1Q,9037,2:0.1,0.1,0\r\n"),
        reply("%R1P,0,2:8710"),
        Step::Expect("%R1Q,5004,3:\r\n"),
        reply("%R1P,3081,3:0"),
        Step::Expect("%R1Q,5003,4:\r\n"),
        reply("%R1P,0,4,12345:0,1"),
        Step::Expect("%R1Q,5003,5:\r\n"),
        Step::Reply(b"%R1P,0,5:0,1".to_vec()),
    ]);
    let err = ts.acquire(SearchWindow { hz: 0.1, v: 0.1 }).unwrap_err();
    assert_eq!(
        err,
        DriverError::Instrument {
            rpc: 9037,
            code: 8710
        }
    );
    assert_eq!(
        err.to_string(),
        "RPC 9037: instrument error 8710 (AUT_NO_TARGET)"
    );
    assert_eq!(
        ts.identify().unwrap_err(),
        DriverError::Com {
            rpc: 5004,
            code: 3081
        }
    );
    let crc = ts.call(5003, &[], 100, |r| r.param(0)?.long()).unwrap_err();
    assert!(
        matches!(crc, DriverError::Reply(e) if e.offset == 9 && matches!(e.kind, tsloc_station::geocom::ReplyErrorKind::CrcMismatch { received: 12345, .. })),
        "{crc:?}"
    );
    // A reply cut off and then silence: the transport closes.
    assert_eq!(
        ts.call(5003, &[], 100, |r| r.param(0)?.long()).unwrap_err(),
        DriverError::Closed
    );
}

#[test]
fn fine_adjustment_switches_the_atr_on_once_and_again_after_it_was_refused() {
    // An instrument keeps the aiming mode its last user left (GeoComPy `geo/aus.py`,
    // `geo/aut.py`: AUT_FineAdjust answers AUT_NOT_ENABLED with the ATR off).
    let window = SearchWindow { hz: 0.1, v: 0.1 };
    let mut ts = driver(vec![
        // On once; a fine adjustment that finds nothing leaves it on.
        Step::Expect("%R1Q,18005,1:1\r\n"),
        reply("%R1P,0,1:0"),
        Step::Expect("%R1Q,9037,2:0.1,0.1,0\r\n"),
        reply("%R1P,0,2:8710"),
        Step::Expect("%R1Q,9037,3:0.1,0.1,0\r\n"),
        reply("%R1P,0,3:0"),
        // Switched off behind the driver's back (the keyboard): on again, once more.
        Step::Expect("%R1Q,9037,4:0.1,0.1,0\r\n"),
        reply("%R1P,0,4:8714"),
        Step::Expect("%R1Q,18005,5:1\r\n"),
        reply("%R1P,0,5:0"),
        Step::Expect("%R1Q,9037,6:0.1,0.1,0\r\n"),
        reply("%R1P,0,6:0"),
        // Refused again after that: the error, not a loop.
        Step::Expect("%R1Q,9029,7:0.1,0.1,0\r\n"),
        reply("%R1P,0,7:8714"),
        Step::Expect("%R1Q,18005,8:1\r\n"),
        reply("%R1P,0,8:0"),
        Step::Expect("%R1Q,9029,9:0.1,0.1,0\r\n"),
        reply("%R1P,0,9:8714"),
        // LOCK includes the ATR: switching ATR on now would end the LOCK mode, even when
        // AUT_LockIn found nothing to lock on.
        Step::Expect("%R1Q,18007,10:1\r\n"),
        reply("%R1P,0,10:0"),
        Step::Expect("%R1Q,9013,11:\r\n"),
        reply("%R1P,0,11:8710"),
        Step::Expect("%R1Q,9037,12:0.1,0.1,0\r\n"),
        reply("%R1P,0,12:0"),
        // LOCK off: the ATR is switched on again before the next fine adjustment.
        Step::Expect("%R1Q,18007,13:0\r\n"),
        reply("%R1P,0,13:0"),
        Step::Expect("%R1Q,18005,14:1\r\n"),
        reply("%R1P,0,14:0"),
        Step::Expect("%R1Q,9037,15:0.1,0.1,0\r\n"),
        reply("%R1P,0,15:0"),
    ]);
    assert_eq!(
        ts.acquire(window).unwrap_err(),
        DriverError::Instrument {
            rpc: 9037,
            code: 8710
        }
    );
    ts.acquire(window).unwrap();
    ts.acquire(window).unwrap();
    assert_eq!(
        ts.search(window).unwrap_err(),
        DriverError::Instrument {
            rpc: 9029,
            code: 8714
        }
    );
    assert!(ts.set_lock(true).is_err());
    ts.acquire(window).unwrap();
    ts.set_lock(false).unwrap();
    ts.acquire(window).unwrap();
}

#[test]
fn target_lock_and_crc_framing() {
    let crc_line = |text: &str| {
        let (head, tail) = text.split_once(':').unwrap();
        let crc = crc16_arc(text.as_bytes());
        format!("{head},{crc}:{tail}\r\n")
    };
    let lines: Vec<String> = [
        "%R1Q,17021,1:0",
        "%R1Q,17008,2:3",
        "%R1Q,18007,3:1",
        "%R1Q,9013,4:",
    ]
    .iter()
    .map(|t| crc_line(t))
    .collect();
    let leak = |s: String| -> &'static str { Box::leak(s.into_boxed_str()) };
    let mut steps = Vec::new();
    for (i, l) in lines.into_iter().enumerate() {
        steps.push(Step::Expect(leak(format!("\n{l}"))));
        steps.push(Step::Reply(
            crc_line(&format!("%R1P,0,{}:0", i + 1)).into_bytes(),
        ));
    }
    let script = Script::new(steps);
    let mut ts = GeoCom::new(
        script,
        Framing {
            leading_lf: true,
            crc: true,
            double_digits: 15,
        },
        Timeouts::default(),
    );
    ts.set_target(Target::Prism(Reflector::Prism360)).unwrap();
    ts.set_lock(true).unwrap();
}

#[test]
fn rpcs_the_generation_lacks_are_refused_before_sending() {
    let mut steps = identify_tps1000();
    steps.extend([
        // TPS1000: lock through AUT_SetLockStatus, then AUT_LockIn.
        Step::Expect("%R1Q,9020,6:1\r\n"),
        reply("%R1P,0,6:0"),
        Step::Expect("%R1Q,9013,7:\r\n"),
        reply("%R1P,0,7:0"),
    ]);
    let mut ts = driver(steps);
    assert_eq!(ts.identify().unwrap().family, "TPS1000");
    assert_eq!(ts.generation(), Generation::Tps1000);
    ts.set_lock(true).unwrap();
    // BAP_SetTargetType (17021) arrived with TPS1100: nothing is sent.
    let err = ts
        .set_target(Target::Prism(Reflector::Prism360))
        .unwrap_err();
    assert_eq!(
        err,
        DriverError::Unsupported {
            rpc: 17021,
            generation: Generation::Tps1000
        }
    );
    assert_eq!(
        err.to_string(),
        "RPC 17021 (BAP_SetTargetType) does not exist on Tps1000 instruments"
    );
}

#[test]
fn typed_tracking_and_setup_calls() {
    let mut ts = driver(vec![
        Step::Expect("%R1Q,111,1:1\r\n"),
        reply("%R1P,0,1:5"),
        Step::Expect("%R1Q,108,2:\r\n"),
        reply("%R1P,0,2:0,9"),
        Step::Expect("%R1Q,18005,3:1\r\n"),
        reply("%R1P,0,3:0"),
        // ATR known on: the search goes out alone.
        Step::Expect("%R1Q,9029,4:0.1,0.05,0\r\n"),
        reply("%R1P,0,4:8710"),
        Step::Expect("%R1Q,9011,5:60.0,7.0\r\n"),
        reply("%R1P,0,5:0"),
        Step::Expect("%R1Q,6021,6:\r\n"),
        reply("%R1P,0,6:0,2"),
        Step::Expect("%R1Q,2107,7:1\r\n"),
        reply("%R1P,0,7:1288,0.5,1.6"),
        Step::Expect("%R1Q,2117,8:\r\n"),
        reply("%R1P,0,8:0,0.5,1.6,33.25"),
        Step::Expect("%R1Q,9028,9:0,0,0\r\n"),
        reply("%R1P,0,9:0"),
    ]);
    ts.switch_on().unwrap(); // RC 5: already on
    assert_eq!(ts.read_double_precision().unwrap(), 9);
    // The driver now writes doubles with 9 decimals at most.
    ts.set_atr(true).unwrap();
    assert_eq!(
        ts.search(SearchWindow { hz: 0.1, v: 0.05 }).unwrap_err(),
        DriverError::Instrument {
            rpc: 9029,
            code: 8710
        }
    );
    ts.set_positioning_timeout(90.0, 2.0).unwrap();
    assert_eq!(
        ts.lock_status().unwrap(),
        tsloc_station::geocom::LockStatus::Prediction
    );
    assert_eq!(ts.angles().unwrap(), (0.5, 1.6, Quality::AnglesOnly));
    assert_eq!(ts.quick_distance().unwrap(), (0.5, 1.6, 33.25));
    ts.change_face().unwrap();
}

/// The five identify exchanges of a TPS1000 (a TC1800, device class 2), ids 1–5.
fn identify_tps1000() -> Vec<Step> {
    vec![
        Step::Expect("%R1Q,5004,1:\r\n"),
        reply("%R1P,0,1:0,\"TC1800\""),
        Step::Expect("%R1Q,5003,2:\r\n"),
        reply("%R1P,0,2:0,42"),
        Step::Expect("%R1Q,110,3:\r\n"),
        reply("%R1P,0,3:0,1,0,0"),
        Step::Expect("%R1Q,5034,4:\r\n"),
        reply("%R1P,0,4:0,2,0,0"),
        Step::Expect("%R1Q,5035,5:\r\n"),
        reply("%R1P,0,5:0,2,12"),
    ]
}

/// The five identify exchanges of a Viva instrument (device class 600), ids 1–5, with the
/// name and serial replies given.
fn identify_viva(name_reply: &'static str, serial_reply: &'static str) -> Vec<Step> {
    vec![
        Step::Expect("%R1Q,5004,1:\r\n"),
        reply(name_reply),
        Step::Expect("%R1Q,5003,2:\r\n"),
        reply(serial_reply),
        Step::Expect("%R1Q,110,3:\r\n"),
        reply("%R1P,0,3:0,1,50,0"),
        Step::Expect("%R1Q,5034,4:\r\n"),
        reply("%R1P,0,4:0,7,20,1"),
        Step::Expect("%R1Q,5035,5:\r\n"),
        reply("%R1P,0,5:0,600,3084"),
    ]
}

#[test]
fn the_full_measurement_distance_time_is_a_double_in_any_form() {
    // TMC_GetFullMeas's dDistTime is a double (GeoComPy float, DMPACK REAL64): an integer, a
    // decimal and an exponent form all read, rounded to whole milliseconds.
    let mut steps = identify_viva("%R1P,0,1:0,\"TS16\"", "%R1P,0,2:0,1");
    let forms = ["81234567", "81234567.4", "8.1234568E+07", "8.1234567e7"];
    let ids = ["6", "7", "8", "9", "10", "11", "12", "13"];
    let mut lines = Vec::new();
    for (k, form) in forms.iter().enumerate() {
        let (m, f) = (ids[2 * k], ids[2 * k + 1]);
        lines.push((
            format!("%R1Q,2008,{m}:1,1\r\n"),
            format!("%R1P,0,{m}:0"),
            format!("%R1Q,2167,{f}:14000,1\r\n"),
            format!("%R1P,0,{f}:0,1.25,1.5,0.0000048,0.0000012,-0.0000007,0.0000048,10.3,{form}"),
        ));
    }
    let lines: &'static [(String, String, String, String)] = Box::leak(lines.into_boxed_slice());
    for (a, b, c, d) in lines {
        steps.extend([
            Step::Expect(a.as_str()),
            reply(b.as_str()),
            Step::Expect(c.as_str()),
            reply(d.as_str()),
        ]);
    }
    let mut ts = driver(steps);
    assert_eq!(ts.identify().unwrap().family, "Viva");
    let got: Vec<Option<i64>> = (0..4)
        .map(|_| ts.measure().unwrap().instrument_time_ms)
        .collect();
    assert_eq!(
        got,
        [
            Some(81_234_567),
            Some(81_234_567),
            Some(81_234_568),
            Some(81_234_567)
        ]
    );
}

#[test]
fn abort_stops_the_measurement_program_with_tmc_stop() {
    // TMC_DoMeasure(TMC_STOP = 0); TMC_CLEAR (3) would only clear the data.
    let mut ts = driver(vec![
        Step::Expect("%R1Q,2008,1:0,1\r\n"),
        reply("%R1P,0,1:0"),
    ]);
    ts.abort().unwrap();
}

#[test]
fn device_class_350_is_a_tdra6000() {
    assert_eq!(
        tsloc_station::geocom::blocking::generation_of(350),
        Generation::Ts30
    );
}

/// A UART FIFO: ready only when the device has sent something, no timeouts of its own.
struct Fifo {
    rx: std::collections::VecDeque<u8>,
    sent: Vec<u8>,
}

impl embedded_io::ErrorType for Fifo {
    type Error = embedded_io::ErrorKind;
}

impl embedded_io::Read for Fifo {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        let n = buf.len().min(self.rx.len());
        for slot in buf.iter_mut().take(n) {
            *slot = self.rx.pop_front().unwrap_or(0);
        }
        Ok(n)
    }
}

impl embedded_io::ReadReady for Fifo {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        Ok(!self.rx.is_empty())
    }
}

impl embedded_io::Write for Fifo {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.sent.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// A delay that only advances a shared virtual clock.
struct VirtualDelay(std::rc::Rc<std::cell::Cell<u64>>);

impl embedded_hal::delay::DelayNs for VirtualDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.0.set(self.0.get() + u64::from(ns));
    }
}

#[test]
fn a_uart_without_read_timeouts_gets_each_deadline_from_the_firmware_clock() {
    let nanos = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let clock = {
        let nanos = nanos.clone();
        move || tsloc_station::Instant::from_millis(nanos.get() / 1_000_000)
    };
    let fifo = Fifo {
        rx: b"%R1P,0,1:0,1234567\r\n".iter().copied().collect(),
        sent: Vec::new(),
    };
    let uart = tsloc_station::Polled::new(fifo, clock, VirtualDelay(nanos.clone()), 500);
    let mut ts = GeoCom::new(uart, Framing::default(), Timeouts::default());
    let (_, serial) = ts.call(5003, &[], 100, |r| r.param(0)?.long()).unwrap();
    assert_eq!(serial, 1234567);
    // Silence: the call ends at its deadline on the virtual clock, not never.
    assert_eq!(
        ts.call(5004, &[], 250, |_| Ok(())),
        Err(DriverError::Timeout { rpc: 5004 })
    );
    assert_eq!(nanos.get() / 1_000_000, 250);
    let (fifo, _, _) = ts.into_inner().into_inner();
    assert_eq!(fifo.sent, b"%R1Q,5003,1:\r\n%R1Q,5004,2:\r\n");
}

#[test]
fn tracking_locks_starts_rapid_tracking_reads_full_measurements_and_clears() {
    use tsloc_station::tracking::TrackingStation;
    let mut steps = identify_viva("%R1P,0,1:0,\"TS16\"", "%R1P,0,2:0,7");
    steps.extend([
        // LOCK on (AUS_SetUserLockState), AUT_LockIn, TMC_DoMeasure(RTRK_DIST, AUTO_INC).
        Step::Expect("%R1Q,18007,6:1\r\n"),
        reply("%R1P,0,6:0"),
        Step::Expect("%R1Q,9013,7:\r\n"),
        reply("%R1P,0,7:0"),
        Step::Expect("%R1Q,2008,8:8,1\r\n"),
        reply("%R1P,0,8:0"),
        Step::Expect("%R1Q,2167,9:0,1\r\n"),
        reply("%R1P,0,9:0,1.25,1.5,0.0000048,0,0,0.0000048,10.3004,123456"),
        // The prism hidden: angles only, no distance and no time.
        Step::Expect("%R1Q,2167,10:0,1\r\n"),
        reply("%R1P,0,10:1285,1.26,1.5,0.0000048,0,0,0.0000048,0,0"),
        // TMC_DoMeasure(CLEAR), LOCK off.
        Step::Expect("%R1Q,2008,11:3,1\r\n"),
        reply("%R1P,0,11:0"),
        Step::Expect("%R1Q,18007,12:0\r\n"),
        reply("%R1P,0,12:0"),
    ]);
    let mut ts = driver(steps);
    ts.identify().unwrap();
    ts.start_tracking().unwrap();
    let first = ts.tracking_reading().unwrap();
    assert_eq!(
        (first.sd, first.instrument_time_ms),
        (Some(10.3004), Some(123_456))
    );
    let hidden = ts.tracking_reading().unwrap();
    assert_eq!((hidden.sd, hidden.instrument_time_ms), (None, None));
    ts.stop_tracking().unwrap();
}

#[test]
fn tracking_is_refused_before_sending_on_an_instrument_without_full_measurements() {
    use tsloc_station::tracking::TrackingStation;
    let mut ts = driver(identify_tps1000());
    ts.identify().unwrap();
    assert_eq!(
        ts.start_tracking().unwrap_err(),
        DriverError::Unsupported {
            rpc: 2167,
            generation: Generation::Tps1000
        }
    );
}
