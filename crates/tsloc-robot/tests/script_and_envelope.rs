//! URScript move programs, the rotation conversions, and the safety envelope.

use tsloc_robot::envelope::{EnvelopeError, SafetyEnvelope};
use tsloc_robot::ur::script::{
    move_program, program_name, quaternion_to_rotation_vector, rotation_vector_to_quaternion,
};

#[test]
fn move_program_is_a_named_movel_in_metres_and_rotation_vectors() {
    let mut buf = [0u8; 256];
    // 180° about y: the rotation vector (0, π, 0).
    let n = move_program(
        7,
        [0.1, -0.4, 0.3],
        [0.0, 0.0, 1.0, 0.0],
        0.1,
        0.5,
        &mut buf,
    )
    .unwrap();
    assert_eq!(
        std::str::from_utf8(&buf[..n]).unwrap(),
        "def tsloc_move_7():\n  movel(p[0.100000,-0.400000,0.300000,0.0000000,3.1415927,0.0000000], a=0.5000, v=0.1000)\nend\n"
    );
    let mut name = heapless::String::<32>::new();
    assert_eq!(program_name(7, &mut name), "tsloc_move_7");
    assert!(
        move_program(
            1,
            [f64::NAN, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            0.1,
            0.5,
            &mut buf
        )
        .is_err()
    );
    assert!(move_program(1, [0.0; 3], [0.0; 4], 0.1, 0.5, &mut buf).is_err());
    assert!(move_program(1, [0.0; 3], [1.0, 0.0, 0.0, 0.0], 0.0, 0.5, &mut buf).is_err());
    assert!(move_program(1, [0.0; 3], [1.0, 0.0, 0.0, 0.0], 0.1, 0.5, &mut [0u8; 10]).is_err());
}

#[test]
fn rotation_conversions_round_trip() {
    // The recorded UR5e TCP rotation vector (PROVENANCE.md).
    let r = [-0.001221, 3.116277, 0.038892];
    let q = rotation_vector_to_quaternion(r);
    assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12);
    let back = quaternion_to_rotation_vector(q).unwrap();
    for (a, b) in back.iter().zip(r) {
        assert!((a - b).abs() < 1e-12, "{back:?}");
    }
    // −q is the same rotation.
    let back = quaternion_to_rotation_vector(q.map(|c| -c)).unwrap();
    assert!((back[1] - r[1]).abs() < 1e-12);
    assert_eq!(
        quaternion_to_rotation_vector([1.0, 0.0, 0.0, 0.0]),
        Some([0.0, 0.0, 0.0])
    );
}

#[test]
fn the_envelope_refuses_with_the_reason() {
    let e = SafetyEnvelope::default();
    assert_eq!(e.check([0.3, -0.4, 0.2], 0.1, 0.5), Ok(()));
    assert!(matches!(
        e.check([0.9, 0.0, 0.2], 0.1, 0.5),
        Err(EnvelopeError::OutOfReach { .. })
    ));
    assert!(matches!(
        e.check([0.3, 0.0, -0.1], 0.1, 0.5),
        Err(EnvelopeError::TooLow { .. })
    ));
    assert!(matches!(
        e.check([0.3, 0.0, 0.2], 0.5, 0.5),
        Err(EnvelopeError::Speed { .. })
    ));
    assert!(matches!(
        e.check([0.3, 0.0, 0.2], -0.1, 0.5),
        Err(EnvelopeError::Speed { .. })
    ));
    assert!(matches!(
        e.check([0.3, 0.0, 0.2], 0.1, 3.0),
        Err(EnvelopeError::Acceleration { .. })
    ));
    assert_eq!(
        e.check([f64::NAN, 0.0, 0.2], 0.1, 0.5),
        Err(EnvelopeError::NotFinite)
    );
    let msg = e.check([0.9, 0.0, 0.2], 0.1, 0.5).unwrap_err().to_string();
    assert_eq!(
        msg,
        "target 0.922 m from the arm base is outside the 0.850 m reach"
    );
}

#[test]
fn settle_statistics_average_translation_and_sign_aligned_quaternions() {
    use tsloc_robot::controller::{Pose, settle_statistics};
    let q = rotation_vector_to_quaternion([0.0, 0.0, 0.3]);
    // q ∘ (a rad about the TCP's x axis).
    let mul = |a: [f64; 4], b: [f64; 4]| {
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    };
    let tilt = |a: f64| mul(q, rotation_vector_to_quaternion([a, 0.0, 0.0]));
    let samples = [
        Pose {
            translation: [1.0, 2.0, 3.0],
            rotation: q,
        },
        // The same rotation with the opposite sign must not cancel.
        Pose {
            translation: [1.002, 2.0, 3.0],
            rotation: q.map(|c| -c),
        },
        Pose {
            translation: [1.001, 2.0, 3.0],
            rotation: tilt(0.002),
        },
        Pose {
            translation: [0.999, 2.0, 3.0],
            rotation: tilt(-0.002),
        },
    ];
    let (mean, spread) = settle_statistics(&samples).unwrap();
    assert!((mean.translation[0] - 1.0005).abs() < 1e-12);
    let r = quaternion_to_rotation_vector(mean.rotation).unwrap();
    assert!((r[2] - 0.3).abs() < 1e-6 && r[0].abs() < 1e-9, "{r:?}");
    // x: samples 0, 2, 1, −1 mm about 0.5 mm → σ = √(1.25e-6) m.
    assert!((spread[0] - 1.25e-6f64.sqrt()).abs() < 1e-9, "{spread:?}");
    assert_eq!((spread[1], spread[2]), (0.0, 0.0));
    // Rotation about x: 0, 0, ±2 mrad → σ = √2 mrad (to first order).
    assert!((spread[3] - 0.002 / 2f64.sqrt()).abs() < 1e-6, "{spread:?}");
    assert!(spread[4] < 1e-9 && spread[5] < 1e-9, "{spread:?}");
    assert!(settle_statistics(&[]).is_none());
}
