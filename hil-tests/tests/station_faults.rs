//! The GeoCOM driver through the real serialport crate on a pseudo-terminal (and once over
//! TCP) against scripted devices that misbehave as field hardware does. Each fault ends in a
//! typed error with a clear message, or is absorbed, and the driver keeps working after it.

use std::time::{Duration, Instant};

use hil_tests::{Script, ScriptedDevice, Step, TempDir};
use tsloc_station::geocom::blocking::rpc;
use tsloc_station::geocom::{DriverError, Framing, GeoCom, LockStatus, Timeouts, crc16_arc};
use tsloc_station::host::{HostPort, SerialSettings};
use tsloc_station::{SearchWindow, TotalStation};

fn driver(address: &str, framing: Framing) -> GeoCom<HostPort> {
    let port = HostPort::open(
        address,
        &SerialSettings::default(),
        Duration::from_millis(300),
    )
    .expect("open the device");
    GeoCom::new(
        port,
        framing,
        Timeouts {
            default_ms: 400,
            positioning_ms: 400,
            fine_adjust_ms: 400,
            measure_ms: 1500,
        },
    )
}

fn precision_twice(first: Step) -> Script {
    Script::new()
        .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
        .then(first)
        .answer(rpc::GET_DOUBLE_PRECISION, "0,15")
}

#[test]
fn garbage_before_a_reply_is_skipped() {
    // A noise line, then XON/XOFF glitches in front of the reply on its own line.
    let script = Script::new()
        .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
        .then(Step::Raw(b"\x00\xff\xfe line noise\r\n".to_vec()))
        .then(Step::Reply("\x13\x11%R1P,0,{tr}:0,15\r\n".into()))
        .answer(rpc::GET_DOUBLE_PRECISION, "0,15");
    let dev = ScriptedDevice::on_pty(script, None).unwrap();
    let mut ts = driver(&dev.address, Framing::default());
    assert_eq!(ts.read_double_precision().unwrap(), 15);
    assert_eq!(ts.read_double_precision().unwrap(), 15);
    drop(ts);
    dev.finish().unwrap();
}

#[test]
fn a_reply_split_into_single_bytes_with_delays_is_reassembled() {
    for device in [
        ScriptedDevice::on_pty(
            precision_twice(Step::ReplyBytewise("%R1P,0,{tr}:0,15\r\n".into(), 5)),
            None,
        )
        .unwrap(),
        ScriptedDevice::on_tcp(precision_twice(Step::ReplyBytewise(
            "%R1P,0,{tr}:0,15\r\n".into(),
            5,
        )))
        .unwrap(),
    ] {
        let mut ts = driver(&device.address, Framing::default());
        assert_eq!(
            ts.read_double_precision().unwrap(),
            15,
            "{}",
            device.address
        );
        assert_eq!(ts.read_double_precision().unwrap(), 15);
        drop(ts);
        device.finish().unwrap();
    }
}

