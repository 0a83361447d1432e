//! Every `tsloc` command line the README and the guides in `docs/` show (also as
//! `cargo run … -p tsloc-cli -- ARGS`) is one this `tsloc` takes: parsed by the command's own argument types, in its shortest form (the optional
//! `[...]` parts left out) and with each optional part that holds no placeholder. A flag
//! renamed or removed fails here before a reader finds it.

use std::path::Path;

use clap::Parser;
use tsloc_cli::args::Cli;

/// The command lines in a Markdown text's code blocks: those that start with `tsloc ` or end
/// in `/tsloc ...` (a built binary), continuation lines joined, comments and `&` dropped.
fn command_lines(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_block = false;
    let mut pending = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
            continue;
        }
        if !in_block {
            continue;
        }
        let line = line.split(" # ").next().unwrap_or("").trim_end();
        let (line, continued) = match line.strip_suffix('\\') {
            Some(head) => (head, true),
            None => (line, false),
        };
        pending.push_str(line.trim());
        pending.push(' ');
        if continued {
            continue;
        }
        let command = std::mem::take(&mut pending);
        let command = command.trim().trim_end_matches('&').trim();
        let first = command.split_whitespace().next().unwrap_or("");
        if first == "tsloc" || first.ends_with("/tsloc") {
            out.push(command.to_string());
        } else if let Some((_, args)) = command
            .strip_prefix("cargo run")
            .filter(|rest| rest.contains("-p tsloc-cli"))
            .and_then(|rest| rest.split_once(" -- "))
        {
            // `cargo run … -p tsloc-cli -- ARGS` runs `tsloc ARGS`.
            out.push(format!("tsloc {}", args.trim()));
        }
    }
    out
}

/// The line split into its required words and its optional groups (`[...]`, not nested).
fn parts(command: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut required = Vec::new();
    let mut groups = Vec::new();
    let mut rest = command;
    while let Some(open) = rest.find('[') {
        required.extend(rest[..open].split_whitespace().map(str::to_string));
        let close = rest[open..].find(']').map_or(rest.len(), |c| open + c);
        groups.push(
            rest[open + 1..close]
                .split_whitespace()
                .map(str::to_string)
                .collect(),
        );
        rest = rest.get(close + 1..).unwrap_or("");
    }
    required.extend(rest.split_whitespace().map(str::to_string));
    (required, groups)
}

/// A word a reader replaces (`N`, `HOST:PORT`, `…`, `U`), not a value to parse.
fn is_placeholder(word: &str) -> bool {
    word.contains('…')
        || (!word.starts_with('-')
            && word.chars().any(|c| c.is_ascii_uppercase())
            && word
                .chars()
                .all(|c| c.is_ascii_uppercase() || matches!(c, ':' | '_' | ',')))
}

/// An example value for a placeholder, `None` for one no example stands for (a choice).
fn example(word: &str) -> Option<String> {
    Some(
        match word {
            "N" => "0",
            "X,Y,Z" => "1,2,3",
            "HOST:PORT" => "127.0.0.1:6510",
            "URL" => "http://127.0.0.1:8080",
            "F" => return None,
            _ => "x",
        }
        .to_string(),
    )
}

/// The words with placeholders replaced by examples (`None` when one has none).
fn filled(words: &[String]) -> Option<Vec<String>> {
    words
        .iter()
        .map(|w| {
            if is_placeholder(w) {
                example(w)
            } else {
                Some(w.clone())
            }
        })
        .collect()
}

/// A word with alternatives (`geocom|gsi|sokkia`, `1|2`) as its first one.
fn first_alternative(word: &str) -> String {
    word.split('|').next().unwrap_or(word).to_string()
}

fn parse(words: &[String]) -> Result<(), String> {
    let argv: Vec<String> = std::iter::once("tsloc".to_string())
        .chain(words.iter().skip(1).map(|w| first_alternative(w)))
        .collect();
    Cli::try_parse_from(&argv)
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", argv.join(" ")))
}

#[test]
fn every_command_line_in_the_readme_and_the_guides_parses() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = vec![root.join("README.md")];
    let mut guides: Vec<_> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    guides.sort();
    files.extend(guides);
    let (mut commands, mut checked_groups, mut failures) = (0, 0, Vec::new());
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        for command in command_lines(&text) {
            commands += 1;
            let (required, groups) = parts(&command);
            let Some(required) = filled(&required) else {
                failures.push(format!(
                    "{}: no example for a placeholder in {command}",
                    file.display()
                ));
                continue;
            };
            if let Err(e) = parse(&required) {
                failures.push(format!("{}: {e}", file.display()));
            }
            for group in &groups {
                // A group of prose (`[the same options]`) is no command-line part, and a
                // choice without an example (`--fault F`) is left to its own tests.
                let Some(group) =
                    filled(group).filter(|g| g.first().is_some_and(|w| w.starts_with('-')))
                else {
                    continue;
                };
                checked_groups += 1;
                let with: Vec<String> = required.iter().chain(&group).cloned().collect();
                if let Err(e) = parse(&with) {
                    failures.push(format!("{}: {e}", file.display()));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The guides show at least these many: a parser that finds nothing proves nothing.
    assert!(commands >= 17, "only {commands} command lines found");
    eprintln!("{commands} command lines, {checked_groups} optional parts parsed");
    assert!(
        checked_groups >= 15,
        "only {checked_groups} optional parts checked"
    );
}

#[test]
fn the_parts_of_a_command_line_are_read_as_a_reader_reads_them() {
    let cargo = "```sh\ncargo run --release -p tsloc-cli -- demo --seed 3\n```\n";
    assert_eq!(command_lines(cargo), ["tsloc demo --seed 3"]);
    let text = "```sh\ntsloc station info --port /dev/ttyUSB0 [--baud 19200] [--protocol geocom|gsi] \\\n  [--json]   # a comment\nnot a command\n```\ntsloc outside a block\n";
    let lines = command_lines(text);
    assert_eq!(
        lines,
        ["tsloc station info --port /dev/ttyUSB0 [--baud 19200] [--protocol geocom|gsi] [--json]"]
    );
    let (required, groups) = parts(&lines[0]);
    assert_eq!(
        required,
        ["tsloc", "station", "info", "--port", "/dev/ttyUSB0"]
    );
    assert_eq!(groups.len(), 3);
    assert!(parse(&[required.clone(), groups[1].clone()].concat()).is_ok());
    assert!(is_placeholder("HOST:PORT") && is_placeholder("…") && !is_placeholder("--json"));
    assert_eq!(filled(&["--to".into(), "…".into()]).unwrap(), ["--to", "x"]);
    assert_eq!(filled(&["--fault".into(), "F".into()]), None);
    assert!(
        parse(&[
            "tsloc".into(),
            "station".into(),
            "info".into(),
            "--no-such".into()
        ])
        .is_err()
    );
    // A local origin west and south of the map's origin is a value, not a flag.
    let words = [
        "tsloc",
        "solve",
        "p.json",
        "--ros2",
        "--local-origin",
        "-1.5,-2,3",
    ];
    assert!(parse(&words.map(String::from)).is_ok());
}
