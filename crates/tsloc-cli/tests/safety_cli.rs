//! Safety and data integrity of the `tsloc` command under hostile input and signals, as a
//! hostile user would try it: limits that would open the envelope are usage errors before
//! anything connects; SIGINT and SIGTERM stop a moving arm; no session replaces another's
//! journal; every failure is reported (a trace that cannot be written, a link that is not
//! ours, out-of-range numbers); memory stays bounded on endless or oversized input; errors
//! are sentences, and JSON objects with `--json`.

mod common;

use std::io::{Read, Write};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{json_lines, robot_args, spawn_first_line, tsloc, tsloc_on_file};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("tsloc-safety-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn limits_that_would_open_the_envelope_are_usage_errors() {
    // Nothing listens on port 9: a usage error must come before any connection attempt.
    for (flag, value, needle) in [
        ("--reach", "nan", "reach"),
        ("--reach", "inf", "reach"),
        ("--reach=-1", "", "reach"),
        ("--min-z", "nan", "lowest TCP height"),
        ("--max-speed", "inf", "speed limit"),
        ("--max-speed", "50", "speed limit"),
        ("--max-acceleration", "1000000", "acceleration limit"),
    ] {
        for dry in [true, false] {
            let mut args = robot_args("move", "9", "9");
            args.extend(["--to", "0.3,0,0.3,0,0,1,0", "--speed", "0.1", flag]);
            if !value.is_empty() {
                args.push(value);
            }
            if dry {
                args.push("--dry-run");
            }
            let out = tsloc(&args);
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
            assert!(
                err.contains(needle) && err.contains("envelope"),
                "{flag} {value}: {err}"
            );
            assert!(
                !err.contains("connect"),
                "{flag} {value} reached the network: {err}"
            );
        }
    }
    // A move outside a valid envelope is a refused result (1), also before connecting.
    let mut args = robot_args("move", "9", "9");
    args.extend(["--to", "3,0,0.3,0,0,1,0", "--speed", "0.1", "--dry-run"]);
    let out = tsloc(&args);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("outside the 0.850 m reach"));
}

/// Sends `signal` (`-INT`, `-TERM`) to `child`.
fn send(signal: &str, child: &std::process::Child) {
    let sent = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill {signal}");
}

/// Waits for `child` and returns its status and what it wrote on stderr.
fn wait_with_stderr(child: &mut std::process::Child) -> (std::process::ExitStatus, String) {
    let status = child.wait().unwrap();
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        e.read_to_string(&mut err).unwrap();
    }
    (status, err)
}

fn ur5e_site() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap()
}

