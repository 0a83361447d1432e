//! Times moves of the UR client against the simulated controller at a given time scale.
use std::time::Instant;
use tsloc_robot::controller::{Motion, Pose, RobotController, Settle};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

fn main() {
    let scale: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200.0);
    let sim = SimUrController::start(SimUrConfig {
        time_scale: scale,
        ..Default::default()
    })
    .unwrap();
    let mut c = UrConfig::new(UrEndpoint {
        host: "127.0.0.1".into(),
        rtde_port: sim.rtde_port(),
        primary_port: sim.primary_port(),
    });
    c.frequency = 500.0;
    c.envelope = SafetyEnvelope {
        reach_centre: [0.0, 0.0, 1.0],
        reach_radius: 2.6,
        min_z: 0.0,
        max_speed: 1.5,
        max_acceleration: 3.0,
    };
    let mut ur = UrClient::connect(c).unwrap();
    let m = Motion {
        speed: 1.5,
        acceleration: 3.0,
        settle: Settle::default(),
    };
    for i in 0..10 {
        let y = if i % 2 == 0 { 2.4 } else { -2.4 };
        let t = Instant::now();
        ur.move_linear(
            &Pose {
                translation: [0.5, y, 1.0],
                rotation: [0.0, 0.0, 1.0, 0.0],
            },
            &m,
        )
        .unwrap();
        println!(
            "move {i}: {:.1} ms {:?}",
            t.elapsed().as_secs_f64() * 1e3,
            ur.statistics()
        );
    }
}
