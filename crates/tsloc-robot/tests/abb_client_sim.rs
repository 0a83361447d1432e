//! The ABB client against the simulated ABB controller over loopback: RWS 1.0 (Digest, HTTP)
//! and RWS 2.0 (Basic, HTTPS with the certificate pinned), moves settled from RWS polling and
//! from EGM, the pose streamed over EGM while the arm moves, the RAPID server installed
//! through the file service, and every scripted fault ending in its own error before or during
//! the move.

use std::time::Duration;

use tsloc_robot::abb::client::{
    AbbClient, AbbConfig, AbbError, RwsEndpoint, RwsSession, parse_fingerprint,
};
use tsloc_robot::abb::rapid;
use tsloc_robot::abb::rws::{ControllerState, OperationMode, RwsVersion};
use tsloc_robot::abb::tracker::AbbMoveError;
use tsloc_robot::controller::{
    ArmState, Motion, MoveReport, Pose, RobotController, RobotError, RobotFailureKind, Settle,
    distance,
};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::stop::StopRequest;
use tsloc_robot::stream::{MotionProgress, MotionSample, PoseStream};
use tsloc_sim::abb::program::EgmFrame;
use tsloc_sim::abb::{AbbFault, SimAbbConfig, SimAbbController};

fn sim(version: RwsVersion, fault: Option<AbbFault>) -> SimAbbController {
    SimAbbController::start(SimAbbConfig {
        version,
        fault,
        time_scale: 5.0,
        ..SimAbbConfig::default()
    })
    .unwrap()
}

fn config(c: &SimAbbController) -> AbbConfig {
    let mut config = AbbConfig::new(RwsEndpoint::parse(&c.url("127.0.0.1")).unwrap());
    config.fingerprint = c.fingerprint().map(|f| parse_fingerprint(f).unwrap());
    config.envelope = SafetyEnvelope {
        reach_radius: 2.0,
        max_speed: 0.5,
        ..SafetyEnvelope::default()
    };
    config
}

fn target() -> Pose {
    Pose {
        translation: [0.7, 0.15, 0.7],
        rotation: [0.0, 1.0, 0.0, 0.0],
    }
}

fn motion() -> Motion {
    Motion {
        speed: 0.25,
        acceleration: 1.0,
        settle: Settle::default(),
    }
}

fn data(c: &SimAbbController, name: &str) -> String {
    c.with_state(|s| s.data.get(name).cloned().unwrap_or_default())
}

fn move_and_check(c: &SimAbbController, client: &mut AbbClient) {
    let r = client.move_linear(&target(), &motion()).unwrap();
    // The arm stops within its 0.03 mm repeatability of the target.
    let miss = distance(r.reached.pose.translation, target().translation);
    assert!(miss < 2e-4, "reached {miss} m from the target");
    assert_eq!(r.samples, 10);
    assert!(r.spread[..3].iter().all(|s| *s < 2e-5), "{:?}", r.spread);
    assert_eq!(data(c, rapid::DONE), "1");
    assert_eq!(data(c, rapid::STARTED), "1");
    // The target the controller holds is the one sent, in millimetres.
    let held = rapid::parse_robtarget(&data(c, rapid::TARGET)).unwrap();
    assert!(distance(held.translation, target().translation) < 1e-9);
    // A second move takes the next request number.
    let back = Pose {
        translation: [0.6, 0.0, 0.8],
        ..target()
    };
    client.move_linear(&back, &motion()).unwrap();
    assert_eq!(data(c, rapid::DONE), "2");
}

