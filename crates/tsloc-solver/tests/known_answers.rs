//! Known-answer tests: conventions, the noise model, each method on exact data, the paper's
//! formulas, closed-form covariances, propagation against finite differences, and every
//! refusal the solver owes its callers.

use tsloc_solver::nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};
use tsloc_solver::so3::{exp, log, skew};
use tsloc_solver::{
    Base, InstrumentModel, Method, NoiseModel, PointFrame, PointPair, PolarObservation, Pose,
    PoseWithCovariance, Quantity, SolveError, SolverConfig, Station, StationPoint, solve,
};

fn truth() -> Pose<Base, Station> {
    Pose::new(
        Rotation3::from_euler_angles(0.01, -0.02, 2.4),
        Vector3::new(3.0, 9.0, -1.5),
    )
}

fn design() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(2.5, 0.0, 1.0),
        Vector3::new(0.2, 2.4, 0.9),
        Vector3::new(0.1, -2.4, 1.2),
        Vector3::new(1.2, 0.3, 3.0),
        Vector3::new(1.5, -1.0, 0.3),
        Vector3::new(0.8, 1.5, 2.2),
    ]
}

fn exact_pairs(pose: &Pose<Base, Station>, robot: &[Vector3<f64>]) -> Vec<PointPair> {
    robot
        .iter()
        .map(|p| {
            let obs = PolarObservation::from_cartesian(&pose.transform_point(p)).unwrap();
            PointPair::polar(*p, obs)
        })
        .collect()
}

/// Station points `pose·p + offset(i)` with the same isotropic covariance (1 mm²) for every point.
fn isotropic_pairs(
    pose: &Pose<Base, Station>,
    offset: impl Fn(usize) -> Vector3<f64>,
) -> Vec<PointPair> {
    let covariance = Matrix3::identity() * 1e-6;
    design()
        .iter()
        .enumerate()
        .map(|(i, p)| PointPair {
            robot: *p,
            station: StationPoint::WithCovariance {
                position: pose.transform_point(p) + offset(i),
                covariance,
            },
        })
        .collect()
}

fn config() -> SolverConfig {
    SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, 0.5e-3))
}

fn assert_pose_close(a: &Pose<Base, Station>, b: &Pose<Base, Station>, tol: f64) {
    let d_theta = log(&(a.rotation() * b.rotation().inverse())).norm();
    let d_t = (a.translation() - b.translation()).norm();
    assert!(
        d_theta < tol && d_t < tol,
        "rotation diff {d_theta:e}, translation diff {d_t:e}"
    );
}

