//! Progress as a person sees it: on a terminal (a real pseudo-terminal as stderr), `tsloc study`
//! draws a bar with the step count, elapsed and remaining time; into a pipe it writes plain
//! lines instead.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

#[test]
fn a_terminal_gets_a_bar_and_a_pipe_gets_lines() {
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    master.set_timeout(Duration::from_millis(200)).unwrap();
    let slave_path = slave.name().expect("the slave's path");
    let terminal = std::fs::OpenOptions::new()
        .write(true)
        .open(&slave_path)
        .expect("open the slave");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(["study", "--trials", "200"])
        .stdout(Stdio::null())
        .stderr(terminal)
        .spawn()
        .expect("start tsloc study");
    let mut seen = Vec::new();
    let started = Instant::now();
    let mut buf = [0u8; 4096];
    loop {
        match master.read(&mut buf) {
            Ok(n) => seen.extend_from_slice(&buf[..n]),
            Err(_) => {
                if child.try_wait().unwrap().is_some() {
                    break;
                }
            }
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "study did not end"
        );
    }
    assert!(child.wait().unwrap().success());
    drop(slave);
    let text = String::from_utf8_lossy(&seen);
    // The bar's template: elapsed as [hh:mm:ss], position/length, the unit and the remaining time,
    // redrawn in place (carriage returns or cursor movements).
    assert!(text.contains("[00:0"), "{text}");
    assert!(text.contains("/9 steps"), "{text}");
    assert!(text.contains("remaining"), "{text}");
    assert!(
        text.contains('\r') || text.contains("\u{1b}["),
        "not redrawn: {text:?}"
    );
    // Finished steps stay above the bar as lines.
    assert!(
        text.contains("planning: paper vs target-optimal design"),
        "{text}"
    );

    let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(["study", "--trials", "20"])
        .output()
        .expect("tsloc study into a pipe");
    assert!(out.status.success());
    let lines = String::from_utf8_lossy(&out.stderr);
    assert!(
        !lines.contains('\r') && !lines.contains("\u{1b}["),
        "{lines:?}"
    );
    assert!(
        lines.lines().any(|l| l.starts_with("[9/9 steps, ")),
        "{lines}"
    );
}
