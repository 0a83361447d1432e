//! The described drivers (Topcon GTS, its coordinate-mode description file, Sokkia SET) and the
//! probe through the real serialport crate over a pseudo-terminal, against the virtual
//! station's Topcon and Sokkia dialects (written from the public sources, not from these
//! drivers), its serial line at a baud rate of its own.

use std::time::Duration;

use tsloc_sim::station::dialect::{LineDevice, SokkiaDevice, TopconDevice};
use tsloc_sim::station::faults::{Fault, Faulty};
use tsloc_sim::station::pty::{PtyDevice, serve_bytes};
use tsloc_sim::station::{VirtualStation, one_prism_station};
use tsloc_station::described::{Described, sokkia_set, topcon_gts};
use tsloc_station::host::probe::{Heard, probe};
use tsloc_station::host::{HostPort, SerialSettings, parse_description};
use tsloc_station::probe::ProbeProtocol;
use tsloc_station::sokkia::{RequestFraming, SokkiaSet};
use tsloc_station::{FailureKind, StationError, TotalStation};

fn station() -> VirtualStation {
    one_prism_station()
}

fn open(device: &PtyDevice, settings: &SerialSettings) -> HostPort {
    HostPort::open(&device.path, settings, Duration::from_secs(2)).unwrap()
}

fn topcon_line() -> SerialSettings {
    topcon_gts().serial
}

#[test]
fn a_topcon_gts_measures_in_slope_and_in_coordinate_mode() {
    let device = serve_bytes(TopconDevice::new(station()), Some(1200)).unwrap();
    let mut gts = Described::topcon_gts(open(&device, &topcon_line()));
    let o = gts.measure().unwrap();
    let sd = o.sd.unwrap();
    assert!((sd - 10.0).abs() < 0.01, "{o:?}");
    assert!(o.hz.min(std::f64::consts::TAU - o.hz) < 1e-4, "{o:?}");
    assert!((o.v - std::f64::consts::FRAC_PI_2).abs() < 1e-4, "{o:?}");
    assert_eq!(
        gts.identify().unwrap().name.as_str(),
        "Topcon GTS (not identified)"
    );
    assert_eq!(
        gts.aim(0.0, 1.0).map_err(|e| e.kind()),
        Err(FailureKind::Unsupported)
    );
    // The coordinate-mode description file: N, E, Z turned into the same polar measurement
    // (to the records' resolution: 1 mm and 1" against 0.1 mm).
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/descriptions/topcon-gts-coordinates.toml"
    );
    let description = parse_description(&std::fs::read_to_string(path).unwrap()).unwrap();
    let io = gts.into_inner();
    let mut coordinates = Described::new(io, description).map_err(|(e, _)| e).unwrap();
    let c = coordinates.measure().unwrap();
    assert!((c.sd.unwrap() - sd).abs() < 0.003, "{c:?} against {o:?}");
    assert!((c.v - o.v).abs() < 5e-5, "{c:?} against {o:?}");
}

#[test]
fn a_topcon_at_another_baud_rate_is_a_timeout_not_a_pose() {
    let device = serve_bytes(TopconDevice::new(station()), Some(1200)).unwrap();
    let mut description = topcon_gts();
    description.framing.ack_timeout_ms = 300;
    let io = open(
        &device,
        &SerialSettings {
            baud: 9600,
            ..topcon_line()
        },
    );
    let mut gts = Described::new(io, description.clone())
        .map_err(|(e, _)| e)
        .unwrap();
    let e = gts.measure().unwrap_err();
    assert_eq!(e.kind(), FailureKind::Timeout, "{e}");
    drop(gts);
    // At the right rate: the instrument still holds the garbage it read (no ETX ended it), so
    // the first command is not acknowledged; that ETX ends it, and the next measurement works.
    let io = open(&device, &topcon_line());
    let mut gts = Described::new(io, description.clone())
        .map_err(|(e, _)| e)
        .unwrap();
    assert_eq!(gts.measure().unwrap_err().kind(), FailureKind::Timeout);
    assert!(gts.measure().is_ok());
    drop(gts);
    // A driver that does not acknowledge the record gets no answer to its next command.
    let device = serve_bytes(TopconDevice::new(station()), Some(1200)).unwrap();
    let mut forgetful = topcon_gts();
    forgetful.framing.host_ack = None;
    forgetful.framing.ack_timeout_ms = 300;
    let io = open(&device, &topcon_line());
    let mut gts = Described::new(io, forgetful).map_err(|(e, _)| e).unwrap();
    assert!(gts.measure().is_ok());
    assert_eq!(gts.measure().unwrap_err().kind(), FailureKind::Timeout);
    drop(gts);
    // A description with a bad key never reaches the wire.
    let mut bad = description;
    bad.record.fields.clear();
    let io = open(&device, &topcon_line());
    let (invalid, _io) = Described::new(io, bad).map(|_| ()).unwrap_err();
    assert_eq!(invalid.key, "record.fields");
}

