//! Helpers shared by the process-level tests of the `tsloc` binary.
#![allow(dead_code, unreachable_pub)]

use std::process::Output;

use serde_json::Value;

/// Every stdout line of `out`, parsed as JSON (panics with the line if one is not JSON).
pub fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8(out.stdout.clone())
        .expect("UTF-8 output")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

/// Asserts that the process succeeded, showing its stderr otherwise.
pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
