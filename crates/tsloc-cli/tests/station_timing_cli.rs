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
    for (command, flag, value, said) in [
        ("demo", "--station-rate-hz", "0", "station rate 0 Hz"),
        (
            "demo",
            "--station-latency-ms",
            "-5",
            "station latency -5 ms",
        ),
        (
            "demo",
            "--station-clock-drift-ppm",
            "NaN",
            "station clock drift NaN ppm",
        ),
        ("sim", "--station-rate-hz", "1000", "station rate 1000 Hz"),
        (
            "sim",
            "--station-angle-lag-ms",
            "-5000",
            "station angle lag -5000 ms must be within ±1000",
        ),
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
        assert!(stderr.contains(said), "{args:?} {flag}: {stderr}");
    }
}
