//! The UR client against the simulated controller over loopback TCP: a normal move and every
//! scripted fault, each ending in its own typed error.

use std::time::Duration;

use tsloc_robot::controller::{Motion, Phase, Pose, RobotController, Settle};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint, UrError};
use tsloc_robot::ur::prepare::PrepareError;
use tsloc_robot::ur::tracker::{MoveError, PhaseTimeouts};
use tsloc_sim::ur::{ArmMotion, SimUrConfig, SimUrController, UrFault};

fn sim(fault: Option<UrFault>) -> SimUrController {
    SimUrController::start(SimUrConfig {
        fault,
        ..SimUrConfig::default()
    })
    .expect("simulated controller")
}

fn config(sim: &SimUrController) -> UrConfig {
    let mut c = UrConfig::new(UrEndpoint {
        host: "127.0.0.1".into(),
        rtde_port: sim.rtde_port(),
        primary_port: sim.primary_port(),
    });
    c.envelope = SafetyEnvelope {
        reach_centre: [0.0, 0.0, 0.0],
        reach_radius: 0.85,
        min_z: 0.0,
        max_speed: 0.5,
        max_acceleration: 2.0,
    };
    c
}

/// Pointing down (rotation vector (0, π, 0)): q = (0, 0, 1, 0).
const DOWN: [f64; 4] = [0.0, 0.0, 1.0, 0.0];

fn target(x: f64, y: f64, z: f64) -> Pose {
    Pose {
        translation: [x, y, z],
        rotation: DOWN,
    }
}

fn motion() -> Motion {
    Motion {
        speed: 0.25,
        acceleration: 1.2,
        settle: Settle {
            max_speed: 1e-4,
            max_angular_speed: 1e-3,
            dwell_ms: 100,
            samples: 10,
        },
    }
}

#[test]
fn a_move_finishes_on_the_controller_and_settles() {
    let sim = sim(None);
    let mut ur = UrClient::connect(config(&sim)).expect("connect");
    let info = ur.info().unwrap();
    assert_eq!(info.vendor, "Universal Robots");
    assert_eq!(info.model.as_str(), "UR5e");
    assert_eq!(info.software, [5, 8, 0, 0]);
    let start = ur.tcp_pose().unwrap();
    assert!((start.pose.translation[1] + 0.4).abs() < 1e-3, "{start:?}");
    assert!(start.controller_time.is_some() && start.host_time_ms.is_some());

    let goal = target(0.05, -0.45, 0.35);
    let report = ur.move_linear(&goal, &motion()).expect("move");
    assert_eq!(report.samples, 10);
    for k in 0..3 {
        // Reached within the arm's 0.03 mm repeatability (5σ) plus jitter.
        let d = report.reached.pose.translation[k] - goal.translation[k];
        assert!(d.abs() < 2e-4, "axis {k}: {d}");
        // Spread of the settle samples is the 5 µm jitter, not the 0.3 mm vibration.
        assert!(report.spread[k] < 2e-5, "spread {:?}", report.spread);
    }
    let dot: f64 = (0..4)
        .map(|k| report.reached.pose.rotation[k] * DOWN[k])
        .sum();
    assert!(dot.abs() > 1.0 - 1e-9);
    let status = ur.status().unwrap();
    assert!(!status.program_running);
    assert_eq!(status.arm, tsloc_robot::controller::ArmState::Running);
    assert_eq!(status.safety, tsloc_robot::controller::SafetyState::Normal);
    let scripts = sim.scripts();
    assert_eq!(scripts.len(), 1);
    assert!(
        scripts[0].starts_with("def tsloc_move_0():\n  movel(p[0.050000,-0.450000,0.350000,"),
        "{}",
        scripts[0]
    );
    assert!(scripts[0].contains("a=1.2000, v=0.2500)"));

    // A second move gets the next program name.
    ur.move_linear(&target(0.0, -0.4, 0.4), &motion()).unwrap();
    assert!(sim.scripts()[1].starts_with("def tsloc_move_1():"));
    let stats = ur.statistics();
    assert!(stats.samples > 50, "{stats:?}");
}

