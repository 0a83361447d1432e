//! Kinematic registration against a seeded simulation: a prism swept along a Lissajous path in
//! front of a station 10 m away, sampled at 10 Hz in LOCK with a tracking programme's noise,
//! the station's stamps late by a time offset, the pose stream at 125 Hz; the truth is kept to
//! score the estimate and its covariance (NEES over many draws).

use tsloc_sim::rng::SimRng;
use tsloc_solver::kinematic::{
    KinematicConfig, KinematicError, KinematicPrediction, TrackSample, TrackedObservation,
    interpolate, register_kinematic,
};
use tsloc_solver::nalgebra::{Rotation3, SVector, Vector3};
use tsloc_solver::{InstrumentModel, NoiseModel, PolarObservation};

/// A tracking programme: angles of the TS16's class, distance 3 mm + 1.5 ppm.
const TRACKING: InstrumentModel = InstrumentModel::from_datasheet(1.0, 3.0, 1.5);

/// The prism's path in the base frame (metres) and its velocity, at time `t` (s).
fn path(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (a, w) = ([0.35, 0.30, 0.20], [0.9, 1.3, 0.7]);
    let phase = [0.0, 0.8, 1.9];
    let centre = Vector3::new(0.6, 0.1, 0.9);
    let p = Vector3::from_fn(|i, _| centre[i] + a[i] * (w[i] * t + phase[i]).sin());
    let v = Vector3::from_fn(|i, _| a[i] * w[i] * (w[i] * t + phase[i]).cos());
    (p, v)
}

struct Scene {
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
    track: Vec<TrackSample>,
}

fn scene() -> Scene {
    let track = (0..=30 * 125)
        .map(|k| {
            let t = f64::from(k) / 125.0;
            let (position, velocity) = path(t);
            TrackSample {
                t,
                position,
                velocity,
            }
        })
        .collect();
    Scene {
        rotation: Rotation3::from_euler_angles(0.01, -0.02, 0.6),
        translation: Vector3::new(8.0, 5.5, -1.2),
        track,
    }
}

fn gaussian3(rng: &mut SimRng) -> Vector3<f64> {
    Vector3::new(rng.normal(), rng.normal(), rng.normal())
}

/// Station samples at 10 Hz from 2 s to 28 s: each the prism at its true instant, the stamp
/// `offset` early plus timing jitter, polar noise of `TRACKING` and the arm's error; every
/// `group_length` consecutive samples one group sharing an error of `config.shared_sigma`; a
/// prism's cyclic error `a sin 6Hz + b cos 6Hz` with `a`, `b` drawn of `config.prism_cyclic_sigma`.
fn grouped_samples(
    s: &Scene,
    config: &KinematicConfig,
    offset: f64,
    group_length: u32,
    rng: &mut SimRng,
) -> Vec<TrackedObservation> {
    lagged_samples(s, config, offset, 0.0, group_length, rng)
}

/// [`grouped_samples`] whose angles are taken `lag` after their distance (the stamp's instant).
fn lagged_samples(
    s: &Scene,
    config: &KinematicConfig,
    offset: f64,
    lag: f64,
    group_length: u32,
    rng: &mut SimRng,
) -> Vec<TrackedObservation> {
    let mut shared = Vector3::zeros();
    let (a, b) = if config.prism_cyclic_sigma > 0.0 {
        let sigma = config.prism_cyclic_sigma;
        (gaussian3(rng) * sigma, gaussian3(rng) * sigma)
    } else {
        (Vector3::zeros(), Vector3::zeros())
    };
    (20..280u32)
        .map(|k| {
            let group = (k - 20) / group_length;
            if config.shared_sigma > 0.0 && (k - 20) % group_length == 0 {
                shared = gaussian3(rng) * config.shared_sigma;
            }
            let truth = f64::from(k) / 10.0;
            let arm = gaussian3(rng) * config.noise.point_sigma + shared;
            let seen = |at: f64| {
                let mut m = s.rotation * (path(at).0 + arm) + s.translation;
                let hz = PolarObservation::from_cartesian(&m).unwrap().hz;
                m += a * (6.0 * hz).sin() + b * (6.0 * hz).cos();
                PolarObservation::from_cartesian(&m).unwrap()
            };
            let (angles, distance) = (seen(truth + lag), seen(truth));
            let exact = PolarObservation::new(angles.hz, angles.v, distance.sd);
            let c = TRACKING.covariance(&exact);
            let noisy = exact.to_cartesian() + c.cholesky().unwrap().l() * gaussian3(rng);
            TrackedObservation {
                t: truth - offset + rng.normal() * config.timing_sigma,
                polar: PolarObservation::from_cartesian(&noisy).unwrap(),
                group,
            }
        })
        .collect()
}

