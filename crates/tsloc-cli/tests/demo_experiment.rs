//! The demo's experiment in-process with its default seed, through the real pty and TCP paths:
//! Procedure B stays flat, Procedure A drifts, tsloc's method ends closer to B than the
//! paper's, and the network of tie points does not drift; a tie that is not there is a warning
//! and the session goes on; and `tsloc demo` as a process writes its report and plot.

mod common;

use tsloc_experiment::{DemoSettings, DemoStep, run_demo};

#[test]
fn procedure_a_drifts_procedure_b_stays_flat_and_tsloc_drifts_less() {
    let settings = DemoSettings::default();
    let mut lines = Vec::new();
    let report = run_demo(&settings, &mut |step| {
        let (DemoStep::Doing(l) | DemoStep::CycleDone(l) | DemoStep::Warning(l)) = step;
        lines.push(l.to_string())
    })
    .expect("demo");
    let cycles = settings.site.cycles;
    assert!(lines.len() >= 4 * cycles, "progress shown: {lines:?}");
    let paper = &report.methods[0];
    let tsloc = &report.methods[1];
    assert_eq!(
        (paper.name.as_str(), tsloc.name.as_str()),
        ("paper", "tsloc")
    );
    assert_eq!(paper.cycles_mm.len(), cycles);
    // A grows: the last two cycles deviate more than the first two, for the paper's method.
    let early = paper.cycles_mm[0] + paper.cycles_mm[1];
    let late = paper.cycles_mm[cycles - 2] + paper.cycles_mm[cycles - 1];
    assert!(late > 1.5 * early, "paper {:?}", paper.cycles_mm);
    assert!(
        paper.truth_mm[cycles - 1] > paper.truth_mm[0],
        "{:?}",
        paper.truth_mm
    );
    // B is flat: its error against the truth never exceeds a third of the paper's final drift
    // and does not grow.
    let b = &report.procedure_b_truth_mm;
    let b_max = b.iter().copied().fold(0.0, f64::max);
    assert!(
        b_max < paper.cycles_mm[cycles - 1] / 3.0,
        "B {b:?} vs paper {:?}",
        paper.cycles_mm
    );
    assert!(b[cycles - 1] < b[0] + 10.0, "B {b:?}");
    // tsloc ends closer to B than the paper does.
    assert!(
        tsloc.cycles_mm[cycles - 1] < paper.cycles_mm[cycles - 1],
        "tsloc {:?} vs paper {:?}",
        tsloc.cycles_mm,
        paper.cycles_mm
    );
    // Every registration used at least its planned points (nothing silently dropped).
    assert!(paper.points.iter().all(|p| p.iter().all(|n| *n >= 3)));
    assert!(tsloc.points.iter().all(|p| p.iter().all(|n| *n >= 8)));
    // The network: every planned tie sighting made, no warning, and against the truth it
    // ends well below both chains and does not grow.
    let network = &report.methods[2];
    assert_eq!(network.name, "tsloc-network");
    assert_eq!(report.ties.per_pair, 3);
    assert_eq!(report.ties.pairs.len(), cycles);
    assert_eq!(report.ties.sightings[1], 0, "{:?}", report.warnings);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    let last = network.truth_mm[cycles - 1];
    assert!(
        last < 0.5 * tsloc.truth_mm[cycles - 1] && last < 0.25 * paper.truth_mm[cycles - 1],
        "network {:?}, tsloc {:?}, paper {:?}",
        network.truth_mm,
        tsloc.truth_mm,
        paper.truth_mm
    );
    let worst = network.truth_mm.iter().copied().fold(0.0, f64::max);
    assert!(worst < 15.0, "network {:?}", network.truth_mm);
    // Its reported 1σ and the plan's prediction are of the same size (a few mm), and the
    // network's σ stays flat where the chain's grows.
    assert!(network.sigma_mm.iter().all(|s| (1.0..10.0).contains(s)));
    assert!(network.sigma_mm[cycles - 1] < 1.5 * network.sigma_mm[0]);
    assert!(tsloc.sigma_mm[cycles - 1] > 2.0 * tsloc.sigma_mm[0]);
    assert_eq!(report.ties.predicted_mm.len(), cycles + 1);
    assert!(
        report
            .ties
            .predicted_mm
            .iter()
            .all(|s| (1.0..10.0).contains(s))
    );
    let j = serde_json::to_value(&report).unwrap();
    assert_eq!(
        j["methods"][0]["cycles_mm"].as_array().unwrap().len(),
        cycles
    );
    assert_eq!(j["site"]["seed"], settings.site.seed);
    // The README's figures for this seed (mean and peak, mm): a change of the simulation's
    // draws or of a method shows here, not only in a reader's eyes. The station turns while
    // the arm moves, on the real clock, so a run differs from the next by hundredths of a
    // millimetre: within 0.15 mm of the printed figure.
    let mean_peak = |m: &tsloc_experiment::MethodSeries| {
        let mean = m.cycles_mm.iter().sum::<f64>() / m.cycles_mm.len() as f64;
        let peak = m.cycles_mm.iter().copied().fold(0.0, f64::max);
        (mean, peak)
    };
    assert_eq!(settings.site.seed, 13);
    for (m, (mean, peak)) in
        [paper, tsloc, network]
            .into_iter()
            .zip([(66.6, 127.9), (57.2, 108.7), (1.7, 2.8)])
    {
        let (got_mean, got_peak) = mean_peak(m);
        assert!(
            (got_mean - mean).abs() <= 0.15 && (got_peak - peak).abs() <= 0.15,
            "{}: mean {got_mean:.3}, peak {got_peak:.3}; the README has {mean} / {peak}",
            m.name
        );
    }
    // Continuous tracking: one static point and a sweep per localisation, in less device time
    // than tsloc's static design (its figures depend on the host's timing, run to run: bounds
    // here, the seeded study in the README).
    let tracking = &report.methods[3];
    assert_eq!(tracking.name, "tsloc-tracking");
    assert!(
        tracking.points.iter().all(|p| *p == [1, 1]),
        "{:?}",
        tracking.points
    );
    // Seed 13 gave 47-58 mm at cycle 5 in five runs against tsloc's 108 (the seeded study over 30 seeds is in
    // docs/demo.md; the host's timing enters a sweep, run to run, and a debug build on a busy
    // host reads the link slower): the bound catches a sweep that fails outright, not the
    // accuracy, which the study states.
    assert!(
        tracking
            .truth_mm
            .iter()
            .all(|e| e.is_finite() && *e < 300.0),
        "{:?}",
        tracking.truth_mm
    );
    for (k, (t, s)) in tracking.device_s.iter().zip(&tsloc.device_s).enumerate() {
        assert!(
            *t > 5.0 && t < s,
            "cycle {}: tracking {t:.1} s, tsloc {s:.1} s",
            k + 1
        );
    }
    let offsets = tracking
        .time_offset_error_ms
        .as_ref()
        .expect("offset errors");
    assert_eq!(offsets.len(), cycles);
    // All finite, the median within 10 ms (0.27 ms RMS in the release study; a debug build on
    // a busy host reads the link slower, and at 200× every real millisecond is 200 of the
    // devices'; one such run once paired a sweep 310 ms off, before the stamps were taken when
    // the prism is seen).
    assert!(offsets.iter().all(|e| e.is_finite()), "{offsets:?}");
    let mut magnitudes: Vec<f64> = offsets.iter().map(|e| e.abs()).collect();
    magnitudes.sort_by(f64::total_cmp);
    assert!(magnitudes[cycles / 2] < 10.0, "{offsets:?}");
    assert!(paper.time_offset_error_ms.is_none());
    // Every sweep's line beyond LOCK's range from the instrument, the demo's as `tsloc sim
    // site`'s letting go under 5 m: no lock lost.
    let losses = tracking.lock_losses.as_ref().expect("lock losses");
    assert_eq!(losses.len(), cycles);
    assert!(losses.iter().all(|n| *n == 0), "{losses:?}");
    assert!(paper.lock_losses.is_none());
}
