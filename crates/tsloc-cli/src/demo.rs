//! `tsloc demo`'s text: the per-cycle tables and the summary of the experiment's report
//! (the experiment itself is the `tsloc-experiment` crate).

use tsloc_experiment::DemoReport;

/// The per-cycle table and the summary, for people.
pub fn report_text(r: &DemoReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let cycles = r.procedure_b_truth_mm.len();
    let _ = writeln!(
        s,
        "\nXY deviation of the working point, Procedure A against Procedure B (mm)"
    );
    let _ = write!(s, "{:<14}", "cycle");
    for k in 1..=cycles {
        let _ = write!(s, "{k:>8}");
    }
    let _ = writeln!(s, "{:>8}{:>8}", "mean", "peak");
    for m in &r.methods {
        let _ = write!(s, "{:<14}", m.name);
        for v in &m.cycles_mm {
            let _ = write!(s, "{v:>8.1}");
        }
        let mean = m.cycles_mm.iter().sum::<f64>() / m.cycles_mm.len().max(1) as f64;
        let peak = m.cycles_mm.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(s, "{mean:>8.1}{peak:>8.1}");
    }
    let _ = writeln!(s, "\nXY error against the simulation's truth (mm)");
    for m in &r.methods {
        let _ = write!(s, "{:<14}", m.name);
        for v in &m.truth_mm {
            let _ = write!(s, "{v:>8.1}");
        }
        let _ = writeln!(s);
    }
    let _ = write!(s, "{:<14}", "B");
    for v in &r.procedure_b_truth_mm {
        let _ = write!(s, "{v:>8.1}");
    }
    let _ = write!(
        s,
        "\n\n{} moves, {} station measurements, {:.1} s",
        r.moves, r.measurements, r.elapsed_s
    );
    if let Some(n) = r.rws_requests {
        let _ = write!(
            s,
            ", {n} RWS requests ({:.1} per move)",
            n as f64 / r.moves.max(1) as f64
        );
    }
    let _ = writeln!(s);
    s
}
