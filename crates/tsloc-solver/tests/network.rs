//! The session-wide network adjustment: a known answer (one setup and one stop is the
//! registration), exact recovery from rough approximations, invariance to the order of the
//! observations, a blunder on a tie point found, and a seeded Monte Carlo against the
//! a-priori covariance (efficiency and NEES).

use tsloc_sim::SimRng;
use tsloc_sim::measure::observe;
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::network::{
    Network, NetworkConfig, NetworkObservation, NetworkTarget, SetupApproximation, adjust,
};
use tsloc_solver::so3::log;
use tsloc_solver::{InstrumentModel, Method, NoiseModel, Pose, SolverConfig, solve};

const ROBOT_SIGMA: f64 = 0.5e-3;
const TIE_SIGMA: f64 = 0.3e-3;
const CONFIG_SIGMA: f64 = 1.0e-3;

fn yaw(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a)
}

/// A three-setup, three-stop session along a wall, Procedure A's order: setup s sees stop s − 1
/// (the robot has not moved yet) and stop s, and all three tie points.
struct Session {
    setups: Vec<(Rotation3<f64>, Vector3<f64>)>,
    stops: Vec<(Rotation3<f64>, Vector3<f64>)>,
    ties: Vec<Vector3<f64>>,
    points: Vec<Vector3<f64>>,
    pairs: Vec<(usize, usize)>,
}

fn session() -> Session {
    Session {
        setups: vec![
            (yaw(0.0), Vector3::zeros()),
            (yaw(0.7), Vector3::new(12.0, 3.0, 0.2)),
            (yaw(-0.4), Vector3::new(24.0, -2.0, -0.1)),
        ],
        stops: vec![
            (yaw(0.3), Vector3::new(6.0, 8.0, -1.5)),
            (yaw(0.1), Vector3::new(14.0, 9.0, -1.5)),
            (yaw(-0.2), Vector3::new(22.0, 8.0, -1.5)),
        ],
        ties: vec![
            Vector3::new(10.0, 14.0, 0.5),
            Vector3::new(18.0, -6.0, 1.0),
            Vector3::new(5.0, -8.0, 0.0),
        ],
        points: (0..6)
            .map(|j| {
                let phi = j as f64 * std::f64::consts::TAU / 6.0;
                Vector3::new(0.6 * phi.cos(), 0.6 * phi.sin(), 0.5 + 0.3 * (j % 3) as f64)
            })
            .collect(),
        pairs: vec![(0, 0), (1, 0), (1, 1), (2, 1), (2, 2)],
    }
}

fn noise() -> NoiseModel {
    NoiseModel::new(InstrumentModel::POS150, 0.0)
}

fn config() -> NetworkConfig {
    NetworkConfig::new(noise(), CONFIG_SIGMA)
}

/// The measurements of `s`, with noise from `rng` (none without), the arm configurations' errors
/// `errors` (point j is always in configuration j).
fn measure(
    s: &Session,
    errors: &[Vector3<f64>],
    rng: Option<&mut SimRng>,
) -> Vec<NetworkObservation> {
    let mut rng = rng;
    let mut out = Vec::new();
    let mut look = |setup: usize, x: Vector3<f64>, sigma: f64, target: NetworkTarget| {
        let (r, t) = s.setups[setup];
        let local = r.inverse() * (x - t);
        let polar = match rng.as_deref_mut() {
            Some(rng) => observe(
                &local,
                &NoiseModel::new(InstrumentModel::POS150, sigma),
                rng,
            ),
            None => tsloc_solver::PolarObservation::from_cartesian(&local),
        }
        .unwrap();
        out.push(NetworkObservation {
            setup,
            target,
            polar,
            target_sigma: sigma,
        });
    };
    for &(setup, stop) in &s.pairs {
        let (q, b) = s.stops[stop];
        for (j, p) in s.points.iter().enumerate() {
            let x = q * (p + errors[j]) + b;
            let target = NetworkTarget::Robot {
                stop,
                configuration: Some(j),
                point: *p,
            };
            look(setup, x, ROBOT_SIGMA, target);
        }
    }
    for setup in 0..s.setups.len() {
        for (m, z) in s.ties.iter().enumerate() {
            look(setup, *z, TIE_SIGMA, NetworkTarget::Tie(m));
        }
    }
    out
}

/// The network with approximations `shift` metres and `turn` radians off the truth.
fn network(s: &Session, observations: Vec<NetworkObservation>, shift: f64, turn: f64) -> Network {
    let off = Vector3::new(shift, -shift, 0.5 * shift);
    Network {
        setups: s
            .setups
            .iter()
            .enumerate()
            .map(|(i, (r, t))| {
                let (r, t) = if i == 0 {
                    (*r, *t)
                } else {
                    (yaw(turn) * r, t + off)
                };
                SetupApproximation {
                    pose: Pose::new(r, t),
                    levelled: true,
                }
            })
            .collect(),
        stops: s
            .stops
            .iter()
            .map(|(q, b)| Pose::new(yaw(-turn) * q, b - off))
            .collect(),
        ties: s.ties.iter().map(|z| z + off).collect(),
        configurations: s.points.len(),
        observations,
    }
}

