//! `tsloc localize` with the shipped example against `tsloc sim site`, as the README shows it:
//! two processes, the real pty and the real TCP ports; and a session killed with SIGKILL
//! part-way, resumed to a passed gate with nothing measured twice.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use tsloc::journal::{self, JournalRecord};
use tsloc::procedures::Record;

/// A running `tsloc sim site`, killed when dropped.
struct SimSite {
    child: Child,
    control: ChildStdin,
    lines: std::sync::mpsc::Receiver<String>,
    link: PathBuf,
    rtde: u16,
    primary: u16,
    /// The truth station ← base the site started with (translation, metres).
    truth: [f64; 3],
    /// Where it said it listens.
    listening: Value,
}

impl SimSite {
    fn start(dir: &Path, time_scale: &str, extra: &[&str]) -> Self {
        let link = dir.join("station");
        let mut child = Command::new(env!("CARGO_BIN_EXE_tsloc"))
            .args([
                "sim",
                "site",
                "--rtde-port",
                "0",
                "--primary-port",
                "0",
                "--json",
            ])
            .args(extra)
            .args(["--time-scale", time_scale, "--link"])
            .arg(&link)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start tsloc sim site");
        let control = child.stdin.take().expect("piped stdin");
        let lines = lines_of(&mut child);
        let next = |lines: &std::sync::mpsc::Receiver<String>| {
            lines
                .recv_timeout(Duration::from_secs(20))
                .expect("a line from tsloc sim site")
        };
        let pty = next(&lines);
        assert!(pty.starts_with("/dev/pts/"), "first line {pty}");
        let ready: Value = serde_json::from_str(&next(&lines)).expect("JSON ready line");
        // A UR site says where RTDE and the primary interface listen; an ABB one its RWS URL.
        let abb = ready["listening"]["rws"].is_string();
        let port = |key: &str| -> u16 {
            ready["listening"][key]
                .as_str()
                .and_then(|a| a.rsplit(':').next())
                .and_then(|p| p.parse().ok())
                .unwrap_or_else(|| {
                    if abb {
                        0
                    } else {
                        panic!("no {key} in {ready}")
                    }
                })
        };
        let t = &ready["status"]["truth_station_from_base"]["translation_m"];
        let truth = [0, 1, 2].map(|i| t[i].as_f64().expect("truth"));
        assert_eq!(std::fs::read_link(&link).unwrap(), PathBuf::from(&pty));
        Self {
            rtde: port("rtde"),
            primary: port("primary"),
            child,
            control,
            lines,
            link,
            truth,
            listening: ready["listening"].clone(),
        }
    }

    /// Sends one control command and returns its reply.
    fn command(&mut self, line: &str) -> Value {
        writeln!(self.control, "{line}").expect("write a command");
        let reply = self
            .lines
            .recv_timeout(Duration::from_secs(10))
            .expect("a reply");
        serde_json::from_str(&reply).expect("a JSON reply")
    }

    /// `tsloc localize` with the device addresses of this site.
    fn localize(&self, args: &[&str]) -> Command {
        self.with_devices("localize", args)
    }

    /// `tsloc localize --config SITE_FILE --json --journal JOURNAL` with `extra`, passed: its
    /// JSON report.
    fn localized_json(&self, site_file: &Path, journal: &Path, extra: &[&str]) -> Value {
        let out = self
            .localize(&["--config", site_file.to_str().unwrap(), "--json"])
            .args(extra)
            .arg("--journal")
            .arg(journal)
            .output()
            .expect("run tsloc localize");
        passed(&out).0
    }

    /// `tsloc SUBCOMMAND` with the device addresses of this site.
    fn with_devices(&self, subcommand: &str, args: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_tsloc"));
        c.arg(subcommand).arg("--station-port").arg(&self.link);
        match self.listening["rws"].as_str() {
            Some(url) => c.args(["--robot-host", url]),
            None => c
                .args(["--rtde-port", &self.rtde.to_string()])
                .args(["--primary-port", &self.primary.to_string()]),
        };
        c.args(args);
        c
    }
}

impl Drop for SimSite {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tsloc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn example() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    )
    .into()
}

