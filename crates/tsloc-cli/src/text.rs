//! Plain-text rendering of results for people.

use std::fmt::Write as _;

use tsloc_solver::ARCSEC;

use tsloc::outcome::Outcome;
use tsloc_solver::horizontal_sigma;

/// " (the budget B s)" when a planned sweep was planned within a time budget, else nothing.
pub(crate) fn budget_note(outcome: &tsloc::plan_file::SweepOutcome) -> String {
    outcome
        .time_budget_s
        .map_or_else(String::new, |b| format!(" (the budget {b:.1} s)"))
}

/// A readable block for one `tsloc solve` outcome.
pub fn outcome_text(index: usize, outcome: &Outcome) -> String {
    let mut s = String::new();
    let (problem, r) = match (&outcome.problem, &outcome.result) {
        (_, Err(e)) => {
            let _ = writeln!(
                s,
                "problem {index} (line {}): FAILED [{}] {}",
                outcome.line, e.kind, e.message
            );
            return s;
        }
        (Some(p), Ok(r)) => (p, r),
        (None, Ok(_)) => return s,
    };
    let rejected: Vec<usize> = r.rejected().collect();
    let _ = writeln!(
        s,
        "problem {index} (line {}): method {}, {} points{}",
        outcome.line,
        r.method.name(),
        r.points.len(),
        if rejected.is_empty() {
            String::new()
        } else {
            format!(", rejected as blunders: {rejected:?}")
        }
    );
    let t = r.pose.pose.translation();
    let c = &r.pose.covariance;
    let sd = |k: usize| c[(k, k)].max(0.0).sqrt();
    let _ = writeln!(
        s,
        "  base origin   x {:>11.4} m  y {:>11.4} m  z {:>9.4} m   1σ {:.2} / {:.2} / {:.2} mm",
        t.x,
        t.y,
        t.z,
        sd(3) * 1e3,
        sd(4) * 1e3,
        sd(5) * 1e3
    );
    let (roll, pitch, yaw) = r.pose.pose.rotation().euler_angles();
    let _ = writeln!(
        s,
        "  orientation   yaw {:>9.4}°  pitch {:>7.4}°  roll {:>7.4}°   1σ yaw {:.1}\"  tilt {:.1}\" / {:.1}\"",
        yaw.to_degrees(),
        pitch.to_degrees(),
        roll.to_degrees(),
        sd(2) / ARCSEC,
        sd(0) / ARCSEC,
        sd(1) / ARCSEC
    );
    let _ = writeln!(
        s,
        "  fit           chi2 {:.2} on {} dof, p = {:.3}, s0 = {:.2}: global test {}",
        r.fit.chi2,
        r.fit.dof,
        r.fit.p_value,
        r.fit.sigma0(),
        if r.fit.passed { "passed" } else { "FAILED" }
    );
    let _ = writeln!(
        s,
        "  point   residual x / y / z (mm)         local test (p)"
    );
    for (i, p) in r.points.iter().enumerate() {
        let test = p
            .local_test
            .map(|t| format!("{:.3}", t.p_value))
            .unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "  {i:>5}   {:>8.2} {:>8.2} {:>8.2}        {test}{}",
            p.residual.x * 1e3,
            p.residual.y * 1e3,
            p.residual.z * 1e3,
            if p.rejected { "   rejected" } else { "" }
        );
    }
    for q in &problem.targets {
        let (y, cov) = r.target(q);
        let _ = writeln!(
            s,
            "  target ({:.2}, {:.2}, {:.2}) -> station ({:.4}, {:.4}, {:.4}) m, horizontal 1σ {:.2} mm",
            q.x,
            q.y,
            q.z,
            y.x,
            y.y,
            y.z,
            horizontal_sigma(&cov) * 1e3
        );
    }
    s
}
