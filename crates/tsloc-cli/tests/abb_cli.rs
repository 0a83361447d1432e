//! `tsloc robot pose|move|install --abb` against the simulated ABB controller over loopback
//! (RWS 1.0 and 2.0), its faults as exit codes and messages, the dry run, and `tsloc sim robot
//! --abb` as a separate process.

mod common;

use common::{assert_success, json_lines, spawn_first_line, tsloc};
use tsloc_robot::abb::rws::RwsVersion;
use tsloc_sim::abb::{AbbFault, SimAbbConfig, SimAbbController};

fn sim(version: RwsVersion, fault: Option<AbbFault>, loaded: bool) -> SimAbbController {
    SimAbbController::start(SimAbbConfig {
        version,
        fault,
        server_loaded: loaded,
        time_scale: 5.0,
        ..SimAbbConfig::default()
    })
    .unwrap()
}

const TO: &str = "0.7,0.1,0.7,0,1,0,0";

fn robot(sub: &str, sim: &SimAbbController, extra: &[&str]) -> std::process::Output {
    let url = sim.url("127.0.0.1");
    let mut args = vec!["robot", sub, "--abb", url.as_str(), "--reach", "2"];
    let fingerprint;
    if let Some(f) = sim.fingerprint() {
        fingerprint = f.to_string();
        args.extend(["--fingerprint", fingerprint.as_str()]);
    }
    args.extend_from_slice(extra);
    tsloc(&args)
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn pose_and_move_on_both_generations_with_the_ur_json_shapes() {
    for version in [RwsVersion::V1, RwsVersion::V2] {
        let c = sim(version, None, true);
        let out = robot("pose", &c, &["--json"]);
        assert_success(&out);
        let j = &json_lines(&out)[0];
        assert_eq!(j["controller"]["vendor"], "ABB");
        let x = j["tcp"]["pose"]["translation_m"][0].as_f64().unwrap();
        assert!((x - 0.6).abs() < 1e-5, "{j}");
        assert_eq!(
            j["tcp"]["pose"]["rotation_wxyz"].as_array().unwrap().len(),
            4
        );
        let out = robot("move", &c, &["--to", TO, "--speed", "0.2", "--json"]);
        assert_success(&out);
        let j = &json_lines(&out)[0];
        let miss = j["distance_from_target_m"].as_f64().unwrap();
        assert!(miss < 2e-4, "{j}");
        assert_eq!(j["samples"], 10);
        assert_eq!(
            c.with_state(|s| s.data["tsloc_done"].clone()),
            "1",
            "{version:?}"
        );
    }
}

#[test]
fn dry_run_and_envelope_send_nothing() {
    let c = sim(RwsVersion::V1, None, true);
    let out = robot(
        "move",
        &c,
        &["--to", TO, "--speed", "0.2", "--dry-run", "--json"],
    );
    assert_success(&out);
    let j = &json_lines(&out)[0];
    assert!(
        j["rapid"]["tsloc_target"]
            .as_str()
            .unwrap()
            .starts_with("[[700.000,100.000,700.000],")
    );
    let out = robot("move", &c, &["--to", "3,0,0.7,0,1,0,0", "--speed", "0.2"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("nothing sent"), "{}", stderr(&out));
    // Nothing written: the request and the target are the module's own.
    assert_eq!(c.with_state(|s| s.data["tsloc_request"].clone()), "0");
    assert!(c.with_state(|s| s.data["tsloc_target"].starts_with("[[0,0,0]")));
}

#[test]
fn faults_exit_with_their_reason() {
    for (fault, needle) in [
        (AbbFault::MotorsOff, "motors are not on"),
        (AbbFault::ManualMode, "not AUTO"),
        (AbbFault::MastershipRefused, "mastership refused"),
        (AbbFault::ExecutionErrorMidMove, "event 50204"),
        (AbbFault::DropConnectionMidMove, "connection lost"),
    ] {
        let c = sim(RwsVersion::V1, Some(fault), true);
        let out = robot("move", &c, &["--to", TO, "--speed", "0.2"]);
        assert!(!out.status.success(), "{fault:?}");
        assert!(stderr(&out).contains(needle), "{fault:?}: {}", stderr(&out));
    }
    // RWS 2.0 without the fingerprint: refused, the certificate's own shown to check.
    let c = sim(RwsVersion::V2, None, true);
    let url = c.url("127.0.0.1");
    let out = tsloc(&["robot", "pose", "--abb", &url]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains(c.fingerprint().unwrap()),
        "{}",
        stderr(&out)
    );
    let out = tsloc(&["robot", "pose", "--abb", &url, "--fingerprint", "00:11"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("SHA-256"), "{}", stderr(&out));
    let out = tsloc(&["robot", "pose", "--abb", "ftp://x"]);
    assert!(stderr(&out).contains("http://HOST"), "{}", stderr(&out));
    let out = tsloc(&["robot", "pose", "--ur", "127.0.0.1", "--abb", &url]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn install_loads_the_server_then_a_move_runs_it() {
    let c = sim(RwsVersion::V2, None, false);
    let out = robot("move", &c, &["--to", TO, "--speed", "0.2"]);
    assert!(
        stderr(&out).contains("tsloc robot install"),
        "{}",
        stderr(&out)
    );
    let out = robot("install", &c, &["--json"]);
    assert_success(&out);
    assert_eq!(json_lines(&out)[0]["installed"], "TslocServer.mod");
    let out = robot("move", &c, &["--to", TO, "--speed", "0.2"]);
    assert_success(&out);
}

#[test]
fn sim_robot_abb_runs_as_a_process() {
    let (mut child, line) = spawn_first_line([
        "sim",
        "robot",
        "--abb",
        "--rws-port",
        "0",
        "--rws-version",
        "2",
    ]);
    let words: Vec<&str> = line.split_whitespace().collect();
    let url = words.iter().find(|w| w.starts_with("https://")).unwrap();
    let at = words.iter().position(|w| *w == "fingerprint").unwrap();
    let out = tsloc(&[
        "robot",
        "pose",
        "--abb",
        url,
        "--fingerprint",
        words[at + 1],
        "--json",
    ]);
    let _ = child.kill();
    let _ = child.wait();
    assert_success(&out);
    assert!(
        json_lines(&out)[0]["controller"]["model"]
            .as_str()
            .unwrap()
            .starts_with("OmniCore")
    );
}
