//! `tsloc solve --ros2` as a process: the same results on stdout as without it, and the ROS
//! options refused with the reason named (by `tsloc monitor` too, before any device is opened). (What a DDS subscriber receives is checked by
//! `.ci/run` with Cyclone DDS: `hil-tests/clients/ros2_pose_subscriber.py`, `tsloc monitor`'s
//! watch on /diagnostics included.)

use std::process::Command;

fn problem() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/solve/paper-design-facing.json"
    )
    .into()
}

fn tsloc(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tsloc"));
    c.args(args).env_remove("ROS_DOMAIN_ID");
    c
}

#[test]
fn publishing_changes_nothing_on_stdout() {
    let plain = tsloc(&["solve", &problem()]).output().unwrap();
    assert!(plain.status.success());
    let published = tsloc(&[
        "solve",
        &problem(),
        "--ros2",
        "--ros-domain",
        "77",
        "--ros-linger",
        "0",
        "--ros-interface",
        "127.0.0.1",
    ])
    .output()
    .unwrap();
    assert!(
        published.status.success(),
        "{}",
        String::from_utf8_lossy(&published.stderr)
    );
    assert_eq!(plain.stdout, published.stdout);
}

#[test]
fn bad_ros_options_are_refused_with_the_reason() {
    let domain = tsloc(&["solve", &problem(), "--ros2", "--ros-linger", "0"])
        .env("ROS_DOMAIN_ID", "999")
        .output()
        .unwrap();
    assert_eq!(domain.status.code(), Some(2));
    let e = String::from_utf8_lossy(&domain.stderr);
    assert!(e.contains("ROS_DOMAIN_ID \"999\""), "{e}");
    let file = problem();
    for (args, needle) in [
        (vec!["--ros-namespace", "robot1"], "namespace \"robot1\""),
        (vec!["--frame-id", "/map"], "frame id \"/map\""),
        (vec!["--ros-linger=-1"], "--ros-linger"),
    ] {
        let mut all = vec!["solve", file.as_str(), "--ros2"];
        all.extend(args);
        let out = tsloc(&all).output().unwrap();
        assert!(!out.status.success());
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // tsloc monitor refuses them before it opens a device (the site file's are not there).
    let site = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/localize/paper-site-sim.toml"
    );
    let out = tsloc(&[
        "monitor",
        "--config",
        site,
        "--ros2",
        "--ros-namespace",
        "robot1",
    ])
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("namespace \"robot1\""), "{e}");
    // The ROS options need --ros2.
    let out = tsloc(&["solve", &problem(), "--ros-domain", "3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
