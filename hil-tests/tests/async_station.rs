//! The async GeoCOM driver on a real executor and reactor (async-io) against the virtual total
//! station on a pseudo-terminal: the same operations as the blocking driver, each call's
//! deadline from a real timer.

use std::fs::OpenOptions;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use async_io::{Async, Timer};
use embedded_io_adapters::futures_03::FromFutures;
use tsloc_sim::station::pty::{PtyDevice, serve_lines};
use tsloc_sim::station::{Placement, StaticScene, VirtualStation, VirtualStationConfig};
use tsloc_solver::InstrumentModel;
use tsloc_solver::nalgebra::Vector3;
use tsloc_station::geocom::asynch::GeoCom;
use tsloc_station::geocom::{DriverError, Framing, Quality, Timeouts};
use tsloc_station::{AsyncTotalStation, Reflector, SearchWindow, Target};

/// `embedded-hal-async`'s timer on async-io's.
struct AsyncIoDelay;

impl embedded_hal_async::delay::DelayNs for AsyncIoDelay {
    async fn delay_ns(&mut self, ns: u32) {
        Timer::after(Duration::from_nanos(u64::from(ns))).await;
    }
}

/// The pty slave, non-blocking, as an `embedded-io-async` transport.
fn open(path: &str) -> FromFutures<Async<std::fs::File>> {
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .expect("open the pty");
    FromFutures::new(Async::new(file).expect("register the pty with the reactor"))
}

/// The virtual station (real time scale off) seeing one prism, answering on a pty with
/// `answer` (its GeoCOM or its GSI Online side).
fn virtual_station(
    name: &str,
    prism: Vector3<f64>,
    answer: fn(&mut VirtualStation, &[u8]) -> Option<String>,
) -> PtyDevice {
    let mut config = VirtualStationConfig::new(name, InstrumentModel::TS16, 7);
    config.time_scale = 0.0;
    let scene = Arc::new(StaticScene {
        prisms: vec![prism],
        obstacles: Vec::new(),
    });
    let placement = Arc::new(Mutex::new(Placement {
        position: Vector3::zeros(),
        yaw: 0.0,
    }));
    let station = Mutex::new(VirtualStation::new(config, placement, scene));
    serve_lines(move |line| {
        let mut station = station.lock().ok()?;
        answer(&mut station, line).map(String::into_bytes)
    })
    .expect("serve the virtual station")
}

#[test]
fn the_async_driver_identifies_aims_and_measures_the_virtual_station() {
    let prism = Vector3::new(3.0, 12.0, -0.8);
    let pty = virtual_station("Virtual TS16", prism, VirtualStation::answer);
    let mut ts = GeoCom::new(
        open(&pty.path),
        AsyncIoDelay,
        Framing::default(),
        Timeouts::default(),
    );
    let (info, observation) = async_io::block_on(async {
        let info = ts.identify().await.expect("identify");
        ts.set_target(Target::Prism(Reflector::Mini360))
            .await
            .expect("target");
        let hz = prism.x.atan2(prism.y);
        let v = prism.xy().norm().atan2(prism.z);
        ts.aim(hz, v).await.expect("aim");
        ts.acquire(SearchWindow { hz: 0.02, v: 0.02 })
            .await
            .expect("fine-adjust");
        let observation = ts.measure().await.expect("measure");
        (info, observation)
    });
    assert_eq!(info.name.as_str(), "Virtual TS16");
    assert_eq!(info.family, "Viva");
    assert_eq!(observation.quality, Quality::Full);
    let sd = observation.sd.expect("a distance");
    assert!(
        (sd - prism.norm()).abs() < 0.01,
        "{sd} m to a prism {} m away",
        prism.norm()
    );
    assert_eq!(ts.drained(), 0);
    drop(ts);
    assert!(pty.stop() >= 8, "every call went over the pty");
}

#[test]
fn a_silent_line_ends_the_call_at_the_timer_and_the_late_reply_is_drained() {
    // Answers the first request only after the next one arrived: the first call times out.
    let held = Arc::new(Mutex::new(Vec::<Vec<u8>>::new()));
    let pty = serve_lines(move |line| {
        let mut held = held.lock().ok()?;
        let id = std::str::from_utf8(line)
            .ok()?
            .split([',', ':'])
            .nth(2)?
            .to_string();
        let reply = format!("%R1P,0,{id}:0,15\r\n").into_bytes();
        if held.is_empty() && id == "1" {
            held.push(reply);
            return None;
        }
        let mut out: Vec<u8> = held.drain(..).flatten().collect();
        out.extend(reply);
        Some(out)
    })
    .expect("serve");
    let mut ts = GeoCom::new(
        open(&pty.path),
        AsyncIoDelay,
        Framing::default(),
        Timeouts::default(),
    );
    let (first, elapsed, second) = async_io::block_on(async {
        let started = Instant::now();
        let first = ts.call(108, &[], 300, |r| r.param(0)?.long()).await;
        let elapsed = started.elapsed();
        let second = ts.call(108, &[], 300, |r| r.param(0)?.long()).await;
        (first, elapsed, second)
    });
    assert!(
        matches!(first, Err(DriverError::Timeout { rpc: 108 })),
        "{first:?}"
    );
    assert!(elapsed >= Duration::from_millis(300), "{elapsed:?}");
    assert_eq!(second.expect("the second call"), (0, 15));
    assert_eq!(
        ts.drained(),
        1,
        "the late reply to the first call was drained"
    );
}

#[test]
fn the_async_gsi_online_driver_reads_the_virtual_station() {
    // GSI Online cannot aim: the prism is where the telescope looks after switching on.
    let prism = Vector3::new(0.0, 10.0, 0.0);
    let pty = virtual_station("Virtual TPS1100", prism, VirtualStation::answer_gsi);
    let mut ts = tsloc_station::asynch::GsiOnline::new(
        open(&pty.path),
        AsyncIoDelay,
        tsloc_station::gsi::OnlineTimeouts::default(),
    );
    let (info, observation, abort) = async_io::block_on(async {
        let info = ts.identify().await.expect("identify");
        let observation = ts.measure().await.expect("measure");
        let abort = ts.abort().await;
        (info, observation, abort)
    });
    assert_eq!((info.name.as_str(), info.serial), ("VIRTUAL", 4711));
    let sd = observation.sd.expect("a distance");
    assert!((sd - 10.0).abs() < 0.01, "{sd} m");
    assert!(abort.is_ok(), "{abort:?}");
    assert!(matches!(
        async_io::block_on(ts.aim(0.0, 1.0)),
        Err(tsloc_station::ProtocolError::Unsupported { operation: "aim" })
    ));
}
