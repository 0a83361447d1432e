//! Site files (`tsloc localize --config`): the shipped ones parse, bad ones are refused with
//! the field named. (The session itself on the simulated site is tested in `hil-tests`.)

use tsloc::site::SessionConfig;

#[test]
fn site_files_are_checked_with_the_field_named() {
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&good).expect("shipped example parses");
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&sim).expect("shipped example parses");
    let abb = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim-abb.toml"
    ))
    .unwrap();
    let c = SessionConfig::from_toml(&abb).expect("shipped ABB example parses");
    assert_eq!(c.robot.vendor, tsloc::choice::Vendor::Abb);
    for (bad, needle) in [
        (
            good.replace("instrument = \"ts16\"", "instrument = \"xyz\""),
            "unknown variant `xyz`, expected `pos150` or `ts16`",
        ),
        (
            good.replace("vendor = \"ur\"", "vendor = \"kuka\""),
            "unknown variant `kuka`, expected `ur` or `abb`",
        ),
        (
            good.replace("vendor = \"ur\"", "vendor = \"abb\""),
            "robot.host",
        ),
        (
            abb.replace(
                "host = \"http://127.0.0.1:8080\"",
                "host = \"https://127.0.0.1\"\nfingerprint = \"12:34\"",
            ),
            "not a SHA-256 fingerprint",
        ),
        (
            good.replace("speed = 0.25 ", "speedy = 0.25 "),
            "unknown field",
        ),
        (good.replace("points = 6", "points = 2"), "task.points"),
        (
            good.replace("protocol = \"geocom\"", "protocol = \"gsi\""),
            "motorised GeoCOM",
        ),
        ("[station]\nport = 3".to_string(), "invalid type"),
        // Finite but absurd: the arm moved 13 times before this failed.
        (
            good.replace("base_x_hz_deg = 75.0", "base_x_hz_deg = 1e300"),
            "station.base_x_hz_deg: 1e300 is beyond ±360 degrees",
        ),
        (
            good.replace("targets = [[1.5, 0.0, 1.0]", "targets = [[1.5e9, 0.0, 1.0]"),
            "task.targets[0]: 1.5e9 is beyond",
        ),
        (
            good.replace("baud = 19200", "baud = 0"),
            "station.baud: baud rate 0",
        ),
        (
            good.replace("port = \"/dev/ttyUSB0\"", "port = \"\""),
            "station.port is empty",
        ),
        (
            good.replace(
                "host = \"192.168.0.10\"",
                &format!("host = \"{}\"", "h".repeat(100_000)),
            ),
            "robot.host: 100000 bytes",
        ),
        (
            abb.replace(
                "host = \"http://127.0.0.1:8080\"",
                "host = \"http://127.0.0.1:8080\"\nfingerprint = \"ab\"",
            ),
            "pins an https:// controller",
        ),
        (
            abb.replace(
                "host = \"http://127.0.0.1:8080\"",
                "host = \"http://127.0.0.1:8080\"\nuser = \"x\\\"\\r\\nX-Injected: 1\"",
            ),
            "credentials: the user name holds a control character",
        ),
        // Refused while the list is read: the 65th target is the error.
        (
            good.replace(
                "targets = [[1.5, 0.0, 1.0]",
                &format!(
                    "targets = [{}[1.5, 0.0, 1.0]",
                    "[1.0, 2.0, 0.5], ".repeat(64)
                ),
            ),
            "more than 64 items",
        ),
        (
            format!("{good}\n# {}\n", "x".repeat(2 << 20)),
            "more than the 1048576 a site file may have",
        ),
    ] {
        let e = SessionConfig::from_toml(&bad).unwrap_err();
        assert!(e.message.contains(needle), "{needle}: {e}");
        // The key is the field the message names.
        assert!(e.message.contains(&e.key), "{e:?}");
    }
}

#[test]
fn a_network_site_file_is_checked_with_the_field_named() {
    let net = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/network-sim-setup0.toml"
    ))
    .unwrap();
    let c = SessionConfig::from_toml(&net).expect("shipped network example parses");
    let n = c.network.as_ref().unwrap();
    assert_eq!((n.setup, n.stop, n.ties.len()), (0, 0, 4));
    for (bad, needle) in [
        (
            net.replace("method = \"network\"", "method = \"single\""),
            "[network] is for task.method",
        ),
        (
            net[..net.find("[network]").unwrap()].to_string(),
            "needs a [network] section",
        ),
        (
            net.replace("prism_sigma_mm = 5.0", "prism_sigma_mm = 9.0"),
            "network.prism_sigma_mm",
        ),
        (
            net.replace("measure_ties = [0, 1, 2]", "measure_ties = [0, 7]"),
            "network.measure_ties: tie 7",
        ),
        (
            net.replace("kind = \"mini-prism\"", "kind = \"cat-eye\""),
            "unknown variant `cat-eye`",
        ),
        (
            net.replace("stop = 0", "stop = 1"),
            "a run adds at most one setup or one stop",
        ),
        (
            net.replace("[-13.0, -2.0, 1.4]", "[-13.0, nan, 1.4]"),
            "network.ties[2].position_in_base",
        ),
    ] {
        let e = SessionConfig::from_toml(&bad).unwrap_err();
        assert!(e.message.contains(needle), "{needle}: {e}");
        // The key is the field the message names.
        assert!(e.message.contains(&e.key), "{e:?}");
    }
}

