//! `tsloc robot pose|move` against the simulated UR controller over loopback TCP, the dry run,
//! and `tsloc sim robot --ur` as a separate process.

mod common;

use common::{assert_success, json_lines, robot_args, spawn_first_line, tsloc};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

/// `tsloc robot <sub> --ur 127.0.0.1 --rtde-port R --primary-port P <extra…>`.
fn robot(sub: &str, rtde: &str, primary: &str, extra: &[&str]) -> std::process::Output {
    let mut args = robot_args(sub, rtde, primary);
    args.extend_from_slice(extra);
    tsloc(&args)
}

fn ports(sim: &SimUrController) -> (String, String) {
    (sim.rtde_port().to_string(), sim.primary_port().to_string())
}

#[test]
fn robot_pose_reports_the_controller_and_the_tcp() {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let (r, p) = ports(&sim);
    let out = robot("pose", &r, &p, &["--json"]);
    assert_success(&out);
    let j = &json_lines(&out)[0];
    assert_eq!(j["controller"]["model"], "UR5e");
    assert_eq!(j["controller"]["software"][0], 5);
    let y = j["tcp"]["pose"]["translation_m"][1].as_f64().unwrap();
    assert!((y + 0.4).abs() < 1e-3, "{j}");
    let text = robot("pose", &r, &p, &[]);
    assert_success(&text);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("Universal Robots UR5e (software 5.8.0.0)"),
        "{text}"
    );
}

#[test]
fn robot_move_reaches_the_target_and_a_dry_run_sends_nothing() {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let (r, p) = ports(&sim);
    let out = robot(
        "move",
        &r,
        &p,
        &[
            "--to",
            "0.05,-0.45,0.35,0,0,1,0",
            "--speed",
            "0.1",
            "--dry-run",
            "--json",
        ],
    );
    assert_success(&out);
    let j = &json_lines(&out)[0];
    assert_eq!(j["dry_run"], true);
    assert!(
        j["script"]
            .as_str()
            .unwrap()
            .contains("movel(p[0.050000,-0.450000,0.350000,")
    );
    // Out of reach: refused with the reason, nothing sent, exit code 1.
    let out = robot(
        "move",
        &r,
        &p,
        &["--to", "2,0,0.3,0,0,1,0", "--speed", "0.1", "--dry-run"],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("outside the 0.850 m reach"));
    let out = robot(
        "move",
        &r,
        &p,
        &["--to", "0.05,-0.45,0.35,0,0,1,0", "--speed", "1.0"],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("speed 1 m/s is not in (0, 0.25] m/s"));
    assert!(sim.scripts().is_empty());

    let out = robot(
        "move",
        &r,
        &p,
        &[
            "--to",
            "0.05,-0.45,0.35,0,0,1,0",
            "--speed",
            "0.2",
            "--json",
        ],
    );
    assert_success(&out);
    let j = &json_lines(&out)[0];
    assert!(j["distance_from_target_m"].as_f64().unwrap() < 2e-4, "{j}");
    assert_eq!(j["samples"], 10);
    assert_eq!(sim.scripts().len(), 1);
}

#[test]
fn bad_targets_name_the_wrong_field() {
    for (to, needle) in [
        ("1,2,3", "7 comma-separated numbers"),
        ("0,0,0.3,NaN,0,0,1", "field qw"),
        ("0,0,0.3,0,0,0,0", "quaternion"),
    ] {
        let out = tsloc(&[
            "robot",
            "move",
            "--ur",
            "127.0.0.1",
            "--to",
            to,
            "--speed",
            "0.1",
            "--dry-run",
        ]);
        assert_eq!(out.status.code(), Some(2), "{to}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{to}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn sim_robot_serves_until_killed() {
    let (mut child, line) = spawn_first_line([
        "sim",
        "robot",
        "--ur",
        "--rtde-port",
        "0",
        "--primary-port",
        "0",
    ]);
    // "simulated UR controller: RTDE 127.0.0.1:P primary 127.0.0.1:Q"
    let port_after = |key: &str| -> String {
        let rest = &line[line.find(key).unwrap() + key.len()..];
        rest.split_whitespace()
            .next()
            .unwrap()
            .rsplit(':')
            .next()
            .unwrap()
            .to_string()
    };
    let (r, p) = (port_after("RTDE "), port_after("primary "));
    let out = robot("pose", &r, &p, &["--json"]);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_success(&out);
    assert_eq!(
        json_lines(&out)[0]["controller"]["vendor"],
        "Universal Robots"
    );
}
