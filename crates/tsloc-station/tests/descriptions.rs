//! The description files beside the crate: each reads to its built-in twin, and a bad file is
//! refused with the key that is wrong.

use tsloc_station::described::{sokkia_set, topcon_gts};
use tsloc_station::host::parse_description;
use tsloc_station::sokkia::RequestFraming;

fn file(name: &str) -> String {
    let path = format!("{}/descriptions/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn the_files_are_the_built_in_descriptions() {
    assert_eq!(
        parse_description(&file("topcon-gts.toml")),
        Ok(topcon_gts())
    );
    assert_eq!(
        parse_description(&file("sokkia-set.toml")),
        Ok(sokkia_set(RequestFraming::BareDc1))
    );
    let coordinates = parse_description(&file("topcon-gts-coordinates.toml")).unwrap();
    assert_eq!(coordinates.measure.commands[0].as_slice(), b"Z64");
    assert_eq!(coordinates.framing, topcon_gts().framing);
}

#[test]
fn a_bad_file_names_the_key() {
    let good = file("topcon-gts.toml");
    // (what is replaced, by what, the key the error names)
    let cases = [
        ("digits = 3", "digits = 2", "checksum.digits"),
        ("digits = 3", "digits = \"3\"", "checksum.digits"),
        ("baud = 1200", "baud = 0", "serial.baud"),
        ("parity = \"even\"", "parity = \"mark\"", "serial.parity"),
        ("retries = 0", "retry = 0", "framing.retry"),
        (
            "width = 7, format = \"dms\" },\n  { quantity = \"horizontal\"",
            "width = 7, format = \"dmx\" },\n  { quantity = \"horizontal\"",
            "record.fields[1].format",
        ),
        (
            "commands = [\"Z34\", \"C\"]",
            "commands = []",
            "measure.commands",
        ),
        (
            "commands = [\"Z34\", \"C\"]",
            "commands = [\"Z34\", 7]",
            "measure.commands[1]",
        ),
        (
            "quantity = \"zenith\"",
            "quantity = \"horizontal\"",
            "record.fields",
        ),
        ("[serial]", "[serial]\nspeed = 3", "serial.speed"),
        ("name = \"Topcon GTS\"", "", "name"),
        (
            "ack = \"\\u0006006\"",
            "ack = \"\\u0006006\\u0003\"",
            "framing.ack",
        ),
    ];
    for (from, to, key) in cases {
        assert!(good.contains(from), "{from}");
        let e = parse_description(&good.replacen(from, to, 1)).unwrap_err();
        assert_eq!(e.key, key, "{from} -> {to}: {e}");
    }
    let syntax = parse_description("name = ").unwrap_err();
    assert!(
        syntax.key.is_empty() && !syntax.problem.is_empty(),
        "{syntax}"
    );
}
