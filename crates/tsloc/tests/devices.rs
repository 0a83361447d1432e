//! Opening a site file's devices: a failure says which device, of what kind, naming its port.

use tsloc::error::SessionError;
use tsloc::site::SessionConfig;
use tsloc_station::FailureKind;

#[test]
fn a_station_port_that_is_not_there_is_a_link_failure_naming_it() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let mut site = SessionConfig::from_toml(&text).unwrap();
    site.station.port = "/dev/tsloc-no-such-port".into();
    let Err(err) = tsloc::devices::open_devices(&site, None) else {
        panic!("a port that does not exist opened");
    };
    match &err {
        SessionError::Station(f) => {
            assert_eq!(f.kind, FailureKind::Link, "{err}");
            assert!(f.message.starts_with("/dev/tsloc-no-such-port: "), "{err}");
        }
        other => panic!("not a station failure: {other}"),
    }
}
