//! `tsloc station` over real TCP on loopback against the test GeoCOM device, recording a trace
//! that `tsloc trace replay` then decodes; and a port that does not exist.

mod common;

use common::{assert_success, json_lines, tsloc};

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;

use serde_json::Value;
use tsloc_sim::geocom_device::GeoComDevice;

/// Serves one connection with the test device; returns the port.
fn serve_once() -> (u16, std::thread::JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let handle = std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        let device = GeoComDevice::default();
        let mut writer = stream.try_clone().unwrap();
        let mut reader = BufReader::new(stream);
        let mut line = Vec::new();
        while reader.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
            if let Some(answer) = device.answer(&line) {
                writer.write_all(answer.as_bytes()).unwrap();
            }
            line.clear();
        }
    });
    (port, handle)
}

#[test]
fn station_info_and_measure_over_tcp_with_a_recorded_trace() {
    let (port, dev) = serve_once();
    let addr = format!("tcp:127.0.0.1:{port}");
    let out = tsloc(&["station", "info", "--port", &addr, "--json"]);
    assert_success(&out);
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["name"], "TS16 1\" R500");
    assert_eq!(info["serial"], 1234567);
    assert_eq!(info["family"], "Viva");
    assert_eq!(info["capabilities"]["atr"], true);
    dev.join().unwrap();

    let (port, dev) = serve_once();
    let addr = format!("tcp:127.0.0.1:{port}");
    let trace = std::env::temp_dir().join(format!("tsloc-station-{}.trace", std::process::id()));
    let out = tsloc(&[
        "station",
        "measure",
        "--port",
        &addr,
        "--json",
        "--record",
        trace.to_str().unwrap(),
    ]);
    assert_success(&out);
    let m: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (m["hz"].as_f64(), m["v"].as_f64(), m["sd"].as_f64()),
        (Some(1.25), Some(1.5), Some(10.3))
    );
    assert_eq!(m["instrument_time_ms"], 81_234_567);
    assert!(
        m["host_time_ms"]
            .as_u64()
            .is_some_and(|t| t > 1_700_000_000_000),
        "{m}"
    );
    dev.join().unwrap();

    let out = tsloc(&["trace", "replay", trace.to_str().unwrap(), "--json"]);
    assert_success(&out);
    let lines: Vec<Value> = json_lines(&out);
    // identify (5 exchanges), the ATR switched on and a fine adjustment (ATR present), measure
    // (2): 9 requests, 9 replies.
    assert_eq!(lines.len(), 18, "{lines:?}");
    assert!(
        lines[0]["decoded"]
            .as_str()
            .unwrap()
            .starts_with("GeoCOM request RPC 5004")
    );
    let request = |rpc: &str| {
        lines.iter().position(|l| {
            l["decoded"]
                .as_str()
                .unwrap()
                .starts_with(&format!("GeoCOM request RPC {rpc} "))
        })
    };
    assert!(request("18005") < request("9037") && request("18005").is_some());
    assert!(
        lines[17]["decoded"]
            .as_str()
            .unwrap()
            .contains("RC 0 (GRC_OK), 8 parameter(s)")
    );
}

#[test]
fn a_missing_port_and_bad_arguments_are_clear_errors() {
    // A port that cannot be opened is an I/O error (2), like a missing file.
    let out = tsloc(&["station", "info", "--port", "/dev/does-not-exist-tsloc"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/does-not-exist-tsloc"));
    let out = tsloc(&[
        "station",
        "info",
        "--port",
        "/dev/null",
        "--protocol",
        "nikon",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("invalid value 'nikon' for '--protocol <PROTOCOL>'")
    );
    let out = tsloc(&["trace", "replay", "/nonexistent.trace"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_recorded_topcon_trace_is_decoded_message_by_message() {
    let trace = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/topcon-pty-measure.trace"
    );
    let out = tsloc(&["trace", "replay", trace]);
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    for expected in [
        "Topcon GTS command Z34",
        "Topcon GTS command C",
        "< \\x06006",
        "Topcon GTS acknowledgement\n",
        "Topcon GTS record: Hz 1.042669 rad",
        "slope distance 7.4760 m",
        "Topcon GTS acknowledgement (of a record)",
    ] {
        assert!(text.contains(expected), "{expected}:\n{text}");
    }
}
