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

/// A line whose writes never go out (a UART whose transmitter never drains: flow control held,
/// or QEMU's UART once the host side of its line closed) and that never brings a byte.
struct StuckLine;

impl embedded_io::ErrorType for StuckLine {
    type Error = std::io::Error;
}

impl embedded_io_async::Write for StuckLine {
    async fn write(&mut self, _buf: &[u8]) -> Result<usize, std::io::Error> {
        std::future::pending().await
    }

    async fn flush(&mut self) -> Result<(), std::io::Error> {
        std::future::pending().await
    }
}

impl embedded_io_async::Read for StuckLine {
    async fn read(&mut self, _buf: &mut [u8]) -> Result<usize, std::io::Error> {
        std::future::pending().await
    }
}

/// Runs `call` on a thread; its result, or `None` when it has not returned after 60 s (a call
/// that hangs fails the test instead of hanging it).
fn within_a_minute<R: Send + 'static>(call: impl FnOnce() -> R + Send + 'static) -> Option<R> {
    let (sender, receiver) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = sender.send(call());
    });
    receiver.recv_timeout(Duration::from_secs(60)).ok()
}

#[test]
fn a_request_that_cannot_be_written_ends_at_the_deadline_not_never() {
    // GeoCOM: the call's deadline bounds its write as well as its reply.
    let geocom = within_a_minute(|| {
        let mut ts = GeoCom::new(
            StuckLine,
            AsyncIoDelay,
            Framing::default(),
            Timeouts::default(),
        );
        let started = Instant::now();
        let result = async_io::block_on(ts.call(108, &[], 300, |r| r.param(0)?.long()));
        (result.map(drop), started.elapsed())
    })
    .expect("the GeoCOM call returned");
    assert!(
        matches!(geocom.0, Err(DriverError::Timeout { rpc: 108 })),
        "{:?}",
        geocom.0
    );
    assert!(geocom.1 >= Duration::from_millis(300), "{:?}", geocom.1);
    // The line protocols (GSI Online here): the same for their shell.
    let gsi = within_a_minute(|| {
        let timeouts = tsloc_station::gsi::OnlineTimeouts {
            default_ms: 300,
            measure_ms: 300,
        };
        let mut ts = tsloc_station::asynch::GsiOnline::new(StuckLine, AsyncIoDelay, timeouts);
        let started = Instant::now();
        (
            async_io::block_on(ts.measure()).map(drop),
            started.elapsed(),
        )
    })
    .expect("the GSI Online call returned");
    assert!(
        matches!(
            gsi.0,
            Err(tsloc_station::ProtocolError::Link(
                tsloc_station::LinkError::Timeout
            ))
        ),
        "{:?}",
        gsi.0
    );
    assert!(gsi.1 >= Duration::from_millis(300), "{:?}", gsi.1);
}

/// A UART that takes several polls per byte, as a one-byte transmit buffer does: each write
/// yields once before it takes one byte.
struct SlowWriter {
    inner: FromFutures<Async<std::fs::File>>,
    ready: bool,
}

impl embedded_io::ErrorType for SlowWriter {
    type Error = std::io::Error;
}

impl embedded_io_async::Read for SlowWriter {
    async fn read(&mut self, buf: &mut [u8]) -> Result<usize, std::io::Error> {
        self.inner.read(buf).await
    }
}

impl embedded_io_async::Write for SlowWriter {
    async fn write(&mut self, buf: &[u8]) -> Result<usize, std::io::Error> {
        let ready = &mut self.ready;
        std::future::poll_fn(|cx| {
            let was = *ready;
            *ready = !was;
            if was {
                std::task::Poll::Ready(())
            } else {
                cx.waker().wake_by_ref();
                std::task::Poll::Pending
            }
        })
        .await;
        let n = self.inner.write(buf.get(..1).unwrap_or(&[])).await?;
        self.inner.flush().await?;
        Ok(n)
    }

    async fn flush(&mut self) -> Result<(), std::io::Error> {
        self.inner.flush().await
    }
}

/// async-io's timer, but done at once for no time at all (as embassy's is once polled).
struct PromptDelay;

impl embedded_hal_async::delay::DelayNs for PromptDelay {
    async fn delay_ns(&mut self, ns: u32) {
        if ns > 0 {
            Timer::after(Duration::from_nanos(u64::from(ns))).await;
        }
    }
}

#[test]
fn a_request_that_awaits_no_reply_gets_out_over_a_slow_uart() {
    // The Topcon GTS takes no command until the host has acknowledged its record: the
    // acknowledgement awaits no reply, and its write must not race a zero deadline.
    let pty = tsloc_sim::station::pty::serve_bytes(
        tsloc_sim::station::dialect::TopconDevice::new(tsloc_sim::station::one_prism_station()),
        None,
    )
    .expect("serve the virtual GTS");
    let io = SlowWriter {
        inner: open(&pty.path),
        ready: false,
    };
    let description = tsloc_station::described::topcon_gts();
    let Ok(mut ts) = tsloc_station::asynch::Described::new(io, PromptDelay, description) else {
        panic!("the built-in description is valid");
    };
    let (first, second) = async_io::block_on(async { (ts.measure().await, ts.measure().await) });
    assert!(first.is_ok(), "{first:?}");
    assert!(second.is_ok(), "after the acknowledgement: {second:?}");
}
