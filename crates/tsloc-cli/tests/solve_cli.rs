//! Process-level tests of `tsloc solve` and `tsloc study`: the real binary, real pipes, the shipped examples,
//! and hostile input. Every bad line gets an error object naming the line; the others solve.

mod common;

use common::{assert_success, json_lines};

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn tsloc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tsloc"))
}

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/solve")
}

/// Runs `tsloc solve` on a shipped example with extra arguments.
fn solve_example(name: &str, extra: &[&str]) -> Output {
    tsloc()
        .arg("solve")
        .arg(examples().join(name))
        .args(extra)
        .output()
        .expect("tsloc runs")
}

fn run_stdin(args: &[&str], input: &[u8]) -> Output {
    let mut child = tsloc()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tsloc starts");
    let mut stdin = child.stdin.take().expect("stdin");
    let bytes = input.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(&bytes);
    });
    let out = child.wait_with_output().expect("tsloc finishes");
    writer.join().expect("writer thread");
    out
}

const GOOD: &str = r#"{"instrument":"pos150","point_sigma_mm":0.5,"points":[{"robot":[2.5,0,1],"station":[2.5,10,-0.5]},{"robot":[0,2.4,1],"station":[0,12.4,-0.5]},{"robot":[0,-2.4,1.2],"station":[0,7.6,-0.3]},{"robot":[1,0.5,3],"station":[1,10.5,1.5]}],"targets":[[20,0,1]]}"#;

#[test]
fn shipped_single_example_solves() {
    let out = solve_example("paper-design-facing.json", &[]);
    assert_success(&out);
    let results = json_lines(&out);
    assert_eq!(results.len(), 1);
    let r = &results[0];
    assert_eq!(r["ok"], true);
    assert_eq!(r["method"], "ml");
    assert_eq!(r["covariance"].as_array().unwrap().len(), 6);
    assert_eq!(r["dof"], 6);
    assert_eq!(r["targets"].as_array().unwrap().len(), 4);
    // The design faces the instrument: at 20 m the predicted error is several millimetres.
    let sigma = r["targets"][0]["horizontal_sigma_mm"].as_f64().unwrap();
    assert!((5.0..12.0).contains(&sigma), "{sigma}");
}