#[test]
fn rws1_reads_state_and_moves_with_digest_authentication() {
    let c = sim(RwsVersion::V1, None);
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let info = client.info().unwrap();
    assert_eq!(info.vendor, "ABB");
    assert!(info.model.starts_with("IRC5"), "{}", info.model);
    assert_eq!(info.software, [6, 15, 0, 0]);
    assert_eq!(info.tcp_offset, [0.0; 6]);
    let status = client.status().unwrap();
    assert_eq!(status.arm, ArmState::Running);
    assert!(status.program_running);
    assert_eq!(client.operation_mode().unwrap(), OperationMode::Auto);
    let p = client.tcp_pose().unwrap();
    assert!(distance(p.pose.translation, [0.6, 0.0, 0.8]) < 1e-5);
    let joints = client.joints().unwrap();
    assert!(joints.iter().all(|j| j.is_finite()));
    assert!(!client.event_log().unwrap().is_empty());
    move_and_check(&c, &mut client);
    // Kept alive: one session, a few requests per poll, not a new login each time.
    assert!(client.requests() > 20);
    assert_eq!(c.with_state(|s| s.mastership.clone()), None);
}

#[test]
fn rws2_over_https_takes_only_the_pinned_certificate() {
    let c = sim(RwsVersion::V2, None);
    let mut client = AbbClient::connect(config(&c)).unwrap();
    assert!(client.info().unwrap().model.starts_with("OmniCore"));
    move_and_check(&c, &mut client);
    drop(client);

    let mut unpinned = config(&c);
    unpinned.fingerprint = None;
    let e = AbbClient::connect(unpinned).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, AbbError::Tls(_)), "{e}");
    assert!(text.contains(c.fingerprint().unwrap()), "{text}");
    assert!(text.contains("none is pinned"), "{text}");
    let mut wrong = config(&c);
    wrong.fingerprint = Some([7u8; 32]);
    let e = AbbClient::connect(wrong).unwrap_err();
    assert!(e.to_string().contains("not the one pinned"), "{e}");
}

/// A simulated controller streaming EGM to a free local port, and the port.
fn egm_sim() -> (SimAbbController, u16) {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let c = SimAbbController::start(SimAbbConfig {
        egm_to: Some(format!("127.0.0.1:{port}").parse().unwrap()),
        time_scale: 5.0,
        ..SimAbbConfig::default()
    })
    .unwrap();
    (c, port)
}

#[test]
fn egm_feedback_settles_the_move() {
    let (c, port) = egm_sim();
    let mut config = config(&c);
    config.egm_port = Some(port);
    config.egm_bind = Some(std::net::Ipv4Addr::LOCALHOST.into());
    let mut client = AbbClient::connect(config).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    move_and_check(&c, &mut client);
    let (received, refused) = client
        .egm()
        .unwrap()
        .with_inbox(|i| (i.received, i.refused));
    assert!(received > 50, "{received} EGM messages");
    assert_eq!(refused, 0);
}

#[test]
fn the_server_installs_through_the_file_service() {
    let c = SimAbbController::start(SimAbbConfig {
        server_loaded: false,
        time_scale: 5.0,
        ..SimAbbConfig::default()
    })
    .unwrap();
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let e = client.move_linear(&target(), &motion()).unwrap_err();
    assert!(matches!(e, AbbError::ServerMissing(_)), "{e}");
    client.install_server().unwrap();
    assert!(c.with_state(|s| s.module_loaded && !s.running));
    // The move starts RAPID itself.
    move_and_check(&c, &mut client);
}

#[test]
fn the_server_installs_on_robotware_7_beside_the_task_s_main() {
    // RobotWare 7: the upload typed text/plain;v=2.0, the module loaded from $HOME/, the
    // program pointer set to tsloc_main (the task's MainModule keeps its own main).
    let c = SimAbbController::start(SimAbbConfig {
        version: RwsVersion::V2,
        server_loaded: false,
        time_scale: 5.0,
        ..SimAbbConfig::default()
    })
    .unwrap();
    let mut client = AbbClient::connect(config(&c)).unwrap();
    client.install_server().unwrap();
    assert_eq!(
        c.with_state(|s| s.program_pointer.clone()),
        Some(rapid::ENTRY.to_string())
    );
    move_and_check(&c, &mut client);
}

/// A session of its own on `c`, for requests the client never makes.
fn session(c: &SimAbbController) -> RwsSession {
    let cfg = config(c);
    RwsSession::new(
        cfg.endpoint,
        &cfg.user,
        &cfg.password,
        cfg.fingerprint,
        Duration::from_secs(2),
        Duration::from_secs(5),
    )
}

