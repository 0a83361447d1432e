//! The safety envelope cannot be opened: for any envelope limits and any move — NaN, ±∞,
//! negative, huge and ordinary values alike — a program is written only when every limit is
//! valid, and then its target, speed and acceleration (read back from the program text) lie
//! inside the envelope.

use proptest::prelude::*;
use tsloc_robot::controller::{Motion, Pose, Settle};
use tsloc_robot::envelope::{
    EnvelopeError, MAX_ACCELERATION, MAX_REACH, MAX_SPEED, SafetyEnvelope,
};
use tsloc_robot::ur::prepare_move;

/// Any f64 a user could type or a file could hold, weighted towards the hostile ones and the
/// boundaries.
fn hostile() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(1e300),
        Just(-1e300),
        Just(MAX_SPEED),
        Just(MAX_REACH),
        -5.0..5.0f64,
        -20.0..20.0f64,
        0.0..2.5f64,
        any::<f64>(),
    ]
}

/// Mostly a plausible value in `range`, sometimes a hostile one: so that both accepted and
/// refused moves are drawn often.
fn mostly(range: std::ops::Range<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![4 => range, 1 => hostile()]
}

/// The numbers of `movel(p[x,y,z,rx,ry,rz], a=A, v=V)`.
fn program_numbers(script: &str) -> ([f64; 3], f64, f64) {
    let inside = script
        .split("movel(p[")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .expect("a movel");
    let (pose, rest) = inside.split_once(']').expect("pose list");
    let p: Vec<f64> = pose.split(',').map(|v| v.parse().unwrap()).collect();
    let a: f64 = rest
        .split("a=")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .unwrap()
        .parse()
        .unwrap();
    let v: f64 = rest.split("v=").nth(1).unwrap().trim().parse().unwrap();
    ([p[0], p[1], p[2]], a, v)
}

/// Moves the property test accepted (it asserts some were, or it proves nothing).
static ACCEPTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[test]
fn no_program_leaves_the_envelope_and_many_are_accepted() {
    no_program_leaves_the_envelope();
    let accepted = ACCEPTED.load(std::sync::atomic::Ordering::Relaxed);
    eprintln!("accepted {accepted} of 4000 drawn moves");
    assert!(accepted > 50, "{accepted}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    fn no_program_leaves_the_envelope(
        centre in [mostly(-0.2..0.2), mostly(-0.2..0.2), mostly(-0.2..1.2)],
        radius in mostly(0.5..2.0),
        min_z in mostly(-0.5..0.5),
        max_speed in mostly(0.01..1.0),
        max_acceleration in mostly(0.1..3.0),
        target in [mostly(-0.6..0.6), mostly(-0.6..0.6), mostly(-0.2..1.2)],
        speed in mostly(0.0..0.6),
        acceleration in mostly(0.0..3.0),
    ) {
        ACCEPTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let envelope = SafetyEnvelope {
            reach_centre: centre,
            reach_radius: radius,
            min_z,
            max_speed,
            max_acceleration,
        };
        let pose = Pose { translation: target, rotation: [0.0, 0.0, 1.0, 0.0] };
        let motion = Motion { speed, acceleration, settle: Settle::default() };
        match prepare_move(&envelope, 3, &pose, &motion) {
            Ok(prepared) => {
                prop_assert!(envelope.validate().is_ok());
                prop_assert!(radius > 0.0 && radius <= MAX_REACH);
                prop_assert!(max_speed > 0.0 && max_speed <= MAX_SPEED);
                prop_assert!(max_acceleration > 0.0 && max_acceleration <= MAX_ACCELERATION);
                let (p, a, v) = program_numbers(&prepared.script);
                let d = (0..3).map(|k| (p[k] - centre[k]).powi(2)).sum::<f64>().sqrt();
                prop_assert!(d <= radius + 1e-12, "{d} > {radius}: {}", prepared.script);
                prop_assert!(p[2] >= min_z - 1e-12, "{} < {min_z}", p[2]);
                prop_assert!(v > 0.0 && v <= max_speed + 1e-12, "v {v} vs {max_speed}");
                prop_assert!(a > 0.0 && a <= max_acceleration + 1e-12, "a {a} vs {max_acceleration}");
            }
            // Refused: nothing to send, whatever the reason.
            Err(_) => {
                ACCEPTED.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
            }
        }
    }
}

#[test]
fn an_invalid_envelope_refuses_even_a_harmless_move() {
    let harmless = Pose {
        translation: [0.3, 0.0, 0.2],
        rotation: [0.0, 0.0, 1.0, 0.0],
    };
    let motion = Motion {
        speed: 0.1,
        acceleration: 0.5,
        settle: Settle::default(),
    };
    for (name, e) in [
        (
            "reach NaN",
            SafetyEnvelope {
                reach_radius: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "floor NaN",
            SafetyEnvelope {
                min_z: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "speed ∞",
            SafetyEnvelope {
                max_speed: f64::INFINITY,
                ..Default::default()
            },
        ),
        (
            "speed 50",
            SafetyEnvelope {
                max_speed: 50.0,
                ..Default::default()
            },
        ),
        (
            "acceleration 1e6",
            SafetyEnvelope {
                max_acceleration: 1e6,
                ..Default::default()
            },
        ),
        (
            "reach −1",
            SafetyEnvelope {
                reach_radius: -1.0,
                ..Default::default()
            },
        ),
        (
            "floor above reach",
            SafetyEnvelope {
                min_z: 2.0,
                ..Default::default()
            },
        ),
    ] {
        let err = prepare_move(&e, 0, &harmless, &motion).unwrap_err();
        let text = err.to_string();
        assert!(
            matches!(
                err,
                tsloc_robot::ur::prepare::PrepareError::Envelope(
                    EnvelopeError::InvalidLimit { .. } | EnvelopeError::Empty { .. }
                )
            ),
            "{name}: {text}"
        );
        assert!(text.contains("envelope"), "{name}: {text}");
    }
}

#[test]
fn a_value_rounded_into_the_program_is_checked_as_sent() {
    // A speed limit with more decimals than the program prints: the speed that would print
    // above it is refused, not sent.
    let e = SafetyEnvelope {
        max_speed: 0.123_456,
        ..Default::default()
    };
    let pose = Pose {
        translation: [0.3, 0.0, 0.2],
        rotation: [0.0, 0.0, 1.0, 0.0],
    };
    let motion = Motion {
        speed: 0.123_456,
        acceleration: 0.5,
        settle: Settle::default(),
    };
    assert!(prepare_move(&e, 0, &pose, &motion).is_err());
    let motion = Motion {
        speed: 0.1234,
        ..motion
    };
    assert!(prepare_move(&e, 0, &pose, &motion).is_ok());
}