#[test]
fn a_target_outside_the_envelope_is_refused_and_nothing_is_sent() {
    let sim = sim(None);
    let mut ur = UrClient::connect(config(&sim)).unwrap();
    let err = ur
        .move_linear(&target(1.0, -0.4, 0.4), &motion())
        .unwrap_err();
    assert!(
        matches!(err, UrError::Refused(PrepareError::Envelope(_))),
        "{err}"
    );
    assert!(
        err.to_string().contains("outside the 0.850 m reach"),
        "{err}"
    );
    let fast = Motion {
        speed: 3.0,
        ..motion()
    };
    assert!(matches!(
        ur.move_linear(&target(0.0, -0.4, 0.3), &fast),
        Err(UrError::Refused(_))
    ));
    std::thread::sleep(Duration::from_millis(50));
    assert!(sim.scripts().is_empty());
}

#[test]
fn a_slow_move_times_out_in_the_finish_phase_and_is_stopped() {
    let sim = sim(Some(UrFault::SlowMove { factor: 0.02 }));
    let mut c = config(&sim);
    c.phases = PhaseTimeouts {
        started_ms: 2000,
        finish_margin_ms: 300,
        settle_ms: 2000,
    };
    let mut ur = UrClient::connect(c).unwrap();
    let err = ur
        .move_linear(&target(0.0, -0.5, 0.4), &motion())
        .unwrap_err();
    match err {
        UrError::Move(MoveError::Timeout {
            phase: Phase::Finished,
            waited_ms,
        }) => assert!(waited_ms >= 300),
        other => panic!("expected a finish timeout, got {other}"),
    }
    std::thread::sleep(Duration::from_millis(50));
    let scripts = sim.scripts();
    assert!(scripts.last().unwrap().contains("stopl("), "{scripts:?}");
}

#[test]
fn a_protective_stop_mid_move_is_its_own_error_and_blocks_the_next_move() {
    let sim = sim(Some(UrFault::ProtectiveStopMidMove));
    let mut ur = UrClient::connect(config(&sim)).unwrap();
    let err = ur
        .move_linear(&target(0.0, -0.55, 0.4), &motion())
        .unwrap_err();
    assert!(
        matches!(err, UrError::Move(MoveError::ProtectiveStop { .. })),
        "{err}"
    );
    assert!(err.to_string().contains("protective stop"));
    let again = ur
        .move_linear(&target(0.0, -0.4, 0.4), &motion())
        .unwrap_err();
    assert!(matches!(again, UrError::NotReady(..)), "{again}");
    // Cleared by the operator, the arm moves again.
    sim.with_state(|c| c.arm.clear_stop());
    std::thread::sleep(Duration::from_millis(50));
    ur.move_linear(&target(0.0, -0.4, 0.4), &motion()).unwrap();
}

#[test]
fn rtde_inputs_in_use_are_refused_at_setup() {
    let sim = sim(Some(UrFault::RtdeInUse));
    let err = UrClient::connect(config(&sim)).unwrap_err();
    match &err {
        UrError::ResourceInUse(names) => assert_eq!(names, "input_int_register_24"),
        other => panic!("expected ResourceInUse, got {other}"),
    }
    assert!(err.to_string().contains("in use by another client"));
}

#[test]
fn a_second_client_cannot_claim_the_same_arm_until_the_first_leaves() {
    let sim = sim(None);
    let first = UrClient::connect(config(&sim)).unwrap();
    assert!(matches!(
        UrClient::connect(config(&sim)),
        Err(UrError::ResourceInUse(_))
    ));
    drop(first);
    std::thread::sleep(Duration::from_millis(50));
    UrClient::connect(config(&sim)).expect("free again");
}

#[test]
fn a_disconnect_mid_move_is_a_lost_connection_in_that_phase() {
    let sim = sim(Some(UrFault::DisconnectMidMove));
    let mut ur = UrClient::connect(config(&sim)).unwrap();
    let err = ur
        .move_linear(&target(0.0, -0.6, 0.4), &motion())
        .unwrap_err();
    match &err {
        UrError::ConnectionLost { phase, .. } => assert_eq!(*phase, Phase::Finished),
        other => panic!("expected ConnectionLost, got {other}"),
    }
    // Whatever is asked afterwards fails the same way instead of hanging.
    assert!(matches!(ur.tcp_pose(), Err(UrError::ConnectionLost { .. })));
}

#[test]
fn dropped_data_packages_are_counted_and_the_move_still_settles() {
    let sim = sim(Some(UrFault::DropDataPackages { one_in: 3 }));
    let mut ur = UrClient::connect(config(&sim)).unwrap();
    let report = ur.move_linear(&target(0.05, -0.4, 0.4), &motion()).unwrap();
    assert_eq!(report.samples, 10);
    let stats = ur.statistics();
    assert!(
        stats.missed_samples * 4 > stats.samples,
        "about one in three missing: {stats:?}"
    );
}

