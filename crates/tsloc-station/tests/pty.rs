//! The drivers through the real serialport crate over a pseudo-terminal pair, against a
//! device thread on the other end that speaks GeoCOM; and a recorded trace of the same exchange.

use std::io::{BufRead, BufReader, Write};
use std::thread;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use tsloc_sim::geocom_device::GeoComDevice;
use tsloc_station::TotalStation;
use tsloc_station::geocom::{DriverError, Framing, GeoCom, Timeouts};
use tsloc_station::host::{HostPort, Recorder, parse_trace};

/// The test GeoCOM device on the master end (it ignores RPC 9999, to provoke a timeout).
fn device(master: TTYPort) -> thread::JoinHandle<usize> {
    let geocom = GeoComDevice::default();
    serve(master, move |line| {
        geocom.answer(line).map(String::into_bytes)
    })
}

/// A device on the master end: `answer` maps each request line to the reply bytes (or none).
fn serve(
    mut master: TTYPort,
    answer: impl Fn(&[u8]) -> Option<Vec<u8>> + Send + 'static,
) -> thread::JoinHandle<usize> {
    master
        .set_timeout(Duration::from_millis(100))
        .expect("master timeout");
    thread::spawn(move || {
        let mut writer = master.try_clone_native().expect("clone master");
        let mut reader = BufReader::new(master);
        let mut served = 0;
        let mut line = Vec::new();
        loop {
            if line.ends_with(b"\n") {
                line.clear();
            }
            match reader.read_until(b'\n', &mut line) {
                Ok(0) => return served,
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                    // Keep a partial line; stop once the driver's end is gone.
                    if writer.bytes_to_read().is_err() {
                        return served;
                    }
                    continue;
                }
                Err(_) => return served,
            }
            if !line.ends_with(b"\n") {
                continue;
            }
            let Some(reply) = answer(&line) else {
                continue;
            };
            let _ = writer.write_all(&reply);
            let _ = writer.flush();
            served += 1;
        }
    })
}

fn pair() -> (TTYPort, HostPort) {
    let (master, slave) = TTYPort::pair().expect("pseudo-terminal pair");
    let mut slave: Box<dyn SerialPort> = Box::new(slave);
    slave.set_timeout(Duration::from_millis(2000)).unwrap();
    (master, HostPort::from_serial(slave, "pty"))
}

#[test]
fn geocom_over_a_real_pty_identifies_measures_and_survives_a_timeout() {
    let (master, port) = pair();
    let dev = device(master);
    let mut ts = GeoCom::new(
        port,
        Framing::default(),
        Timeouts {
            default_ms: 2000,
            ..Timeouts::default()
        },
    );
    let info = ts.identify().unwrap();
    assert_eq!(info.name.as_str(), "TS16 1\" R500");
    assert_eq!(info.family, "Viva");
    let o = ts.measure().unwrap();
    assert_eq!((o.hz, o.v, o.sd), (1.25, 1.5, Some(10.3)));
    // An RPC the device never answers: a timeout within the configured time, then still usable.
    let started = std::time::Instant::now();
    let r = ts.call(9999, &[], 300, |_| Ok(()));
    assert!(
        matches!(r, Err(DriverError::Timeout { rpc: 9999 })),
        "{r:?}"
    );
    assert!(started.elapsed() < Duration::from_secs(2));
    assert_eq!(ts.measure().unwrap().sd, Some(10.3));
    drop(ts);
    assert_eq!(dev.join().unwrap(), 9);
}

#[test]
fn a_recorded_pty_session_replays() {
    let (master, port) = pair();
    let dev = device(master);
    let mut trace = Vec::new();
    {
        let recorder = Recorder::new(port, &mut trace, "pty test session\nsource: tsloc-station tests/pty.rs, scripted GeoCOM device on a pseudo-terminal (not a real instrument)").unwrap();
        let mut ts = GeoCom::new(recorder, Framing::default(), Timeouts::default());
        ts.identify().unwrap();
        ts.measure().unwrap();
    }
    let text = String::from_utf8(trace).unwrap();
    assert!(text.starts_with("# tsloc trace v1\n# pty test session\n# source: "));
    // `TSLOC_WRITE_FIXTURES=1 cargo test -p tsloc-station --test pty` refreshes the fixture.
    if std::env::var_os("TSLOC_WRITE_FIXTURES").is_some() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/geocom-pty-identify-measure.trace");
        std::fs::write(path, &text).unwrap();
    }
    let records = parse_trace(&text).unwrap();
    assert!(records.len() >= 14, "{text}");
    // Replay the same session through a fresh driver at several chunk sizes.
    for chunk in [1, 5, 64] {
        let replay = tsloc_station::host::Replay::new(records.clone(), chunk);
        let mut ts = GeoCom::new(replay, Framing::default(), Timeouts::default());
        assert_eq!(ts.identify().unwrap().serial, 1234567);
        assert_eq!(ts.measure().unwrap().sd, Some(10.3));
        assert!(ts.into_inner().is_finished());
    }
    drop(dev);
}

#[test]
fn gsi_online_and_sokkia_over_a_real_pty() {
    let (master, port) = pair();
    let dev = serve(master, |line| match line {
        b"GET/I/WI13\r\n" => Some(b"*13....+00000000TCRA1105 \r\n".to_vec()),
        b"GET/I/WI12\r\n" => Some(b"*12....+0000000000437711 \r\n".to_vec()),
        b"GET/M/WI21/WI22/WI31\r\n" => Some(
            b"*21.322+0000000016901313 22.322+0000000009955914 31..00+0000000000029462 \r\n"
                .to_vec(),
        ),
        b"c\r\n" => Some(b"?\r\n".to_vec()),
        _ => Some(b"@E101\r\n".to_vec()),
    });
    let mut ts =
        tsloc_station::gsi::GsiOnline::new(port, tsloc_station::gsi::OnlineTimeouts::default());
    assert_eq!(ts.identify().unwrap().name.as_str(), "TCRA1105");
    assert_eq!(ts.measure().unwrap().sd, Some(29.462));
    ts.abort().unwrap();
    drop(ts);
    assert_eq!(dev.join().unwrap(), 4);

    let (master, port) = pair();
    let dev = serve(master, |line| {
        (line == b"\x11\r\n").then(|| b"0002624 0941455 0244103 88\r\n".to_vec())
    });
    let mut ts = tsloc_station::sokkia::SokkiaSet::new(port, 2000);
    // The line-based test device waits for a line end.
    ts.set_request_framing(tsloc_station::sokkia::RequestFraming::Dc1CrLf);
    assert_eq!(ts.measure().unwrap().sd, Some(2.624));
    drop(ts);
    assert_eq!(dev.join().unwrap(), 1);
}