#[test]
fn one_setup_and_one_stop_is_the_registration() {
    let s = session();
    let mut rng = SimRng::new(11);
    let (q, b) = s.stops[0];
    let mut observations = Vec::new();
    let mut pairs = Vec::new();
    for p in &s.points {
        let polar = observe(
            &(q * p + b),
            &NoiseModel::new(InstrumentModel::POS150, ROBOT_SIGMA),
            &mut rng,
        )
        .unwrap();
        observations.push(NetworkObservation {
            setup: 0,
            target: NetworkTarget::Robot {
                stop: 0,
                configuration: None,
                point: *p,
            },
            polar,
            target_sigma: ROBOT_SIGMA,
        });
        pairs.push(tsloc_solver::PointPair::polar(*p, polar));
    }
    let net = Network {
        setups: vec![SetupApproximation {
            pose: Pose::identity(),
            levelled: true,
        }],
        stops: vec![Pose::new(yaw(0.25), b + Vector3::new(0.05, 0.05, 0.0))],
        ties: Vec::new(),
        configurations: 0,
        observations,
    };
    let adjusted = adjust(&net, &config()).unwrap();
    let mut registration_config =
        SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, ROBOT_SIGMA));
    registration_config.reject_blunders = false;
    let registration = solve(&pairs, Method::Ml, &registration_config).unwrap();
    let (a, r) = (&adjusted.stops[0], &registration.pose);
    assert!((a.pose.translation() - r.pose.translation()).norm() < 1e-9);
    assert!(log(&(a.pose.rotation() * r.pose.rotation().inverse())).norm() < 1e-10);
    let scale = r.covariance.abs().max();
    assert!((a.covariance - r.covariance).abs().max() < 1e-6 * scale);
    assert!((adjusted.fit.chi2 - registration.fit.chi2).abs() < 1e-6);
    assert_eq!(adjusted.fit.dof, registration.fit.dof);
}

#[test]
fn exact_measurements_are_recovered_from_rough_approximations() {
    let s = session();
    let errors = vec![Vector3::zeros(); s.points.len()];
    let net = network(&s, measure(&s, &errors, None), 0.05, 0.02);
    let adjusted = adjust(&net, &config()).unwrap();
    for (est, (r, t)) in adjusted.setups.iter().zip(&s.setups) {
        assert!((est.pose.translation() - t).norm() < 1e-7);
        assert!(log(&(est.pose.rotation() * r.inverse())).norm() < 1e-9);
    }
    for (est, (q, b)) in adjusted.stops.iter().zip(&s.stops) {
        assert!((est.pose.translation() - b).norm() < 1e-7);
        assert!(log(&(est.pose.rotation() * q.inverse())).norm() < 1e-9);
    }
    for ((z, _), truth) in adjusted.ties.iter().zip(&s.ties) {
        assert!((z - truth).norm() < 1e-7);
    }
    assert!(adjusted.fit.chi2 < 1e-8, "{}", adjusted.fit.chi2);
    // The predicted error at a target 8 m along the wall from the last stop: what the stop's
    // covariance propagates, and finite.
    let (y, cov) = adjusted.target(2, &Vector3::new(0.0, 8.0, 1.0)).unwrap();
    let (q, b) = s.stops[2];
    assert!((y - (q * Vector3::new(0.0, 8.0, 1.0) + b)).norm() < 1e-7);
    assert!(cov.trace() > 0.0 && cov.trace().is_finite());
    assert!(adjusted.target(3, &Vector3::zeros()).is_none());
    // 5 stop sightings × 6 points + 3 setups × 3 ties, plus 6 configuration priors, all × 3;
    // unknowns: 2 levelled setups × 4 + 3 stops × 6 + 3 ties × 3 + 6 configurations × 3.
    assert_eq!(adjusted.fit.dof, 3 * (30 + 9 + 6) - (8 + 18 + 9 + 18));
}

#[test]
fn the_order_of_the_observations_does_not_matter() {
    let s = session();
    let mut rng = SimRng::new(5);
    let errors: Vec<_> = (0..s.points.len())
        .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()) * CONFIG_SIGMA)
        .collect();
    let observations = measure(&s, &errors, Some(&mut rng));
    let forward = adjust(&network(&s, observations.clone(), 0.02, 0.01), &config()).unwrap();
    let mut shuffled = observations;
    shuffled.reverse();
    shuffled.rotate_left(7);
    let other = adjust(&network(&s, shuffled, 0.02, 0.01), &config()).unwrap();
    for (a, b) in forward.stops.iter().zip(&other.stops) {
        assert!((a.pose.translation() - b.pose.translation()).norm() < 1e-9);
        assert!((a.covariance - b.covariance).abs().max() < 1e-12);
    }
    assert!((forward.fit.chi2 - other.fit.chi2).abs() < 1e-6);
}