/// The commanded points of every `observed` record, in journal order.
fn observed(path: &Path) -> Vec<[f64; 3]> {
    journal::measured_points(&journal::read(path).expect("journal").entries)
        .iter()
        .map(|m| m.commanded)
        .collect()
}

/// A site file with the rough setup `status` printed (`site_file`) in place of its own.
fn with_rough_setup(site_file: &str, rough: &Value) -> String {
    site_file
        .lines()
        .map(|l| {
            if l.starts_with("position_in_base") {
                format!("position_in_base = {}", rough["position_in_base"])
            } else if l.starts_with("base_x_hz_deg") {
                format!("base_x_hz_deg = {}", rough["base_x_hz_deg"])
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The report of a localisation that passed its gate (exit 0), and its stderr.
/// The report's pose is `truth` within its predicted uncertainty: 5σ per axis (the base
/// compliance bends the arm's points, which the truth leaves out), plus 2 mm.
fn assert_near_truth(report: &Value, truth: [f64; 3], what: &str) {
    let t = &report["pose_station_from_base"]["translation_m"];
    let sigma = &report["pose_station_from_base"]["sigma_translation_mm"];
    for i in 0..3 {
        let error_mm = (t[i].as_f64().unwrap() - truth[i]).abs() * 1e3;
        let s = sigma[i].as_f64().unwrap();
        assert!(
            error_mm < 5.0 * s + 2.0,
            "{what}, axis {i}: {error_mm:.1} mm, 1σ {s:.1} mm"
        );
    }
}

fn passed(out: &std::process::Output) -> (Value, String) {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).expect("one JSON result");
    assert_eq!(report["gate"]["passed"], true, "{report}");
    (report, stderr)
}

#[test]
fn the_shipped_example_localises_against_the_simulated_site() {
    let dir = temp_dir("sim-site-example");
    let mut site = SimSite::start(&dir, "20", &[]);
    let status = site.command("status");
    assert_eq!(status["status"]["setup"], 0, "{status}");
    let journal_path = dir.join("journal.jsonl");
    let out = site
        .localize(&["--config", &example(), "--json", "--journal"])
        .arg(&journal_path)
        .output()
        .expect("run tsloc localize");
    let (report, stderr) = passed(&out);
    // Progress came as JSON lines on stderr, point by point.
    let progress: Vec<Value> = stderr
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let done = progress
        .iter()
        .filter(|p| p["progress"]["event"] == "done")
        .count();
    assert_eq!(done as u64, report["points"].as_u64().unwrap(), "{stderr}");
    assert_near_truth(&report, site.truth, "stop 0");
    // The site plan beside the journal, by default: a document resvg reads, the base's 2σ
    // ellipse and each target's in it, every point measured numbered.
    let plan = std::fs::read_to_string(journal_path.with_extension("svg")).expect("JOURNAL.svg");
    resvg::usvg::Tree::from_str(&plan, &resvg::usvg::Options::default()).expect("an SVG");
    let targets = report["targets"].as_array().unwrap().len();
    assert_eq!(plan.matches("<ellipse").count(), 1 + targets);
    assert!(plan.contains("quality gate passed"));
    // The journal reads back typed, from the session record to the result.
    let entries = journal::read(&journal_path).unwrap().entries;
    assert_eq!(entries.first().unwrap().kind(), "session");
    assert_eq!(entries.last().unwrap().kind(), "result");
    assert!(
        entries
            .iter()
            .any(|e| matches!(e.record, JournalRecord::Procedure(Record::Planned { .. })))
    );
    // Procedure A by hand: the robot drives on to stop 1, the station stays; the site file for
    // the new stop takes the rough setup `status` prints, and localises again to its truth.
    let moved = site.command("drive 1");
    assert_eq!(moved["status"]["stop"], 1, "{moved}");
    let refused = site.command("drive 99");
    assert_eq!(refused["ok"], false, "{refused}");
    let rough = &moved["status"]["site_file"];
    let example_text = std::fs::read_to_string(example()).unwrap();
    let at_stop_1 = with_rough_setup(&example_text, rough);
    let site_file = dir.join("stop-1.toml");
    std::fs::write(&site_file, at_stop_1).unwrap();
    let out = site
        .localize(&["--json", "--config", site_file.to_str().unwrap()])
        .output()
        .expect("localise at stop 1");
    let (report, _) = passed(&out);
    let truth = &moved["status"]["truth_station_from_base"]["translation_m"];
    let truth = [0, 1, 2].map(|i| truth[i].as_f64().unwrap());
    assert_near_truth(&report, truth, "stop 1");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_abb_example_localises_against_the_simulated_site_with_an_abb_arm() {
    for version in ["1", "2"] {
        let dir = temp_dir(&format!("sim-site-abb{version}"));
        let site = SimSite::start(
            &dir,
            "20",
            &[
                "--robot",
                "abb",
                "--rws-port",
                "0",
                "--rws-version",
                version,
            ],
        );
        let url = site.listening["rws"].as_str().unwrap().to_string();
        let mut text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/localize/paper-site-sim-abb.toml"
        ))
        .unwrap();
        if let Some(f) = site.listening["fingerprint"].as_str() {
            text = text.replace(
                "host = \"http://127.0.0.1:8080\"",
                &format!("host = \"{url}\"\nfingerprint = \"{f}\""),
            );
        }
        let site_file = dir.join("abb.toml");
        std::fs::write(&site_file, text).unwrap();
        let journal_path = dir.join("journal.jsonl");
        let report = site.localized_json(&site_file, &journal_path, &[]);
        assert_near_truth(&report, site.truth, &format!("RWS {version}"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn an_abb_arm_localises_by_tracking_with_its_pose_streamed_over_egm() {
    let dir = temp_dir("sim-site-abb-tracking");
    let egm_port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let egm_to = format!("127.0.0.1:{egm_port}");
    // Real time: the host's clock and the devices' run at one pace, as on a site.
    let site = SimSite::start(
        &dir,
        "1",
        &["--robot", "abb", "--rws-port", "0", "--egm-to", &egm_to],
    );
    assert_eq!(site.listening["egm_to"], egm_to.as_str());
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim-abb.toml"
    ))
    .unwrap()
    .replace("# egm_port = 6510", &format!("egm_port = {egm_port}"));
    let site_file = dir.join("abb-tracking.toml");
    std::fs::write(&site_file, text).unwrap();
    let journal_path = dir.join("journal.jsonl");
    let report = site.localized_json(&site_file, &journal_path, &["--tracking"]);
    assert_near_truth(&report, site.truth, "ABB tracking");
    let tracking = &report["tracking"];
    let entries = journal::read(&journal_path).unwrap().entries;
    let count = |kind| count_after(&entries, None, kind) as u64;
    let (samples, poses) = (
        tracking["samples"].as_u64().unwrap(),
        tracking["robot_samples"].as_u64().unwrap(),
    );
    assert_eq!(count("tracked"), samples);
    assert_eq!(count("streamed"), poses);
    // EGM's 250 Hz against the station's 10.
    assert!(poses > 10 * samples, "{poses} poses for {samples} samples");
    assert_eq!(count("observed"), 1, "one point measured at rest");
    // The pose refined after the second of the sweep's three lines, before the last: near the
    // sweep's result, within what its own covariance says.
    let refined: Vec<_> = entries
        .iter()
        .filter_map(|e| match &e.record {
            JournalRecord::Procedure(Record::Refined {
                line, lines, pose, ..
            }) => Some((*line, *lines, **pose)),
            _ => None,
        })
        .collect();
    assert_eq!(refined.len(), 1, "{refined:?}");
    let (line, lines, pose) = refined[0];
    assert_eq!((line, lines), (2, 3));
    let result = &report["pose_station_from_base"]["translation_m"];
    for i in 0..3 {
        let apart_mm = (pose.pose.translation()[i] - result[i].as_f64().unwrap()).abs() * 1e3;
        let sigma_mm = pose.covariance[(3 + i, 3 + i)].sqrt() * 1e3;
        assert!(
            apart_mm < 5.0 * sigma_mm + 2.0,
            "axis {i}: refined {apart_mm:.1} mm from the result, its 1σ {sigma_mm:.1} mm"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_session_killed_with_sigkill_resumes_to_a_passed_gate_measuring_nothing_twice() {
    let dir = temp_dir("sim-site-kill");
    let site = SimSite::start(&dir, "10", &[]);
    let journal_path = dir.join("journal.jsonl");
    let mut first = site
        .localize(&["--config", &example(), "--journal"])
        .arg(&journal_path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start tsloc localize");
    // Killed without warning once a few points are in the journal.
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(&journal_path).unwrap_or_default();
        if text.matches("\"record\":\"observed\"").count() >= 3 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no points after 2 min"
        );
        assert!(first.try_wait().unwrap().is_none(), "ended before the kill");
        std::thread::sleep(Duration::from_millis(20));
    }
    first.kill().expect("SIGKILL");
    first.wait().unwrap();
    let before = observed(&journal_path);
    assert!(before.len() >= 3, "{before:?}");

    let out = site
        .localize(&["--json", "--resume"])
        .arg(&journal_path)
        .output()
        .expect("resume");
    let (report, _) = passed(&out);

    let entries = journal::read(&journal_path).unwrap().entries;
    assert!(entries.iter().any(|e| e.kind() == "resumed"));
    assert_eq!(entries.last().unwrap().kind(), "result");
    for (i, e) in entries.iter().enumerate() {
        assert_eq!(e.seq, i as u64 + 1, "numbered without a gap");
    }
    // Nothing measured before the kill was measured again (unless the blunder tests asked
    // for it, which they did not here: no point was rejected).
    assert_eq!(report["rejected"], serde_json::json!([]), "{report}");
    let all = observed(&journal_path);
    for (i, p) in all.iter().enumerate() {
        assert!(
            !all[..i].iter().any(|q| q == p),
            "point {p:?} measured twice"
        );
    }
    assert!(all.len() > before.len());
    assert_eq!(all.len() as u64, report["points"].as_u64().unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_station_is_also_served_on_tcp_as_a_network_bridge_would() {
    let dir = temp_dir("sim-site-tcp");
    let site = SimSite::start(&dir, "20", &["--station-tcp", "0"]);
    let address = site.listening["station_tcp"]
        .as_str()
        .expect("a TCP address")
        .to_string();
    for port in [format!("tcp:{address}"), site.link.display().to_string()] {
        let out = Command::new(env!("CARGO_BIN_EXE_tsloc"))
            .args(["station", "info", "--json", "--port", &port])
            .output()
            .expect("tsloc station info");
        assert!(
            out.status.success(),
            "{port}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let info: Value = serde_json::from_slice(&out.stdout).expect("JSON");
        assert_eq!(info["name"], "Virtual POS 150 5\"", "{port}: {info}");
    }
    // SIGTERM ends it with 143 and removes its link.
    let mut site = site;
    let pid = site.child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = site.child.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    assert!(
        std::fs::symlink_metadata(&site.link).is_err(),
        "the link is left"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A pose `[translation, rpy]` from a status or report object.
fn pose_of(v: &Value) -> tsloc_solver::Pose<tsloc_solver::Base, tsloc_solver::Station> {
    let t = &v["translation_m"];
    let r = &v["rotation_rpy_rad"];
    let f = |a: &Value, i: usize| a[i].as_f64().expect("a number");
    tsloc_solver::Pose::new(
        tsloc_solver::nalgebra::Rotation3::from_euler_angles(f(r, 0), f(r, 1), f(r, 2)),
        tsloc_solver::nalgebra::Vector3::new(f(t, 0), f(t, 1), f(t, 2)),
    )
}

#[test]
fn a_network_session_of_three_runs_localises_the_new_stop_in_the_first_setup() {
    let dir = temp_dir("sim-site-network");
    let mut site = SimSite::start(&dir, "50", &[]);
    let example_text = std::fs::read_to_string(example()).unwrap();
    let start = site.command("status")["status"].clone();
    let ties = start["site_file"]["ties"].as_array().unwrap().clone();
    let pairs: Vec<Vec<u64>> =
        serde_json::from_value(start["site_file"]["tie_pairs"].clone()).expect("tie pairs");
    let ties_toml: String = ties
        .iter()
        .map(|t| {
            format!(
                "\n[[network.ties]]\nposition_in_base = {}\nkind = {}\n",
                t["position_in_base"], t["kind"]
            )
        })
        .collect();
    // Procedure A with ties, as a crew runs it: setup 0 at stop 0; the instrument re-placed
    // (setup 1) sees stop 0 again and the ties; the robot drives to stop 1.
    let mut journals: Vec<PathBuf> = Vec::new();
    let mut truths = Vec::new();
    let mut last = Value::Null;
    for (run, (setup, stop, command)) in [
        (0usize, 0usize, None),
        (1, 0, Some("place 1")),
        (1, 1, Some("drive 1")),
    ]
    .into_iter()
    .enumerate()
    {
        let status = match command {
            Some(c) => site.command(c)["status"].clone(),
            None => start.clone(),
        };
        truths.push(pose_of(&status["truth_station_from_base"]));
        let rough = &status["site_file"];
        let mut here: Vec<u64> = Vec::new();
        for p in [setup.checked_sub(1), Some(setup)].into_iter().flatten() {
            for t in pairs.get(p).into_iter().flatten() {
                if !here.contains(t) {
                    here.push(*t);
                }
            }
        }
        let text = with_rough_setup(&example_text, rough);
        let previous: Vec<String> = journals.iter().map(|p| format!("{p:?}")).collect();
        let text = format!(
            "{text}\nmethod = \"network\"\n\n[network]\nsetup = {setup}\nstop = {stop}\nprevious = [{}]\nprism_sigma_mm = 5.0\nmeasure_ties = {here:?}\n{ties_toml}",
            previous.join(", ")
        );
        let site_file = dir.join(format!("run-{run}.toml"));
        std::fs::write(&site_file, text).unwrap();
        let journal_path = dir.join(format!("run-{run}.jsonl"));
        // The last run also publishes for ROS 2 (what a subscriber receives is checked by
        // .ci/run with Cyclone DDS).
        let ros: &[&str] = if run == 2 {
            &[
                "--ros2",
                "--ros-domain",
                "91",
                "--ros-linger",
                "0",
                "--ros-interface",
                "127.0.0.1",
            ]
        } else {
            &[]
        };
        let out = site
            .localize(&[
                "--json",
                "--config",
                site_file.to_str().unwrap(),
                "--journal",
            ])
            .arg(&journal_path)
            .args(ros)
            .output()
            .expect("tsloc localize");
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "run {run}: {stderr}");
        last = serde_json::from_slice(&out.stdout).expect("one JSON result");
        assert_eq!(last["method"], "network", "{last}");
        assert_eq!(
            last["network"]["warnings"].as_array().unwrap().len(),
            0,
            "{last}"
        );
        let entries = journal::read(&journal_path).unwrap().entries;
        assert_eq!(entries.last().unwrap().kind(), "network_result");
        let sightings = entries.iter().filter(|e| e.kind() == "tie").count();
        let new_setup = run == 0 || command == Some("place 1");
        assert_eq!(
            sightings,
            if new_setup { here.len() } else { 0 },
            "run {run}"
        );
        journals.push(journal_path);
    }
    let network = &last["network"];
    assert_eq!(
        (network["setup"].as_u64(), network["stop"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(network["stops"].as_array().unwrap().len(), 2);
    assert!(network["ties"].as_array().unwrap().len() >= 2, "{network}");
    assert_eq!(network["chi2"]["passed"], true, "{network}");
    // The last run's site plan, in setup 0's frame: this stop's 2σ ellipse, each target's, the
    // earlier stop's and each tie's.
    let plan = std::fs::read_to_string(journals.last().unwrap().with_extension("svg"))
        .expect("the last run's JOURNAL.svg");
    resvg::usvg::Tree::from_str(&plan, &resvg::usvg::Options::default()).expect("an SVG");
    let targets = last["registration"]["targets"].as_array().unwrap().len();
    let ties = network["ties"].as_array().unwrap().len();
    assert_eq!(
        plan.matches("<ellipse").count(),
        1 + targets + 1 + ties,
        "{plan}"
    );
    assert!(plan.contains("earlier stop") && plan.contains("tie point"));
    // Stop 1 in setup 0's frame against the truth: setup 0 ← base 0 ← setup 1 ← base 1.
    let truth = truths[0].compose(&truths[1].inverse()).compose(&truths[2]);
    let t = &network["pose_site_from_base"]["translation_m"];
    let sigma = &network["pose_site_from_base"]["sigma_translation_mm"];
    for i in 0..3 {
        let error_mm = (t[i].as_f64().unwrap() - truth.translation()[i]).abs() * 1e3;
        let s = sigma[i].as_f64().unwrap();
        assert!(
            error_mm < 5.0 * s + 2.0,
            "stop 1 in setup 0, axis {i}: {error_mm:.1} mm, 1σ {s:.1} mm"
        );
    }
    // Robot points of both setups and every tie sighting are in the adjustment.
    let observed: usize = journals.iter().map(|j| observed(j).len()).sum();
    let sightings: usize = journals
        .iter()
        .map(|j| {
            journal::read(j)
                .unwrap()
                .entries
                .iter()
                .filter(|e| e.kind() == "tie")
                .count()
        })
        .sum();
    assert_eq!(
        network["observations"].as_u64().unwrap() as usize,
        observed + sightings
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Lines of a child's stdout as they come.
fn lines_of(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    let out = BufReader::new(child.stdout.take().expect("piped stdout"));
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in out.lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    lines
}

#[test]
fn tsloc_monitor_reports_a_slip_of_the_base_as_a_json_line_and_stops_the_arm() {
    let dir = temp_dir("sim-site-monitor");
    let mut site = SimSite::start(&dir, "20", &[]);
    let site_file = dir.join("site.toml");
    let text = std::fs::read_to_string(example()).unwrap();
    std::fs::write(
        &site_file,
        format!("{text}\n[monitor]\non_shift = \"stop\"\n"),
    )
    .unwrap();
    let journal_path = dir.join("monitor.jsonl");
    let mut monitor = site
        .with_devices("monitor", &["--json", "--duration-s", "600", "--journal"])
        .arg(&journal_path)
        .arg("--config")
        .arg(&site_file)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start tsloc monitor");
    let lines = lines_of(&mut monitor);
    let next = |what: &str, seconds: u64| -> Value {
        let line = lines
            .recv_timeout(Duration::from_secs(seconds))
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("{what}: {e}: {line}"))
    };
    let localized = next("localized", 300);
    assert_eq!(localized["event"], "localized", "{localized}");
    assert_eq!(localized["registration"]["gate"]["passed"], true);
    // The reference set and more watched: then the base slips 2 mm across the line of sight.
    let tracked = || {
        journal::read(&journal_path)
            .map(|j| j.entries.iter().filter(|e| e.kind() == "tracked").count())
            .unwrap_or(0)
    };
    let waiting = Instant::now();
    while tracked() < 160 {
        assert!(
            waiting.elapsed() < Duration::from_secs(120),
            "{} samples",
            tracked()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = site.command("status")["status"].clone();
    let xy = |key: &str| [0, 1].map(|i| status[key][i].as_f64().unwrap());
    let (prism, station) = (xy("prism_site_m"), xy("station_site_m"));
    let sight = [prism[0] - station[0], prism[1] - station[1]];
    let norm = sight[0].hypot(sight[1]);
    let across = [-sight[1] / norm * 2.0, sight[0] / norm * 2.0];
    let reply = site.command(&format!("shift {} {}", across[0], across[1]));
    assert_eq!(reply["ok"], true, "{reply}");
    let slipped_ms = reply["shifted"]["station_clock_ms"].as_f64().unwrap();
    let event = next("an event", 60);
    assert_eq!(event["event"], "base-shift", "{event}");
    assert!(event["shift_mm"].as_f64().unwrap() > 0.0, "{event}");
    assert!(event["t"].as_f64().unwrap() > 0.0, "{event}");
    // Within 1.5 s of the instrument's 10 Hz: 15 measurements after the slip at most.
    let event_ms = event["device_ms"].as_i64().unwrap();
    let stamps: Vec<i64> = journal::read(&journal_path)
        .unwrap()
        .entries
        .iter()
        .filter_map(|e| match &e.record {
            JournalRecord::Procedure(Record::Tracked { device_ms, .. }) => Some(*device_ms),
            _ => None,
        })
        .collect();
    let after = stamps
        .iter()
        .filter(|t| **t as f64 > slipped_ms && **t <= event_ms)
        .count();
    assert!(
        (1..=15).contains(&after),
        "{after} measurements after the slip: {event}"
    );
    let ended = next("ended", 30);
    assert_eq!(ended["event"], "ended", "{ended}");
    assert_eq!(ended["monitor"]["ended"], "arm-stopped", "{ended}");
    let status = monitor.wait().expect("tsloc monitor exits");
    assert_eq!(status.code(), Some(4), "a base shift exits 4");
    let entries = journal::read(&journal_path).unwrap().entries;
    let kinds: Vec<&str> = entries.iter().map(|e| e.kind()).collect();
    assert!(
        kinds.contains(&"result") && kinds.contains(&"base_shift"),
        "{kinds:?}"
    );
    assert_eq!(kinds.last(), Some(&"monitor_result"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The journal's entries of one kind after the last entry of kind `after` (all of them without
/// one).
fn count_after(entries: &[journal::Entry], after: Option<&str>, kind: &str) -> usize {
    let from = entries
        .iter()
        .rposition(|e| Some(e.kind()) == after)
        .map_or(0, |i| i + 1);
    entries[from..].iter().filter(|e| e.kind() == kind).count()
}

#[test]
fn a_tracking_localisation_killed_mid_sweep_resumes_with_a_new_sweep_to_the_truth() {
    let dir = temp_dir("sim-site-tracking");
    // Real time: the host's clock and the devices' run at one pace, as on a site.
    let site = SimSite::start(&dir, "1", &[]);
    let journal_path = dir.join("tracking.jsonl");
    let mut first = site
        .localize(&["--config", &example(), "--tracking", "--journal"])
        .arg(&journal_path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start tsloc localize --tracking");
    // Killed without warning once the sweep is under way.
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(&journal_path).unwrap_or_default();
        if text.matches("\"record\":\"tracked\"").count() >= 20 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no sweep after 2 min"
        );
        assert!(first.try_wait().unwrap().is_none(), "ended before the kill");
        std::thread::sleep(Duration::from_millis(20));
    }
    first.kill().expect("SIGKILL");
    first.wait().unwrap();
    let before = journal::read(&journal_path).unwrap().entries;
    let tracked_before = count_after(&before, None, "tracked");
    assert!(tracked_before >= 20, "{tracked_before}");

    let out = site
        .localize(&["--json", "--resume"])
        .arg(&journal_path)
        .output()
        .expect("resume");
    let (report, stderr) = passed(&out);
    assert!(
        stderr.contains(&format!(
            "{tracked_before} tracking sample(s) of an earlier sweep"
        )),
        "{stderr}"
    );
    assert_near_truth(&report, site.truth, "tracking");
    let tracking = &report["tracking"];
    // What the planned path was predicted to give, every line beyond LOCK's range.
    let planned = &tracking["planned"];
    assert!(
        planned["rms_horizontal_sigma_mm"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    assert!(
        planned["nearest_range_m"].as_f64().unwrap() >= 5.5,
        "{report}"
    );
    assert!(planned["samples"].as_u64().unwrap() > 10, "{report}");
    assert_eq!(tracking["lock_losses"], 0, "{report}");
    let entries = journal::read(&journal_path).unwrap().entries;
    assert_eq!(entries.last().unwrap().kind(), "result");
    for (i, e) in entries.iter().enumerate() {
        assert_eq!(e.seq, i as u64 + 1, "numbered without a gap");
    }
    // Nothing measured before the kill is lost, and the new sweep's every sample, gap and
    // pose is in the journal as the report counts them.
    assert_eq!(
        count_after(&entries[..before.len()], None, "tracked"),
        tracked_before
    );
    let count = |kind| count_after(&entries, Some("resumed"), kind) as u64;
    assert_eq!(
        count("tracked"),
        tracking["samples"].as_u64().unwrap(),
        "{report}"
    );
    assert_eq!(
        count("streamed"),
        tracking["robot_samples"].as_u64().unwrap()
    );
    assert_eq!(
        count("tracking_gap"),
        tracking["gaps"].as_array().unwrap().len() as u64
    );
    // One point measured at rest (the sweep's first), the others swept through.
    assert_eq!(count("observed"), 1);
    let waypoints = tracking["waypoints_base_m"].as_array().unwrap();
    assert_eq!(waypoints.len(), 4, "{tracking}");
    assert!(report["points"].as_u64().unwrap() >= 40, "{report}");
    // The fit found the time offset the clock mappings left, to a fraction of a period.
    assert!(
        tracking["time_offset_sigma_ms"].as_f64().unwrap() < 5.0,
        "{tracking}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_tracking_gate_that_fails_sweeps_again_and_fits_both_sweeps_together() {
    let dir = temp_dir("sim-site-tracking-rounds");
    // Real time: the host's clock and the devices' run at one pace, as on a site.
    let site = SimSite::start(&dir, "1", &[]);
    // A tolerance no sweep of this site meets (its 1σ at the targets is about 4 mm), and three
    // waypoints for a shorter test: the first sweep's χ² test passes and its gate fails, so a
    // second sweep of five waypoints is planned from its pose and fitted with it.
    let text = std::fs::read_to_string(example())
        .unwrap()
        .replace("tolerance_mm = 9.5", "tolerance_mm = 1.0")
        .replace("[localize]\n", "[localize]\nsweep_points = 3\n");
    let site_file = dir.join("rounds.toml");
    std::fs::write(&site_file, text).unwrap();
    let journal_path = dir.join("rounds.jsonl");
    let out = site
        .localize(&[
            "--config",
            site_file.to_str().unwrap(),
            "--json",
            "--tracking",
        ])
        .arg("--journal")
        .arg(&journal_path)
        .output()
        .expect("run tsloc localize");
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).expect("the JSON report");
    assert_eq!(report["rounds"], 2, "{report}");
    let tracking = &report["tracking"];
    assert_eq!(tracking["sweeps"], 2, "{tracking}");
    assert_eq!(tracking["waypoints_base_m"].as_array().unwrap().len(), 5);
    assert_near_truth(&report, site.truth, "two sweeps");
    let entries = journal::read(&journal_path).unwrap().entries;
    let procedure = || {
        entries.iter().filter_map(|e| match &e.record {
            JournalRecord::Procedure(r) => Some(r),
            _ => None,
        })
    };
    let planned: Vec<(usize, usize)> = procedure()
        .filter_map(|r| match r {
            Record::Planned { round, points, .. } => Some((*round, points.len())),
            _ => None,
        })
        .collect();
    assert_eq!(planned, [(1, 3), (2, 5)]);
    let gates: Vec<_> = procedure()
        .filter_map(|r| match r {
            Record::Gate(g) => Some(g.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(gates.len(), 2, "{gates:?}");
    assert!(gates[0].chi2_passed && !gates[0].passed, "{gates:?}");
    // Both sweeps' samples in the second fit: more than the second sweep read, and a smaller
    // predicted error than the first sweep's alone.
    let used = report["points"].as_u64().unwrap();
    let read = tracking["samples"].as_u64().unwrap();
    assert!(
        used > read,
        "{used} samples fitted, {read} read by the second sweep"
    );
    assert!(gates[1].worst_sigma_m < gates[0].worst_sigma_m, "{gates:?}");
    // The second sweep's refined poses (after its lines 2 and 3 of 4) say they are of both
    // sweeps; the first, of two lines, has none.
    let refined: Vec<usize> = procedure()
        .filter_map(|r| match r {
            Record::Refined { sweeps, .. } => Some(*sweeps),
            _ => None,
        })
        .collect();
    assert_eq!(refined, [2, 2]);
    // One point measured at rest per sweep.
    assert_eq!(count_after(&entries, None, "observed"), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
