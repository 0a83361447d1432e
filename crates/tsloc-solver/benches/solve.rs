//! Criterion benchmarks of every estimator at N = 3, 4, 6, 12 points, on seeded simulated
//! POS 150 measurements (D = 10 m, robot side-on, 0.5 mm prism/arm). Each `solve` call includes
//! validation, the degeneracy check, the estimate, its 6×6 covariance and the tests.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use tsloc_sim::SimRng;
use tsloc_sim::geometry::{PAPER_DESIGN_4, PAPER_DESIGN_6, PAPER_L_LAYOUT, points, robot_pose};
use tsloc_sim::measure::observe;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{
    InstrumentModel, Method, NoiseModel, PointPair, SolverConfig, fisher_information, solve,
};

fn twelve() -> Vec<Vector3<f64>> {
    (0..12)
        .map(|k| {
            let a = -1.4 + 2.8 * k as f64 / 11.0;
            let r = if k % 2 == 0 { 2.4 } else { 1.6 };
            Vector3::new(0.1 + r * a.cos().abs(), r * a.sin(), 0.4 + 0.25 * k as f64)
        })
        .collect()
}

fn measured(design: &[Vector3<f64>], noise: &NoiseModel, seed: u64) -> Vec<PointPair> {
    let pose = robot_pose(10.0, 0.3, std::f64::consts::FRAC_PI_2);
    let mut rng = SimRng::new(seed);
    design
        .iter()
        .map(|p| {
            PointPair::polar(
                *p,
                observe(&pose.transform_point(p), noise, &mut rng).expect("visible"),
            )
        })
        .collect()
}

fn estimators(c: &mut Criterion) {
    let noise = NoiseModel::new(InstrumentModel::POS150, 0.5e-3);
    let config = SolverConfig::new(noise);
    let sets = [
        (3, points(&PAPER_L_LAYOUT)),
        (4, points(&PAPER_DESIGN_4)),
        (6, points(&PAPER_DESIGN_6)),
        (12, twelve()),
    ];
    let mut group = c.benchmark_group("solve");
    for (n, design) in &sets {
        let pairs = measured(design, &noise, 42);
        let mut methods = vec![
            Method::Ml,
            Method::Kabsch,
            Method::PaperLeastSquares,
            Method::SumOfNorms,
        ];
        if *n == 3 {
            methods.extend([Method::ThreePoint, Method::ThreePointGramSchmidt]);
        }
        for method in methods {
            assert!(solve(&pairs, method, &config).is_ok(), "{method:?} N={n}");
            group.bench_with_input(BenchmarkId::new(method.name(), n), &pairs, |b, pairs| {
                b.iter(|| solve(black_box(pairs), method, &config))
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("fisher_information");
    let pose = robot_pose(10.0, 0.3, std::f64::consts::FRAC_PI_2);
    for (n, design) in &sets {
        group.bench_with_input(BenchmarkId::from_parameter(n), design, |b, design| {
            b.iter(|| fisher_information(&pose, black_box(design), &noise))
        });
    }
    group.finish();
}

criterion_group!(benches, estimators);
criterion_main!(benches);
