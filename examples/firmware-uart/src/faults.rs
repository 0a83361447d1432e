//! Faults on the wire: the async GeoCOM driver against `tsloc sim station --fault …`, with
//! short deadlines. A fixed sequence of calls — identify (five requests), then measurements
//! (two requests each) — each printed with its outcome and how long it took on the board's
//! clock (virtual time, which under `-icount sleep=on` follows the host's while the core
//! sleeps), so the run script checks what each fault must give: a lost reply a timeout at the
//! deadline and then a working call, a late reply (its transaction id stale by then) a timeout
//! and then a drained reply and a working call, a trickle that never ends a reply a timeout at
//! the deadline, not when the bytes stop.

use defmt::info;
use embassy_time::{Delay, Instant};
use embedded_io_async::{Read, Write};
use tsloc_station::geocom::asynch::GeoCom;
use tsloc_station::geocom::{Framing, Timeouts};
use tsloc_station::{AsyncTotalStation, FailureKind, StationError};

/// The deadlines of this run, milliseconds: every exchange of the scenario is bounded by one.
pub const TIMEOUTS: Timeouts = Timeouts {
    default_ms: 1_000,
    positioning_ms: 5_000,
    fine_adjust_ms: 5_000,
    measure_ms: 4_000,
};

/// Which call.
#[derive(Clone, Copy, defmt::Format)]
enum Call {
    Identify,
    Measure,
}

/// The calls of the scenario, in order.
const CALLS: [Call; 5] = [
    Call::Identify,
    Call::Identify,
    Call::Measure,
    Call::Measure,
    Call::Measure,
];

fn outcome_name(kind: Option<FailureKind>) -> &'static str {
    match kind {
        None => "ok",
        Some(FailureKind::Timeout) => "timeout",
        Some(FailureKind::Link) => "link",
        Some(FailureKind::Garbled) => "garbled",
        Some(FailureKind::Refused { .. }) => "refused",
        Some(FailureKind::NoTarget) => "no-target",
        Some(FailureKind::Unsupported) => "unsupported",
        Some(_) => "other",
    }
}

/// Runs the scenario on `station_uart`; whether every call returned (none hung).
pub async fn run<S: Read + Write>(station_uart: S) -> bool {
    let mut station = GeoCom::new(station_uart, Delay, Framing::default(), TIMEOUTS);
    info!("fault_default_timeout_ms={}", TIMEOUTS.default_ms);
    for (k, call) in CALLS.iter().enumerate() {
        let started = Instant::now();
        let kind = match call {
            Call::Identify => station.identify().await.err().map(|e| e.kind()),
            Call::Measure => station.measure().await.err().map(|e| e.kind()),
        };
        let took = started.elapsed().as_millis();
        info!(
            "fault_call k={} call={} outcome={=str} ms={}",
            k + 1,
            call,
            outcome_name(kind),
            took
        );
    }
    info!("fault_drained={}", station.drained());
    true
}