/// [`grouped_samples`] with every sample's error its own.
fn samples(
    s: &Scene,
    config: &KinematicConfig,
    offset: f64,
    rng: &mut SimRng,
) -> Vec<TrackedObservation> {
    grouped_samples(s, config, offset, 1, rng)
}

fn config() -> KinematicConfig {
    KinematicConfig {
        noise: NoiseModel::new(TRACKING, 0.0002),
        timing_sigma: 0.0002,
        ..KinematicConfig::default()
    }
}

/// The 7-vector error (rotation, translation, offset) of a fit against the truth.
fn error(fit: &tsloc_solver::kinematic::KinematicFit, s: &Scene, offset: f64) -> SVector<f64, 7> {
    let pose = &fit.pose.pose;
    // δθ: the left perturbation that takes the truth to the estimate.
    let d_rot = (pose.rotation() * s.rotation.inverse()).scaled_axis();
    let d_t = pose.translation() - s.translation;
    SVector::<f64, 7>::from_iterator(
        d_rot
            .iter()
            .chain(d_t.iter())
            .copied()
            .chain([fit.time_offset - offset]),
    )
}

#[test]
fn the_pose_and_a_20_ms_offset_come_out_of_a_sweep_with_an_honest_covariance() {
    let s = scene();
    let c = config();
    let (draws, offset) = (500, 0.020);
    let (mut nees, mut offset_sq, mut translation_sq) = (0.0, 0.0, 0.0);
    let mut rng = SimRng::new(2028);
    for _ in 0..draws {
        let obs = samples(&s, &c, offset, &mut rng);
        let fit = register_kinematic(&s.track, &obs, &c).unwrap();
        let e = error(&fit, &s, offset);
        let information = fit.covariance.try_inverse().unwrap();
        nees += (e.transpose() * information * e)[0] / f64::from(draws);
        offset_sq += e[6] * e[6] / f64::from(draws);
        translation_sq += (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) / f64::from(draws);
    }
    let offset_rms_ms = offset_sq.sqrt() * 1e3;
    eprintln!(
        "NEES {nees:.2} (7 dof), offset RMS {offset_rms_ms:.4} ms, translation RMS {:.3} mm",
        translation_sq.sqrt() * 1e3
    );
    // Within ±10 % of its dimension over 500 draws.
    assert!((6.3..=7.7).contains(&nees), "NEES {nees}");
    assert!(offset_rms_ms < 1.0, "offset RMS {offset_rms_ms} ms");
}

/// Samples whose lines share 5 mm per axis, 0.5 mm each sample's own.
fn line_sharing() -> KinematicConfig {
    KinematicConfig {
        noise: NoiseModel::new(TRACKING, 0.0005),
        shared_sigma: 0.005,
        ..config()
    }
}

/// The NEES of `draws` draws of samples made as `truth` says (in groups of `group_length`,
/// from `seed`), each draw fitted with every configuration of `fitted`: one NEES for each.
fn nees(
    truth: &KinematicConfig,
    fitted: &[KinematicConfig],
    group_length: u32,
    draws: u32,
    seed: u64,
) -> Vec<f64> {
    let s = scene();
    let mut rng = SimRng::new(seed);
    let mut nees = vec![0.0; fitted.len()];
    for _ in 0..draws {
        let obs = grouped_samples(&s, truth, 0.020, group_length, &mut rng);
        for (sum, config) in nees.iter_mut().zip(fitted) {
            let fit = register_kinematic(&s.track, &obs, config).unwrap();
            let e = error(&fit, &s, 0.020);
            *sum +=
                (e.transpose() * fit.covariance.try_inverse().unwrap() * e)[0] / f64::from(draws);
        }
    }
    nees
}

