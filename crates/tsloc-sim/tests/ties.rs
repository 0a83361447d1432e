//! The experiment site's tie points: planned for every seed, where the crew set them, and what
//! the virtual station makes of them (range, acceptance angle, line of sight, their own noise).

use tsloc_sim::site::{ExperimentSite, SiteParams};

#[test]
fn every_seed_gets_its_ties_planned_between_consecutive_setups() {
    for per_pair in [2, 3] {
        let mut worst: f64 = 0.0;
        let mut count = 0;
        for seed in 1..=30 {
            let site = ExperimentSite::generate(SiteParams {
                seed,
                ties_per_pair: per_pair,
                ..SiteParams::default()
            });
            assert!(
                site.tie_plan_error.is_none(),
                "seed {seed}: {:?}",
                site.tie_plan_error
            );
            assert_eq!(site.tie_pairs.len(), site.params.cycles);
            let plan = site.plan_ties(per_pair).unwrap();
            for (j, pair) in site.tie_pairs.iter().enumerate() {
                assert_eq!(pair.len(), per_pair);
                worst = worst.max(plan.pair_sigma[j]);
            }
            count += site.ties.len();
        }
        println!(
            "{per_pair} per pair: {count} ties over 30 seeds, worst pair σ {:.2} mm",
            worst * 1e3
        );
    }
}