#[test]
fn the_settle_rule_waits_out_the_vibration() {
    // A 2 mm vibration decaying over 0.1 s: the reached pose must be the still one.
    let sim = SimUrController::start(SimUrConfig {
        motion: ArmMotion {
            residual_amplitude: 2e-3,
            residual_tau: 0.1,
            ..ArmMotion::default()
        },
        ..SimUrConfig::default()
    })
    .unwrap();
    let mut ur = UrClient::connect(config(&sim)).unwrap();
    let goal = target(0.0, -0.45, 0.4);
    let report = ur.move_linear(&goal, &motion()).unwrap();
    for k in 0..3 {
        assert!(
            (report.reached.pose.translation[k] - goal.translation[k]).abs() < 2e-4,
            "{report:?}"
        );
    }
}

#[test]
fn nothing_listening_is_a_connect_error_naming_the_port() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    drop(listener);
    let mut c = UrConfig::new(UrEndpoint {
        host: "127.0.0.1".into(),
        rtde_port: port,
        primary_port: port,
    });
    c.connect_timeout = Duration::from_millis(500);
    let err = UrClient::connect(c).unwrap_err();
    assert!(matches!(err, UrError::Connect { .. }), "{err}");
    assert!(err.to_string().contains(&port.to_string()));
}

#[test]
fn the_simulator_closes_a_client_that_never_ends_its_program() {
    use std::io::{Read, Write};
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let mut s = std::net::TcpStream::connect(("127.0.0.1", sim.primary_port())).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    let chunk = vec![b'x'; 64 * 1024];
    let mut sent = 0usize;
    // More than the 1 MiB of unfinished program the simulator keeps: it closes the connection.
    while sent < 64 << 20 && s.write_all(&chunk).is_ok() {
        sent += chunk.len();
    }
    let mut buf = [0u8; 65536];
    let closed = loop {
        match s.read(&mut buf) {
            Ok(0) => break true,
            Ok(_) => continue, // ROBOT_STATE packets before the close
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break true,
            Err(_) => break false,
        }
    };
    assert!(closed, "still open after {sent} bytes");
    assert!(
        sent < 64 << 20,
        "the simulator took {sent} bytes without closing"
    );
}

#[test]
fn the_output_frequency_is_checked_against_the_controller_version_before_it_is_sent() {
    // A CB3 (URControl 3.15) streams at most 125 Hz, an e-Series 500 Hz.
    let cb3 = SimUrController::start(SimUrConfig {
        version: [3, 15, 0, 0],
        ..SimUrConfig::default()
    })
    .unwrap();
    let mut c = config(&cb3);
    c.frequency = 500.0;
    let err = UrClient::connect(c.clone()).unwrap_err();
    assert!(matches!(err, UrError::Unsupported(_)), "{err}");
    assert!(err.to_string().contains("at most 125 Hz"), "{err}");
    c.frequency = 125.0;
    drop(UrClient::connect(c).expect("125 Hz on a CB3"));
    let e = sim(None);
    let mut c = config(&e);
    c.frequency = 501.0;
    assert!(UrClient::connect(c.clone()).is_err());
    c.frequency = 500.0;
    drop(UrClient::connect(c).expect("500 Hz on an e-Series"));
}

#[test]
fn every_client_error_has_a_vendor_neutral_kind() {
    use tsloc_robot::controller::{RobotError, RobotFailureKind as K};
    // A port nobody listens on: Link.
    let mut c = config(&sim(None));
    c.endpoint.rtde_port = 9;
    assert_eq!(UrClient::connect(c).unwrap_err().kind(), K::Link);
    // A protective stop mid-move: SafetyStop; the envelope: Refused.
    let s = sim(Some(UrFault::ProtectiveStopMidMove));
    let mut ur = UrClient::connect(config(&s)).unwrap();
    let motion = Motion {
        speed: 0.25,
        acceleration: 1.2,
        settle: Settle::default(),
    };
    let err = ur
        .move_linear(&target(0.05, -0.45, 0.35), &motion)
        .unwrap_err();
    assert_eq!(err.kind(), K::SafetyStop, "{err}");
    let err = ur
        .move_linear(&target(3.0, 0.0, 0.35), &motion)
        .unwrap_err();
    assert_eq!(err.kind(), K::Refused, "{err}");
    assert_eq!(UrError::Move(MoveError::RemoteControlOff).kind(), K::Fault);
}

