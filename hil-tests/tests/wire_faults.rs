//! The wire faults of `tsloc sim station --fault` against the host's async GeoCOM driver: the
//! same scenario the embassy firmware runs over the emulated UART (`examples/firmware-uart`,
//! `src/faults.rs`) — identify twice, then three measurements — with the same outcomes, so a
//! fault reaches the firmware's driver as it reaches the host's. Bytes are written one at a
//! time, as a UART sends them: the fault counts whole requests.

use std::fs::OpenOptions;
use std::time::{Duration, Instant};

use async_io::{Async, Timer};
use embedded_io_adapters::futures_03::FromFutures;
use tsloc_sim::station::dialect::LineDevice;
use tsloc_sim::station::faults::{Fault, with_fault};
use tsloc_sim::station::one_prism_station;
use tsloc_sim::station::pty::serve_bytes;
use tsloc_station::geocom::asynch::GeoCom;
use tsloc_station::geocom::{Framing, Timeouts};
use tsloc_station::{AsyncTotalStation, FailureKind, StationError};

/// `embedded-hal-async`'s timer on async-io's.
struct AsyncIoDelay;

impl embedded_hal_async::delay::DelayNs for AsyncIoDelay {
    async fn delay_ns(&mut self, ns: u32) {
        Timer::after(Duration::from_nanos(u64::from(ns))).await;
    }
}

/// A transport that writes one byte per call, as a UART does.
struct ByteAtATime(FromFutures<Async<std::fs::File>>);

impl embedded_io::ErrorType for ByteAtATime {
    type Error = std::io::Error;
}

impl embedded_io_async::Read for ByteAtATime {
    async fn read(&mut self, buf: &mut [u8]) -> Result<usize, std::io::Error> {
        self.0.read(buf).await
    }
}

impl embedded_io_async::Write for ByteAtATime {
    async fn write(&mut self, buf: &[u8]) -> Result<usize, std::io::Error> {
        let one = buf.get(..1).unwrap_or(&[]);
        let n = self.0.write(one).await?;
        self.0.flush().await?;
        Ok(n)
    }

    async fn flush(&mut self) -> Result<(), std::io::Error> {
        self.0.flush().await
    }
}

/// The deadlines of the scenario (shorter than the firmware's: this station measures at once).
const TIMEOUTS: Timeouts = Timeouts {
    default_ms: 300,
    positioning_ms: 2_000,
    fine_adjust_ms: 2_000,
    measure_ms: 600,
};

/// Each call's outcome (`None`: it worked) and how long it took, and the replies drained.
fn scenario(fault: Fault) -> (Vec<(Option<FailureKind>, Duration)>, u32) {
    let mut station = one_prism_station();
    let device = LineDevice::new(move |line| station.answer(line).map(String::into_bytes));
    let pty =
        serve_bytes(with_fault(device, fault, b"\r\n"), None).expect("serve the virtual station");
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(&pty.path)
        .expect("open the pty");
    let io = ByteAtATime(FromFutures::new(
        Async::new(file).expect("register the pty"),
    ));
    let mut ts = GeoCom::new(io, AsyncIoDelay, Framing::default(), TIMEOUTS);
    let outcomes = async_io::block_on(async {
        let mut outcomes = Vec::new();
        for k in 0..5 {
            let started = Instant::now();
            let kind = if k < 2 {
                ts.identify().await.err().map(|e| e.kind())
            } else {
                ts.measure().await.err().map(|e| e.kind())
            };
            outcomes.push((kind, started.elapsed()));
        }
        outcomes
    });
    (outcomes, ts.drained())
}

fn kinds(outcomes: &[(Option<FailureKind>, Duration)]) -> Vec<Option<FailureKind>> {
    outcomes.iter().map(|(k, _)| *k).collect()
}

const T: Option<FailureKind> = Some(FailureKind::Timeout);

#[test]
fn a_lost_reply_times_out_at_its_deadline_and_the_next_call_works() {
    let (outcomes, drained) = scenario(Fault::SilentOnce);
    assert_eq!(
        kinds(&outcomes),
        [T, None, None, None, None],
        "{outcomes:?}"
    );
    assert!(outcomes[0].1 >= Duration::from_millis(300), "{outcomes:?}");
    assert_eq!(drained, 0);
}

#[test]
fn a_late_reply_is_drained_by_its_stale_transaction_id_and_the_next_call_works() {
    // Requests 1–10 are the two identifies, 11 the first measurement's first.
    let fault = Fault::Late {
        nth: 11,
        delay: Duration::from_millis(900),
    };
    let (outcomes, drained) = scenario(fault);
    assert_eq!(
        kinds(&outcomes),
        [None, None, T, None, None],
        "{outcomes:?}"
    );
    assert!(outcomes[2].1 >= Duration::from_millis(600), "{outcomes:?}");
    assert!(drained >= 1, "the stale reply was drained: {drained}");
}

#[test]
fn a_trickle_that_never_ends_a_reply_times_out_at_each_deadline() {
    // Bytes for 1.2 s, never a reply's end, then the line closed.
    let fault = Fault::Trickle {
        byte: b'0',
        period: Duration::from_millis(100),
        lasting: Duration::from_millis(1_200),
    };
    let (outcomes, drained) = scenario(fault);
    let kinds = kinds(&outcomes);
    assert_eq!(kinds[..3], [T; 3], "{outcomes:?}");
    assert!(outcomes[0].1 >= Duration::from_millis(300), "{outcomes:?}");
    // Once the line closed, the host's pty reports it (the firmware's UART cannot: it only
    // stops hearing, and times out).
    for kind in &kinds[3..] {
        assert!(
            matches!(kind, Some(FailureKind::Link | FailureKind::Timeout)),
            "{outcomes:?}"
        );
    }
    assert_eq!(drained, 0);
}
