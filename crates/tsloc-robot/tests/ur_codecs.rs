//! The controller's side of the codecs (robot messages, robot state, RTDE replies) round-trips
//! through the client's decoders; the move tracker on fabricated events; and the simulated
//! controller answers the recorded requests of UR's own RTDE client library.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::time::Duration;

use tsloc_robot::controller::{Phase, Pose, Settle};
use tsloc_robot::primary::{
    CartesianInfo, PROGRAM_STARTED, PROGRAM_STOPPED, RobotMessage, RobotState,
    decode_robot_message, decode_robot_state, model_name, split_packet, write_robot_message,
    write_robot_state,
};
use tsloc_robot::rtde::{Reply, decode_reply, read_values};
use tsloc_robot::ur::recipe::{OUTPUT_TYPES, RUNTIME_PLAYING, RUNTIME_STOPPED, UrSample};
use tsloc_robot::ur::tracker::{MoveEvent, MoveTracker, PhaseTimeouts, Progress};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

fn real(name: &str) -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/ur")
        .join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn robot_messages_round_trip_and_every_prefix_is_an_error() {
    let messages = [
        RobotMessage::Key {
            code: 0,
            argument: 0,
            title: PROGRAM_STARTED,
            text: "tsloc_move_7",
        },
        RobotMessage::RuntimeException {
            line: 2,
            column: 3,
            text: "movel: bad pose",
        },
        RobotMessage::ErrorCode {
            code: 210,
            argument: 0,
            level: 3,
            text: "C210",
        },
        RobotMessage::Text { text: "hello" },
    ];
    for m in messages {
        let mut buf = [0u8; 256];
        let n = write_robot_message(123_456, -2, &m, &mut buf).unwrap();
        let (ts, source, back) = decode_robot_message(&buf[..n]).unwrap();
        assert_eq!((ts, source, back), (123_456, -2, m));
        for cut in 0..n {
            assert!(decode_robot_message(&buf[..cut]).is_err(), "prefix {cut}");
            assert!(matches!(split_packet(&buf[..cut]), Ok(None) | Err(_)));
        }
    }
}

#[test]
fn the_real_packet_reports_a_ur5e_and_robot_state_round_trips() {
    let state = decode_robot_state(&real("ursim58-ur5e-primary-robot-state.bin")).unwrap();
    let config = state.configuration.unwrap();
    assert_eq!((config.robot_type, config.robot_sub_type), (1, 3));
    assert_eq!(
        (config.masterboard_version, config.controller_box_type),
        (6, 4)
    );
    assert_eq!(model_name(&config), Some("UR5e"));
    let written = RobotState {
        sub_packages: 4,
        mode: state.mode,
        joints: state.joints,
        cartesian: Some(CartesianInfo {
            tcp_pose: [0.1, 0.2, 0.3, 0.0, 3.1, 0.0],
            tcp_offset: Some([0.0; 6]),
        }),
        kinematics: None,
        configuration: Some(config),
        skipped_short: 0,
    };
    let mut buf = [0u8; 2048];
    let n = write_robot_state(&written, &mut buf).unwrap();
    assert_eq!(decode_robot_state(&buf[..n]).unwrap(), written);
}

fn sample(t: f64, x: f64, speed: f64, running: bool) -> UrSample {
    UrSample {
        timestamp: t,
        actual_tcp_pose: [x, 0.0, 0.0, 0.0, 0.0, 0.0],
        actual_tcp_speed: [speed, 0.0, 0.0, 0.0, 0.0, 0.0],
        robot_mode: 7,
        safety_status_bits: 1,
        robot_status_bits: if running { 3 } else { 1 },
        runtime_state: if running {
            RUNTIME_PLAYING
        } else {
            RUNTIME_STOPPED
        },
        ..UrSample::default()
    }
}

