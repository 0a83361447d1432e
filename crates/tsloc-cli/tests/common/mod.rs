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

/// Runs the `tsloc` binary with `args` to completion.
pub fn tsloc(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(args)
        .output()
        .expect("run tsloc")
}

/// Starts the `tsloc` binary with `args` and returns it with the first line it printed (a
/// foreground simulator announces where it listens there).
pub fn spawn_first_line<I, S>(args: I) -> (std::process::Child, String)
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("start tsloc");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("piped stdout"))
        .read_line(&mut line)
        .expect("first line");
    (child, line)
}

/// The arguments of `tsloc robot <sub> --ur 127.0.0.1 --rtde-port R --primary-port P`.
pub fn robot_args<'a>(sub: &'a str, rtde: &'a str, primary: &'a str) -> Vec<&'a str> {
    vec![
        "robot",
        sub,
        "--ur",
        "127.0.0.1",
        "--rtde-port",
        rtde,
        "--primary-port",
        primary,
    ]
}

/// Writes `contents` to `dir/name` and runs `tsloc` with `args` and that file's path
/// appended, then `after`.
pub fn tsloc_on_file(
    dir: &std::path::Path,
    name: &str,
    contents: &[u8],
    args: &[&str],
    after: &[&str],
) -> Output {
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write the input file");
    let mut all: Vec<&str> = args.to_vec();
    all.push(path.to_str().expect("UTF-8 path"));
    all.extend_from_slice(after);
    tsloc(&all)
}