#[test]
fn the_simulator_refuses_what_robotware_refuses() {
    let module = rapid::MODULE_SOURCE.as_bytes();
    // RobotWare 7: an unversioned media type is 415.
    let c = sim(RwsVersion::V2, None);
    let mut s = session(&c);
    let r = s
        .request(
            "PUT",
            "/fileservice/$HOME/T.mod",
            Some("text/plain"),
            module,
        )
        .unwrap();
    assert_eq!(r.status, 415);
    let r = s
        .request(
            "PUT",
            "/fileservice/$HOME/T.mod",
            Some("text/plain;v=2.0"),
            module,
        )
        .unwrap();
    assert_eq!(r.status, 204);
    // RAPID's device syntax is not a module path; $HOME/ is.
    let form = RwsVersion::V2.form_type();
    s.request("POST", "/rw/mastership/edit/request", Some(form), b"")
        .unwrap();
    s.request(
        "POST",
        "/rw/rapid/execution/stop",
        Some(form),
        b"stopmode=stop",
    )
    .unwrap();
    let load = |s: &mut RwsSession, path: &str| {
        let body = format!("modulepath={path}&replace=true");
        s.request(
            "POST",
            "/rw/rapid/tasks/T_ROB1/loadmod",
            Some(form),
            body.as_bytes(),
        )
        .unwrap()
        .status
    };
    assert_eq!(load(&mut s, "HOME:/T.mod"), 400);
    assert_eq!(load(&mut s, "$HOME/T.mod"), 204);
    // A module with a global main beside MainModule's main does not load.
    let with_main = rapid::MODULE_SOURCE.replace("PROC tsloc_main()", "PROC main()");
    s.request(
        "PUT",
        "/fileservice/$HOME/M.mod",
        Some("text/plain;v=2.0"),
        with_main.as_bytes(),
    )
    .unwrap();
    let body = "modulepath=$HOME/M.mod&replace=true";
    let r = s
        .request(
            "POST",
            "/rw/rapid/tasks/T_ROB1/loadmod",
            Some(form),
            body.as_bytes(),
        )
        .unwrap();
    assert_eq!(r.status, 400);
    assert!(String::from_utf8_lossy(&r.body).contains("ambiguous name main"));

    // RobotWare 6: while RAPID runs, motion mastership (and so every domain's) is the
    // program's; RAPID mastership is granted.
    let c = sim(RwsVersion::V1, None);
    let mut s = session(&c);
    let form = RwsVersion::V1.form_type();
    for (target, status) in [
        ("/rw/mastership?action=request&json=1", 403),
        ("/rw/mastership/motion?action=request&json=1", 403),
        ("/rw/mastership/rapid?action=request&json=1", 204),
        ("/rw/mastership/rapid?action=release&json=1", 204),
    ] {
        let r = s.request("POST", target, Some(form), b"").unwrap();
        assert_eq!(r.status, status, "{target}");
    }
    // The RobotWare 7 forms are not RobotWare 6's.
    let r = s
        .request("POST", "/rw/mastership/edit/request", Some(form), b"")
        .unwrap();
    assert_eq!(r.status, 404);
}

