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
