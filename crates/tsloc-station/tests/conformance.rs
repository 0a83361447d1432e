//! The conformance kit run against every in-tree driver: GeoCOM, GSI Online, Sokkia SET and
//! Topcon GTS, each through the real serialport crate on a pseudo-terminal against the virtual
//! station's dialect for it, with the faults of `tsloc_sim::station::faults` staging the
//! scenarios.

use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Duration;

use tsloc_sim::station::dialect::{ByteDevice, LineDevice, SokkiaDevice, TopconDevice};
use tsloc_sim::station::faults::{Fault, Faulty};
use tsloc_sim::station::pty::{PtyDevice, serve_bytes};
use tsloc_sim::station::{VirtualStation, one_prism_station};
use tsloc_station::TotalStation;
use tsloc_station::conformance::{CHECKS, Expected, Report, Rig, Scenario, Verdict, check};
use tsloc_station::described::{Described, topcon_gts};
use tsloc_station::geocom::{Framing, GeoCom, Timeouts, parse_request};
use tsloc_station::gsi::{GsiOnline, OnlineTimeouts};
use tsloc_station::host::{HostPort, SerialSettings};
use tsloc_station::sokkia::SokkiaSet;

/// The longest command deadline of every driver under test here, ms.
const DEADLINE_MS: u64 = 1_000;

/// A protocol's device on the virtual station, by what its instrument sees.
type MakeDevice = fn(VirtualStation) -> Box<dyn ByteDevice>;

/// A rig on the virtual station: `device` makes the protocol's device, `refusing` one that
/// refuses every measurement (where the protocol has a refusal), `open` the driver.
struct PtyRig<S> {
    device: MakeDevice,
    refusing: Option<fn() -> Box<dyn ByteDevice>>,
    open: fn(HostPort) -> S,
    /// Scenarios the virtual instrument cannot stage as the real one would behave.
    unstaged: &'static [Scenario],
    /// Devices kept running while their stations are used.
    running: Vec<PtyDevice>,
}

fn pointed_away() -> VirtualStation {
    let mut s = one_prism_station();
    s.point(PI, FRAC_PI_2);
    s
}

impl<S: TotalStation> Rig for PtyRig<S> {
    type Station = S;

    fn supports(&self, scenario: Scenario) -> bool {
        (scenario != Scenario::Refusing || self.refusing.is_some())
            && !self.unstaged.contains(&scenario)
    }

    fn station(&mut self, scenario: Scenario) -> S {
        let fault = |f| -> Box<dyn ByteDevice> {
            Box::new(Faulty::new((self.device)(one_prism_station()), f))
        };
        let device: Box<dyn ByteDevice> = match scenario {
            Scenario::Normal | Scenario::Disconnect => (self.device)(one_prism_station()),
            Scenario::NoTarget => (self.device)(pointed_away()),
            Scenario::Refusing => self
                .refusing
                .map_or_else(|| (self.device)(one_prism_station()), |r| r()),
            Scenario::Silent => fault(Fault::Silent),
            Scenario::SilentOnce => fault(Fault::SilentOnce),
            Scenario::Trickle => fault(Fault::Trickle {
                byte: b'.',
                period: Duration::from_millis(50),
                lasting: Duration::from_millis(4 * DEADLINE_MS),
            }),
        };
        let pty = serve_bytes(device, None).unwrap();
        let port = HostPort::open(
            &pty.path,
            &SerialSettings::eight_n_one(9600),
            Duration::from_secs(2),
        )
        .unwrap();
        let station = (self.open)(port);
        if scenario == Scenario::Disconnect {
            drop(pty);
        } else {
            self.running.push(pty);
        }
        station
    }

    fn expected(&self) -> Expected {
        Expected {
            hz: 0.0,
            v: FRAC_PI_2,
            sd: 10.0,
            angle_tolerance: 1e-3,
            distance_tolerance: 0.01,
        }
    }
}

