//! Process-level tests of `tsloc completions`, `tsloc man`, `tsloc init` and `tsloc check`: the
//! completion script completes in a real bash, the man pages are roff of every command, the
//! starter site file is written once and refused for an instrument that cannot aim, and a site
//! file's problems are reported all at once with their lines.

mod common;

use common::{assert_success, tsloc};

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tsloc-shell-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    dir
}

#[test]
fn bash_completes_the_commands_and_their_options() {
    let out = tsloc(&["completions", "bash"]);
    assert_success(&out);
    let dir = temp_dir("bash");
    let script = dir.join("tsloc.bash");
    std::fs::write(&script, &out.stdout).expect("write the script");
    // What bash offers after `tsloc lo` and after `tsloc localize --con`.
    let complete = |words: &str, cword: usize| {
        let program = format!(
            "source {}; COMP_WORDS=({words}); COMP_CWORD={cword}; COMP_LINE=\"{words}\"; \
             COMP_POINT=${{#COMP_LINE}}; _tsloc tsloc \"${{COMP_WORDS[$COMP_CWORD]}}\" \
             \"${{COMP_WORDS[$COMP_CWORD-1]}}\"; printf '%s\\n' \"${{COMPREPLY[@]}}\"",
            script.display()
        );
        let out = std::process::Command::new("bash")
            .args(["--norc", "-c", &program])
            .output()
            .expect("run bash");
        assert_success(&out);
        String::from_utf8(out.stdout).expect("UTF-8")
    };
    let commands = complete("tsloc lo", 1);
    assert!(commands.lines().any(|l| l == "localize"), "{commands}");
    let options = complete("tsloc localize --con", 2);
    assert!(options.lines().any(|l| l == "--config"), "{options}");
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let out = tsloc(&["completions", shell]);
        assert_success(&out);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("localize") && text.contains("monitor"),
            "{shell}"
        );
    }
    assert_eq!(tsloc(&["completions", "tcsh"]).status.code(), Some(2));
}

#[test]
fn the_man_pages_cover_every_command() {
    let out = tsloc(&["man"]);
    assert_success(&out);
    let page = String::from_utf8(out.stdout).expect("UTF-8");
    assert!(
        page.starts_with(".ie") || page.contains(".TH tsloc 1"),
        "{page}"
    );
    assert!(
        page.contains("localize") && page.contains("completions"),
        "{page}"
    );
    let dir = temp_dir("man");
    let out = tsloc(&["man", "--dir", dir.to_str().expect("a UTF-8 path")]);
    assert_success(&out);
    for name in [
        "tsloc",
        "tsloc-localize",
        "tsloc-sim",
        "tsloc-sim-site",
        "tsloc-station-probe",
    ] {
        let page = std::fs::read_to_string(dir.join(format!("{name}.1")))
            .unwrap_or_else(|e| panic!("{name}.1: {e}"));
        assert!(page.contains(&format!(".TH {name} 1")), "{name}: {page}");
    }
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("the pages")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    assert!(!names.iter().any(|n| n.contains("help")), "{names:?}");
    let localize = std::fs::read_to_string(dir.join("tsloc-localize.1")).expect("read");
    assert!(localize.contains("config"), "{localize}");
}

#[test]
fn init_writes_a_starter_once_and_refuses_an_instrument_that_cannot_aim() {
    let dir = temp_dir("init");
    let site = dir.join("site.toml");
    let path = site.to_str().expect("a UTF-8 path");
    let out = tsloc(&["init", "--robot", "abb", "--out", path]);
    assert_success(&out);
    let text = std::fs::read_to_string(&site).expect("the starter");
    assert!(
        text.contains("vendor = \"abb\"") && text.contains("FILL IN"),
        "{text}"
    );
    // tsloc localize names the empty address before it opens anything.
    let out = tsloc(&["localize", "--config", path]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("station.port"), "{stderr}");
    // Not overwritten without --force; overwritten with it.
    let again = tsloc(&["init", "--out", path]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_success(&tsloc(&["init", "--out", path, "--force"]));
    assert!(
        std::fs::read_to_string(&site)
            .expect("read")
            .contains("vendor = \"ur\"")
    );
    let gsi = tsloc(&["init", "--station", "gsi"]);
    assert_eq!(gsi.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&gsi.stderr).contains("--station geocom"));
}

#[test]
fn check_reports_every_problem_with_its_line() {
    let dir = temp_dir("check");
    let site = dir.join("site.toml");
    let path = site.to_str().expect("a UTF-8 path");
    assert_success(&tsloc(&["init", "--out", path]));
    let out = tsloc(&["check", "--config", path, "--json"]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let text = std::fs::read_to_string(&site).expect("the starter");
    let line_of = |needle: &str| {
        text.lines()
            .position(|l| l.starts_with(needle))
            .map(|i| i + 1)
    };
    let problems: Vec<(String, u64)> = report["problems"]
        .as_array()
        .expect("problems")
        .iter()
        .map(|p| {
            (
                p["key"].as_str().unwrap_or("").to_string(),
                p["line"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    assert_eq!(
        problems,
        [
            (
                "station.port".to_string(),
                line_of("port = ").unwrap_or(0) as u64
            ),
            (
                "robot.host".to_string(),
                line_of("host = ").unwrap_or(0) as u64
            ),
        ],
        "{report}"
    );
    assert_eq!(report["values_checked"], true);
    // Filled in, it passes: the same file `tsloc localize` then takes.
    let filled = text
        .replacen("port = \"\"", "port = \"/dev/ttyUSB0\"", 1)
        .replacen("host = \"\"", "host = \"192.168.0.10\"", 1);
    std::fs::write(&site, filled).expect("fill in");
    let out = tsloc(&["check", "--config", path]);
    assert_success(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("no problem"));
    // The shipped simulated site's file, with its [localize] section, passes; a bad value of
    // that section is found with its line.
    let sim = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    );
    assert_success(&tsloc(&["check", "--config", sim]));
    let sim_text = std::fs::read_to_string(sim).expect("the example");
    std::fs::write(
        &site,
        sim_text.replacen("sweep_speed = 0.5", "sweep_speed = 5.0", 1),
    )
    .expect("write");
    let out = tsloc(&["check", "--config", path]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = sim_text
        .lines()
        .position(|l| l.starts_with("sweep_speed"))
        .expect("the example's sweep speed")
        + 1;
    assert!(
        stdout.contains(&format!(":{line}:1: localize.sweep_speed")),
        "{stdout}"
    );
    // Fields that do not read: each named with its line, the values left for later.
    std::fs::write(&site, "[station]\nport = 5\ncolour = 1\n").expect("write");
    let out = tsloc(&["check", "--config", path]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for expected in [
        ":2:1: station.port",
        ":3:1: station.colour",
        "the section [robot] is missing",
    ] {
        assert!(stdout.contains(expected), "{expected}: {stdout}");
    }
    assert_eq!(
        tsloc(&["check", "--config", "/nonexistent/site.toml"])
            .status
            .code(),
        Some(2)
    );
}