#[test]
fn egm_of_the_flange_is_caught_by_the_robtarget() {
    // A prism 150 mm from the flange. The module starts EGM with EGMActPose and the prism
    // as its tool: the stream is the prism's and the move settles on it. A module that
    // started it with EGMStreamStart before any move (as TslocServer did) streams the flange
    // (tool0): the settled pose is 150 mm from the controller's robtarget, an error.
    let prism = "[TRUE,[[0,0,150],[1,0,0,0]],[1,[0,0,1],[1,0,0,0],0,0,0]]";
    for frame in [EgmFrame::Prism, EgmFrame::Flange] {
        let (c, port) = egm_sim();
        c.with_state(|s| {
            s.data.insert(rapid::PRISM_TOOL.into(), prism.into());
            if let Some(m) = s.server_module.as_mut() {
                m.egm = frame;
            }
            s.egm_stream = None;
        });
        let mut config = config(&c);
        config.egm_port = Some(port);
        let mut client = AbbClient::connect(config).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(c.with_state(|s| s.egm_stream), Some(frame));
        let r = client.move_linear(&target(), &motion());
        match frame {
            EgmFrame::Prism => {
                let r = r.unwrap();
                assert!(distance(r.reached.pose.translation, target().translation) < 2e-4);
            }
            _ => {
                let e = r.unwrap_err();
                assert!(matches!(e, AbbError::FeedbackDisagrees { .. }), "{e}");
                assert!(e.to_string().contains("150.0 mm"), "{e}");
            }
        }
    }
}

fn refused_before_moving(fault: AbbFault) -> AbbError {
    let c = sim(RwsVersion::V1, Some(fault));
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let e = client.move_linear(&target(), &motion()).unwrap_err();
    assert_eq!(
        data(&c, rapid::REQUEST),
        "0",
        "{e}: nothing may be triggered"
    );
    assert!(!c.with_state(|s| s.arm.is_moving()));
    e
}

#[test]
fn faults_before_the_move_refuse_it_with_their_own_error() {
    let e = refused_before_moving(AbbFault::MotorsOff);
    assert!(
        matches!(e, AbbError::MotorsOff(ControllerState::MotorOff)),
        "{e}"
    );
    assert_eq!(e.kind(), RobotFailureKind::Refused);
    let e = refused_before_moving(AbbFault::ManualMode);
    assert!(
        matches!(e, AbbError::NotAuto(OperationMode::ManualReduced)),
        "{e}"
    );
    let e = refused_before_moving(AbbFault::MastershipRefused);
    assert!(matches!(e, AbbError::MastershipHeld(_)), "{e}");
    assert!(e.to_string().contains("403"), "{e}");

    let c = sim(RwsVersion::V1, None);
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let far = Pose {
        translation: [3.0, 0.0, 0.7],
        ..target()
    };
    let e = client.move_linear(&far, &motion()).unwrap_err();
    assert!(matches!(e, AbbError::Refused(_)), "{e}");
    assert_eq!(data(&c, rapid::REQUEST), "0");
    let mut bad = config(&c);
    bad.password = "wrong".into();
    let e = AbbClient::connect(bad).unwrap_err();
    assert!(matches!(e, AbbError::Unauthorized(_)), "{e}");
}

#[test]
fn faults_during_the_move_end_it_with_their_own_error() {
    let c = sim(RwsVersion::V1, Some(AbbFault::ExecutionErrorMidMove));
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let e = client.move_linear(&target(), &motion()).unwrap_err();
    assert!(
        matches!(
            &e,
            AbbError::Move(AbbMoveError::ExecutionError { code: 50204, .. })
        ),
        "{e}"
    );
    assert_eq!(e.kind(), RobotFailureKind::Fault);
    assert_eq!(data(&c, rapid::DONE), "0");

    let c = sim(RwsVersion::V2, Some(AbbFault::DropConnectionMidMove));
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let e = client.move_linear(&target(), &motion()).unwrap_err();
    assert!(matches!(e, AbbError::ConnectionLost { .. }), "{e}");
    assert_eq!(e.kind(), RobotFailureKind::Link);

    // A stop request ends the move and stops RAPID.
    let c = sim(RwsVersion::V1, None);
    let mut config = config(&c);
    let stop = StopRequest::new();
    config.stop = Some(stop.clone());
    let mut client = AbbClient::connect(config).unwrap();
    let raiser = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            stop.raise();
        })
    };
    let slow = Motion {
        speed: 0.02,
        ..motion()
    };
    let e = client.move_linear(&target(), &slow).unwrap_err();
    raiser.join().unwrap();
    assert!(matches!(e, AbbError::Interrupted { .. }), "{e}");
    assert!(c.wait_idle(Duration::from_secs(5)));
    assert!(!c.with_state(|s| s.running));
    assert_eq!(data(&c, rapid::DONE), "0");
}

