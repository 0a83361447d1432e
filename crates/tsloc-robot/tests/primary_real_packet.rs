//! The recorded URSim 5.8 UR5e ROBOT_STATE packet decodes to the values PROVENANCE.md states.

use std::path::PathBuf;

use tsloc_robot::primary::{PrimaryError, ROBOT_STATE, decode_robot_state, packet_header};

fn packet() -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/ur/ursim58-ur5e-primary-robot-state.bin");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn robot_state_matches_the_provenance() {
    let bytes = packet();
    assert_eq!(packet_header(&bytes).unwrap(), (1386, ROBOT_STATE));
    let s = decode_robot_state(&bytes).unwrap();
    assert_eq!(s.sub_packages, 13);
    let m = s.mode.unwrap();
    assert_eq!((m.robot_mode, m.control_mode), (7, 0));
    assert!(m.real_robot_connected && m.real_robot_enabled && m.power_on);
    assert!(
        !m.emergency_stopped && !m.protective_stopped && !m.program_running && !m.program_paused
    );
    assert!(close(m.target_speed_fraction, 0.97, 1e-12));
    assert_eq!(m.timestamp, 25_643_784_000);
    let expected_q = [-1.6007, -1.7271, -2.2030, -0.8080, 1.5951, -0.0310];
    for (j, q) in s.joints.unwrap().iter().zip(expected_q) {
        assert!(
            close(j.q_actual, q, 5e-5) && close(j.q_target, q, 5e-5),
            "{j:?}"
        );
        assert_eq!(j.mode, 253);
    }
    let c = s.cartesian.unwrap();
    let pose = [-0.14397, -0.43562, 0.20203, -0.001221, 3.116277, 0.038892];
    for (got, want) in c.tcp_pose.iter().zip(pose) {
        assert!(close(*got, want, 5e-6), "{got} vs {want}");
    }
    assert_eq!(c.tcp_offset, Some([0.0; 6]));
    let k = s.kinematics.unwrap();
    assert_eq!(k.checksum, [u32::MAX; 6]);
    assert_eq!(k.dh_theta, [0.0; 6]);
    let a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0];
    let d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996];
    // The provenance gives 1.570796327 rad: π/2 to 9 decimals.
    let half_pi = std::f64::consts::FRAC_PI_2;
    let alpha = [half_pi, 0.0, 0.0, half_pi, -half_pi, 0.0];
    for i in 0..6 {
        assert!(
            close(k.dh_a[i], a[i], 1e-9)
                && close(k.dh_d[i], d[i], 1e-9)
                && close(k.dh_alpha[i], alpha[i], 1e-9)
        );
    }
}

#[test]
fn truncated_and_corrupt_packets_are_typed_errors() {
    let bytes = packet();
    for cut in [0, 3, 4, 100, 1385] {
        assert!(decode_robot_state(&bytes[..cut]).is_err(), "cut {cut}");
    }
    let mut corrupt = bytes.clone();
    corrupt[5..9].copy_from_slice(&(-2i32).to_be_bytes());
    assert_eq!(
        decode_robot_state(&corrupt),
        Err(PrimaryError::BadSize { offset: 5 })
    );
    let mut short = bytes.clone();
    // ROBOT_MODE_DATA claims 20 bytes: shorter than its layout.
    short[5..9].copy_from_slice(&20i32.to_be_bytes());
    assert!(decode_robot_state(&short).is_err());
}