#[test]
fn the_tracker_settles_only_after_the_controller_says_stopped() {
    let goal = Pose {
        translation: [0.1, 0.0, 0.0],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
    let settle = Settle {
        max_speed: 1e-4,
        max_angular_speed: 1e-3,
        dwell_ms: 20,
        samples: 3,
    };
    let mut t = MoveTracker::new(
        "tsloc_move_3",
        goal,
        settle,
        PhaseTimeouts::default(),
        ms(400),
        at(0),
    )
    .unwrap();
    // Still and idle before the program starts: says nothing about the move.
    let idle = sample(1.000, 0.0, 0.0, false);
    assert_eq!(
        t.on_event(MoveEvent::Sample(&idle), at(1)).unwrap(),
        Progress::Waiting(Phase::Started)
    );
    // Another program's keys are ignored.
    let other = MoveEvent::Key {
        title: PROGRAM_STOPPED,
        text: "tsloc_move_2",
    };
    assert_eq!(
        t.on_event(other, at(2)).unwrap(),
        Progress::Waiting(Phase::Started)
    );
    let started = MoveEvent::Key {
        title: PROGRAM_STARTED,
        text: "tsloc_move_3",
    };
    assert_eq!(
        t.on_event(started, at(3)).unwrap(),
        Progress::Waiting(Phase::Finished)
    );
    // Arrived (by distance) but the controller has not said so: still waiting.
    let there = sample(1.2, 0.1, 0.0, true);
    assert_eq!(
        t.on_event(MoveEvent::Sample(&there), at(4)).unwrap(),
        Progress::Waiting(Phase::Finished)
    );
    let stopped = MoveEvent::Key {
        title: PROGRAM_STOPPED,
        text: "tsloc_move_3",
    };
    t.on_event(stopped, at(5)).unwrap();
    let mut time = 1.3;
    let mut done = None;
    // Moving fast, then still, 8 ms apart: a sample counts after 20 ms of stillness, so the
    // 4th still sample is the first counted and the 6th completes three.
    let still = (0.0, 0.1);
    for (i, (speed, x)) in [(1e-2, 0.1001), still, still, still, still, still, still]
        .into_iter()
        .enumerate()
    {
        time += 0.008;
        if let Progress::Done(r) = t
            .on_event(MoveEvent::Sample(&sample(time, x, speed, false)), at(6))
            .unwrap()
        {
            assert!(done.is_none());
            done = Some((i, r));
        }
    }
    let (at, report) = done.expect("settled");
    assert_eq!(at, 6);
    assert_eq!(report.samples, 3);
    assert_eq!(report.reached.pose.translation, [0.1, 0.0, 0.0]);
}

#[test]
fn the_tracker_times_out_each_phase_with_its_own_name() {
    let pose = Pose {
        translation: [0.0; 3],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
    let timeouts = PhaseTimeouts {
        started_ms: 100,
        finish_margin_ms: 50,
        settle_ms: 70,
    };
    let mut t =
        MoveTracker::new("p", pose, Settle::default(), timeouts, ms(200), at(1000)).unwrap();
    // The deadline it gives a shell to sleep until is the first time poll fails.
    let just_after = |ms: u64| tsloc_time::Instant::from_micros(ms * 1000 + 1);
    assert_eq!(t.deadline(), just_after(1100));
    assert!(t.poll(at(1100)).is_ok());
    let e = t.poll(just_after(1100)).unwrap_err().to_string();
    assert!(e.contains("program start"), "{e}");
    t.on_event(
        MoveEvent::Key {
            title: PROGRAM_STARTED,
            text: "p",
        },
        at(1050),
    )
    .unwrap();
    assert_eq!(t.deadline(), just_after(1300));
    assert!(t.poll(at(1300)).is_ok());
    assert!(
        t.poll(just_after(1300))
            .unwrap_err()
            .to_string()
            .contains("program finish")
    );
    assert!(
        MoveTracker::new(
            "p",
            pose,
            Settle {
                samples: 0,
                ..Settle::default()
            },
            timeouts,
            ms(1),
            at(0)
        )
        .is_err()
    );
}

/// Sends the recorded request (made by UR's client library) and returns the reply frame.
fn ask(stream: &mut TcpStream, pending: &mut Vec<u8>, request: &[u8]) -> Vec<u8> {
    stream.write_all(request).unwrap();
    loop {
        if let Ok((_, _, rest)) = tsloc_robot::rtde::split_frame(pending) {
            let used = pending.len() - rest.len();
            return pending.drain(..used).collect();
        }
        let mut chunk = [0u8; 4096];
        let n = stream.read(&mut chunk).unwrap();
        assert!(n > 0, "closed");
        pending.extend_from_slice(&chunk[..n]);
    }
}

#[test]
fn the_simulator_answers_the_client_librarys_recorded_requests() {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let mut s = TcpStream::connect(("127.0.0.1", sim.rtde_port())).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut pending = Vec::new();
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-protocol-version-v2.bin"),
    );
    assert_eq!(
        reply,
        real("rtde-reply-request-protocol-version-accepted.bin")
    );
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-get-urcontrol-version.bin"),
    );
    assert_eq!(reply, real("rtde-reply-get-urcontrol-version-5.8.0-0.bin"));
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-setup-inputs-speed-slider.bin"),
    );
    assert_eq!(reply, real("rtde-reply-setup-inputs-uint32-double.bin"));
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-setup-outputs-v2-500hz-actual-q-qd.bin"),
    );
    let Ok((
        Reply::Setup {
            outputs: true,
            recipe_id,
            types,
        },
        _,
    )) = decode_reply(&reply)
    else {
        panic!("{reply:?}");
    };
    assert_eq!(types, "VECTOR6D,VECTOR6D");
    assert_ne!(recipe_id, 0);
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-control-package-start.bin"),
    );
    assert_eq!(reply, real("rtde-reply-control-package-start-accepted.bin"));
    // Data packages of this recipe (the slot spacing is checked in the next test).
    let mut count = 0;
    while count < 20 {
        let frame = ask(&mut s, &mut pending, &[]);
        if let Ok((
            Reply::Data {
                recipe_id: id,
                values,
            },
            _,
        )) = decode_reply(&frame)
        {
            assert_eq!(id, recipe_id);
            read_values("VECTOR6D,VECTOR6D", values, |_, _| {}).unwrap();
            count += 1;
        }
    }
    let reply = ask(
        &mut s,
        &mut pending,
        &real("rtde-request-control-package-pause.bin"),
    );
    // Packages already in flight may come before the pause reply.
    let mut reply = reply;
    while !matches!(
        decode_reply(&reply),
        Ok((Reply::Control { start: false, .. }, _))
    ) {
        reply = ask(&mut s, &mut pending, &[]);
    }
    assert_eq!(reply, real("rtde-reply-control-package-pause-accepted.bin"));
}