/// A client of `c` listening for its EGM on `port`.
fn egm_client(c: &SimAbbController, port: u16) -> AbbClient {
    let mut config = config(c);
    config.egm_port = Some(port);
    config.egm_bind = Some(std::net::Ipv4Addr::LOCALHOST.into());
    let client = AbbClient::connect(config).unwrap();
    // The stream's first feedback.
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while client
        .egm()
        .unwrap()
        .fresh(Duration::from_millis(200))
        .is_none()
    {
        assert!(std::time::Instant::now() < deadline, "no EGM feedback");
        std::thread::sleep(Duration::from_millis(5));
    }
    client
}

/// Follows the streamed move under way to its end: every sample handed over, and the report.
fn follow(client: &mut AbbClient) -> (Vec<MotionSample>, Result<MoveReport, AbbError>) {
    let mut samples = Vec::new();
    loop {
        match client.poll_motion(&mut |s| samples.push(s)) {
            Ok(MotionProgress::Moving) => std::thread::sleep(Duration::from_millis(2)),
            Ok(MotionProgress::Done(r)) => return (samples, Ok(r)),
            Err(e) => return (samples, Err(e)),
        }
    }
}

#[test]
fn egm_streams_the_pose_and_its_velocity_while_the_arm_moves() {
    let (c, port) = egm_sim();
    let mut client = egm_client(&c, port);
    client.stream_ready().expect("EGM is streaming");
    let start = client.tcp_pose().unwrap().pose.translation;
    client.start_linear(&target(), &motion()).unwrap();
    // One move at a time.
    let twice = client.start_linear(&target(), &motion()).unwrap_err();
    assert!(
        matches!(twice, AbbError::MoveSequence { under_way: true }),
        "{twice}"
    );
    let (samples, report) = follow(&mut client);
    let report = report.expect("the move settles");
    assert!(distance(report.reached.pose.translation, target().translation) < 2e-4);
    assert_eq!(data(&c, rapid::DONE), "1");
    // At 250 Hz of real time (the controller's clock runs 5×), stamps 20 ms apart on its clock,
    // each after the one before.
    let length = distance(start, target().translation);
    let expected_s = length / motion().speed;
    assert!(
        samples.len() as f64 > 0.5 * expected_s / 0.020,
        "{} samples for a {expected_s:.2} s move",
        samples.len()
    );
    assert!(
        samples
            .windows(2)
            .all(|w| w[1].controller_time > w[0].controller_time)
    );
    // The velocity is the path's: along the line to the target, at most the programmed speed,
    // reaching it on the way.
    let direction: Vec<f64> = (0..3)
        .map(|i| (target().translation[i] - start[i]) / length)
        .collect();
    let mut fastest: f64 = 0.0;
    for s in &samples {
        let v = &s.velocity[..3];
        let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        fastest = fastest.max(speed);
        let along: f64 = v.iter().zip(&direction).map(|(a, b)| a * b).sum();
        assert!((speed - along.abs()).abs() < 0.01 + 0.05 * speed, "{v:?}");
        assert!(speed < motion().speed * 1.1, "{speed} m/s");
    }
    assert!(fastest > 0.9 * motion().speed, "fastest {fastest} m/s");
    // Nothing to follow once it is over.
    let idle = client.poll_motion(&mut |_| {}).unwrap_err();
    assert!(
        matches!(idle, AbbError::MoveSequence { under_way: false }),
        "{idle}"
    );
}

