//! Load: 10 000 GeoCOM transactions through a real pty with no desynchronisation and flat
//! memory, and the UR client reading one hour of RTDE data (450 000 packages at 125 Hz,
//! time-compressed) with flat memory. The figures are printed (`--nocapture`) and in the README.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::time::{Duration, Instant};

use hil_tests::{peak_rss_kb, rss_kb};
use tsloc_robot::rtde::{
    Request, decode_request, write_control_reply, write_data_package, write_protocol_version_reply,
    write_setup_reply, write_urcontrol_version_reply,
};
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint};
use tsloc_robot::ur::recipe::{OUTPUT_TYPES, UrSample};
use tsloc_sim::geocom_device::GeoComDevice;
use tsloc_sim::station::pty::serve_lines;
use tsloc_station::geocom::{Framing, GeoCom, Timeouts};
use tsloc_station::host::{HostPort, SerialSettings};

#[test]
fn ten_thousand_geocom_transactions_through_a_pty() {
    let device = GeoComDevice::default();
    let pty = serve_lines(move |line| device.answer(line).map(String::into_bytes)).unwrap();
    let port = HostPort::open(
        &pty.path,
        &SerialSettings::default(),
        Duration::from_secs(2),
    )
    .unwrap();
    let mut ts = GeoCom::new(port, Framing::default(), Timeouts::default());
    let mut rss_at_1000 = 0;
    let started = Instant::now();
    for i in 0..10_000 {
        assert_eq!(ts.read_double_precision().unwrap(), 15, "transaction {i}");
        if i == 999 {
            rss_at_1000 = rss_kb().unwrap_or(0);
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let rss_end = rss_kb().unwrap_or(0);
    assert_eq!(ts.drained(), 0, "every reply matched its request");
    assert!(
        rss_end < rss_at_1000 + 2048,
        "memory grew from {rss_at_1000} kB to {rss_end} kB"
    );
    drop(ts);
    let answered = pty.stop();
    assert_eq!(answered, 10_000);
    println!(
        "geocom over pty: 10000 transactions in {seconds:.2} s ({:.0}/s); RSS {rss_at_1000} -> {rss_end} kB, peak {} kB",
        10_000.0 / seconds,
        peak_rss_kb().unwrap_or(0)
    );
}

/// An RTDE controller that answers the handshake, then sends `packages` data packages as fast as
/// the socket takes them (controller time 8 ms apart), then one more on request.
fn rtde_blaster(packages: u64) -> (u16, u16, std::thread::JoinHandle<()>) {
    let rtde = TcpListener::bind("127.0.0.1:0").unwrap();
    let primary = TcpListener::bind("127.0.0.1:0").unwrap();
    let ports = (
        rtde.local_addr().unwrap().port(),
        primary.local_addr().unwrap().port(),
    );
    let handle = std::thread::spawn(move || {
        let (mut s, _) = rtde.accept().unwrap();
        let (_p, _) = primary.accept().unwrap();
        let mut buf = Vec::new();
        let mut out = vec![0u8; 4096];
        loop {
            let mut chunk = [0u8; 4096];
            let n = s.read(&mut chunk).unwrap();
            buf.extend_from_slice(&chunk[..n]);
            let mut started = false;
            while let Ok((req, rest)) = decode_request(&buf, 2) {
                let used = buf.len() - rest.len();
                let n = match req {
                    Request::ProtocolVersion { .. } => write_protocol_version_reply(true, &mut out),
                    Request::UrControlVersion => {
                        write_urcontrol_version_reply([5, 8, 0, 0], &mut out)
                    }
                    Request::SetupOutputs { .. } => {
                        write_setup_reply(true, 1, OUTPUT_TYPES, &mut out)
                    }
                    Request::SetupInputs { .. } => write_setup_reply(false, 2, "INT32", &mut out),
                    Request::Start => {
                        started = true;
                        write_control_reply(true, true, &mut out)
                    }
                    _ => Ok(0),
                }
                .unwrap();
                s.write_all(&out[..n]).unwrap();
                buf.drain(..used);
            }
            if started {
                break;
            }
        }
        let mut batch = Vec::with_capacity(220 * 1000);
        let mut sample = UrSample {
            robot_mode: 7,
            safety_status_bits: 1,
            robot_status_bits: 1,
            runtime_state: 1,
            ..UrSample::default()
        };
        for k in 0..=packages {
            sample.timestamp = k as f64 * 0.008;
            sample.actual_tcp_pose = [0.3, -0.4, 0.5, 0.0, 3.0, 0.0];
            let n = write_data_package(1, OUTPUT_TYPES, &sample.values(), &mut out).unwrap();
            batch.extend_from_slice(&out[..n]);
            if batch.len() > 200_000 || k == packages {
                if s.write_all(&batch).is_err() {
                    return;
                }
                batch.clear();
            }
        }
        // Hold the connection until the client leaves.
        let _ = s.read(&mut [0u8; 16]);
    });
    (ports.0, ports.1, handle)
}

#[test]
fn one_hour_of_rtde_data_with_flat_memory() {
    const HOUR: u64 = 125 * 3600;
    let (rtde, primary, server) = rtde_blaster(HOUR);
    let mut c = UrConfig::new(UrEndpoint {
        host: "127.0.0.1".into(),
        rtde_port: rtde,
        primary_port: primary,
    });
    c.frequency = 125.0;
    let ur = UrClient::connect(c).unwrap();
    let started = Instant::now();
    let mut rss_early = None;
    loop {
        let s = ur.statistics();
        if rss_early.is_none() && s.samples > 20_000 {
            rss_early = rss_kb();
        }
        if s.samples > HOUR {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "stalled at {s:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let seconds = started.elapsed().as_secs_f64();
    let stats = ur.statistics();
    let (early, end) = (rss_early.unwrap_or(0), rss_kb().unwrap_or(0));
    assert_eq!(stats.missed_samples, 0, "{stats:?}");
    // Nobody read the inbox: it kept the newest 4096 and counted the rest as dropped.
    assert_eq!(stats.dropped_items, HOUR + 1 - 4096, "{stats:?}");
    assert!(
        end < early + 4096,
        "memory grew from {early} kB to {end} kB"
    );
    drop(ur);
    let _ = server.join();
    println!(
        "rtde: {} packages (1 h at 125 Hz) in {seconds:.2} s ({:.0}/s); RSS {early} -> {end} kB, peak {} kB",
        HOUR + 1,
        (HOUR + 1) as f64 / seconds,
        peak_rss_kb().unwrap_or(0)
    );
}