#[test]
fn samples_that_share_their_lines_error_are_worth_what_the_lines_show() {
    let truth = line_sharing();
    // 13 lines of 20 samples, each line's 5 mm its own: modelled, the covariance is honest.
    let honest = nees(&truth, &[truth], 20, 500, 4711)[0];
    // Taken as every sample's own error, the same data claim a hundred points' worth.
    let unmodelled = KinematicConfig {
        noise: NoiseModel::new(TRACKING, (0.0005f64.powi(2) + 0.005f64.powi(2)).sqrt()),
        shared_sigma: 0.0,
        ..truth
    };
    let naive = nees(&truth, &[unmodelled], 20, 100, 4711)[0];
    eprintln!("NEES with the shared error modelled {honest:.2}, taken as independent {naive:.1}");
    assert!((6.3..=7.7).contains(&honest), "NEES {honest}");
    assert!(naive > 30.0, "NEES {naive}");
}

#[test]
fn a_prisms_cyclic_error_shared_by_the_whole_sweep_is_marginalised_honestly() {
    let truth = KinematicConfig {
        prism_cyclic_sigma: 0.005,
        ..config()
    };
    let unmodelled = KinematicConfig {
        prism_cyclic_sigma: 0.0,
        noise: NoiseModel::new(TRACKING, 0.005),
        ..truth
    };
    let [honest, naive] = nees(&truth, &[truth, unmodelled], 1, 500, 1234)[..] else {
        unreachable!()
    };
    eprintln!("NEES with the prism's cyclic error modelled {honest:.2}, as independent {naive:.1}");
    assert!((6.3..=7.7).contains(&honest), "NEES {honest}");
    assert!(naive > 30.0, "NEES {naive}");
}

#[test]
fn a_blunder_stands_out_against_its_line_though_the_line_shares_a_large_error() {
    let s = scene();
    let c = line_sharing();
    let mut rng = SimRng::new(99);
    let mut obs = grouped_samples(&s, &c, 0.040, 20, &mut rng);
    // 1 cm off across the line of sight: within the lines' shared 5 mm on its own, far from
    // what its line's other samples say.
    let bad = 137;
    let m = obs[bad].polar.to_cartesian() + Vector3::new(0.0, 0.0, 0.01);
    obs[bad].polar = PolarObservation::from_cartesian(&m).unwrap();
    let fit = register_kinematic(&s.track, &obs, &c).unwrap();
    assert_eq!(fit.rejected.as_slice(), &[bad]);
    let bad_sigma = KinematicConfig {
        shared_sigma: f64::NAN,
        ..c
    };
    assert!(matches!(
        register_kinematic(&s.track, &obs, &bad_sigma),
        Err(KinematicError::Solve(
            tsloc_solver::SolveError::InvalidParameter { .. }
        ))
    ));
    let bad_lag = KinematicConfig {
        angle_lag_sigma: -0.01,
        ..c
    };
    assert_eq!(
        register_kinematic(&s.track, &obs, &bad_lag).unwrap_err(),
        KinematicError::Solve(tsloc_solver::SolveError::InvalidParameter {
            parameter: tsloc_solver::Parameter::AngleLagSigma
        })
    );
}

#[test]
fn a_large_offset_and_a_blunder_are_both_dealt_with() {
    let s = scene();
    let c = config();
    let mut rng = SimRng::new(7);
    let mut obs = samples(&s, &c, 0.150, &mut rng);
    // One sample 2 cm off across the line of sight: left out, not averaged in.
    let bad = 100;
    let m = obs[bad].polar.to_cartesian() + Vector3::new(0.0, 0.0, 0.02);
    obs[bad].polar = PolarObservation::from_cartesian(&m).unwrap();
    let fit = register_kinematic(&s.track, &obs, &c).unwrap();
    assert_eq!(fit.rejected.as_slice(), &[bad]);
    assert!(
        (fit.time_offset - 0.150).abs() < 0.001,
        "{}",
        fit.time_offset
    );
    assert!((fit.pose.pose.translation() - s.translation).norm() < 0.002);
}

