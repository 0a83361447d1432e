//! Property tests over random poses and point sets: exact recovery without noise, invariance
//! to point order, never a reflection, never a panic, and no heap allocation.

use proptest::prelude::*;
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::so3::log;
use tsloc_solver::{
    Base, InstrumentModel, Method, NoiseModel, PointPair, PolarObservation, Pose, SolveError,
    SolverConfig, Station, StationPoint, solve,
};

fn config() -> SolverConfig {
    SolverConfig::new(NoiseModel::new(InstrumentModel::POS150, 0.5e-3))
}

prop_compose! {
    fn any_pose()(axis in prop::array::uniform3(-1.0f64..1.0), angle in -3.1f64..3.1,
                  t in prop::array::uniform3(-40.0f64..40.0)) -> Pose<Base, Station> {
        let axis = Vector3::from(axis);
        let rot = if axis.norm() > 1e-3 { Rotation3::new(axis.normalize() * angle) } else { Rotation3::identity() };
        // Keep the base away from the station itself.
        let t = Vector3::from(t) + Vector3::new(0.0, 6.0, -1.5);
        Pose::new(rot, t)
    }
}

fn any_points(min: usize, max: usize) -> impl Strategy<Value = Vec<Vector3<f64>>> {
    prop::collection::vec(prop::array::uniform3(-2.5f64..2.5), min..=max).prop_map(|v| {
        v.into_iter()
            .map(|p| Vector3::new(p[0], p[1], p[2] + 1.0))
            .collect()
    })
}

fn pairs(
    pose: &Pose<Base, Station>,
    robot: &[Vector3<f64>],
    noise: &[[f64; 3]],
) -> Option<Vec<PointPair>> {
    robot
        .iter()
        .zip(noise.iter().cycle())
        .map(|(p, n)| {
            let y = pose.transform_point(p) + Vector3::from(*n);
            PolarObservation::from_cartesian(&y).map(|obs| PointPair::polar(*p, obs))
        })
        .collect()
}

fn rotation_gap(a: &Pose<Base, Station>, b: &Pose<Base, Station>) -> f64 {
    log(&(a.rotation() * b.rotation().inverse())).norm()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn exact_data_is_recovered_by_every_general_method(pose in any_pose(), robot in any_points(3, 12)) {
        let data = pairs(&pose, &robot, &[[0.0; 3]]).expect("points away from the station");
        for method in [Method::Ml, Method::Kabsch, Method::PaperLeastSquares, Method::SumOfNorms] {
            match solve(&data, method, &config()) {
                Ok(r) => {
                    prop_assert!(rotation_gap(&r.pose.pose, &pose) < 1e-7, "{:?}", method);
                    prop_assert!((r.pose.pose.translation() - pose.translation()).norm() < 1e-6, "{:?}", method);
                }
                Err(SolveError::Degenerate { .. } | SolveError::DuplicatePoint { .. }) => {}
                Err(e) => prop_assert!(false, "{:?}: {}", method, e),
            }
        }
    }

    #[test]
    fn result_does_not_depend_on_point_order(pose in any_pose(), robot in any_points(4, 10),
                                             noise in prop::collection::vec(prop::array::uniform3(-0.003f64..0.003), 10)) {
        let data = pairs(&pose, &robot, &noise).expect("points away from the station");
        let mut reversed = data.clone();
        reversed.reverse();
        for method in [Method::Ml, Method::Kabsch, Method::PaperLeastSquares] {
            if let (Ok(a), Ok(b)) = (solve(&data, method, &config()), solve(&reversed, method, &config())) {
                prop_assert!(rotation_gap(&a.pose.pose, &b.pose.pose) < 1e-9, "{:?}", method);
                prop_assert!((a.pose.pose.translation() - b.pose.pose.translation()).norm() < 1e-8);
                let mut ra: Vec<usize> = a.rejected().collect();
                let rb: Vec<usize> = b.rejected().map(|i| data.len() - 1 - i).collect();
                ra.sort_unstable();
                let mut rb = rb;
                rb.sort_unstable();
                prop_assert_eq!(ra, rb);
            }
        }
    }

    #[test]
    fn no_method_ever_returns_a_reflection(pose in any_pose(), robot in any_points(3, 8),
                                           noise in prop::collection::vec(prop::array::uniform3(-0.05f64..0.05), 8)) {
        // Up to 5 cm of noise, three (always coplanar) to eight points.
        let data = pairs(&pose, &robot, &noise).expect("points away from the station");
        for method in Method::ALL {
            if let Ok(r) = solve(&data, method, &config()) {
                let m = r.pose.pose.rotation().matrix();
                prop_assert!((m.determinant() - 1.0).abs() < 1e-9, "{:?}", method);
                prop_assert!((m.transpose() * m - tsloc_solver::nalgebra::Matrix3::identity()).amax() < 1e-9);
                prop_assert!(r.pose.covariance.iter().all(|x| x.is_finite()));
            }
        }
    }

    #[test]
    fn arbitrary_numbers_never_panic(values in prop::collection::vec(
        prop_oneof![any::<f64>(), -1e3f64..1e3, Just(f64::NAN), Just(f64::INFINITY), Just(0.0), Just(1e300)], 6..=60),
        polar in any::<bool>()) {
        let data: Vec<PointPair> = values.chunks_exact(6).map(|c| {
            let robot = Vector3::new(c[0], c[1], c[2]);
            let station = if polar {
                StationPoint::Polar(PolarObservation::new(c[3], c[4], c[5]))
            } else {
                StationPoint::Cartesian(Vector3::new(c[3], c[4], c[5]))
            };
            PointPair { robot, station }
        }).collect();
        for method in Method::ALL {
            if let Ok(r) = solve(&data, method, &config()) {
                prop_assert!(r.pose.pose.translation().iter().all(|x| x.is_finite()));
                prop_assert!(r.pose.pose.rotation().matrix().iter().all(|x| x.is_finite()));
            }
        }
    }
}

#[test]
fn solving_allocates_nothing() {
    let pose = Pose::<Base, Station>::new(
        Rotation3::from_euler_angles(0.0, 0.0, 1.0),
        Vector3::new(2.0, 10.0, -1.5),
    );
    let robot: Vec<Vector3<f64>> = (0..12)
        .map(|i| {
            let a = i as f64 * 0.5;
            Vector3::new(1.2 + a.cos(), 2.0 * a.sin(), 0.3 + 0.2 * i as f64)
        })
        .collect();
    let mut data = pairs(
        &pose,
        &robot,
        &[[0.001, -0.002, 0.0005], [0.0, 0.001, -0.001]],
    )
    .unwrap();
    data[5].station =
        StationPoint::Cartesian(pose.transform_point(&robot[5]) + Vector3::new(0.02, 0.0, 0.0));
    let cfg = config();
    for method in [
        Method::Ml,
        Method::Kabsch,
        Method::PaperLeastSquares,
        Method::SumOfNorms,
    ] {
        let mut ok = false;
        let info = allocation_counter::measure(|| {
            ok = solve(&data, method, &cfg).is_ok();
        });
        assert!(ok, "{method:?}");
        assert_eq!(info.count_total, 0, "{method:?} allocated");
    }
}