#[test]
fn a_site_file_error_tells_its_kind_and_its_key() {
    use tsloc::site::SiteErrorKind::{
        BadAddress, Inconsistent, OutOfRange, Syntax, TooLarge, Unsupported,
    };
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap();
    let net = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/network-sim-setup0.toml"
    ))
    .unwrap();
    for (bad, kind, key) in [
        (
            good.replace("baud = 19200", "baud = 0"),
            OutOfRange,
            "station.baud",
        ),
        (
            good.replace("port = \"/dev/ttyUSB0\"", "port = \"\""),
            BadAddress,
            "station.port",
        ),
        (
            good.replace("targets = [[1.5, 0.0, 1.0]", "targets = [[1.5e9, 0.0, 1.0]"),
            OutOfRange,
            "task.targets[0]",
        ),
        (
            good.replace("protocol = \"geocom\"", "protocol = \"gsi\""),
            Unsupported,
            "station.protocol",
        ),
        (
            good.replace("[task]", "[task]\nno_such_key = 1"),
            Syntax,
            "",
        ),
        (format!("{good}\n# {}\n", "x".repeat(2 << 20)), TooLarge, ""),
        (
            net.replace("measure_ties = [0, 1, 2]", "measure_ties = [0, 7]"),
            Inconsistent,
            "network.measure_ties",
        ),
    ] {
        let e = SessionConfig::from_toml(&bad).unwrap_err();
        assert_eq!((e.kind, e.key.as_str()), (kind, key), "{e}");
    }
}

#[test]
fn a_monitor_section_takes_its_defaults_and_is_checked_with_the_field_named() {
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    ))
    .unwrap();
    // Without [monitor], and with an empty one, the defaults.
    let none = SessionConfig::from_toml(&sim).unwrap();
    let empty = SessionConfig::from_toml(&format!("{sim}\n[monitor]\n")).unwrap();
    for c in [&none, &empty] {
        let m = c.monitor_settings(None);
        assert_eq!(m.test.shift, 0.002);
        assert_eq!(m.test.reference, 100);
        assert_eq!(m.on_shift, tsloc::procedures::OnShift::Report);
    }
    let stop = SessionConfig::from_toml(&format!(
        "{sim}\n[monitor]\nshift_mm = 5.0\non_shift = \"stop\"\n"
    ))
    .unwrap();
    let m = stop.monitor_settings(Some(tsloc_time::Duration::from_secs(60)));
    assert_eq!(m.test.shift, 0.005);
    assert_eq!(m.on_shift, tsloc::procedures::OnShift::Stop);
    for (section, needle) in [
        ("shift_mm = -2.0", "monitor.shift_mm -2"),
        ("shift_mm = nan", "monitor.shift_mm NaN"),
        (
            "false_alarms_per_hour = 0.0",
            "monitor.false_alarms_per_hour 0",
        ),
        ("rate_hz = 1000.0", "monitor.rate_hz 1000"),
        ("at_rest_mm = 0.0", "monitor.at_rest_mm 0"),
        ("reference_samples = 0", "monitor.reference_samples 0"),
        (
            "on_shift = \"halt\"",
            "unknown variant `halt`, expected `report` or `stop`",
        ),
        ("shift = 2.0", "unknown field `shift`"),
    ] {
        let e = SessionConfig::from_toml(&format!("{sim}\n[monitor]\n{section}\n")).unwrap_err();
        assert!(e.message.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn a_false_alarm_rate_the_tracking_rate_cannot_give_is_refused_before_anything_moves() {
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    ))
    .unwrap();
    let e = SessionConfig::from_toml(&format!(
        "{sim}\n[monitor]\nrate_hz = 0.0001\nfalse_alarms_per_hour = 100.0\n"
    ))
    .unwrap_err();
    assert_eq!(e.key, "monitor", "{e:?}");
    assert!(e.message.contains("false_alarms_per_hour"), "{e}");
}

