//! Criterion benchmark of planning: N = 6 target-optimal points among 100 obstacle boxes
//! (seeded layout), POS 150, station 10 m away, 16 targets on a 30 m ring.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tsloc_sim::SimRng;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{Aabb, PlanMethod, Site, Workspace, plan};
use tsloc_solver::{InstrumentModel, NoiseModel};

/// 100 boxes scattered around the robot, none covering the arm base or the station.
fn obstacles(seed: u64) -> Vec<Aabb> {
    let mut rng = SimRng::new(seed);
    let mut boxes = Vec::new();
    while boxes.len() < 100 {
        let c = Vector3::new(
            rng.uniform() * 12.0 - 4.0,
            rng.uniform() * 12.0 - 6.0,
            rng.uniform() * 2.0,
        );
        let h = Vector3::new(
            0.05 + 0.2 * rng.uniform(),
            0.05 + 0.2 * rng.uniform(),
            0.1 + 0.5 * rng.uniform(),
        );
        let b = Aabb::new(c - h, c + h);
        let clear_of =
            |p: Vector3<f64>| (0..3).any(|k| p[k] < b.min[k] - 0.3 || p[k] > b.max[k] + 0.3);
        if clear_of(Vector3::new(0.0, 0.0, 1.0)) && clear_of(Vector3::new(10.0, 0.0, 1.5)) {
            boxes.push(b);
        }
    }
    boxes
}

fn planning(c: &mut Criterion) {
    let boxes = obstacles(7);
    let targets: Vec<Vector3<f64>> = (0..16)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 16.0;
            Vector3::new(30.0 * a.cos(), 30.0 * a.sin(), 1.0)
        })
        .collect();
    let site = Site {
        workspace: Workspace::default(),
        station: Vector3::new(10.0, 0.0, 1.5),
        noise: NoiseModel::new(InstrumentModel::POS150, 0.5e-3),
        targets: &targets,
        obstacles: &boxes,
        end_effector: Some(Vector3::new(0.1, 0.1, 0.15)),
    };
    let mut group = c.benchmark_group("plan");
    group.sample_size(20);
    for method in [
        PlanMethod::TargetOptimal,
        PlanMethod::Paper,
        PlanMethod::PaperScored,
    ] {
        assert!(plan(&site, method, 6).is_ok(), "{method:?}");
        group.bench_function(format!("{}/n6/100-boxes", method.name()), |b| {
            b.iter(|| plan(black_box(&site), method, 6))
        });
    }
    group.finish();
}

criterion_group!(benches, planning);
criterion_main!(benches);