#[test]
fn polar_convention_is_leica_e_n_h() {
    let north = PolarObservation::new(0.0, std::f64::consts::FRAC_PI_2, 10.0).to_cartesian();
    assert!((north - Vector3::new(0.0, 10.0, 0.0)).norm() < 1e-12);
    let east = PolarObservation::new(
        std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_2,
        10.0,
    );
    assert!((east.to_cartesian() - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-12);
    let up = PolarObservation::new(0.3, 0.0, 2.0).to_cartesian();
    assert!((up - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
    // Round trip.
    let obs = PolarObservation::new(4.0, 1.7, 23.4);
    let back = PolarObservation::from_cartesian(&obs.to_cartesian()).unwrap();
    assert!(
        (back.hz - obs.hz).abs() < 1e-12
            && (back.v - obs.v).abs() < 1e-12
            && (back.sd - obs.sd).abs() < 1e-12
    );
    assert!(PolarObservation::from_cartesian(&Vector3::zeros()).is_none());
}

#[test]
fn jacobian_matches_finite_differences() {
    let obs = PolarObservation::new(0.7, 1.4, 12.0);
    let j = obs.jacobian();
    let h = 1e-6;
    for (k, bump) in [(0, [h, 0.0, 0.0]), (1, [0.0, h, 0.0]), (2, [0.0, 0.0, h])] {
        let plus = PolarObservation::new(obs.hz + bump[1], obs.v + bump[2], obs.sd + bump[0])
            .to_cartesian();
        let minus = PolarObservation::new(obs.hz - bump[1], obs.v - bump[2], obs.sd - bump[0])
            .to_cartesian();
        let fd = (plus - minus) / (2.0 * h);
        assert!((fd - j.column(k)).norm() < 1e-6, "column {k}");
    }
}

#[test]
fn pos150_covariance_at_10_m_is_anisotropic_as_the_data_sheet_says() {
    let obs = PolarObservation::new(0.4, std::f64::consts::FRAC_PI_2, 10.0);
    let cov = InstrumentModel::POS150.covariance(&obs);
    let (u, e_h, e_v) = obs.unit_vectors();
    let along = (u.transpose() * cov * u)[0].sqrt();
    let across_h = (e_h.transpose() * cov * e_h)[0].sqrt();
    let across_v = (e_v.transpose() * cov * e_v)[0].sqrt();
    assert!((along - 2.02e-3).abs() < 1e-9, "along {along}");
    assert!((across_h - 0.2424e-3).abs() < 1e-6, "across {across_h}");
    assert!((across_v - across_h).abs() < 1e-12);
    // Equivalently J diag(σ_sd², σ_Hz², σ_V²) Jᵀ.
    let j = obs.jacobian();
    let s = InstrumentModel::POS150;
    let d = Matrix3::from_diagonal(&Vector3::new(
        s.distance_sigma(10.0).powi(2),
        s.angle_sigma.powi(2),
        s.angle_sigma.powi(2),
    ));
    assert!((j * d * j.transpose() - cov).amax() < 1e-15);
    // TS16: 1", 1 mm + 1.5 ppm.
    assert!((InstrumentModel::TS16.distance_sigma(10.0) - 1.015e-3).abs() < 1e-12);
    assert!((InstrumentModel::TS16.angle_sigma - 4.8481e-6).abs() < 1e-9);
}

#[test]
fn every_general_method_recovers_an_exact_pose() {
    let pairs = exact_pairs(&truth(), &design());
    for method in [
        Method::Ml,
        Method::Kabsch,
        Method::PaperLeastSquares,
        Method::SumOfNorms,
    ] {
        let r = solve(&pairs, method, &config()).unwrap_or_else(|e| panic!("{method:?}: {e}"));
        assert_pose_close(&r.pose.pose, &truth(), 1e-8);
        assert!(r.fit.chi2 < 1e-6, "{method:?} chi2 {}", r.fit.chi2);
        assert_eq!(r.rejected().count(), 0);
        assert!((r.pose.pose.rotation().matrix().determinant() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn three_point_methods_follow_eq_1_to_6() {
    let d = 2.51;
    let p2 = Vector3::new(0.04, 0.01, 1.02);
    let robot = [p2 + Vector3::x() * d, p2, p2 + Vector3::y() * d];
    let pairs = exact_pairs(&truth(), &robot);
    for method in [Method::ThreePoint, Method::ThreePointGramSchmidt] {
        let r = solve(&pairs, method, &config()).unwrap();
        assert_pose_close(&r.pose.pose, &truth(), 1e-9);
    }
    // With a perturbed M3 the literal axes are Eq. 1–2 exactly and not orthogonal.
    let mut noisy = pairs.clone();
    let along_x = truth().rotation() * Vector3::x();
    let m3 = truth().transform_point(&robot[2]) + along_x * 0.004;
    noisy[2].station = StationPoint::Cartesian(m3);
    let r = solve(&noisy, Method::ThreePoint, &config()).unwrap();
    let axes = r.paper_axes.unwrap();
    let m1 = truth().transform_point(&robot[0]);
    let m2 = truth().transform_point(&robot[1]);
    let x = (m1 - m2).normalize();
    let y = (m3 - m2).normalize();
    let z = x.cross(&y).normalize();
    assert!((axes.column(0) - x).norm() < 1e-9 && (axes.column(1) - y).norm() < 1e-9);
    assert!((axes.column(2) - z).norm() < 1e-9);
    let origin = m2 - x * p2.x - y * p2.y - z * p2.z;
    assert!((r.pose.pose.translation() - origin).norm() < 1e-9);
    assert!(x.dot(&y).abs() > 1e-4, "literal axes stay non-orthogonal");
    // Eq. 5–6: a station point maps back through the inverse of T_R^W.
    let (q, _) = r.station_to_robot(&m1, &Matrix3::zeros());
    let expected = axes.try_inverse().unwrap() * (m1 - origin);
    assert!((q - expected).norm() < 1e-12);
    // Gram–Schmidt: Ȳ ← Z̄ × X̄.
    let gs = solve(&noisy, Method::ThreePointGramSchmidt, &config()).unwrap();
    let r_gs = gs.pose.pose.rotation().matrix();
    assert!((r_gs.column(0) - x).norm() < 1e-9 && (r_gs.column(1) - z.cross(&x)).norm() < 1e-9);
}

#[test]
fn three_point_refuses_points_off_the_l_layout() {
    let pairs = exact_pairs(&truth(), &design()[..3]);
    assert_eq!(
        solve(&pairs, Method::ThreePoint, &config()).unwrap_err(),
        SolveError::NotLLayout { point: 0 }
    );
    let four = exact_pairs(&truth(), &design()[..4]);
    assert!(matches!(
        solve(&four, Method::ThreePoint, &config()),
        Err(SolveError::TooManyPoints {
            count: 4,
            capacity: 3
        })
    ));
}

#[test]
fn paper_least_squares_agrees_with_kabsch_under_equal_weights() {
    // Same isotropic covariance for every point: weighted Kabsch is the unweighted one, and
    // the authors' Σ‖r‖² objective has the same minimiser.
    let offsets = [
        Vector3::new(0.003, -0.001, 0.002),
        Vector3::new(-0.002, 0.002, 0.0),
        Vector3::new(0.001, 0.001, -0.003),
        Vector3::new(0.0, -0.002, 0.001),
        Vector3::new(-0.001, 0.0, 0.002),
        Vector3::new(0.002, 0.001, -0.001),
    ];
    let pairs = isotropic_pairs(&truth(), |i| offsets[i]);
    let kabsch = solve(&pairs, Method::Kabsch, &config()).unwrap();
    let lsq = solve(&pairs, Method::PaperLeastSquares, &config()).unwrap();
    let ml = solve(&pairs, Method::Ml, &config()).unwrap();
    assert_pose_close(&lsq.pose.pose, &kabsch.pose.pose, 1e-9);
    assert_pose_close(&ml.pose.pose, &kabsch.pose.pose, 1e-9);
    // Isotropic closed form: Cov(δθ) = σ² (tr S·I − S)⁻¹ with S the centred scatter of R·p.
    let rotated: Vec<Vector3<f64>> = design()
        .iter()
        .map(|p| ml.pose.pose.rotation() * p)
        .collect();
    let mean = rotated.iter().sum::<Vector3<f64>>() / rotated.len() as f64;
    let s: Matrix3<f64> = rotated
        .iter()
        .map(|q| (q - mean) * (q - mean).transpose())
        .sum();
    let expected = (Matrix3::identity() * s.trace() - s).try_inverse().unwrap() * 1e-6;
    let got = ml.pose.covariance.fixed_view::<3, 3>(0, 0).into_owned();
    assert!(
        (got - expected).amax() < 1e-6 * expected.amax(),
        "{got} vs {expected}"
    );
    // Translation at the centroid: σ²/N.
    let (_, at_centroid) = ml
        .pose
        .transform_point(&(ml.pose.pose.rotation().inverse() * mean));
    assert!((at_centroid - Matrix3::identity() * (1e-6 / 6.0)).amax() < 1e-12);
    // The linearised covariance of unweighted Kabsch equals the ML one here, up to the
    // residual-curvature terms Gauss–Newton leaves out (relative size ≈ residual / lever arm,
    // 3 mm / 2.5 m here).
    let diff = (kabsch.pose.covariance - ml.pose.covariance).amax();
    assert!(diff < 5e-3 * ml.pose.covariance.amax(), "{diff:e}");
}

#[test]
fn large_site_coordinates_do_not_lose_precision() {
    // A national grid: 2.6·10⁶ m east, 1.2·10⁶ m north.
    let offset = Vector3::new(2.6e6, 1.2e6, 450.0);
    let pose = truth();
    let pairs = isotropic_pairs(&pose, |_| offset);
    let r = solve(&pairs, Method::Ml, &config()).unwrap();
    let expected = Pose::new(*pose.rotation(), pose.translation() + offset);
    assert_pose_close(&r.pose.pose, &expected, 1e-8);
}

#[test]
fn a_blunder_is_rejected_and_reported() {
    let mut pairs = exact_pairs(&truth(), &design());
    let wrong = truth().transform_point(&design()[3]) + Vector3::new(0.012, -0.008, 0.006);
    pairs[3].station = StationPoint::Cartesian(wrong);
    let r = solve(&pairs, Method::Ml, &config()).unwrap();
    assert_eq!(r.rejected().collect::<Vec<_>>(), vec![3]);
    assert!(r.fit.passed);
    assert_eq!(r.fit.dof, 9);
    assert_pose_close(&r.pose.pose, &truth(), 1e-8);
    let test = r.points[3].local_test.unwrap();
    assert!(
        test.p_value < 1e-6,
        "the rejected point fails as a prediction"
    );
    assert_eq!(r.points[3].redundancy, Some(0.0));
    // Redundancy numbers of the points used sum to 3N − 6.
    let total: f64 = r.points.iter().filter_map(|p| p.redundancy).sum();
    assert!((total - 9.0).abs() < 1e-9, "{total}");
    // Without rejection the global test flags the fit instead.
    let mut keep = config();
    keep.reject_blunders = false;
    let flagged = solve(&pairs, Method::Ml, &keep).unwrap();
    assert!(!flagged.fit.passed && flagged.rejected().count() == 0);
}

#[test]
fn degenerate_geometry_is_refused() {
    let line = |offset: f64| {
        vec![
            Vector3::new(0.0, -2.0, 1.0),
            Vector3::new(offset, 0.0, 1.0),
            Vector3::new(0.0, 2.0, 1.0),
        ]
    };
    for offset in [0.0, 0.005, 0.02] {
        let pairs = exact_pairs(&truth(), &line(offset));
        let err = solve(&pairs, Method::Ml, &config()).unwrap_err();
        assert!(
            matches!(err, SolveError::Degenerate { .. }),
            "offset {offset}: {err:?}"
        );
        assert_eq!(err.kind(), "degenerate");
    }
    let pairs = exact_pairs(&truth(), &line(0.5));
    assert!(solve(&pairs, Method::Ml, &config()).is_ok());
}

#[test]
fn bad_input_gets_a_typed_error_that_names_the_point() {
    let good = exact_pairs(&truth(), &design());
    let c = config();
    assert_eq!(
        solve(&good[..2], Method::Ml, &c),
        Err(SolveError::TooFewPoints {
            count: 2,
            required: 3
        })
    );
    let many: Vec<PointPair> = (0..33)
        .map(|i| {
            let p = Vector3::new(
                1.0 + 0.05 * i as f64,
                (i as f64).sin(),
                1.0 + 0.03 * i as f64,
            );
            PointPair::cartesian(p, truth().transform_point(&p))
        })
        .collect();
    assert_eq!(
        solve(&many, Method::Ml, &c),
        Err(SolveError::TooManyPoints {
            count: 33,
            capacity: 32
        })
    );

    let with = |index: usize, station: StationPoint| {
        let mut v = good.clone();
        v[index].station = station;
        solve(&v, Method::Ml, &c).unwrap_err()
    };
    assert_eq!(
        with(
            2,
            StationPoint::Polar(PolarObservation::new(f64::NAN, 1.5, 10.0))
        ),
        SolveError::NotFinite {
            point: 2,
            quantity: Quantity::Hz
        }
    );
    assert_eq!(
        with(
            1,
            StationPoint::Polar(PolarObservation::new(0.1, 1.5, -3.0))
        ),
        SolveError::NonPositiveDistance { point: 1 }
    );
    assert_eq!(
        with(1, StationPoint::Polar(PolarObservation::new(0.1, 1.5, 0.0))),
        SolveError::NonPositiveDistance { point: 1 }
    );
    assert_eq!(
        with(4, StationPoint::Polar(PolarObservation::new(0.1, 0.0, 3.0))),
        SolveError::ZenithOutOfRange { point: 4 }
    );
    assert_eq!(
        with(
            0,
            StationPoint::Cartesian(Vector3::new(1.0, f64::INFINITY, 0.0))
        ),
        SolveError::NotFinite {
            point: 0,
            quantity: Quantity::StationPoint
        }
    );
    assert_eq!(
        with(
            3,
            StationPoint::WithCovariance {
                position: Vector3::new(1.0, 5.0, 0.0),
                covariance: -Matrix3::identity()
            }
        ),
        SolveError::InvalidCovariance { point: 3 }
    );
    let mut dup = good.clone();
    dup[4] = dup[1];
    assert_eq!(
        solve(&dup, Method::Ml, &c),
        Err(SolveError::DuplicatePoint {
            first: 1,
            second: 4,
            frame: PointFrame::Robot
        })
    );
    let mut nan_robot = good.clone();
    nan_robot[5].robot.x = f64::NAN;
    assert_eq!(
        solve(&nan_robot, Method::Ml, &c),
        Err(SolveError::NotFinite {
            point: 5,
            quantity: Quantity::RobotPoint
        })
    );
    let mut bad_model = c;
    bad_model.noise.point_sigma = -1.0;
    assert!(matches!(
        solve(&good, Method::Ml, &bad_model),
        Err(SolveError::InvalidParameter { .. })
    ));
    // Messages say what and where.
    let msg = SolveError::NotFinite {
        point: 2,
        quantity: Quantity::Hz,
    }
    .to_string();
    assert_eq!(msg, "point 2: horizontal direction Hz is NaN or infinite");
}

fn tangent(a: &Pose<Base, Station>, b: &Pose<Base, Station>) -> Vector6<f64> {
    let d = log(&(b.rotation() * a.rotation().inverse()));
    let t = b.translation() - a.translation();
    Vector6::new(d.x, d.y, d.z, t.x, t.y, t.z)
}

fn perturb<F, T>(pose: &Pose<F, T>, xi: &Vector6<f64>) -> Pose<F, T> {
    let d_theta = Vector3::new(xi[0], xi[1], xi[2]);
    Pose::new(
        exp(&d_theta) * pose.rotation(),
        pose.translation() + Vector3::new(xi[3], xi[4], xi[5]),
    )
}

/// Numerical Jacobian of a pose-valued map in the (δθ, δt) convention.
fn numeric_jacobian(f: impl Fn(&Vector6<f64>) -> Pose<Base, Station>) -> Matrix6<f64> {
    let base = f(&Vector6::zeros());
    let h = 1e-7;
    let mut j = Matrix6::zeros();
    for k in 0..6 {
        let mut e = Vector6::zeros();
        e[k] = h;
        let d = (tangent(&base, &f(&e)) - tangent(&base, &f(&-e))) / (2.0 * h);
        j.set_column(k, &d);
    }
    j
}

#[test]
fn inverse_and_composition_covariances_match_finite_differences() {
    let a = PoseWithCovariance::<Station, Base>::new(
        truth().inverse(),
        Matrix6::from_diagonal(&Vector6::new(1e-8, 2e-8, 3e-8, 1e-6, 2e-6, 3e-6)),
    );
    // Inverse.
    let inv = a.inverse();
    let j = numeric_jacobian(|xi| perturb(&a.pose, xi).inverse().cast_frames());
    let expected = j * a.covariance * j.transpose();
    assert!((inv.covariance - expected).amax() < 1e-6 * expected.amax());
    // Composition T = B ∘ C.
    let b = PoseWithCovariance::<Base, Station>::new(truth(), Matrix6::identity() * 1e-7);
    let c = PoseWithCovariance::<Base, Base>::new(
        Pose::new(
            Rotation3::from_euler_angles(0.0, 0.0, 0.7),
            Vector3::new(4.0, -1.0, 0.0),
        ),
        Matrix6::from_diagonal(&Vector6::new(4e-8, 1e-8, 9e-8, 2e-6, 1e-6, 5e-6)),
    );
    let composed = b.compose(&c);
    let j1 = numeric_jacobian(|xi| perturb(&b.pose, xi).compose(&c.pose));
    let j2 = numeric_jacobian(|xi| b.pose.compose(&perturb(&c.pose, xi)));
    let expected = j1 * b.covariance * j1.transpose() + j2 * c.covariance * j2.transpose();
    assert!((composed.covariance - expected).amax() < 1e-6 * expected.amax());
    // A composed with its inverse is the identity.
    let id = a.compose(&a.inverse());
    assert!(id.pose.translation().norm() < 1e-12 && log(id.pose.rotation()).norm() < 1e-12);
}

#[test]
fn point_propagation_matches_finite_differences() {
    let pose = truth();
    let cov = Matrix6::from_diagonal(&Vector6::new(3e-8, 1e-8, 5e-8, 1e-6, 4e-6, 2e-6));
    let pwc = PoseWithCovariance::new(pose, cov);
    let q = Vector3::new(20.0, -5.0, 1.0);
    let (y, sigma) = pwc.transform_point(&q);
    assert!((y - pose.transform_point(&q)).norm() < 1e-12);
    let h = 1e-7;
    let mut j = tsloc_solver::nalgebra::SMatrix::<f64, 3, 6>::zeros();
    for k in 0..6 {
        let mut e = Vector6::zeros();
        e[k] = h;
        let d = (perturb(&pose, &e).transform_point(&q) - perturb(&pose, &-e).transform_point(&q))
            / (2.0 * h);
        j.set_column(k, &d);
    }
    let expected = j * cov * j.transpose();
    assert!((sigma - expected).amax() < 1e-6 * expected.amax());
    // Station → robot with the point's own covariance (Eq. 5–6 with covariance).
    let y_cov = Matrix3::identity() * 4e-6;
    let (back, back_cov) = pwc.inverse().transform_uncertain_point(&y, &y_cov);
    assert!((back - q).norm() < 1e-9);
    let r_t = pose.rotation().inverse().into_inner();
    let jy = skew(&(y - pose.translation()));
    let mut jp = tsloc_solver::nalgebra::SMatrix::<f64, 3, 6>::zeros();
    jp.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r_t * jy));
    jp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r_t));
    let expected = jp * cov * jp.transpose() + r_t * y_cov * r_t.transpose();
    assert!((back_cov - expected).amax() < 1e-9 * expected.amax());
}

#[test]
fn method_names_round_trip() {
    for m in Method::ALL {
        assert_eq!(Method::from_name(m.name()), Some(m));
    }
    assert_eq!(Method::from_name("nope"), None);
}