/// A simulated controller and an RTDE connection to it that has agreed on protocol 2: the
/// controller (kept alive), the stream and its pending bytes.
fn rtde_session() -> (SimUrController, TcpStream, Vec<u8>) {
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let mut s = TcpStream::connect(("127.0.0.1", sim.rtde_port())).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut pending = Vec::new();
    let mut buf = [0u8; 16];
    let n = tsloc_robot::rtde::request_protocol_version(2, &mut buf).unwrap();
    ask(&mut s, &mut pending, &buf[..n]);
    (sim, s, pending)
}

/// Sets up an output recipe of `names` at `hz` and returns the controller's recipe id and types.
fn setup_outputs(s: &mut TcpStream, pending: &mut Vec<u8>, hz: f64, names: &str) -> (u8, String) {
    let mut buf = vec![0u8; names.len() + 64];
    let n = tsloc_robot::rtde::setup_outputs(Some(hz), names, &mut buf).unwrap();
    let reply = ask(s, pending, &buf[..n]);
    let Ok((
        Reply::Setup {
            recipe_id, types, ..
        },
        _,
    )) = decode_reply(&reply)
    else {
        panic!("{reply:?}")
    };
    (recipe_id, types.to_string())
}

#[test]
fn the_simulator_streams_in_slots_of_the_requested_period() {
    let (_sim, mut s, mut pending) = rtde_session();
    let mut buf = [0u8; 512];
    let names = "timestamp,actual_TCP_pose,target_TCP_pose,actual_TCP_speed,tcp_offset,robot_mode,safety_status_bits,robot_status_bits,runtime_state";
    let (_, types) = setup_outputs(&mut s, &mut pending, 250.0, names);
    assert_eq!(types, OUTPUT_TYPES);
    let n = tsloc_robot::rtde::start(&mut buf).unwrap();
    ask(&mut s, &mut pending, &buf[..n]);
    let mut times = Vec::new();
    while times.len() < 30 {
        let frame = ask(&mut s, &mut pending, &[]);
        if let Ok((Reply::Data { values, .. }, _)) = decode_reply(&frame) {
            times.push(UrSample::decode(OUTPUT_TYPES, values).unwrap().timestamp);
        }
    }
    for w in times.windows(2) {
        let periods = (w[1] - w[0]) / 0.004;
        assert!(
            periods >= 0.999 && (periods - periods.round()).abs() < 1e-6,
            "{w:?}"
        );
    }
}