#[test]
fn without_egm_a_streamed_move_is_refused_before_anything_is_sent() {
    let c = sim(RwsVersion::V1, None);
    let mut client = AbbClient::connect(config(&c)).unwrap();
    let e = client.stream_ready().unwrap_err();
    assert!(
        matches!(e, AbbError::NoPoseStream { configured: false }),
        "{e}"
    );
    assert_eq!(e.kind(), RobotFailureKind::Unsupported);
    let e = client.start_linear(&target(), &motion()).unwrap_err();
    assert!(
        matches!(e, AbbError::NoPoseStream { configured: false }),
        "{e}"
    );
    assert!(e.to_string().contains("egm_port"), "{e}");
    assert_eq!(data(&c, rapid::REQUEST), "0");
    // EGM configured, RAPID serving, but the module streams nothing (tsloc_egm FALSE).
    let (c, port) = egm_sim();
    c.with_state(|s| {
        s.data.insert("tsloc_egm".into(), "FALSE".into());
        s.egm_stream = None;
    });
    let mut config = config(&c);
    config.egm_port = Some(port);
    config.egm_bind = Some(std::net::Ipv4Addr::LOCALHOST.into());
    let mut client = AbbClient::connect(config).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let e = client.stream_ready().unwrap_err();
    assert!(
        matches!(e, AbbError::NoPoseStream { configured: true }),
        "{e}"
    );
    let e = client.start_linear(&target(), &motion()).unwrap_err();
    assert!(
        matches!(e, AbbError::NoPoseStream { configured: true }),
        "{e}"
    );
    assert_eq!(data(&c, rapid::REQUEST), "0");
}

#[test]
fn egm_that_stops_mid_move_stops_the_arm() {
    let (c, port) = egm_sim();
    let mut client = egm_client(&c, port);
    let far = Pose {
        translation: [0.2, -0.9, 0.5],
        ..target()
    };
    client.start_linear(&far, &motion()).unwrap();
    let mut samples = 0;
    while samples < 10 {
        match client.poll_motion(&mut |_| samples += 1).unwrap() {
            MotionProgress::Moving => std::thread::sleep(Duration::from_millis(2)),
            MotionProgress::Done(_) => panic!("the move ended before EGM stopped"),
        }
    }
    // The stream goes silent (the UdpUc link lost) while the arm is on its way.
    c.with_state(|s| s.egm_stream = None);
    c.with_state(|s| s.data.insert("tsloc_egm".into(), "FALSE".into()));
    let (_, report) = follow(&mut client);
    let e = report.unwrap_err();
    match &e {
        AbbError::StreamStopped {
            silent_ms, stop, ..
        } => {
            assert!(*silent_ms >= 200, "{silent_ms} ms");
            assert_eq!(stop.rapid_stopped, Ok(()), "{e}");
        }
        other => panic!("{other}"),
    }
    assert_eq!(e.kind(), RobotFailureKind::Link);
    assert!(!c.with_state(|s| s.running), "RAPID still runs");
    assert_ne!(data(&c, rapid::DONE), "1", "the move was not done");
}

#[test]
fn a_stop_ends_a_streamed_move_that_nobody_follows_any_more() {
    let (c, port) = egm_sim();
    let stop = StopRequest::default();
    let mut config = config(&c);
    config.egm_port = Some(port);
    config.egm_bind = Some(std::net::Ipv4Addr::LOCALHOST.into());
    config.stop = Some(stop.clone());
    let mut client = AbbClient::connect(config).unwrap();
    let far = Pose {
        translation: [0.2, -0.9, 0.5],
        ..target()
    };
    client.start_linear(&far, &motion()).unwrap();
    assert!(stop.motion_in_progress());
    for _ in 0..5 {
        assert_eq!(
            client.poll_motion(&mut |_| {}).unwrap(),
            MotionProgress::Moving
        );
    }
    // The follower failed elsewhere (the station, the journal) and stops the arm.
    client.stop().unwrap();
    assert!(!stop.motion_in_progress(), "the stop is still owed");
    assert!(!c.with_state(|s| s.running), "RAPID still runs");
    let idle = client.poll_motion(&mut |_| {}).unwrap_err();
    assert!(
        matches!(idle, AbbError::MoveSequence { under_way: false }),
        "{idle}"
    );
    // The next move is not refused as if one were under way.
    let next = client.start_linear(&target(), &motion());
    assert!(
        !matches!(next, Err(AbbError::MoveSequence { .. })),
        "{next:?}"
    );
}
