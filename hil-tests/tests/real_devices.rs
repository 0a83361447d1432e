//! The suite against a real instrument and a real controller: `cargo test -p hil-tests
//! --features hardware` with `TSLOC_HIL_STATION` (a serial device or `tcp:HOST:PORT`, GeoCOM;
//! `TSLOC_HIL_STATION_BAUD`, default 19200) and `TSLOC_HIL_UR` (controller host). A test whose
//! device is not configured says so and passes; moving the arm also needs
//! `TSLOC_HIL_UR_MOVE=1` (a 2 cm move up and back, inside the default envelope).
#![cfg(feature = "hardware")]

use std::time::Duration;

use tsloc_robot::controller::{Motion, RobotController, Settle};
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint};
use tsloc_station::geocom::{Framing, GeoCom, Timeouts};
use tsloc_station::host::{HostPort, SerialSettings};
use tsloc_station::{SearchWindow, TotalStation};

fn configured(var: &str) -> Option<String> {
    match std::env::var(var) {
        Ok(v) if !v.is_empty() => Some(v),
        _ => {
            eprintln!("skipped: {var} is not set");
            None
        }
    }
}

#[test]
fn the_instrument_identifies_and_measures_the_prism_in_view() {
    let Some(port) = configured("TSLOC_HIL_STATION") else {
        return;
    };
    let baud = std::env::var("TSLOC_HIL_STATION_BAUD")
        .ok()
        .and_then(|b| b.parse().ok())
        .unwrap_or(19_200);
    let io = HostPort::open(
        &port,
        &SerialSettings {
            baud,
            ..SerialSettings::default()
        },
        Duration::from_secs(3),
    )
    .expect("open the instrument's port");
    let mut ts = GeoCom::new(io, Framing::default(), Timeouts::default());
    let info = ts.identify().expect("identify");
    eprintln!("instrument: {info:?}");
    assert!(!info.name.is_empty());
    ts.acquire(SearchWindow { hz: 0.05, v: 0.05 })
        .expect("ATR onto the prism in view");
    let o = ts.measure().expect("measure");
    eprintln!("observation: {o:?}");
    assert!(o.sd.is_some_and(|d| d > 0.5 && d < 3000.0));
}

#[test]
fn the_controller_reports_its_pose_and_moves_when_allowed() {
    let Some(host) = configured("TSLOC_HIL_UR") else {
        return;
    };
    let mut ur = UrClient::connect(UrConfig::new(UrEndpoint::new(&host))).expect("connect");
    let info = ur.info().expect("info");
    eprintln!("controller: {info:?}, status {:?}", ur.status());
    let start = ur.tcp_pose().expect("pose");
    eprintln!("tcp: {start:?}");
    if std::env::var("TSLOC_HIL_UR_MOVE").as_deref() != Ok("1") {
        eprintln!("skipped the move: TSLOC_HIL_UR_MOVE is not 1");
        return;
    }
    let mut up = start.pose;
    up.translation[2] += 0.02;
    let motion = Motion {
        speed: 0.05,
        acceleration: 0.5,
        settle: Settle::default(),
    };
    let r = ur.move_linear(&up, &motion).expect("move up");
    assert!((r.reached.pose.translation[2] - up.translation[2]).abs() < 1e-3);
    ur.move_linear(&start.pose, &motion).expect("move back");
}
