//! The GSI Online and Sokkia SET drivers against the scripted wire-protocol transport.

mod common;

use common::{Script, Step, reply};
use tsloc_station::geocom::Quality;
use tsloc_station::gsi::{GsiOnline, OnlineTimeouts};
use tsloc_station::sokkia::SokkiaSet;
use tsloc_station::{LinkError, ProtocolError, SearchWindow, TotalStation};

fn gon(g: f64) -> f64 {
    g * std::f64::consts::PI / 200.0
}

#[test]
fn gsi_online_identifies_measures_and_aborts() {
    let mut ts = GsiOnline::new(
        Script::new(vec![
            Step::Expect("GET/I/WI13\r\n"),
            reply("*13....+00000000TCRA1105"),
            Step::Expect("GET/I/WI12\r\n"),
            reply("*12....+0000000000437711"),
            Step::Expect("GET/M/WI21/WI22/WI31\r\n"),
            reply("*21.322+0000000016901313 22.322+0000000009955914 31..00+0000000000029462 "),
            Step::Expect("GET/M/WI21/WI22/WI31\r\n"),
            reply("21.322+16901313 22.322+09955914 31..00+00000000"),
            Step::Expect("GET/M/WI21/WI22/WI31\r\n"),
            reply("@E158"),
            Step::Expect("GET/M/WI21/WI22/WI31\r\n"),
            Step::Timeout,
            Step::Expect("c\r\n"),
            reply("?"),
        ]),
        OnlineTimeouts::default(),
    );
    let info = ts.identify().unwrap();
    assert_eq!((info.name.as_str(), info.serial), ("TCRA1105", 437711));
    let o = ts.measure().unwrap();
    assert!((o.hz - gon(169.01313)).abs() < 1e-12 && (o.v - gon(99.55914)).abs() < 1e-12);
    assert_eq!((o.sd, o.quality), (Some(29.462), Quality::Full));
    // GSI-8 reply with a zero distance: angles only.
    let o = ts.measure().unwrap();
    assert_eq!((o.sd, o.quality), (None, Quality::AnglesOnly));
    assert_eq!(ts.measure(), Err(ProtocolError::Refused { code: 158 }));
    assert_eq!(ts.measure(), Err(ProtocolError::Link(LinkError::Timeout)));
    ts.abort().unwrap();
    assert_eq!(
        ts.aim(1.0, 1.0),
        Err(ProtocolError::Unsupported { operation: "aim" })
    );
    assert!(ts.acquire(SearchWindow { hz: 0.1, v: 0.1 }).is_err());
    assert_eq!(
        ts.into_inner().timeouts.as_slice(),
        [3000, 3000, 15000, 15000, 15000, 15000, 3000]
    );
}

#[test]
fn sokkia_set_measures_and_checks_the_checksum() {
    // A bare DC1 by default (edm-arch's driver); the checksum form and, below, the form
    // without a checksum.
    let mut ts = SokkiaSet::new(
        Script::new(vec![
            Step::Expect("\u{11}"),
            reply("0002624 0941455 0244103 88"),
            Step::Expect("\u{11}"),
            reply("0002624 0941455 0244103 89"),
            Step::Expect("\u{11}"),
            Step::Reply(b"0002624 09414".to_vec()),
        ]),
        10_000,
    );
    let o = ts.measure().unwrap();
    assert_eq!(o.sd, Some(2.624));
    assert!((o.hz - (24.0 + 41.0 / 60.0 + 3.0 / 3600.0_f64).to_radians()).abs() < 1e-12);
    assert_eq!(
        ts.measure(),
        Err(ProtocolError::Checksum {
            received: 0x89,
            computed: 0x88
        })
    );
    // Truncated reply, then the line closes.
    assert_eq!(ts.measure(), Err(ProtocolError::Link(LinkError::Closed)));
    assert_eq!(
        ts.identify().unwrap().name.as_str(),
        "Sokkia SET (not identified)"
    );

    // DC1 CR LF framing, and the three-field reply of an instrument with its checksum off.
    let mut ts = SokkiaSet::new(
        Script::new(vec![
            Step::Expect("\u{11}\r\n"),
            reply("0002624 0941455 0244103"),
        ]),
        10_000,
    );
    ts.set_request_framing(tsloc_station::sokkia::RequestFraming::Dc1CrLf);
    assert_eq!(ts.measure().unwrap().sd, Some(2.624));
}
