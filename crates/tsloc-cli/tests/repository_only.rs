//! Everything a test, an example or the fuzz corpus reads lives in this repository: a user's
//! clone has nothing beside it. This test fails when a source file names a path outside the
//! repository again (the project's machines have a `../shared/` that a clone does not).

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Source and script files below `dir`, skipping build output and the fuzz corpus.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if path.is_dir() {
            if !matches!(name.as_ref(), "target" | "corpus" | "artifacts" | ".git") {
                sources(&path, out);
            }
        } else if [".rs", ".sh", ".toml"].iter().any(|e| name.ends_with(e)) || name == "run" {
            out.push(path);
        }
    }
}

/// Whether a relative path literal on `line`, in a file whose paths are relative to a folder
/// `depth` levels below the repository root, climbs out of the repository.
fn escapes(line: &str, depth: usize) -> bool {
    line.split('"').skip(1).step_by(2).any(|literal| {
        let ups = literal.split('/').take_while(|s| *s == "..").count();
        ups > depth
    })
}

#[test]
fn no_source_reads_outside_the_repository() {
    let root = root();
    let mut files = Vec::new();
    for dir in ["crates", "hil-tests", "fuzz", "examples", ".ci"] {
        sources(&root.join(dir), &mut files);
    }
    assert!(files.len() > 50, "only {} files found", files.len());
    let me = Path::new(file!()).file_name().unwrap();
    let mut offenders = Vec::new();
    for file in &files {
        if file.file_name() == Some(me) {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap_or_default();
        let relative = file.strip_prefix(&root).unwrap_or(file);
        // Paths in a crate's tests are relative to its manifest directory.
        let manifest_depth = relative
            .components()
            .position(|c| c.as_os_str() == "tests" || c.as_os_str() == "src")
            .unwrap_or(relative.components().count() - 1);
        // `include_str!`/`include_bytes!` paths are relative to the file's own folder.
        let file_depth = relative.components().count() - 1;
        for (i, line) in text.lines().enumerate() {
            let depth = if line.contains("include_str!") || line.contains("include_bytes!") {
                file_depth
            } else {
                manifest_depth
            };
            let outside = line.contains("shared/real-data")
                || line.contains("../shared")
                || escapes(line, depth);
            if outside {
                offenders.push(format!("{}:{}: {}", relative.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(
        offenders.is_empty(),
        "sources that read outside the repository:\n{}",
        offenders.join("\n")
    );
}

#[test]
fn the_real_recordings_are_in_the_repository_with_their_provenance() {
    let real = root().join("fixtures/real");
    for needed in [
        "PROVENANCE.md",
        "gsi/LICENCE.md",
        "ur/LICENCE.md",
        "gsi/geoeasy-network.gsi",
        "ur/ursim58-ur5e-primary-robot-state.bin",
    ] {
        assert!(
            real.join(needed).is_file(),
            "fixtures/real/{needed} is missing"
        );
    }
    // The GSI field file is byte-exact: CR LF line ends, 239 626 bytes.
    let gsi = std::fs::read(real.join("gsi/geoeasy-network.gsi")).unwrap();
    assert_eq!(gsi.len(), 239_626);
    assert_eq!(gsi.windows(2).filter(|w| w == b"\r\n").count(), 1_421);
}