/// A ROBOT_MESSAGE packet built by hand from the UR client library's layout, not our writer.
fn hand_built_message(message_type: u8, body: &[u8]) -> Vec<u8> {
    let mut p = Vec::new();
    p.extend_from_slice(&[0, 0, 0, 0, 20]);
    p.extend_from_slice(&123_456u64.to_be_bytes());
    p.push(12); // source
    p.push(message_type);
    p.extend_from_slice(body);
    let size = (p.len() as i32).to_be_bytes();
    p[..4].copy_from_slice(&size);
    p
}

#[test]
fn an_error_code_message_has_its_text_after_a_u32_data_type_and_a_u32_data() {
    // i32 code · i32 argument · i32 report level · u32 data type · u32 data · text: the text
    // starts at body byte 20 (UR client library, error_code_message.h at 886d9e2).
    let mut body = Vec::new();
    body.extend_from_slice(&210i32.to_be_bytes());
    body.extend_from_slice(&0i32.to_be_bytes());
    body.extend_from_slice(&3i32.to_be_bytes());
    body.extend_from_slice(&0u32.to_be_bytes());
    body.extend_from_slice(&0u32.to_be_bytes());
    body.extend_from_slice(b"Primary interface is read-only");
    let packet = hand_built_message(6, &body);
    let (_, source, message) = decode_robot_message(&packet).unwrap();
    assert_eq!(source, 12);
    assert_eq!(
        message,
        RobotMessage::ErrorCode {
            code: 210,
            argument: 0,
            level: 3,
            text: "Primary interface is read-only",
        }
    );
    // Our writer (the simulator's) lays it out the same way.
    let mut out = [0u8; 256];
    let n = write_robot_message(123_456, 12, &message, &mut out).unwrap();
    assert_eq!(&out[..n], &packet[..]);
}