#[test]
fn a_still_prism_or_a_stream_that_does_not_cover_the_samples_is_refused() {
    let s = scene();
    let c = config();
    let mut rng = SimRng::new(3);
    let obs = samples(&s, &c, 0.0, &mut rng);
    // The stream stops before the last samples: nothing is extrapolated.
    let short = &s.track[..20 * 125];
    assert!(matches!(
        register_kinematic(short, &obs, &c),
        Err(KinematicError::OutsideTrack { .. })
    ));
    // A prism held still: δ cannot be seen; without estimating it the pose still can be.
    let still: Vec<TrackSample> = s
        .track
        .iter()
        .map(|t| TrackSample {
            velocity: Vector3::zeros(),
            position: path(5.0).0 + Vector3::new(0.0, 0.0, t.t * 1e-9),
            ..*t
        })
        .collect();
    let unobservable = register_kinematic(&still, &obs, &c).unwrap_err();
    assert_eq!(unobservable, KinematicError::TimeOffsetUnobservable);
    assert_eq!(unobservable.kind(), "time-offset-unobservable");
    // Stamps 150 ms early and a stream that ends 50 ms after the last stamp: the samples the
    // offset moves past its end are left out, not extrapolated.
    let late = samples(&s, &c, 0.150, &mut rng);
    let end = late.last().unwrap().t + 0.05;
    let cut: Vec<TrackSample> = s.track.iter().filter(|t| t.t <= end).copied().collect();
    let fit = register_kinematic(&cut, &late, &c).unwrap();
    assert!(!fit.outside.is_empty(), "{:?}", fit.outside);
    assert!(
        fit.outside.iter().all(|&i| i + 3 >= late.len()),
        "{:?}",
        fit.outside
    );
    assert!((fit.time_offset - 0.150).abs() < 0.001);
    let mut out_of_order = s.track.clone();
    out_of_order[50].t = out_of_order[49].t;
    assert_eq!(
        register_kinematic(&out_of_order, &obs, &c).unwrap_err(),
        KinematicError::TrackOutOfOrder { index: 50 }
    );
    let mut nan = obs.clone();
    nan[3].polar.sd = f64::NAN;
    assert!(matches!(
        register_kinematic(&s.track, &nan, &c),
        Err(KinematicError::Solve(_))
    ));
}

#[test]
fn interpolation_follows_the_path_between_samples_and_stops_at_its_ends() {
    let s = scene();
    for k in 0..200 {
        let t = 1.0 + f64::from(k) * 0.0137;
        let (p, v) = interpolate(&s.track, t).unwrap();
        let (tp, tv) = path(t);
        // Cubic Hermite at 125 Hz on this path: well below a micrometre.
        assert!((p - tp).norm() < 1e-7, "{t}: {}", (p - tp).norm());
        assert!((v - tv).norm() < 1e-4, "{t}: {}", (v - tv).norm());
    }
    assert!(interpolate(&s.track, -0.001).is_none());
    assert!(interpolate(&s.track, 30.001).is_none());
    assert_eq!(interpolate(&s.track, 30.0).unwrap().0, path(30.0).0);
}

#[test]
fn an_angle_distance_lag_is_estimated_where_the_path_shows_it_and_left_out_of_the_pose() {
    let s = scene();
    let (draws, offset, lag) = (300, 0.020, 0.015);
    let modelled = KinematicConfig {
        angle_lag_sigma: 0.050,
        ..config()
    };
    let (mut nees, mut unmodelled_nees, mut lag_z_sq, mut lag_sq) = (0.0, 0.0, 0.0, 0.0);
    let mut rng = SimRng::new(2031);
    for _ in 0..draws {
        let obs = lagged_samples(&s, &modelled, offset, lag, 1, &mut rng);
        let fit = register_kinematic(&s.track, &obs, &modelled).unwrap();
        let e = error(&fit, &s, offset);
        nees += (e.transpose() * fit.covariance.try_inverse().unwrap() * e)[0] / f64::from(draws);
        let z = (fit.angle_lag - lag) / fit.angle_lag_sigma;
        lag_z_sq += z * z / f64::from(draws);
        lag_sq += (fit.angle_lag - lag).powi(2) / f64::from(draws);
        // Taken as no lag at all, the same samples give a pose its covariance does not cover.
        let blind = register_kinematic(&s.track, &obs, &config()).unwrap();
        let e = error(&blind, &s, offset);
        unmodelled_nees +=
            (e.transpose() * blind.covariance.try_inverse().unwrap() * e)[0] / f64::from(draws);
    }
    let lag_rms_ms = lag_sq.sqrt() * 1e3;
    eprintln!(
        "a 15 ms lag: NEES {nees:.2} (7 dof), lag RMS {lag_rms_ms:.3} ms, its NEES {lag_z_sq:.2}; \
         not modelled: NEES {unmodelled_nees:.1}"
    );
    assert!((6.3..=7.7).contains(&nees), "NEES {nees}");
    assert!((0.8..=1.2).contains(&lag_z_sq), "lag NEES {lag_z_sq}");
    assert!(lag_rms_ms < 2.0, "lag RMS {lag_rms_ms} ms");
    assert!(unmodelled_nees > 20.0, "unmodelled NEES {unmodelled_nees}");
}