/// Runs a future that completes without waiting (the `Blocking` adapter's do).
fn ready<F: std::future::Future>(future: F) -> F::Output {
    let mut future = std::pin::pin!(future);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    match future.as_mut().poll(&mut cx) {
        std::task::Poll::Ready(out) => out,
        std::task::Poll::Pending => panic!("a blocking call behind the async trait must be ready"),
    }
}

#[test]
fn the_blocking_client_serves_the_async_trait() {
    use tsloc_robot::controller::{ArmState, AsyncRobotController, Blocking};
    let sim = sim(None);
    let mut ur = Blocking(UrClient::connect(config(&sim)).unwrap());
    let status = ready(ur.status()).unwrap();
    assert_eq!(status.arm, ArmState::Running);
    let report = ready(ur.move_linear(&target(0.05, -0.45, 0.35), &motion())).unwrap();
    assert!((report.reached.pose.translation[0] - 0.05).abs() < 2e-4);
    let pose = ready(ur.tcp_pose()).unwrap();
    assert!((pose.pose.translation[1] + 0.45).abs() < 2e-4);
}

/// One RTDE request on `s`, the controller's reply to it (data packages skipped).
fn rtde_exchange(
    s: &mut std::net::TcpStream,
    encode: impl FnOnce(&mut [u8]) -> Result<usize, tsloc_robot::rtde::FrameError>,
) -> (u8, String) {
    use std::io::{Read, Write};
    use tsloc_robot::rtde::{Reply, decode_reply};
    let mut out = [0u8; 4096];
    let n = encode(&mut out).unwrap();
    s.write_all(&out[..n]).unwrap();
    let mut buf = Vec::new();
    loop {
        let mut chunk = [0u8; 4096];
        let got = s.read(&mut chunk).unwrap();
        assert!(got > 0, "the simulator closed the connection");
        buf.extend_from_slice(&chunk[..got]);
        if let Ok((reply, _)) = decode_reply(&buf) {
            return match reply {
                Reply::Setup {
                    recipe_id, types, ..
                } => (recipe_id, types.to_string()),
                Reply::ProtocolVersion { accepted } => (u8::from(accepted), String::new()),
                other => panic!("unexpected reply {other:?}"),
            };
        }
    }
}

#[test]
fn the_simulator_refuses_what_a_controller_refuses_on_rtde() {
    use tsloc_robot::rtde::{request_protocol_version, setup_inputs, setup_outputs};
    let cb3 = SimUrController::start(SimUrConfig {
        version: [3, 15, 0, 0],
        ..SimUrConfig::default()
    })
    .unwrap();
    let mut s = std::net::TcpStream::connect(("127.0.0.1", cb3.rtde_port())).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    // Protocol 1 until 2 is accepted: a setup in protocol 2's form (frequency first) sent
    // without asking names nothing the controller knows.
    let (id, types) = rtde_exchange(&mut s, |o| setup_outputs(Some(125.0), "timestamp", o));
    assert_eq!((id, types.as_str()), (0, "NOT_FOUND"));
    assert_eq!(
        rtde_exchange(&mut s, |o| request_protocol_version(3, o)).0,
        0
    );
    assert_eq!(
        rtde_exchange(&mut s, |o| request_protocol_version(2, o)).0,
        1
    );
    // A CB3 streams at most 125 Hz.
    assert_eq!(
        rtde_exchange(&mut s, |o| setup_outputs(Some(500.0), "timestamp", o)).0,
        0
    );
    assert!(rtde_exchange(&mut s, |o| setup_outputs(Some(125.0), "timestamp", o)).0 > 0);
    // Single bit registers are 64–127 (the RTDE guide; the lower 64 only as packed words).
    let (id, types) = rtde_exchange(&mut s, |o| {
        setup_outputs(
            Some(125.0),
            "output_bit_register_3,output_bit_register_64",
            o,
        )
    });
    assert_eq!((id, types.as_str()), (0, "NOT_FOUND,BOOL"));
    let (id, types) = rtde_exchange(&mut s, |o| {
        setup_inputs("input_bit_register_63,input_bit_register_127", o)
    });
    assert_eq!((id, types.as_str()), (0, "NOT_FOUND,BOOL"));
    let (id, types) = rtde_exchange(&mut s, |o| setup_inputs("input_bit_register_64", o));
    assert!(id > 0 && types == "BOOL", "{id} {types}");
}
