//! `tsloc sim station` as a process: the pty path on its first line, a symlink with `--link`,
//! and `tsloc station info|measure` talking to it over GeoCOM and GSI Online.

mod common;

use common::{assert_success, json_lines, spawn_first_line, tsloc};

#[test]
fn the_virtual_station_serves_geocom_and_gsi_on_a_pty() {
    let dir = std::env::temp_dir().join(format!("tsloc-sim-station-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for protocol in ["geocom", "gsi"] {
        let link = dir.join(format!("tty-{protocol}"));
        let (mut child, first) = spawn_first_line(
            ["sim", "station", "--protocol", protocol, "--link"]
                .map(std::ffi::OsString::from)
                .into_iter()
                .chain([link.clone().into_os_string()]),
        );
        assert!(first.starts_with("/dev/pts/"), "{first}");
        assert_eq!(
            std::fs::read_link(&link).unwrap().to_str().unwrap(),
            first.trim()
        );
        let port = link.to_str().unwrap();
        let info = tsloc(&[
            "station",
            "info",
            "--port",
            port,
            "--protocol",
            protocol,
            "--json",
        ]);
        let measure = tsloc(&[
            "station",
            "measure",
            "--port",
            port,
            "--protocol",
            protocol,
            "--json",
        ]);
        child.kill().unwrap();
        child.wait().unwrap();
        assert_success(&info);
        assert_success(&measure);
        let o = &json_lines(&measure)[0];
        // The telescope starts on the robot's prism about 7.5 m away.
        let sd = o["sd"].as_f64().unwrap();
        assert!(sd > 5.0 && sd < 10.0, "{protocol}: {o}");
        if protocol == "geocom" {
            assert_eq!(json_lines(&info)[0]["name"], "Virtual POS 150 5\"");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_probe_finds_a_virtual_topcon_at_its_baud_rate_and_a_description_file_measures_it() {
    let dir = std::env::temp_dir().join(format!("tsloc-sim-probe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("tty-topcon");
    let (mut child, _) = spawn_first_line(
        [
            "sim",
            "station",
            "--protocol",
            "topcon",
            "--baud",
            "2400",
            "--link",
        ]
        .map(std::ffi::OsString::from)
        .into_iter()
        .chain([link.clone().into_os_string()]),
    );
    let port = link.to_str().unwrap();
    let probe = tsloc(&["station", "probe", "--port", port, "--json"]);
    let description = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tsloc-station/descriptions/topcon-gts.toml"
    );
    let measure = tsloc(&[
        "station",
        "measure",
        "--port",
        port,
        "--description",
        description,
        "--baud",
        "2400",
        "--data-bits",
        "7",
        "--parity",
        "even",
        "--json",
    ]);
    let wrong_baud = tsloc(&[
        "station",
        "measure",
        "--port",
        port,
        "--protocol",
        "topcon",
        "--baud",
        "9600",
    ]);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_success(&probe);
    let found = &json_lines(&probe)[0];
    assert_eq!(found["protocol"], "topcon", "{found}");
    assert_eq!(
        (found["baud"].as_u64(), found["data_bits"].as_u64()),
        (Some(2400), Some(7))
    );
    assert_eq!(found["parity"], "even");
    assert!(
        found["command"]
            .as_str()
            .unwrap()
            .contains("--protocol topcon --baud 2400")
    );
    // GeoCOM at 7 rates, GSI Online at 6, then Topcon at 1 200 and 9 600 before 2 400.
    assert_eq!(found["attempts"].as_array().unwrap().len(), 16, "{found}");
    assert_success(&measure);
    let sd = json_lines(&measure)[0]["sd"].as_f64().unwrap();
    assert!(sd > 5.0 && sd < 10.0, "{sd}");
    assert_eq!(wrong_baud.status.code(), Some(1), "{wrong_baud:?}");
    assert!(String::from_utf8_lossy(&wrong_baud.stderr).contains("no reply within the timeout"));
    std::fs::remove_dir_all(&dir).ok();
}
