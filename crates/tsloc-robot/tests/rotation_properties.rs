//! Rotation vector ↔ quaternion at the UR adapter boundary, over all angles up to π.

use proptest::prelude::*;
use tsloc_robot::ur::script::{quaternion_to_rotation_vector, rotation_vector_to_quaternion};

fn same_rotation(a: [f64; 4], b: [f64; 4]) -> f64 {
    // |⟨a, b⟩| = cos(half the angle between them); 1 for the same rotation (q ≡ −q).
    1.0 - a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().abs()
}

fn axis(theta: f64, phi: f64) -> [f64; 3] {
    [phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos()]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn rotation_vector_round_trips(theta in 0.0..std::f64::consts::TAU, phi in 0.0..std::f64::consts::PI,
                                   angle in 0.0..std::f64::consts::PI) {
        let r = axis(theta, phi).map(|c| c * angle);
        let q = rotation_vector_to_quaternion(r);
        prop_assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12);
        let back = quaternion_to_rotation_vector(q).unwrap();
        for (a, b) in back.iter().zip(r) {
            prop_assert!((a - b).abs() < 1e-9, "{r:?} -> {back:?}");
        }
    }

    #[test]
    fn angles_near_pi_keep_the_rotation(theta in 0.0..std::f64::consts::TAU, phi in 0.0..std::f64::consts::PI,
                                        k in 0u32..15) {
        // π − 10⁻ᵏ down to π − 1e-14, and exactly π: the vector may flip to the opposite axis
        // at π (the same rotation), but the rotation must not change.
        let angle = std::f64::consts::PI - if k == 14 { 0.0 } else { 10f64.powi(-(k as i32)) };
        let r = axis(theta, phi).map(|c| c * angle);
        let q = rotation_vector_to_quaternion(r);
        let back = quaternion_to_rotation_vector(q).unwrap();
        let norm = back.iter().map(|c| c * c).sum::<f64>().sqrt();
        prop_assert!(norm <= std::f64::consts::PI + 1e-12, "angle {norm} > π");
        prop_assert!(same_rotation(q, rotation_vector_to_quaternion(back)) < 1e-12);
    }

    #[test]
    fn quaternion_round_trips_up_to_sign(w in -1.0f64..1.0, x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
        let n = (w * w + x * x + y * y + z * z).sqrt();
        prop_assume!(n > 1e-3);
        let q = [w / n, x / n, y / n, z / n];
        let r = quaternion_to_rotation_vector(q).unwrap();
        prop_assert!(same_rotation(q, rotation_vector_to_quaternion(r)) < 1e-12);
    }
}