#[test]
fn a_site_file_cannot_open_the_envelope_and_is_checked_before_any_device() {
    let dir = temp_dir("site");
    for (from, to, needle) in [
        (
            "acceleration = 1.2             # m/s²",
            "acceleration = 1000000.0",
            "robot.acceleration",
        ),
        (
            "speed = 0.25                   # m/s",
            "speed = 50.0",
            "robot.speed",
        ),
        ("max_speed = 0.25 ", "max_speed = inf ", "robot.max_speed"),
        (
            "max_acceleration = 1.2 ",
            "max_acceleration = nan ",
            "robot.max_acceleration",
        ),
    ] {
        let site = ur5e_site();
        assert!(site.contains(from), "{from}");
        let path = dir.join("site.toml");
        std::fs::write(&path, site.replace(from, to)).unwrap();
        let out = tsloc(&["localize", "--config", path.to_str().unwrap()]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{needle}: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(
            !dir.join("site.journal.jsonl").exists(),
            "a journal was started"
        );
    }
}

#[test]
fn an_existing_journal_is_never_replaced_without_the_flag() {
    let dir = temp_dir("existing-journal");
    let site = dir.join("site.toml");
    std::fs::write(&site, ur5e_site()).unwrap();
    let journal = dir.join("site.journal.jsonl");
    std::fs::write(&journal, "measured points of an earlier session\n").unwrap();
    let out = tsloc(&["localize", "--config", site.to_str().unwrap(), "--json"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--resume") && err.contains("--overwrite-journal"),
        "{err}"
    );
    assert_eq!(json_lines(&out)[0]["ok"], false);
    assert_eq!(
        std::fs::read_to_string(&journal).unwrap(),
        "measured points of an earlier session\n"
    );
}

#[test]
fn a_journal_another_process_holds_is_neither_resumed_nor_replaced() {
    // This test process plays the session that holds the journal (its lock, as a running
    // `tsloc localize` holds it). A second session, resuming or overwriting, is refused at
    // once, names the holder, and leaves the journal as it was.
    let dir = temp_dir("locked-journal");
    let site = dir.join("site.toml");
    std::fs::write(&site, ur5e_site()).unwrap();
    let journal = dir.join("site.journal.jsonl");
    let config: serde_json::Value =
        serde_json::to_value(toml::from_str::<toml::Value>(&ur5e_site()).unwrap()).unwrap();
    let before = format!(
        "{}\n",
        serde_json::json!({"seq": 1, "record": "session", "config": config})
    )
    .into_bytes();
    std::fs::write(&journal, &before).unwrap();
    let held = std::fs::OpenOptions::new()
        .append(true)
        .open(&journal)
        .unwrap();
    held.try_lock().unwrap();
    let pid = std::process::id().to_string();
    for args in [
        vec!["localize", "--resume", journal.to_str().unwrap()],
        vec![
            "localize",
            "--config",
            site.to_str().unwrap(),
            "--overwrite-journal",
        ],
    ] {
        let out = tsloc(&args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("in use by another tsloc session"), "{err}");
        assert!(err.contains(&format!("process {pid}")), "{err}");
        assert_eq!(std::fs::read(&journal).unwrap(), before, "{args:?}");
    }
    drop(held);
    // A directory where the journal should be is said to be one.
    let out = tsloc(&[
        "localize",
        "--config",
        site.to_str().unwrap(),
        "--journal",
        dir.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert!(err.contains("not a regular file"), "{err}");
}

/// Starts `tsloc robot move` towards a far target at 0.1 m/s, sends `signals` (one after the
/// other, at once) once the arm has moved 30 mm, and returns (exit code, stderr, stop
/// distance m, stop time s, distance left to the target m).
fn interrupt_a_move(signals: &[&str]) -> (Option<i32>, String, f64, f64, f64) {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let (r, p) = (sim.rtde_port().to_string(), sim.primary_port().to_string());
    let target = [0.4, 0.3, 0.4];
    let start = sim.true_tcp_position();
    let mut args = robot_args("move", &r, &p);
    args.extend(["--to", "0.4,0.3,0.4,0,0,1,0", "--speed", "0.1"]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    let guard = Instant::now();
    while dist(sim.true_tcp_position(), start) < 0.03 {
        assert!(
            guard.elapsed() < Duration::from_secs(20),
            "the arm never moved"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let at_signal = sim.true_tcp_position();
    let signalled = Instant::now();
    for signal in signals {
        send(signal, &child);
    }
    // Sample the arm until its position has not changed for 200 ms; the stop time is when it
    // came within 0.1 mm of where it rests for good (the settling vibration aside).
    let mut samples = vec![(0.0, at_signal)];
    let mut last_change = 0.0;
    loop {
        std::thread::sleep(Duration::from_millis(1));
        let now = sim.true_tcp_position();
        let t = signalled.elapsed().as_secs_f64();
        if dist(now, samples.last().unwrap().1) > 1e-7 {
            last_change = t;
        } else if t - last_change > 0.2 {
            break;
        }
        samples.push((t, now));
        assert!(
            guard.elapsed() < Duration::from_secs(20),
            "the arm never stopped"
        );
    }
    let rest = samples.last().unwrap().1;
    let rest_time = samples
        .iter()
        .rev()
        .find(|(_, p)| dist(*p, rest) > 1e-4)
        .map_or(0.0, |(t, _)| *t);
    let (status, err) = wait_with_stderr(&mut child);
    assert!(
        sim.scripts().iter().any(|s| s.contains("stopl(")),
        "no stopl sent: {:?}",
        sim.scripts()
    );
    // The controller is released: another client gets the pose at once.
    let pose = tsloc(&robot_args("pose", &r, &p));
    assert!(pose.status.success(), "{}", stderr(&pose));
    (
        status.code(),
        err,
        dist(rest, at_signal),
        rest_time,
        dist(rest, target),
    )
}

#[test]
fn sigint_and_sigterm_stop_a_moving_arm_and_release_the_controller() {
    for (signal, code) in [("-INT", 130), ("-TERM", 143), ("-HUP", 129)] {
        // Under `nohup` every child starts with SIGHUP ignored, and tsloc leaves a signal it
        // was started ignoring ignored (what `nohup tsloc …` is for): nothing to stop it then.
        if signal == "-HUP" && tsloc_cli::interrupt::ignored_at_start(signal_hook::consts::SIGHUP) {
            eprintln!("-HUP: not sent, this test runs with SIGHUP ignored (nohup)");
            continue;
        }
        let (status, err, distance, time, left) = interrupt_a_move(&[signal]);
        eprintln!(
            "{signal}: stopped {:.1} mm after the signal, within 0.1 mm of rest {:.0} ms after it, {:.0} mm short of the target",
            distance * 1e3,
            time * 1e3,
            left * 1e3
        );
        assert_eq!(status, Some(code), "{signal}: {err}");
        assert!(
            err.contains("interrupted") && err.contains("stopped"),
            "{err}"
        );
        // At 0.1 m/s and stopl(1.2) the arm brakes over v²/2a = 4.2 mm, plus ~1 mm per 10 ms
        // of latency (5–6 mm measured on an idle machine); the bound leaves room for a loaded
        // one. The move had 776 mm left.
        assert!(
            distance < 0.05,
            "{signal}: went on {distance} m after the signal"
        );
        assert!(left > 0.5, "{signal}: the move finished");
    }
}

#[test]
fn sigint_stops_the_demo() {
    let dir = temp_dir("demo-sigint");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(["demo", "--json"])
        .arg(dir.join("d.json"))
        .arg("--svg")
        .arg(dir.join("d.svg"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    send("-INT", &child);
    let (status, err) = wait_with_stderr(&mut child);
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        err.contains("SIGINT") && err.contains("interrupted"),
        "{err}"
    );
    assert!(
        !dir.join("d.json").exists(),
        "a report of an interrupted run was written"
    );
}

#[test]
fn out_of_range_numbers_are_usage_errors_not_panics() {
    for timeout in ["2e19", "nan", "-1", "0", "1e308"] {
        let flag = format!("--timeout={timeout}");
        let out = tsloc(&["station", "info", "--port", "/dev/null", &flag]);
        assert_eq!(
            out.status.code(),
            Some(2),
            "--timeout {timeout}: {}",
            stderr(&out)
        );
        assert!(stderr(&out).contains("--timeout"), "{}", stderr(&out));
    }
    let out = tsloc(&robot_args("pose", "99999", "30001"));
    assert_eq!(out.status.code(), Some(2));
    assert!(!stderr(&out).contains("panicked"));
    // The ROS 2 options: a linger past an hour (1e300 panicked), a domain past 232 (its
    // ports wrapped), an interface address this host does not have (taken silently).
    let problem = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/solve/paper-design-facing.json"
    );
    for (flag, value, needle) in [
        ("--ros-linger", "1e300", "--ros-linger"),
        ("--ros-linger", "inf", "--ros-linger"),
        ("--ros-domain", "233", "0–232"),
        ("--ros-domain", "65535", "0–232"),
        (
            "--ros-interface",
            "203.0.113.7",
            "203.0.113.7 is not an address",
        ),
    ] {
        let out = tsloc(&["solve", "--ros2", flag, value, problem]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(needle), "{flag} {value}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            stdout.lines().count(),
            1,
            "{flag} {value}: solved before refusing"
        );
        assert!(stdout.contains("\"ok\":false"), "{stdout}");
    }
}

#[test]
fn a_trace_that_cannot_be_written_fails_the_command() {
    let (mut sim, path) = spawn_first_line(["sim", "station"]);
    let out = tsloc(&[
        "station",
        "info",
        "--port",
        path.trim(),
        "--record",
        "/dev/full",
    ]);
    let _ = sim.kill();
    let _ = sim.wait();
    let err = stderr(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("trace"), "{err}");
}

#[test]
fn sim_station_link_never_replaces_a_file_and_removes_its_own_link() {
    let dir = temp_dir("link");
    let precious = dir.join("precious.txt");
    std::fs::write(&precious, "keep me").unwrap();
    let out = tsloc(&["sim", "station", "--link", precious.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("refusing"), "{}", stderr(&out));
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");

    let link = dir.join("tty");
    let (mut child, first) = spawn_first_line(["sim", "station", "--link", link.to_str().unwrap()]);
    assert_eq!(
        std::fs::read_link(&link).unwrap().to_str().unwrap(),
        first.trim()
    );
    send("-TERM", &child);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    assert!(
        std::fs::symlink_metadata(&link).is_err(),
        "the link was left behind"
    );
}

/// Runs `tsloc args` with `input` on stdin under a 1 GiB address-space limit and returns the
/// output and its peak resident memory in kB (from /usr/bin/time, when the machine has it).
fn bounded(args: &[&str], input: Option<Vec<u8>>) -> (Output, Option<u64>) {
    let dir = temp_dir(&format!("rss-{}", args.join("-").replace('/', "_")));
    let rss_file = dir.join("rss");
    let have_time = std::path::Path::new("/usr/bin/time").exists();
    let mut cmd = if have_time {
        let mut c = Command::new("/usr/bin/time");
        c.arg("-f").arg("%M").arg("-o").arg(&rss_file).arg("sh");
        c
    } else {
        Command::new("sh")
    };
    cmd.args([
        "-c",
        "ulimit -v 1048576; exec \"$0\" \"$@\"",
        env!("CARGO_BIN_EXE_tsloc"),
    ])
    .args(args)
    .stdin(Stdio::piped())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd.spawn().unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        if let Some(bytes) = input {
            let _ = stdin.write_all(&bytes);
        }
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    let rss = std::fs::read_to_string(&rss_file)
        .ok()
        .and_then(|s| s.lines().last()?.trim().parse().ok());
    (out, rss)
}

#[test]
fn solve_refuses_binary_input_and_reports_an_overlong_line_while_it_streams() {
    // /dev/zero never ends and has no line end: refused at its first byte.
    let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(["solve", "/dev/zero"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/zero: byte 0 is NUL"), "{err}");
    // An endless line of text: its error comes out while the line still streams in.
    let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .arg("solve")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let writer = std::thread::spawn(move || {
        let block = vec![b'a'; 64 * 1024];
        // 3 MiB now, then more until told to stop (the pipe closes when the reader exits).
        for _ in 0..48 {
            stdin.write_all(&block).unwrap();
        }
        stdin
    });
    let mut first = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut first).unwrap();
    let stdin = writer.join().unwrap();
    let line: serde_json::Value = serde_json::from_str(&first).unwrap();
    assert_eq!(line["ok"], false, "{first}");
    assert!(first.contains("longer than"), "{first}");
    drop(stdin);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1));
}

/// A fake primary interface that announces a 2 GB packet and then streams zeros.
fn hostile_primary() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        if let Ok((mut s, _)) = listener.accept() {
            let _ = s.write_all(&[0x7f, 0xff, 0xff, 0xf0, 16]);
            let zeros = vec![0u8; 1 << 20];
            for _ in 0..256 {
                if s.write_all(&zeros).is_err() {
                    break;
                }
            }
        }
    });
    port
}

#[test]
fn memory_stays_bounded_on_hostile_input() {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let rtde = sim.rtde_port().to_string();
    let primary = hostile_primary().to_string();
    let zeros = vec![0u8; 100 << 20];
    let many_targets = format!(
        "{{\"instrument\":\"pos150\",\"points\":[{{\"robot\":[0,0,0],\"station\":[1,0,0]}}],\"targets\":[{}]}}\n",
        vec!["[1,2,3]"; 2000].join(",")
    );
    /// Name, arguments, stdin, what the error must say.
    type Case<'a> = (&'a str, Vec<&'a str>, Option<Vec<u8>>, &'a str);
    let cases: Vec<Case<'_>> = vec![
        (
            "gsi /dev/zero",
            vec!["gsi", "/dev/zero"],
            None,
            "larger than",
        ),
        (
            "trace replay /dev/zero",
            vec!["trace", "replay", "/dev/zero"],
            None,
            "larger than",
        ),
        (
            "solve, 100 MiB of NUL without a line end",
            vec!["solve"],
            Some(zeros),
            "byte 0 is NUL",
        ),
        (
            "solve, 100 MiB of text without a line end",
            vec!["solve"],
            Some(vec![b'a'; 100 << 20]),
            "problem(s) failed",
        ),
        (
            "solve, 2 000 targets",
            vec!["solve"],
            Some(many_targets.into_bytes()),
            "problem(s) failed",
        ),
        (
            "robot pose, a 2 GB primary packet",
            vec![
                "robot",
                "pose",
                "--ur",
                "127.0.0.1",
                "--rtde-port",
                &rtde,
                "--primary-port",
                &primary,
            ],
            None,
            "more than the 65536",
        ),
    ];
    for (name, args, input, needle) in cases {
        let (out, rss) = bounded(&args, input);
        let err = stderr(&out);
        eprintln!(
            "{name}: exit {:?}, peak RSS {} kB",
            out.status.code(),
            rss.map_or("?".into(), |r| r.to_string())
        );
        assert!(
            out.status.code().is_some_and(|c| c == 1 || c == 2),
            "{name}: {err}"
        );
        assert!(err.contains(needle), "{name}: {err}");
        if let Some(kb) = rss {
            assert!(kb < 160 * 1024, "{name}: peak RSS {kb} kB");
        }
    }
}

#[test]
fn errors_are_sentences_and_json_objects_with_json() {
    let dir = temp_dir("errors");
    let out = tsloc_on_file(
        &dir,
        "bad.json",
        b"{\"instrument\": \"pos150\", \"instrument\": \"ts16\"}",
        &["plan"],
        &["--json"],
    );
    let j = &json_lines(&out)[0];
    assert_eq!(j["ok"], false, "{j}");
    assert!(
        j["error"]
            .as_str()
            .unwrap()
            .contains("duplicate field `instrument`"),
        "{j}"
    );
    // Duplicate keys inside a problem, at any depth, and a target too far to map.
    let batch = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/solve/batch.jsonl"
    ))
    .unwrap();
    let mut far: serde_json::Value = serde_json::from_str(batch.lines().next().unwrap()).unwrap();
    far["targets"] = serde_json::json!([[1e300, 0.0, 0.0]]);
    let input = format!(
        "{}\n{}\n{far}\n",
        "{\"instrument\":{\"angle_sigma_arcsec\":1,\"angle_sigma_arcsec\":2,\"distance_sigma_mm\":1,\"distance_sigma_ppm\":1},\"points\":[]}",
        "{\"instrument\":\"pos150\",\"points\":[{\"robot\":[0,0,0],\"robot\":[1,0,0],\"station\":[0,0,0]}]}",
    );
    let out = tsloc_on_file(&dir, "dup.jsonl", input.as_bytes(), &["solve"], &[]);
    let lines = json_lines(&out);
    assert!(
        lines[0]["error"]
            .as_str()
            .unwrap()
            .contains("instrument.angle_sigma_arcsec: duplicate key"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1]["error"]
            .as_str()
            .unwrap()
            .contains("duplicate field `robot`"),
        "{}",
        lines[1]
    );
    assert_eq!(lines[2]["ok"], false, "{}", lines[2]);
    assert_eq!(lines[2]["kind"], "numerical", "{}", lines[2]);
    assert!(
        lines[2]["error"].as_str().unwrap().contains("targets[0]"),
        "{}",
        lines[2]
    );
    // Robot and station failures: no Rust debug text, a JSON object with --json; a device
    // that cannot be reached is 2, one that answers wrongly 1.
    let mut args = robot_args("pose", "9", "9");
    args.push("--json");
    let out = tsloc(&args);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let j = &json_lines(&out)[0];
    assert_eq!(j["ok"], false);
    assert_eq!(j["exit_code"], 2);
    let out = tsloc(&["station", "info", "--port", "/nonexistent/tty", "--json"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let j = &json_lines(&out)[0];
    assert_eq!(j["ok"], false, "{j}");
    for text in [stderr(&out), j["error"].to_string()] {
        for debug in ["Some(", "Custom {", "kind:", "None }"] {
            assert!(!text.contains(debug), "debug text {debug:?} in {text}");
        }
    }
}

#[test]
fn an_undecodable_gsi_word_is_an_error_with_its_place() {
    // WI 81 whose data holds a letter.
    let out = tsloc_on_file(
        &temp_dir("gsi"),
        "bad.gsi",
        b"*110001+0000000000009001 81..10+00000006984X0332\r\n",
        &["gsi"],
        &["--json"],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let lines = json_lines(&out);
    let e = lines[0]["error"].as_str().unwrap();
    assert!(
        e.contains("line 1, column 25") && e.contains("WI 81"),
        "{e}"
    );
}

#[test]
fn trace_replay_shows_bytes_that_never_got_a_line_end() {
    let out = tsloc_on_file(
        &temp_dir("trace"),
        "t.trace",
        b"# tsloc trace v1\n0.000100 > %R1Q,5003:\\r\\n\n0.010000 < %R1P,0,0:0,\n0.400000 ! timeout\n",
        &["trace", "replay"],
        &["--json"],
    );
    let lines = json_lines(&out);
    let partial: Vec<_> = lines.iter().filter(|l| l["partial"] == true).collect();
    assert_eq!(partial.len(), 1, "{lines:?}");
    assert!(
        partial[0]["decoded"]
            .as_str()
            .unwrap()
            .contains("no line end")
    );
    assert!(
        lines[0]["decoded"].as_str().unwrap().contains("id"),
        "{}",
        lines[0]
    );
    assert!(
        !lines[0]["decoded"].as_str().unwrap().contains("Some("),
        "{}",
        lines[0]
    );
}

#[test]
fn a_second_signal_during_a_move_waits_for_the_stop_to_be_sent() {
    // Two signals back to back (an impatient operator, or `timeout` signalling the process
    // group): the exit waits until stopl is on the wire. Before, the arm went on 1 run in 2.
    for run in 0..4 {
        let (status, err, distance, time, left) = interrupt_a_move(&["-INT", "-INT"]);
        eprintln!(
            "two SIGINTs, run {run}: exit {status:?}, stopped {:.1} mm after them, at rest {:.0} ms after",
            distance * 1e3,
            time * 1e3
        );
        assert_eq!(status, Some(130), "run {run}: {err}");
        assert!(distance < 0.05, "run {run}: went on {distance} m");
        assert!(left > 0.5, "run {run}: the move finished");
    }
}

#[test]
fn a_second_signal_ends_the_process_at_once() {
    // A controller that accepts both connections and never answers: the handshake waits its
    // 2 s. The first SIGINT raises the stop; the second ends the process before that.
    let rtde = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let primary = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let (r, p) = (
        rtde.local_addr().unwrap().port().to_string(),
        primary.local_addr().unwrap().port().to_string(),
    );
    let mut args = robot_args("move", &r, &p);
    args.extend(["--to", "0.3,0,0.3,0,0,1,0", "--speed", "0.1"]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
        .args(&args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let _held = rtde.accept().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    send("-INT", &child);
    std::thread::sleep(Duration::from_millis(100));
    send("-INT", &child);
    let (status, err) = wait_with_stderr(&mut child);
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        !err.contains("timed out"),
        "waited for the handshake: {err}"
    );
}

#[test]
fn a_resume_takes_new_device_addresses_and_keeps_the_site_and_task() {
    // A journal whose session was on another port: the resume opens the port given on the
    // command line (here one that does not exist, so it stops there, before any motion).
    let dir = temp_dir("resume-address");
    let site: serde_json::Value = {
        let text = ur5e_site();
        let parsed: toml::Value = toml::from_str(&text).unwrap();
        serde_json::to_value(parsed).unwrap()
    };
    let journal = dir.join("j.jsonl");
    std::fs::write(
        &journal,
        format!(
            "{}\n",
            serde_json::json!({"seq": 1, "record": "session", "config": site})
        ),
    )
    .unwrap();
    let out = tsloc(&[
        "localize",
        "--resume",
        journal.to_str().unwrap(),
        "--station-port",
        "/dev/tsloc-replugged-adapter",
        "--json",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/tsloc-replugged-adapter"), "{err}");
    assert_eq!(json_lines(&out)[0]["ok"], false);
    // Nothing was journalled: the resume stopped when the new port would not open.
    let text = std::fs::read_to_string(&journal).unwrap();
    assert_eq!(
        text.lines().count(),
        1,
        "nothing is journalled before the devices open"
    );
}