#[test]
fn a_blunder_on_a_tie_point_is_found_and_removed() {
    let s = session();
    let mut rng = SimRng::new(8);
    let errors = vec![Vector3::zeros(); s.points.len()];
    let mut observations = measure(&s, &errors, Some(&mut rng));
    // The wrong prism: 25 mm on one tie sighting from the second setup.
    let index = observations
        .iter()
        .position(|o| o.setup == 1 && o.target == NetworkTarget::Tie(1))
        .unwrap();
    observations[index].polar.sd += 0.025;
    let adjusted = adjust(&network(&s, observations, 0.02, 0.01), &config()).unwrap();
    let rejected: Vec<usize> = adjusted
        .residuals
        .iter()
        .enumerate()
        .filter(|(_, r)| r.rejected)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(rejected, vec![index]);
    assert!(adjusted.fit.passed, "{:?}", adjusted.fit);
    let (z, _) = adjusted.ties[1];
    assert!((z - s.ties[1]).norm() < 0.005, "{}", (z - s.ties[1]).norm());
}

#[test]
fn the_adjustment_is_efficient_and_its_covariance_honest() {
    // Seeded Monte Carlo: configuration errors drawn from their prior, the instrument's and the
    // targets' noise; the last stop's pose error against its a-priori covariance.
    let s = session();
    let mut rng = SimRng::new(2024);
    let trials = 2000;
    let (q, b) = s.stops[2];
    let (mut nees, mut mc_t, mut predicted_t) = (0.0, 0.0, 0.0);
    for _ in 0..trials {
        let errors: Vec<_> = (0..s.points.len())
            .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()) * CONFIG_SIGMA)
            .collect();
        let observations = measure(&s, &errors, Some(&mut rng));
        let mut cfg = config();
        cfg.reject_blunders = false;
        let adjusted = adjust(&network(&s, observations, 0.02, 0.01), &cfg).unwrap();
        let stop = &adjusted.stops[2];
        let d_theta = log(&(stop.pose.rotation() * q.inverse()));
        let d_t = stop.pose.translation() - b;
        let e = tsloc_solver::nalgebra::Vector6::new(
            d_theta.x, d_theta.y, d_theta.z, d_t.x, d_t.y, d_t.z,
        );
        nees += (e.transpose() * stop.covariance.try_inverse().unwrap() * e)[0];
        mc_t += d_t.norm_squared();
        predicted_t += stop.covariance.fixed_view::<3, 3>(3, 3).trace();
    }
    let nees = nees / trials as f64;
    let efficiency = mc_t / predicted_t;
    eprintln!("network, last stop: NEES {nees:.3}, efficiency {efficiency:.3}");
    assert!((5.7..=6.3).contains(&nees), "NEES {nees}");
    assert!(
        (0.95..=1.05).contains(&efficiency),
        "efficiency {efficiency}"
    );
}

#[test]
fn one_tie_sighting_is_its_polar_point_with_the_covariance_worked_out_by_hand() {
    // The datum 1, 2, 3 m from the site origin, its Hz zero (station +y) along site −x. One
    // sighting: Hz 0, V 90°, 20 m — the tie is 20 m along station +y, i.e. at (−19, 2, 3).
    let datum = Pose::new(
        yaw(std::f64::consts::FRAC_PI_2),
        Vector3::new(1.0, 2.0, 3.0),
    );
    let polar = tsloc_solver::PolarObservation::new(0.0, std::f64::consts::FRAC_PI_2, 20.0);
    let net = Network {
        setups: vec![SetupApproximation {
            pose: datum,
            levelled: true,
        }],
        stops: Vec::new(),
        ties: vec![Vector3::new(-18.9, 2.1, 3.0)],
        configurations: 0,
        observations: vec![NetworkObservation {
            setup: 0,
            target: NetworkTarget::Tie(0),
            polar,
            target_sigma: 1e-3,
        }],
    };
    let adjusted = adjust(&net, &config()).unwrap();
    let (x, c) = adjusted.ties[0];
    assert!((x - Vector3::new(-19.0, 2.0, 3.0)).norm() < 1e-9, "{x}");
    // By hand (POS 150): along the line σρ = 2 mm + 2 ppm × 20 m = 2.04 mm; across it, both
    // ways, 20 m × 5″ = 0.4848 mm; the tie's own 1 mm on every axis. The line is site −x.
    let across: f64 = 20.0 * 5.0 / 206_264.806_247;
    let expected = [
        2.04e-3f64.powi(2) + 1e-6,
        across.powi(2) + 1e-6,
        across.powi(2) + 1e-6,
    ];
    for (i, e) in expected.iter().enumerate() {
        assert!(
            (c[(i, i)] - e).abs() < 1e-12,
            "axis {i}: {} vs {e}",
            c[(i, i)]
        );
    }
    assert!(c[(0, 1)].abs() < 1e-15 && c[(0, 2)].abs() < 1e-15 && c[(1, 2)].abs() < 1e-15);
    // Nothing is over-determined: no redundancy, χ² 0 on 0 dof.
    assert_eq!(adjusted.fit.dof, 0);
}