#[test]
fn developer_levels_never_fail_a_move_and_c210_always_does() {
    use tsloc_robot::ur::tracker::{MoveError, fails_move};
    for level in 128..=133 {
        assert!(!fails_move(100, level), "DEVL level {level}");
    }
    assert!(!fails_move(100, 0) && !fails_move(100, 1));
    assert!(fails_move(100, 2) && fails_move(100, 4) && fails_move(100, 5));
    for level in [0, 1, 2, 129] {
        assert!(fails_move(210, level), "C210 at level {level}");
    }
    let t0 = 0;
    let mut tracker = MoveTracker::new(
        "tsloc_move_0",
        Pose {
            translation: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        Settle::default(),
        PhaseTimeouts::default(),
        ms(1000),
        at(t0),
    )
    .unwrap();
    assert!(
        tracker
            .on_event(
                MoveEvent::ErrorCode {
                    code: 1001,
                    level: 130
                },
                at(5)
            )
            .is_ok()
    );
    let err = tracker
        .on_event(
            MoveEvent::ErrorCode {
                code: 210,
                level: 1,
            },
            at(6),
        )
        .unwrap_err();
    assert_eq!(err, MoveError::RemoteControlOff);
    assert!(err.to_string().contains("Remote Control"), "{err}");
}

#[test]
fn older_sub_package_layouts_are_read_or_skipped_never_the_whole_packet() {
    // A CB3 < 3.2 CARTESIAN_INFO (pose only), a sub-type 5 of another layout (before 3.6), and
    // the CONFIGURATION_DATA after them, which must still be read.
    let real = real("ursim58-ur5e-primary-robot-state.bin");
    let full = decode_robot_state(&real).unwrap();
    let mut p = vec![0, 0, 0, 0, 16];
    let sub = |p: &mut Vec<u8>, kind: u8, payload: &[u8]| {
        p.extend_from_slice(&((payload.len() + 5) as i32).to_be_bytes());
        p.push(kind);
        p.extend_from_slice(payload);
    };
    let pose: Vec<u8> = [0.1f64, 0.2, 0.3, 0.0, 3.1, 0.0]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    sub(&mut p, 4, &pose);
    sub(&mut p, 5, &[0u8; 40]);
    // The recorded packet's configuration sub-package, copied as it is.
    let mut at = 5;
    while at < real.len() {
        let size = i32::from_be_bytes(real[at..at + 4].try_into().unwrap()) as usize;
        if real[at + 4] == 6 {
            p.extend_from_slice(&real[at..at + size]);
        }
        at += size;
    }
    let size = (p.len() as i32).to_be_bytes();
    p[..4].copy_from_slice(&size);
    let state = decode_robot_state(&p).unwrap();
    let c = state.cartesian.unwrap();
    assert_eq!(c.tcp_pose, [0.1, 0.2, 0.3, 0.0, 3.1, 0.0]);
    assert_eq!(c.tcp_offset, None);
    assert_eq!(state.kinematics, None);
    assert_eq!(state.skipped_short, 1);
    assert_eq!(state.configuration, full.configuration);
    assert_eq!(model_name(&state.configuration.unwrap()), Some("UR5e"));
}

#[test]
fn the_simulator_knows_every_standard_output_and_streams_them_all() {
    use tsloc_sim::ur::rtde_variables::{input_type, output_names, output_type};
    let names: Vec<&str> = output_names().collect();
    assert!(names.len() >= 75, "{}", names.len());
    for n in [
        "target_qdd",
        "joint_temperatures",
        "joint_mode",
        "actual_tool_accelerometer",
        "actual_main_voltage",
        "standard_analog_input0",
        "payload_cog",
        "elbow_position",
    ] {
        assert!(output_type(n).is_some(), "{n}");
    }
    assert_eq!(output_type("output_bit_register_127"), Some("BOOL"));
    assert_eq!(output_type("input_double_register_47"), Some("DOUBLE"));
    assert_eq!(output_type("output_int_register_48"), None);
    assert_eq!(output_type("actual_q_typo"), None);
    assert_eq!(input_type("standard_analog_output_0"), Some("DOUBLE"));
    assert_eq!(input_type("actual_q"), None);

    // One recipe with every non-register output, at 125 Hz: the types come back, and the data
    // packages decode with them.
    let (_sim, mut s, mut pending) = rtde_session();
    let mut buf = [0u8; 4096];
    let (recipe_id, types) = setup_outputs(&mut s, &mut pending, 125.0, &names.join(","));
    assert_ne!(recipe_id, 0, "{types}");
    assert!(!types.contains("NOT_FOUND"), "{types}");
    assert_eq!(types.split(',').count(), names.len());
    let n = tsloc_robot::rtde::start(&mut buf).unwrap();
    ask(&mut s, &mut pending, &buf[..n]);
    let mut packages = 0;
    while packages < 5 {
        let frame = ask(&mut s, &mut pending, &[]);
        if let Ok((Reply::Data { values, .. }, _)) = decode_reply(&frame) {
            let mut seen = 0;
            read_values(&types, values, |_, _| seen += 1).unwrap();
            assert_eq!(seen, names.len());
            packages += 1;
        }
    }
}

#[test]
fn every_model_the_configuration_reports_has_its_name() {
    use tsloc_robot::primary::ConfigurationData;
    let name = |robot_type, robot_sub_type| {
        model_name(&ConfigurationData {
            masterboard_version: 6,
            controller_box_type: 4,
            robot_type,
            robot_sub_type,
        })
    };
    let e = [
        (1, "UR5e"),
        (2, "UR10e"),
        (3, "UR3e"),
        (4, "UR16e"),
        (7, "UR20"),
        (8, "UR30"),
        (9, "UR15"),
    ];
    for (t, n) in e {
        assert_eq!(name(t, 3), Some(n), "type {t}");
    }
    assert_eq!(name(1, 2), Some("UR5"));
    assert_eq!(name(2, 2), Some("UR10"));
    assert_eq!(name(3, 2), Some("UR3"));
    assert_eq!(name(6, 3), Some("UR8 Long"));
    assert_eq!(name(12, 3), Some("UR10g-1750"));
    assert_eq!(name(42, 3), None);
}

#[test]
fn an_empty_name_from_a_trailing_comma_names_nothing() {
    // ur_rtde ends its output list with a comma; the controller takes the names before it.
    let (_sim, mut s, mut pending) = rtde_session();
    let (recipe_id, types) = setup_outputs(&mut s, &mut pending, 500.0, "timestamp,actual_q,");
    assert_ne!(recipe_id, 0);
    assert_eq!(types, "DOUBLE,VECTOR6D");
}

fn at(ms: u64) -> tsloc_time::Instant {
    tsloc_time::Instant::from_millis(ms)
}

fn ms(ms: u64) -> tsloc_time::Duration {
    tsloc_time::Duration::from_millis(ms)
}