#[test]
fn a_localize_section_chooses_tracking_and_is_checked_with_the_field_named() {
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap();
    // Without [localize], stop and go; with `mode = "tracking"`, the sweep's defaults: four
    // points, the robot's own speed, the task's point error shared along each line.
    let plain = SessionConfig::from_toml(&good).unwrap();
    assert!(!plain.tracking());
    let tracking =
        SessionConfig::from_toml(&format!("{good}\n[localize]\nmode = \"tracking\"\n")).unwrap();
    assert!(tracking.tracking());
    let sweep = tracking.sweep_settings(Vec::new());
    assert_eq!(sweep.motion.speed, tracking.robot.speed);
    assert_eq!(sweep.motion.acceleration, tracking.robot.acceleration);
    assert_eq!(
        sweep.kinematic.shared_sigma,
        tracking.task.point_sigma_mm * 1e-3
    );
    assert_eq!(
        (
            sweep.kinematic.prism_cyclic_sigma,
            sweep.kinematic.compliance_sigma
        ),
        (0.0, 0.0)
    );
    assert_eq!(tracking.localize.unwrap().sweep_points, 4);
    assert_eq!(tracking.localize.unwrap().lock_min_range_m, 5.5);
    assert_eq!(tracking.sweep_design().min_range, 5.5);
    // The planner predicts the fit the sweep will have.
    assert_eq!(
        tracking.sweep_design().kinematic,
        tracking.sweep_settings(Vec::new()).kinematic
    );
    let max_speed = tracking.robot.max_speed;
    for (section, key, needle) in [
        ("sweep_points = 2", "localize.sweep_points", "3 to"),
        (
            &format!("mode = \"tracking\"\nsweep_speed = {}", max_speed * 2.0) as &str,
            "localize.sweep_speed",
            "localize.sweep_speed",
        ),
        ("rate_hz = 0.0", "localize.rate_hz", "localize.rate_hz 0"),
        (
            "column_radius_m = -0.1",
            "localize.column_radius_m",
            "must be 0 to",
        ),
        (
            "line_sigma_mm = -1.0",
            "localize.line_sigma_mm",
            "must be 0 to",
        ),
        (
            "compliance_mrad_per_m = nan",
            "localize.compliance_mrad_per_m",
            "NaN",
        ),
        (
            "timing_sigma_ms = 0.0",
            "localize.timing_sigma_ms",
            "above 0",
        ),
        (
            "angle_lag_sigma_ms = -5.0",
            "localize.angle_lag_sigma_ms",
            "must be 0 to",
        ),
        (
            "lock_min_range_m = inf",
            "localize.lock_min_range_m",
            "must be 0 to",
        ),
        ("max_sweeps = 0", "localize.max_sweeps", "1 to 4"),
        (
            "sweep_time_budget_s = 0.0",
            "localize.sweep_time_budget_s",
            "above 0",
        ),
        (
            "readings_at_rest = 5000",
            "localize.readings_at_rest",
            "0 to 1000",
        ),
    ] {
        let e = SessionConfig::from_toml(&format!("{good}\n[localize]\n{section}\n")).unwrap_err();
        assert_eq!(e.key, key, "{section}: {e}");
        assert!(e.message.contains(needle), "{needle}: {e}");
    }
    // Both a speed and an acceleration above the envelope's: both reported, each by its key.
    let both =
        SessionConfig::from_toml(&format!("{good}\n[localize]\nmode = \"tracking\"\n")).unwrap();
    let mut both = both;
    both.localize = Some(tsloc::site::LocalizeSection {
        sweep_speed: Some(max_speed * 2.0),
        sweep_acceleration: Some(both.robot.max_acceleration * 2.0),
        ..both.localize.unwrap()
    });
    let keys: Vec<String> = both.problems().into_iter().map(|p| p.key).collect();
    assert_eq!(
        keys,
        ["localize.sweep_speed", "localize.sweep_acceleration"],
        "{keys:?}"
    );
    // Tracking needs a pose stream (ABB's over EGM) and a single registration.
    let abb = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim-abb.toml"
    ))
    .unwrap();
    let tracking = abb.replace("mode = \"static\"", "mode = \"tracking\"");
    assert_ne!(tracking, abb);
    let e = SessionConfig::from_toml(&tracking).unwrap_err();
    assert_eq!(e.key, "localize.mode", "{e}");
    assert!(e.message.contains("robot.egm_port"), "{e}");
    let with_egm = tracking.replace("# egm_port = 6510", "egm_port = 6510");
    assert_ne!(with_egm, tracking);
    let c = SessionConfig::from_toml(&with_egm).expect("ABB with EGM tracks");
    assert!(c.tracking());
}
