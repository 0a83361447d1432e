//! Process-level tests of `tsloc plan`: the shipped site files, the JSON report, and bad sites.

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/plan")
}

fn plan(path: &std::path::Path, json: bool) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tsloc"));
    cmd.arg("plan").arg(path);
    if json {
        cmd.arg("--json");
    }
    cmd.output().expect("tsloc runs")
}

/// A JSON array of [x, y, z] points.
fn points(value: &Value) -> Vec<[f64; 3]> {
    value
        .as_array()
        .unwrap()
        .iter()
        .map(|w| {
            let w = w.as_array().unwrap();
            [0, 1, 2].map(|i| w[i].as_f64().unwrap())
        })
        .collect()
}

fn plan_str(site: &str) -> (Output, Value) {
    let dir = std::env::temp_dir().join(format!("tsloc-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let index = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = dir.join(format!("site-{index}.json"));
    std::fs::write(&path, site).unwrap();
    let out = plan(&path, true);
    let value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out, value)
}

#[test]
fn shipped_sites_plan_and_beat_the_paper() {
    for name in ["open-site-facing.json", "wall-and-columns.json"] {
        let out = plan(&examples().join(name), true);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(r["ok"], true);
        assert_eq!(r["method"], "target-optimal");
        let points = r["points"].as_array().unwrap();
        assert!(points.len() >= 4);
        assert!(
            r["predicted"]
                .as_array()
                .unwrap()
                .iter()
                .all(|t| t["horizontal_sigma_mm"].as_f64().unwrap() > 0.0)
        );
        let ours = r["rms_horizontal_sigma_mm"].as_f64().unwrap();
        let paper = r["paper_rms_horizontal_sigma_mm"].as_f64().unwrap();
        assert!(ours < paper, "{name}: {ours} vs paper {paper}");
        assert!(r["rejected"]["examined"].as_u64().unwrap() > 0);
        assert!(r["rejected"].get("line-of-sight").is_some());
    }
    let text = plan(&examples().join("wall-and-columns.json"), false);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("predicted horizontal 1σ at the targets"),
        "{text}"
    );
    assert!(text.contains("line-of-sight"));
}