#[test]
fn shipped_batch_solves_every_method_in_order() {
    let out = solve_example("batch.jsonl", &[]);
    assert!(out.status.success());
    let methods: Vec<String> = json_lines(&out)
        .iter()
        .map(|r| r["method"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        methods,
        [
            "ml",
            "ml",
            "sum-of-norms",
            "three-point",
            "three-point-gs",
            "paper-lsq",
            "kabsch"
        ]
    );
    let results = json_lines(&out);
    // Line 2 carries a 15 mm blunder on point 3: ML rejects it.
    assert_eq!(results[1]["rejected"], serde_json::json!([3]));
    assert_eq!(results[1]["global_test_passed"], true);
}

#[test]
fn bad_lines_get_error_objects_and_the_rest_still_solve() {
    let input = format!(
        "{GOOD}\nnot json\n{{\"instrument\":\"pos150\",\"points\":[]}}\n\n{GOOD}\n{}\n",
        r#"{"instrument":"pos150","points":[{"robot":[0,0,1],"station":[1,5,0]},{"robot":[1,0,1],"station":[2,5,0]},{"robot":[2,0,1],"station":[3,5,0]}]}"#
    );
    let out = run_stdin(&["solve"], input.as_bytes());
    assert_eq!(out.status.code(), Some(1));
    let r = json_lines(&out);
    assert_eq!(r.len(), 5);
    assert_eq!(r[0]["ok"], true);
    assert_eq!(
        (
            r[1]["ok"].clone(),
            r[1]["kind"].clone(),
            r[1]["line"].clone()
        ),
        (false.into(), "invalid-input".into(), 2.into())
    );
    assert_eq!(r[2]["kind"], "degenerate");
    assert!(
        r[2]["error"].as_str().unwrap().contains("0 point(s) given"),
        "{}",
        r[2]["error"]
    );
    assert_eq!(r[3]["ok"], true);
    assert_eq!(r[3]["line"], Value::Null);
    assert_eq!(r[4]["kind"], "degenerate");
    assert!(
        r[4]["error"]
            .as_str()
            .unwrap()
            .starts_with("line 6: points are (nearly) collinear")
    );
}

#[test]
fn errors_name_the_field_and_the_point() {
    let cases: [(&str, &str); 8] = [
        (
            r#"{"instrument":"pos150","points":[{"robot":[0,0,1],"polar":{"hz":1,"v":1.5,"sd":"x"}}]}"#,
            "points[0].polar.sd",
        ),
        (
            r#"{"instrument":"pos150","points":[{"robot":[0,0,1e999],"station":[1,2,3]}]}"#,
            "points[0].robot[2]",
        ),
        (r#"{"instrument":"leica","points":[]}"#, "unknown preset"),
        (
            r#"{"instrument":"pos150","method":"magic","points":[]}"#,
            "method: unknown",
        ),
        (
            r#"{"instrument":"pos150","points":[{"robot":[0,0,1]}]}"#,
            "points[0]: missing polar or station",
        ),
        (
            r#"{"instrument":"pos150","points":[{"robot":[0,0,1],"station":[1,2,3],"polar":{"hz":1,"v":1,"sd":1}}]}"#,
            "not both",
        ),
        (
            r#"{"instrument":"pos150","pointz":[]}"#,
            "unknown field `pointz`",
        ),
        (
            r#"{"instrument":{"angle_sigma_arcsec":-1,"distance_sigma_mm":1,"distance_sigma_ppm":1},"points":[{"robot":[2.5,0,1],"station":[2.5,10,-0.5]},{"robot":[0,2.4,1],"station":[0,12.4,-0.5]},{"robot":[0,-2.4,1.2],"station":[0,7.6,-0.3]}]}"#,
            "angle sigma",
        ),
    ];
    for (input, expected) in cases {
        let out = run_stdin(&["solve"], input.as_bytes());
        assert_eq!(out.status.code(), Some(1), "{input}");
        let r = json_lines(&out);
        let msg = r[0]["error"].as_str().unwrap();
        assert!(
            msg.contains(expected),
            "{msg:?} should mention {expected:?}"
        );
    }
}

#[test]
fn hostile_input_never_crashes() {
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let huge_line = format!(
        r#"{{"instrument":"pos150","points":[{}]}}"#,
        "0,".repeat(5_000_000)
    );
    let inputs: Vec<Vec<u8>> = vec![
        deep.into_bytes(),
        huge_line.into_bytes(),
        vec![0xff, 0xfe, b'{', 0x80, b'\n', 0xc3, 0x28],
        br#"{"instrument":"pos150","points":[{"robot":[1e308,1e308,1e308],"station":[1e308,-1e308,1e308]},{"robot":[0,0,0],"station":[0,1,0]},{"robot":[1,0,0],"station":[1,1,0]}]}"#.to_vec(),
        b"\x00\x00\x00".to_vec(),
    ];
    for input in inputs {
        let out = run_stdin(&["solve"], &input);
        assert_eq!(
            out.status.code(),
            Some(1),
            "stderr: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        for r in json_lines(&out) {
            assert_eq!(r["ok"], false);
            assert!(r["error"].as_str().is_some_and(|e| !e.is_empty()));
        }
    }
}

#[test]
fn empty_input_and_missing_file_are_usage_errors() {
    let out = run_stdin(&["solve"], b"\n\n");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no problem"));
    let out = tsloc()
        .args(["solve", "/nonexistent/problem.json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/problem.json"));
}

#[test]
fn text_report_is_readable() {
    let out = solve_example("batch.jsonl", &["--text"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("problem 2 (line 2): method ml, 6 points, rejected as blunders: [3]"),
        "{text}"
    );
    assert!(text.contains("global test passed"));
    assert!(text.contains("horizontal 1σ"));
}

#[test]
fn study_runs_small_and_reports_json() {
    let out = tsloc()
        .args(["study", "--trials", "50", "--seed", "3", "--json"])
        .output()
        .unwrap();
    assert_success(&out);
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["trials"], 50);
    let scenarios = r["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 6);
    let ml = &scenarios[1]["methods"][0];
    assert_eq!(ml["method"], "ml");
    assert!(ml["efficiency"].as_f64().unwrap() < 1.4, "{ml}");
    // Progress came as JSON lines on stderr: each of the nine steps started and done, in order.
    let progress: Vec<Value> = String::from_utf8_lossy(&out.stderr)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let done: Vec<u64> = progress
        .iter()
        .filter(|p| p["progress"]["event"] == "done")
        .map(|p| p["progress"]["done"].as_u64().unwrap())
        .collect();
    assert_eq!(done, (1..=9).collect::<Vec<u64>>(), "{progress:?}");
    assert!(progress.iter().all(|p| p["progress"]["total"] == 9));
}