#[test]
fn a_truncated_reply_then_silence_is_a_timeout_and_the_driver_recovers() {
    let dev = ScriptedDevice::on_pty(
        precision_twice(Step::Raw(b"%R1P,0,{tr}:0,1".to_vec())),
        None,
    )
    .unwrap();
    let mut ts = driver(&dev.address, Framing::default());
    let started = Instant::now();
    let err = ts.read_double_precision().unwrap_err();
    assert!(
        matches!(
            err,
            DriverError::Timeout {
                rpc: rpc::GET_DOUBLE_PRECISION
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("108"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(3));
    // The partial line is gone: the next reply is read on its own.
    assert_eq!(ts.read_double_precision().unwrap(), 15);
    drop(ts);
    dev.finish().unwrap();
}

fn with_crc(line: &str) -> String {
    // `%R1P,0,<tr>,<crc>:<body>`: the CRC covers the line without it, as the driver checks.
    let (head, body) = line.split_once(':').unwrap();
    let unsigned = format!("{head}:{body}");
    let crc = crc16_arc(unsigned.as_bytes());
    format!("{head},{crc}:{body}\r\n")
}

#[test]
fn a_reply_with_a_wrong_crc_is_refused_as_a_checksum_error() {
    let good = with_crc("%R1P,0,{tr}:0,15");
    let bad = good.replace(":0,15", ":0,16");
    let _ = good;
    let script = Script::new()
        .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
        .then(Step::Reply(bad));
    let dev = ScriptedDevice::on_pty(script, None).unwrap();
    let mut ts = driver(
        &dev.address,
        Framing {
            leading_lf: false,
            crc: true,
            double_digits: 15,
        },
    );
    let err = ts.read_double_precision().unwrap_err();
    let text = err.to_string().to_lowercase();
    assert!(text.contains("crc") || text.contains("checksum"), "{err}");
    drop(ts);
    dev.finish().unwrap();
}

#[test]
fn a_late_reply_to_an_earlier_request_is_drained_not_taken() {
    // Request 1 gets no answer in time; its late reply arrives while request 2 waits.
    let script = Script::new()
        .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
        .then(Step::Request(rpc::READ_LOCK_STATUS))
        .then(Step::Raw(b"%R1P,0,1:0,7\r\n".to_vec()))
        .then(Step::Reply("%R1P,0,{tr}:0,1\r\n".into()));
    let dev = ScriptedDevice::on_pty(script, None).unwrap();
    let mut ts = driver(&dev.address, Framing::default());
    assert!(matches!(
        ts.read_double_precision(),
        Err(DriverError::Timeout { .. })
    ));
    assert_eq!(ts.lock_status().unwrap(), LockStatus::LockedIn);
    assert_eq!(ts.drained(), 1, "the late reply was counted and dropped");
    drop(ts);
    dev.finish().unwrap();
}

#[test]
fn no_target_and_a_lost_prism_are_typed_instrument_states() {
    // The driver switches the ATR on before its first fine adjustment.
    let script = Script::new()
        .answer(rpc::SET_USER_ATR_STATE, "0")
        .then(Step::Request(rpc::FINE_ADJUST))
        .then(Step::Reply("%R1P,0,{tr}:8710\r\n".into()))
        .answer(rpc::READ_LOCK_STATUS, "0,2");
    let dev = ScriptedDevice::on_pty(script, None).unwrap();
    let mut ts = driver(&dev.address, Framing::default());
    let err = ts.acquire(SearchWindow { hz: 0.01, v: 0.01 }).unwrap_err();
    assert!(
        matches!(
            err,
            DriverError::Instrument {
                rpc: rpc::FINE_ADJUST,
                code: 8710
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("AUT_NO_TARGET"), "{err}");
    // Tracking lost the prism: the instrument predicts its motion.
    assert_eq!(ts.lock_status().unwrap(), LockStatus::Prediction);
    drop(ts);
    dev.finish().unwrap();
}

#[test]
fn the_port_disappearing_mid_command_and_coming_back_is_survived() {
    let dir = TempDir::new("replug");
    let link = dir.0.join("ttyTS");
    let script = Script::new()
        .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
        .then(Step::Hangup);
    let mut first = ScriptedDevice::on_pty(script, Some(&link)).unwrap();
    let mut ts = driver(&first.address, Framing::default());
    first.release_slave();
    let err = ts.read_double_precision().unwrap_err();
    // The pty's master is gone: the read fails or times out, with the RPC named.
    assert!(
        matches!(
            err,
            DriverError::Io(_) | DriverError::Closed | DriverError::Timeout { .. }
        ),
        "{err}"
    );
    first.finish().unwrap();
    drop(ts);
    // The adapter comes back under the same name: reopen and carry on.
    let second = ScriptedDevice::on_pty(
        Script::new().answer(rpc::GET_DOUBLE_PRECISION, "0,15"),
        Some(&link),
    )
    .unwrap();
    let mut ts = driver(&second.address, Framing::default());
    assert_eq!(ts.read_double_precision().unwrap(), 15);
    drop(ts);
    second.finish().unwrap();
}

#[test]
fn an_unmet_expectation_fails_the_script() {
    let dev =
        ScriptedDevice::on_pty(Script::new().answer(rpc::READ_LOCK_STATUS, "0,1"), None).unwrap();
    let mut ts = driver(&dev.address, Framing::default());
    let _ = ts.read_double_precision();
    drop(ts);
    let err = dev.finish().unwrap_err();
    assert!(err.contains("got RPC 108 instead"), "{err}");
}

/// A device that never ends its reply, for about four seconds: bytes trickling in with no line
/// end, endless noise lines, or replies with stale transaction ids.
fn endless(kind: &str) -> Step {
    match kind {
        "trickle" => Step::ReplyBytewise("x".repeat(200), 20),
        "noise" => Step::ReplyBytewise("noise\r\n".repeat(80), 7),
        _ => Step::ReplyBytewise("%R1P,0,9999:0,15\r\n".repeat(30), 7),
    }
}

#[test]
fn a_command_deadline_bounds_trickling_noise_and_stale_replies() {
    // The command's 400 ms deadline holds however the device keeps the line busy; without it
    // each of these held the command for the device's whole 4 s.
    for kind in ["trickle", "noise", "stale"] {
        for tcp in [false, true] {
            let script = Script::new()
                .then(Step::Request(rpc::GET_DOUBLE_PRECISION))
                .then(endless(kind));
            let dev = if tcp {
                ScriptedDevice::on_tcp(script)
            } else {
                ScriptedDevice::on_pty(script, None)
            }
            .unwrap();
            let mut ts = driver(&dev.address, Framing::default());
            let started = Instant::now();
            let err = ts.read_double_precision().unwrap_err();
            let took = started.elapsed();
            eprintln!(
                "{kind} over {}: {err} after {took:?}",
                if tcp { "TCP" } else { "pty" }
            );
            assert!(
                matches!(err, DriverError::Timeout { .. }),
                "{kind}/{tcp}: {err}"
            );
            assert!(
                took < Duration::from_secs(2),
                "{kind} over tcp={tcp} held the 400 ms command for {took:?}"
            );
            // The device is still sending: leave it (its script fails on the closed line).
            drop(ts);
            drop(dev);
        }
    }
}
