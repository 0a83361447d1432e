//! Golden replay of every recorded trace in fixtures/ through its driver, at every chunk size
//! 1..=64: the decoded results must not change; a driver that writes something else fails.

use std::path::PathBuf;

use tsloc_station::TotalStation;
use tsloc_station::geocom::{DriverError, Framing, GeoCom, Quality, Timeouts};
use tsloc_station::host::{Replay, ReplayError, parse_trace};

fn fixture(name: &str) -> Vec<tsloc_station::host::TraceRecord> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    parse_trace(&text).unwrap()
}

#[test]
fn geocom_identify_measure_replays_identically_at_every_chunk_size() {
    let records = fixture("geocom-pty-identify-measure.trace");
    for chunk in 1..=64 {
        let mut ts = GeoCom::new(
            Replay::new(records.clone(), chunk),
            Framing::default(),
            Timeouts::default(),
        );
        let info = ts
            .identify()
            .unwrap_or_else(|e| panic!("chunk {chunk}: {e}"));
        assert_eq!(info.name.as_str(), "TS16 1\" R500", "chunk {chunk}");
        assert_eq!((info.serial, info.family), (1234567, "Viva"));
        assert_eq!(
            (
                info.firmware.release,
                info.firmware.version,
                info.firmware.subversion
            ),
            (7, 20, 1)
        );
        let o = ts.measure().unwrap();
        assert_eq!(
            (o.hz, o.v, o.sd, o.quality),
            (1.25, 1.5, Some(10.3), Quality::Full),
            "chunk {chunk}"
        );
        assert!(
            ts.into_inner().is_finished(),
            "chunk {chunk}: trace not fully played"
        );
    }
}

#[test]
fn a_driver_that_writes_something_else_fails_loudly() {
    let records = fixture("geocom-pty-identify-measure.trace");
    let mut ts = GeoCom::new(
        Replay::new(records, 7),
        Framing {
            crc: true,
            ..Framing::default()
        },
        Timeouts::default(),
    );
    let err = ts.identify().unwrap_err();
    assert!(
        matches!(
            err,
            DriverError::Io(ReplayError::WriteMismatch {
                record: 0,
                offset: 11,
                expected: b':',
                got: b','
            })
        ),
        "{err:?}"
    );
}

#[test]
fn the_sokkia_traces_replay_through_the_described_driver_at_every_chunk_size() {
    // Recorded with `tsloc station measure --protocol sokkia --record` against `tsloc sim
    // station --protocol sokkia` (with and without its checksum output). The coded driver this
    // description replaced read the same values from them, bit for bit (fixtures/README.md).
    for name in [
        "sokkia-pty-measure-checksum-on.trace",
        "sokkia-pty-measure-checksum-off.trace",
    ] {
        let records = fixture(name);
        for chunk in 1..=64 {
            let mut ts =
                tsloc_station::sokkia::SokkiaSet::new(Replay::new(records.clone(), chunk), 10_000);
            let o = ts
                .measure()
                .unwrap_or_else(|e| panic!("{name}, chunk {chunk}: {e}"));
            assert_eq!(
                (o.hz.to_bits(), o.v.to_bits(), o.sd, o.quality),
                (
                    1.0426693914150347f64.to_bits(),
                    1.6377975775242344f64.to_bits(),
                    Some(7.476),
                    Quality::Full
                ),
                "{name}, chunk {chunk}"
            );
            assert!(ts.into_inner().is_finished(), "{name}, chunk {chunk}");
        }
    }
}

#[test]
fn the_topcon_trace_replays_through_the_described_driver_at_every_chunk_size() {
    // Recorded with `tsloc station measure --protocol topcon --record` against `tsloc sim
    // station --protocol topcon` (fixtures/README.md): Z34, C, the record, the host's ACK.
    let records = fixture("topcon-pty-measure.trace");
    for chunk in 1..=64 {
        let mut ts =
            tsloc_station::described::Described::topcon_gts(Replay::new(records.clone(), chunk));
        let o = ts
            .measure()
            .unwrap_or_else(|e| panic!("chunk {chunk}: {e}"));
        assert_eq!(
            (o.sd, o.quality),
            (Some(7.476), Quality::Full),
            "chunk {chunk}"
        );
        let deg = |d: f64, m: f64, s: f64| (d + m / 60.0 + s / 3600.0).to_radians();
        assert!((o.v - deg(93.0, 50.0, 20.0)).abs() < 1e-12, "chunk {chunk}");
        assert!(
            (o.hz - deg(59.0, 44.0, 26.0)).abs() < 1e-12,
            "chunk {chunk}"
        );
        assert!(ts.into_inner().is_finished(), "chunk {chunk}");
    }
}
