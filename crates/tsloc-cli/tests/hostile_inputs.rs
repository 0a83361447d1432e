//! Malformed and hostile input for every file and stream the `tsloc` binary reads (plan site
//! files, GSI files, traces, localize site files and journals; `tsloc solve` has its own in
//! solve_cli.rs): huge numbers, NaN, deep nesting, a 10 MB line, invalid UTF-8, NUL bytes.
//! Each ends with a message naming the file and exit code 1 or 2 — never a panic, never a
//! silent success.

use std::path::PathBuf;
use std::process::Command;

struct Dir(PathBuf);

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn dir(name: &str) -> Dir {
    let d = std::env::temp_dir().join(format!("tsloc-hostile-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    Dir(d)
}

fn hostile() -> Vec<(&'static str, Vec<u8>)> {
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let mut long = b"{\"workspace\": \"".to_vec();
    long.extend(std::iter::repeat_n(b'a', 10 << 20));
    long.extend_from_slice(b"\"}\n");
    vec![
        ("empty", Vec::new()),
        (
            "nan",
            b"{\"station\": [NaN, 1e999, -1e400], \"n\": 4}".to_vec(),
        ),
        (
            "huge",
            b"{\"station\": [1e308, 1e308, 1e308], \"n\": 99999999999999999999}".to_vec(),
        ),
        ("deep", deep.into_bytes()),
        ("long-line", long),
        ("invalid-utf8", vec![0xff, 0xfe, b'{', 0x80, b'}', b'\n']),
        ("nul", b"\0\0\0{\"a\":\0}".to_vec()),
        (
            "toml-like",
            b"[station]\nport = \"x\"\nbaud = 99999999999999999999999\n".to_vec(),
        ),
    ]
}

fn check(args: &[&str], file: &std::path::Path, label: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let code = out.status.code();
    assert!(
        matches!(code, Some(1) | Some(2)),
        "{args:?} on {label}: exit {code:?}\n{stderr}"
    );
    assert!(
        !stderr.contains("panicked"),
        "{args:?} on {label}: {stderr}"
    );
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(
        stderr.contains(name.as_ref()),
        "{args:?} on {label}: the message names the file\n{stderr}"
    );
}

#[test]
fn every_input_file_refuses_hostile_content_with_a_message() {
    let d = dir("content");
    for (label, bytes) in hostile() {
        let file = d.0.join(format!("{label}.input"));
        std::fs::write(&file, &bytes).unwrap();
        let f = file.to_str().unwrap();
        check(&["plan", f], &file, label);
        check(&["plan", f, "--json"], &file, label);
        check(&["trace", "replay", f], &file, label);
        check(&["localize", "--config", f], &file, label);
        check(&["localize", "--resume", f], &file, label);
        // A GSI file of garbage decodes nothing and says how many blocks failed.
        if !bytes.is_empty() {
            check(&["gsi", f], &file, label);
        }
    }
}

#[test]
fn missing_files_are_named() {
    let d = dir("missing");
    let file = d.0.join("does-not-exist.json");
    let f = file.to_str().unwrap();
    for args in [
        vec!["plan", f],
        vec!["gsi", f],
        vec!["trace", "replay", f],
        vec!["localize", "--config", f],
        vec!["localize", "--resume", f],
    ] {
        check(&args, &file, "missing");
    }
}
