//! Process-level tests of `tsloc gsi` on the real GSI files and on a malformed one.

mod common;

use common::{assert_success, json_lines};

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn real(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/gsi")
        .join(name)
}

fn tsloc_gsi(path: &std::path::Path, json: bool) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tsloc"));
    cmd.arg("gsi").arg(path);
    if json {
        cmd.arg("--json");
    }
    cmd.output().expect("tsloc runs")
}

#[test]
fn real_files_decode_to_one_json_line_per_block() {
    let out = tsloc_gsi(&real("geoeasy-network.gsi"), true);
    assert_success(&out);
    let lines: Vec<Value> = json_lines(&out);
    assert_eq!(lines.len(), 1422);
    let hz = &lines[1]["words"][1];
    assert_eq!(hz["wi"], 21);
    assert_eq!(hz["unit"], "rad");
    assert!(
        (hz["value"].as_f64().unwrap() - 169.01313 * std::f64::consts::PI / 200.0).abs() < 1e-12
    );
    assert_eq!(lines[1]["words"][0]["value"], "BP03");
    assert_eq!(lines[1]["words"][3]["value"], 29.462);
    assert_eq!(lines[1]["words"][6]["unit"], "missing");
    assert!(lines.iter().all(|l| {
        l["words"]
            .as_array()
            .unwrap()
            .iter()
            .all(|w| w["unit"] != "undecoded")
    }));
    let text = tsloc_gsi(&real("geoeasy-coords.gsi"), false);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("698460.3320 m"), "{text}");
}

#[test]
fn malformed_file_reports_line_and_column() {
    let path = std::env::temp_dir().join(format!("tsloc-bad-{}.gsi", std::process::id()));
    std::fs::write(&path, b"*110001+0000000000009001 81..10+0000000698460332\r\n*110002+0000000000009002 81..10+06984\r\n").unwrap();
    let out = tsloc_gsi(&path, true);
    assert_eq!(out.status.code(), Some(1));
    let lines: Vec<Value> = json_lines(&out);
    // Two blocks, then the command's error object.
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["line"], 2);
    assert_eq!(lines[2]["ok"], false);
    assert_eq!(lines[2]["exit_code"], 1);
    assert!(
        lines[1]["error"]
            .as_str()
            .unwrap()
            .contains("line 2, column 25"),
        "{}",
        lines[1]
    );
}