#[test]
fn a_lag_the_motion_cannot_show_stays_at_its_prior() {
    // The prism moving only across the line of sight (a circle about the station's vertical
    // through it): the lag moves every sample as δ does, so the fit keeps the prior's 1σ.
    let rotation = Rotation3::identity();
    let translation = Vector3::zeros();
    let radius = 10.0;
    let track: Vec<TrackSample> = (0..=12 * 125)
        .map(|k| {
            let t = f64::from(k) / 125.0;
            let (w, a) = (0.05, 0.3 * (0.7 * t).sin());
            let angle = w * t + a;
            let rate = w + 0.3 * 0.7 * (0.7 * t).cos();
            TrackSample {
                t,
                position: Vector3::new(radius * angle.cos(), radius * angle.sin(), 0.2),
                velocity: Vector3::new(
                    -radius * rate * angle.sin(),
                    radius * rate * angle.cos(),
                    0.0,
                ),
            }
        })
        .collect();
    let obs: Vec<TrackedObservation> = (10..110u32)
        .map(|k| {
            let t = f64::from(k) / 10.0;
            let (p, _) = interpolate(&track, t).unwrap();
            TrackedObservation {
                t,
                polar: PolarObservation::from_cartesian(&(rotation * p + translation)).unwrap(),
                group: k,
            }
        })
        .collect();
    let c = KinematicConfig {
        angle_lag_sigma: 0.010,
        ..config()
    };
    let fit = register_kinematic(&track, &obs, &c).unwrap();
    assert!(
        fit.angle_lag_sigma > 0.9 * 0.010,
        "lag 1σ {} s against a 10 ms prior",
        fit.angle_lag_sigma
    );
    assert!(fit.angle_lag.abs() < 1e-6, "lag {}", fit.angle_lag);
    // And δ with it: only δ + λ is seen, so δ's 1σ is the lag's prior too.
    assert!(
        fit.time_offset_sigma > 0.9 * 0.010,
        "offset 1σ {}",
        fit.time_offset_sigma
    );
}

#[test]
fn a_prediction_is_the_covariance_the_fit_reports_for_noise_free_samples() {
    // Every part of the model on: the lines' shared error, the prism's cyclic error, the
    // compliance, the lag. The samples are where the prism is, without noise, in groups of 26.
    let s = scene();
    let config = KinematicConfig {
        shared_sigma: 0.0005,
        prism_cyclic_sigma: 0.0003,
        compliance_sigma: 0.0002,
        angle_lag_sigma: 0.05,
        ..config()
    };
    let times: Vec<f64> = (20..280u32).map(|k| f64::from(k) / 10.0).collect();
    let observed: Vec<TrackedObservation> = times
        .iter()
        .enumerate()
        .map(|(i, t)| TrackedObservation {
            t: *t,
            polar: PolarObservation::from_cartesian(&(s.rotation * path(*t).0 + s.translation))
                .unwrap(),
            group: i as u32 / 26,
        })
        .collect();
    let fit = register_kinematic(&s.track, &observed, &config).unwrap();
    let pose = tsloc_solver::Pose::new(s.rotation, s.translation);
    let mut prediction =
        KinematicPrediction::new(pose, Vector3::new(0.6, 0.1, 0.9), &config).unwrap();
    for group in times.chunks(26) {
        prediction.add_group::<64>(&s.track, group).unwrap();
    }
    let predicted = prediction.finish().unwrap();
    assert_eq!(predicted.samples, times.len());
    let scale = fit.covariance.norm();
    assert!(
        (predicted.covariance - fit.covariance).norm() < 1e-6 * scale,
        "predicted {:.3e}, fitted {:.3e}",
        predicted.covariance,
        fit.covariance
    );
    let relative = |a: f64, b: f64| (a - b).abs() / b;
    assert!(relative(predicted.time_offset_sigma, fit.time_offset_sigma) < 1e-6);
    assert!(relative(predicted.angle_lag_sigma, fit.angle_lag_sigma) < 1e-6);
    // A group beyond its capacity, or outside the stream, is refused.
    assert!(matches!(
        prediction.add_group::<8>(&s.track, &times[..9]),
        Err(KinematicError::TooManySamples { count: 9 })
    ));
    assert!(matches!(
        prediction.add_group::<8>(&s.track, &[40.0]),
        Err(KinematicError::OutsideTrack { sample: 0 })
    ));
}
