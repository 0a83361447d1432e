//! Site files (`tsloc localize --config`): the shipped ones parse, bad ones are refused with
//! the field named. (The session itself on the simulated site is tested in `hil-tests`.)

use tsloc::session::SessionConfig;

#[test]
fn site_files_are_checked_with_the_field_named() {
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/ur5e-geocom.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&good).expect("shipped example parses");
    let sim = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    ))
    .unwrap();
    SessionConfig::from_toml(&sim).expect("shipped example parses");
    for (bad, needle) in [
        (
            good.replace("instrument = \"ts16\"", "instrument = \"xyz\""),
            "unknown variant `xyz`, expected `pos150` or `ts16`",
        ),
        (
            good.replace("vendor = \"ur\"", "vendor = \"abb\""),
            "unknown variant `abb`, expected `ur`",
        ),
        (
            good.replace("speed = 0.25 ", "speedy = 0.25 "),
            "unknown field",
        ),
        (good.replace("points = 6", "points = 2"), "task.points"),
        (
            good.replace("protocol = \"geocom\"", "protocol = \"gsi\""),
            "motorised GeoCOM",
        ),
        ("[station]\nport = 3".to_string(), "invalid type"),
    ] {
        let e = SessionConfig::from_toml(&bad).unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}
