//! The virtual station's timing options of `tsloc sim site` and `tsloc demo`: a number out of
//! its range is a usage error (exit 2) naming the flags, before anything starts.

use std::process::Command;

fn tsloc(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_timing_out_of_range_is_refused_before_the_site_starts() {
    for (command, flag, value) in [
        ("demo", "--station-rate-hz", "0"),
        ("demo", "--station-latency-ms", "-5"),
        ("demo", "--station-clock-drift-ppm", "NaN"),
        ("sim", "--station-rate-hz", "1000"),
    ] {
        let mut args = vec![command];
        if command == "sim" {
            args.push("site");
        }
        let assignment = format!("{flag}={value}");
        args.push(&assignment);
        let (code, stderr) = tsloc(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains("--station-"), "{args:?}: {stderr}");
    }
}
