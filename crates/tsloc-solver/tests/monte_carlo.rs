//! Seeded Monte Carlo acceptance tests: the ML estimator reaches the Cramér–Rao bound, its
//! covariance is honest (NEES ≈ 6), and a 15 mm blunder among 6 points is identified.

use tsloc_sim::geometry::{PAPER_DESIGN_4, PAPER_DESIGN_6, points, target_ring};
use tsloc_sim::study::{Scenario, accuracy, blunder};
use tsloc_solver::{InstrumentModel, Method, NoiseModel, SolverConfig};

const TRIALS: usize = 4000;

fn scenario(design: &[[f64; 3]], psi_deg: f64) -> Scenario {
    Scenario {
        label: format!("psi {psi_deg}"),
        design: points(design),
        distance: 10.0,
        psi: psi_deg.to_radians(),
        noise: NoiseModel::new(InstrumentModel::POS150, 0.5e-3),
        targets: target_ring(20.0, 16, 1.0),
    }
}

#[test]
fn ml_is_efficient_and_honest_on_the_paper_design() {
    for (psi, seed) in [(90.0, 11), (180.0, 12)] {
        let s = scenario(&PAPER_DESIGN_4, psi);
        let config = SolverConfig::new(s.noise);
        let results = accuracy(&s, &[Method::Ml], &config, TRIALS, seed).expect("study runs");
        let ml = &results[0];
        println!("{psi}: {ml:?}");
        assert_eq!(ml.failed, 0);
        assert!(
            ml.efficiency <= 1.05,
            "psi {psi}: efficiency {}",
            ml.efficiency
        );
        assert!(
            (5.7..=6.3).contains(&ml.nees_mean),
            "psi {psi}: NEES {}",
            ml.nees_mean
        );
    }
}

#[test]
fn a_15_mm_blunder_among_6_points_is_identified() {
    for (psi, seed) in [(90.0, 21), (180.0, 22)] {
        let s = scenario(&PAPER_DESIGN_6, psi);
        let config = SolverConfig::new(s.noise);
        let r = blunder(&s, &config, 0.015, &[Method::PaperLeastSquares], 2000, seed);
        println!("{psi}: {r:?}");
        let rate = r.identified as f64 / r.trials as f64;
        assert!(
            rate >= 0.95,
            "psi {psi}: identified in {:.1} % of trials",
            rate * 100.0
        );
    }
}