#[test]
fn bad_sites_name_the_field() {
    let site = |station: &str, extra: &str| {
        format!(
            r#"{{"station": {station}, "instrument": "pos150", "targets": [[20, 0, 1]]{extra}}}"#
        )
    };
    let cases = [
        (site("[0.5, 0, 1]", ""), "station: lies inside"),
        (
            site("[10, 0, 1.5]", r#", "workspace": {"r": 0}"#),
            "workspace.r",
        ),
        (
            site("[10, 0, 1.5]", r#", "n": 2"#),
            "n: 2 points cannot be planned",
        ),
        (site("[10, 0, 1.5]", r#", "n": 1000"#), "n: 1000"),
        (site("[10, 0, 1e999]", ""), "station"),
        (
            site("[10, 0, 1.5]", r#", "method": "best""#),
            "method: unknown",
        ),
        (
            site(
                "[10, 0, 1.5]",
                r#", "obstacles": [{"min": [1, 1, 1], "max": [0, 2, 2]}]"#,
            ),
            "obstacles[0]",
        ),
        (
            site(
                "[10, 0, 1.5]",
                r#", "end_effector": {"half_extents": [-1, 0, 0]}"#,
            ),
            "end_effector",
        ),
        (
            site(
                "[10, 0, 1.5]",
                r#", "obstacles": [{"min": [-9, -9, -1], "max": [9, 9, 9]}]"#,
            ),
            "feasible",
        ),
    ];
    for (input, expected) in cases {
        let (out, r) = plan_str(&input);
        assert_eq!(out.status.code(), Some(1), "{input}");
        assert_eq!(r["ok"], false);
        let msg = r["error"].as_str().unwrap();
        assert!(
            msg.contains(expected),
            "{msg:?} should mention {expected:?}"
        );
        assert!(String::from_utf8_lossy(&out.stderr).contains(expected));
    }
}

#[test]
fn a_tracking_sweep_is_planned_for_its_path_beyond_the_lock_range() {
    let out = plan(&examples().join("tracking-sweep.json"), true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    let sweep = &r["sweep"];
    let waypoints = points(&sweep["waypoints"]);
    assert_eq!(waypoints.len(), 4);
    for w in waypoints {
        assert!(w[0] > 0.0 && w[2] > 0.05, "{w:?}");
    }
    assert!(sweep["nearest_range_m"].as_f64().unwrap() >= 5.5);
    assert!(sweep["samples"].as_u64().unwrap() > 50);
    let planned = sweep["rms_horizontal_sigma_mm"].as_f64().unwrap();
    let swept = sweep["static_points_swept_rms_horizontal_sigma_mm"]
        .as_f64()
        .unwrap();
    assert!(
        planned < swept,
        "planned {planned} mm, static points swept {swept} mm"
    );
    let offset = sweep["time_offset_sigma_ms"].as_f64().unwrap();
    assert!(offset > 0.0 && offset < 50.0);
    assert_eq!(sweep["angle_lag_sigma_ms"], Value::Null);
    // Without a sweep asked for, none.
    let open = plan(&examples().join("open-site-facing.json"), true);
    let open: Value = serde_json::from_slice(&open.stdout).unwrap();
    assert_eq!(open["sweep"], Value::Null);
    let text = plan(&examples().join("tracking-sweep.json"), false);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("sweep (tracking), 4 waypoints"), "{text}");
    assert!(
        text.contains("a target-optimal static plan of 4 points swept in the same tour"),
        "{text}"
    );
    // A longer range keeps the sweep on the reach's far side, every waypoint beyond it.
    let station = [-5.6, -0.1, 1.5];
    let (out, r) = plan_str(
        r#"{"station": [-5.6, -0.1, 1.5], "instrument": "pos150", "point_sigma_mm": 7.0,
            "targets": [[1.5, 0, 1], [1.5, -8, 1], [1.5, 8, 1]],
            "localize": {"sweep_speed": 0.5, "sweep_acceleration": 2.0, "lock_min_range_m": 7.0}}"#,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for w in points(&r["sweep"]["waypoints"]) {
        let range = (0..3)
            .map(|i| (w[i] - station[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(range >= 7.0, "{w:?} at {range} m");
    }
    assert!(r["sweep"]["nearest_range_m"].as_f64().unwrap() >= 7.0);
    // Within a time budget: the sweep keeps to it and is predicted to give a larger error; the
    // static points swept are shown whatever time they take.
    let file = std::fs::read_to_string(examples().join("tracking-sweep.json")).unwrap();
    let mut file: Value = serde_json::from_str(&file).unwrap();
    file["localize"]["sweep_time_budget_s"] = 8.0.into();
    let (out, bounded) = plan_str(&file.to_string());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bounded = &bounded["sweep"];
    assert_eq!(bounded["time_budget_s"], 8.0);
    assert!(bounded["duration_s"].as_f64().unwrap() <= 8.0);
    assert!(sweep["duration_s"].as_f64().unwrap() > 8.0);
    assert!(bounded["rms_horizontal_sigma_mm"].as_f64().unwrap() > planned);
    assert_eq!(
        bounded["static_points_swept_rms_horizontal_sigma_mm"],
        sweep["static_points_swept_rms_horizontal_sigma_mm"]
    );
    assert_eq!(sweep["time_budget_s"], Value::Null);
}

#[test]
fn a_sweep_that_cannot_be_planned_names_the_reason() {
    let site = |localize: &str| {
        format!(
            r#"{{"station": [-5.6, -0.1, 1.5], "instrument": "pos150", "targets": [[1.5, 0, 1]], "point_sigma_mm": 7, "localize": {localize}}}"#
        )
    };
    for (localize, expected) in [
        (
            r#"{"sweep_acceleration": 1.0}"#,
            "localize.sweep_speed: required",
        ),
        (
            r#"{"sweep_speed": 0.5}"#,
            "localize.sweep_acceleration: required",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "rate_hz": 0}"#,
            "localize.rate_hz",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "lock_min_range_m": 9}"#,
            "feasible",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "sweep_time_budget_s": 0}"#,
            "localize.sweep_time_budget_s: not finite or out of range",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "sweep_time_budget_s": 0.5}"#,
            "more than localize.sweep_time_budget_s = 0.5 s",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "sweep_hz": 10}"#,
            "sweep_hz",
        ),
        (
            r#"{"sweep_speed": 0.5, "sweep_acceleration": 1.0, "sweep_points": 2}"#,
            "localize.sweep_points: 2 waypoints",
        ),
    ] {
        let (out, r) = plan_str(&site(localize));
        assert_eq!(out.status.code(), Some(1), "{localize}");
        let msg = r["error"].as_str().unwrap();
        assert!(
            msg.contains(expected),
            "{msg:?} should mention {expected:?}"
        );
    }
    // Where the arm is means nothing without a sweep.
    let (out, r) = plan_str(
        r#"{"station": [-5.6, -0.1, 1.5], "instrument": "pos150", "targets": [[1.5, 0, 1]],
            "arm": [0, 0.4, 1.9]}"#,
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(r["error"].as_str().unwrap().contains("arm: "), "{r}");
    // Without the arm's error a line shares, its samples would count as independent points.
    let (out, r) = plan_str(
        r#"{"station": [-5.6, -0.1, 1.5], "instrument": "pos150", "targets": [[1.5, 0, 1]],
            "localize": {"sweep_speed": 0.5, "sweep_acceleration": 1.0}}"#,
    );
    assert_eq!(out.status.code(), Some(1));
    let msg = r["error"].as_str().unwrap();
    assert!(msg.contains("localize.line_sigma_mm: required"), "{msg}");
}

#[test]
fn plan_draws_its_site_plan_with_the_svg_option() {
    let dir = std::env::temp_dir().join(format!("tsloc-plan-svg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("plan.svg");
    let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .arg("plan")
        .arg(examples().join("wall-and-columns.json"))
        .arg("--svg")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The report still goes to stdout; the picture is a document resvg reads, with the
    // planned points and the targets' ellipses (where, the unit tests check on pixels).
    assert!(String::from_utf8_lossy(&out.stdout).contains("points in the robot base frame"));
    let text = std::fs::read_to_string(&svg).unwrap();
    resvg::usvg::Tree::from_str(&text, &resvg::usvg::Options::default()).expect("an SVG");
    assert_eq!(text.matches("<ellipse").count(), 4, "one per target");
    assert!(text.contains("planned point"));
    let _ = std::fs::remove_dir_all(&dir);
}