fn rig<S>(
    device: MakeDevice,
    refusing: Option<fn() -> Box<dyn ByteDevice>>,
    open: fn(HostPort) -> S,
) -> PtyRig<S> {
    PtyRig {
        device,
        refusing,
        open,
        unstaged: &[],
        running: Vec::new(),
    }
}

fn conforms(report: &Report, skipped: &[&str]) {
    assert_eq!(report.results.len(), CHECKS.len());
    for r in &report.results {
        match &r.verdict {
            Verdict::Pass => assert!(!skipped.contains(&r.name), "{}: ran\n{report}", r.name),
            Verdict::Skipped(_) => {
                assert!(skipped.contains(&r.name), "{}: skipped\n{report}", r.name)
            }
            Verdict::Fail(_) => panic!("{} failed\n{report}", r.name),
        }
    }
    println!("{report}");
}

#[test]
fn the_geocom_driver_conforms() {
    fn device(mut station: VirtualStation) -> Box<dyn ByteDevice> {
        Box::new(LineDevice::new(move |l| {
            station.answer(l).map(String::into_bytes)
        }))
    }
    fn refusing() -> Box<dyn ByteDevice> {
        // Every request answered with RC 2 (IVPARAM) and its own transaction id.
        Box::new(LineDevice::new(|l| {
            let id = parse_request(l).ok()?.transaction.unwrap_or(0);
            Some(format!("%R1P,0,{id}:2\r\n").into_bytes())
        }))
    }
    let mut rig = rig(device, Some(refusing), |port| {
        GeoCom::new(
            port,
            Framing::default(),
            Timeouts {
                default_ms: 400,
                positioning_ms: 400,
                fine_adjust_ms: 400,
                measure_ms: DEADLINE_MS as u32,
            },
        )
    });
    conforms(&check(&mut rig), &[]);
}

#[test]
fn the_gsi_online_driver_conforms() {
    fn device(mut station: VirtualStation) -> Box<dyn ByteDevice> {
        Box::new(LineDevice::new(move |l| {
            station.answer_gsi(l).map(String::into_bytes)
        }))
    }
    fn refusing() -> Box<dyn ByteDevice> {
        Box::new(LineDevice::new(|_| Some(b"@E139\r\n".to_vec())))
    }
    let mut rig = rig(device, Some(refusing), |port| {
        GsiOnline::new(
            port,
            OnlineTimeouts {
                default_ms: 400,
                measure_ms: DEADLINE_MS as u32,
            },
        )
    });
    conforms(&check(&mut rig), &[]);
}

#[test]
fn the_sokkia_set_driver_conforms() {
    fn device(station: VirtualStation) -> Box<dyn ByteDevice> {
        Box::new(SokkiaDevice::new(station, true))
    }
    fn refusing() -> Box<dyn ByteDevice> {
        // `E` in the angle fields: the instrument's error.
        Box::new(SokkiaDevice::new(pointed_away(), true))
    }
    let mut rig = rig(device, Some(refusing), |port| {
        SokkiaSet::new(port, DEADLINE_MS as u32)
    });
    conforms(&check(&mut rig), &[]);
}

#[test]
fn the_topcon_gts_driver_conforms() {
    fn device(station: VirtualStation) -> Box<dyn ByteDevice> {
        Box::new(TopconDevice::new(station))
    }
    // The sources document neither a refusal nor what a GTS answers when its EDM finds no
    // prism (the virtual one acknowledges and sends nothing, which the driver reports as a
    // timeout): neither check can be staged as the instrument would behave.
    let mut rig = rig(device, None, |port| {
        let mut d = topcon_gts();
        d.framing.ack_timeout_ms = 400;
        d.measure.timeout_ms = DEADLINE_MS as u32;
        Described::new(port, d).map_err(|(e, _)| e).unwrap()
    });
    rig.unstaged = &[Scenario::NoTarget];
    conforms(
        &check(&mut rig),
        &["a refusal is typed", "no target is typed"],
    );
}