#[test]
fn a_late_topcon_record_does_not_leave_the_instrument_waiting() {
    // The measurement command's acknowledgement and record come after the driver gave up;
    // the instrument then waits for the host's acknowledgement of that record. The driver
    // acknowledges first in its next measurement: within two more, one measures.
    let late = Fault::Late {
        nth: 2,
        delay: Duration::from_millis(600),
    };
    let device = serve_bytes(Faulty::new(TopconDevice::new(station()), late), Some(1200)).unwrap();
    let mut description = topcon_gts();
    description.framing.ack_timeout_ms = 300;
    description.measure.timeout_ms = 400;
    let io = open(&device, &topcon_line());
    let mut gts = Described::new(io, description).map_err(|(e, _)| e).unwrap();
    assert_eq!(gts.measure().unwrap_err().kind(), FailureKind::Timeout);
    std::thread::sleep(Duration::from_millis(700));
    let tries: Vec<bool> = (0..3).map(|_| gts.measure().is_ok()).collect();
    assert!(tries.contains(&true), "{tries:?}");
    assert!(tries.last() == Some(&true), "{tries:?}");
}

#[test]
fn a_sokkia_set_with_its_checksum_on_and_off() {
    let device = serve_bytes(SokkiaDevice::new(station(), true), Some(9600)).unwrap();
    let mut set = SokkiaSet::new(open(&device, &SerialSettings::eight_n_one(9600)), 5_000);
    let o = set.measure().unwrap();
    assert!((o.sd.unwrap() - 10.0).abs() < 0.01, "{o:?}");
    drop(set);
    let device = serve_bytes(SokkiaDevice::new(station(), false), None).unwrap();
    let mut set = SokkiaSet::new(open(&device, &SerialSettings::eight_n_one(9600)), 5_000);
    set.set_request_framing(RequestFraming::Dc1CrLf);
    assert!((set.measure().unwrap().sd.unwrap() - 10.0).abs() < 0.01);
    // The generic driver with the built-in description is the same driver.
    let io = set.into_inner();
    let mut generic = Described::new(io, sokkia_set(RequestFraming::BareDc1))
        .map_err(|(e, _)| e)
        .unwrap();
    assert!((generic.measure().unwrap().sd.unwrap() - 10.0).abs() < 0.01);
}

#[test]
fn the_probe_finds_each_protocol_and_its_baud_rate() {
    // GeoCOM at 38 400 baud: found by its name, on the fourth setting.
    let mut geocom = station();
    let device = serve_bytes(
        LineDevice::new(move |l| geocom.answer(l).map(String::into_bytes)),
        Some(38_400),
    )
    .unwrap();
    let report = probe(&device.path, &[ProbeProtocol::Geocom], |_| {}).unwrap();
    let found = report.found.unwrap();
    assert_eq!(
        (found.protocol.as_str(), found.settings.baud),
        ("geocom", 38_400)
    );
    assert_eq!(found.instrument.as_deref(), Some("Virtual TS16"));
    assert_eq!(report.attempts.len(), 4);
    assert!(
        report.attempts[..3]
            .iter()
            .all(|a| a.heard != Heard::Answer)
    );

    // A Topcon GTS at 4800 7E1 behind GSI Online, GeoCOM's garbage in its input first; the
    // probe takes the record of its measurement and acknowledges it, so the GTS measures
    // again for the driver straight after.
    let device = serve_bytes(TopconDevice::new(station()), Some(4800)).unwrap();
    let list = [ProbeProtocol::Gsi, ProbeProtocol::Described(topcon_gts())];
    let report = probe(&device.path, &list, |_| {}).unwrap();
    let found = report.found.unwrap();
    assert_eq!(
        (found.index, found.settings.baud, found.settings.data_bits),
        (1, 4800, 7)
    );
    let mut gts = Described::topcon_gts(open(&device, &found.settings));
    assert!(gts.measure().is_ok());

    // A Sokkia SET at 1200 baud.
    let device = serve_bytes(SokkiaDevice::new(station(), true), Some(1200)).unwrap();
    let list = [ProbeProtocol::Described(sokkia_set(
        RequestFraming::BareDc1,
    ))];
    let found = probe(&device.path, &list, |_| {}).unwrap().found.unwrap();
    assert_eq!(found.settings.baud, 1200);

    // Nothing there: every attempt heard nothing, nothing is found.
    let device = serve_bytes(LineDevice::new(|_| None), None).unwrap();
    let report = probe(&device.path, &[ProbeProtocol::Geocom], |_| {}).unwrap();
    assert!(report.found.is_none());
    assert!(report.attempts.iter().all(|a| a.heard == Heard::Nothing));
    let unreachable = probe("/dev/does-not-exist", &[ProbeProtocol::Geocom], |_| {});
    assert!(unreachable.is_err());
}
