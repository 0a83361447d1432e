//! The ACME adapter through tsloc's conformance kit: a model of the instrument on a
//! pseudo-terminal, the kit's scenarios staged with tsloc-sim's faults.

use std::time::Duration;

use tsloc_conformance_adapter_example::Acme;
use tsloc_sim::station::dialect::{ByteDevice, LineDevice};
use tsloc_sim::station::faults::{Fault, Faulty};
use tsloc_sim::station::pty::{PtyDevice, serve_bytes};
use tsloc_station::conformance::{Expected, Rig, Scenario, check};
use tsloc_station::host::{HostPort, SerialSettings};

const TIMEOUT_MS: u32 = 500;

/// The instrument's model: a prism at Hz 0, V 100 gon, 10 m; or the answer `reply` gives.
fn instrument(reply: &'static str) -> Box<dyn ByteDevice> {
    Box::new(LineDevice::new(move |line| {
        (line.trim_ascii() == b"M").then(|| reply.as_bytes().to_vec())
    }))
}

#[derive(Default)]
struct AcmeRig {
    running: Vec<PtyDevice>,
}

impl Rig for AcmeRig {
    type Station = Acme<HostPort>;

    fn supports(&self, _: Scenario) -> bool {
        true
    }

    fn station(&mut self, scenario: Scenario) -> Acme<HostPort> {
        let prism = "M,0.00000,100.00000,10.000\r\n";
        let faulty =
            |fault| -> Box<dyn ByteDevice> { Box::new(Faulty::new(instrument(prism), fault)) };
        let device = match scenario {
            Scenario::Normal | Scenario::Disconnect => instrument(prism),
            Scenario::NoTarget => instrument("E,404\r\n"),
            Scenario::Refusing => instrument("E,500\r\n"),
            Scenario::Silent => faulty(Fault::Silent),
            Scenario::SilentOnce => faulty(Fault::SilentOnce),
            Scenario::Trickle => faulty(Fault::Trickle {
                byte: b'M',
                period: Duration::from_millis(50),
                lasting: Duration::from_millis(4 * u64::from(TIMEOUT_MS)),
            }),
        };
        let pty = serve_bytes(device, None).unwrap();
        let port = HostPort::open(
            &pty.path,
            &SerialSettings::default(),
            Duration::from_secs(2),
        )
        .unwrap();
        if scenario == Scenario::Disconnect {
            drop(pty);
        } else {
            self.running.push(pty);
        }
        Acme::new(port, TIMEOUT_MS)
    }

    fn expected(&self) -> Expected {
        Expected {
            hz: 0.0,
            v: std::f64::consts::FRAC_PI_2,
            sd: 10.0,
            angle_tolerance: 1e-6,
            distance_tolerance: 1e-3,
        }
    }
}

#[test]
fn the_acme_adapter_conforms() {
    let report = check(&mut AcmeRig::default());
    assert!(report.conforms(), "{report}");
    assert_eq!(report.skipped(), 0, "{report}");
}
