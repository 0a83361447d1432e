//! The recorded UR session in fixtures/: a tsloc client connecting to the simulated controller
//! and making one move, captured byte for byte through a loopback proxy. The golden test decodes
//! the committed streams; `TSLOC_WRITE_FIXTURES=1` records them anew.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use tsloc_robot::controller::{Motion, Pose, RobotController, Settle};
use tsloc_robot::primary::{
    PROGRAM_STARTED, PROGRAM_STOPPED, ROBOT_MESSAGE, ROBOT_STATE, RobotMessage,
    decode_robot_message, decode_robot_state, split_packet,
};
use tsloc_robot::rtde::{Reply, Request, decode_reply, decode_request};
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint};
use tsloc_robot::ur::recipe::{INPUT_NAMES, OUTPUT_NAMES, OUTPUT_TYPES, UrSample};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

const FILES: [&str; 4] = [
    "ur-sim-rtde-client.bin",
    "ur-sim-rtde-controller.bin",
    "ur-sim-primary-client.bin",
    "ur-sim-primary-controller.bin",
];

/// Forwards one connection to `to`, appending each direction to its buffer.
fn proxy(to: u16, up: Arc<Mutex<Vec<u8>>>, down: Arc<Mutex<Vec<u8>>>) -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let (client, _) = listener.accept().unwrap();
        let server = TcpStream::connect(("127.0.0.1", to)).unwrap();
        let pump = |mut from: TcpStream, mut to: TcpStream, log: Arc<Mutex<Vec<u8>>>| {
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = from.read(&mut buf) {
                    if n == 0 || to.write_all(&buf[..n]).is_err() {
                        break;
                    }
                    log.lock().unwrap().extend_from_slice(&buf[..n]);
                }
                let _ = to.shutdown(std::net::Shutdown::Both);
            })
        };
        pump(client.try_clone().unwrap(), server.try_clone().unwrap(), up);
        pump(server, client, down);
    });
    port
}

fn record() {
    use tsloc_sim::ur::{SimUrConfig, SimUrController};
    let sim = SimUrController::start(SimUrConfig::default()).unwrap();
    let logs: Vec<Arc<Mutex<Vec<u8>>>> = (0..4).map(|_| Arc::default()).collect();
    let rtde = proxy(sim.rtde_port(), logs[0].clone(), logs[1].clone());
    let primary = proxy(sim.primary_port(), logs[2].clone(), logs[3].clone());
    {
        let mut ur = UrClient::connect(UrConfig::new(UrEndpoint {
            host: "127.0.0.1".into(),
            rtde_port: rtde,
            primary_port: primary,
        }))
        .unwrap();
        let target = Pose {
            translation: [0.05, -0.45, 0.35],
            rotation: [0.0, 0.0, 1.0, 0.0],
        };
        let motion = Motion {
            speed: 0.25,
            acceleration: 1.2,
            settle: Settle {
                dwell_ms: 100,
                samples: 5,
                ..Settle::default()
            },
        };
        ur.move_linear(&target, &motion).unwrap();
    }
    std::thread::sleep(std::time::Duration::from_millis(100));
    for (name, log) in FILES.iter().zip(&logs) {
        std::fs::write(fixture(name), &*log.lock().unwrap()).unwrap();
    }
}

#[test]
fn the_recorded_session_decodes_completely() {
    if std::env::var_os("TSLOC_WRITE_FIXTURES").is_some() {
        record();
    }
    let [rtde_up, rtde_down, primary_up, primary_down] =
        FILES.map(|f| std::fs::read(fixture(f)).unwrap_or_else(|e| panic!("{f}: {e}")));

    // Client → controller, RTDE: V 2, v, O at 125 Hz with the recipe, I with the claim, S.
    let mut requests = Vec::new();
    let mut rest = &rtde_up[..];
    while !rest.is_empty() {
        let (r, tail) = decode_request(rest, 2).unwrap();
        requests.push(format!("{r:?}"));
        rest = tail;
    }
    assert_eq!(requests.len(), 5, "{requests:?}");
    assert_eq!(
        requests[0],
        format!("{:?}", Request::ProtocolVersion { version: 2 })
    );
    assert_eq!(
        requests[2],
        format!(
            "{:?}",
            Request::SetupOutputs {
                frequency: Some(125.0),
                names: OUTPUT_NAMES
            }
        )
    );
    assert_eq!(
        requests[3],
        format!("{:?}", Request::SetupInputs { names: INPUT_NAMES })
    );

    // Controller → client, RTDE: four replies, then data packages of the recipe.
    let mut rest = &rtde_down[..];
    let mut replies = Vec::new();
    let mut samples = Vec::new();
    while !rest.is_empty() {
        let Ok((reply, tail)) = decode_reply(rest) else {
            break; // the capture may end inside the last package
        };
        match reply {
            Reply::Data { values, .. } => {
                samples.push(UrSample::decode(OUTPUT_TYPES, values).unwrap())
            }
            other => replies.push(other),
        }
        rest = tail;
    }
    assert_eq!(replies[0], Reply::ProtocolVersion { accepted: true });
    assert_eq!(
        replies[1],
        Reply::UrControlVersion {
            major: 5,
            minor: 8,
            bugfix: 0,
            build: 0
        }
    );
    assert!(matches!(
        replies[2],
        Reply::Setup {
            outputs: true,
            types: OUTPUT_TYPES,
            ..
        }
    ));
    assert!(matches!(
        replies[3],
        Reply::Setup {
            outputs: false,
            types: "INT32",
            ..
        }
    ));
    assert!(samples.len() > 30, "{} samples", samples.len());
    assert!(samples.windows(2).all(|w| w[1].timestamp > w[0].timestamp));
    assert!(samples.iter().any(|s| s.program_running()));
    let last = samples.last().unwrap();
    assert!((last.actual_tcp_pose[0] - 0.05).abs() < 2e-4 && !last.program_running());

    // Client → controller, primary: the one program.
    let script = String::from_utf8(primary_up).unwrap();
    assert!(
        script.starts_with("def tsloc_move_0():\n  movel(p[0.050000,-0.450000,0.350000,"),
        "{script}"
    );
    assert!(script.ends_with("a=1.2000, v=0.2500)\nend\n"));

    // Controller → client, primary: robot state at 10 Hz and the program's start and stop.
    let mut rest = &primary_down[..];
    let (mut states, mut keys) = (0, Vec::new());
    while let Ok(Some((packet, tail))) = split_packet(rest) {
        match packet[4] {
            ROBOT_STATE => {
                decode_robot_state(packet).unwrap();
                states += 1;
            }
            ROBOT_MESSAGE => {
                if let (_, _, RobotMessage::Key { title, text, .. }) =
                    decode_robot_message(packet).unwrap()
                {
                    keys.push((title.to_string(), text.to_string()));
                }
            }
            other => panic!("unexpected packet type {other}"),
        }
        rest = tail;
    }
    assert!(states >= 2, "{states}");
    let name = "tsloc_move_0".to_string();
    assert_eq!(
        keys,
        [
            (PROGRAM_STARTED.to_string(), name.clone()),
            (PROGRAM_STOPPED.to_string(), name)
        ]
    );
}
