//! What a localisation reports, to the journal, as JSON and for people: the single run's pose,
//! targets, tests and gate, and the network's adjustment after a run.

use serde::{Deserialize, Serialize};
use tsloc_solver::PoseWithCovariance;

use crate::procedures::{Gate, Localization, Record};
use crate::site::SessionConfig;

/// A localisation's result: the pose (station ← base) and its uncertainty, the predicted error
/// at each target, the tests and the gate. `tsloc localize --json` prints it and the journal's
/// `result` record holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// The pose and its 1σ.
    pub pose_station_from_base: PoseReport,
    /// The predicted horizontal 1σ at each target.
    pub targets: Vec<TargetReport>,
    /// Points used.
    pub points: usize,
    /// Points rejected by the blunder tests (indices into the points).
    pub rejected: Vec<usize>,
    /// The global test.
    pub chi2: Chi2Report,
    /// The quality gate.
    pub gate: Gate,
    /// Planning rounds.
    pub rounds: usize,
    /// The sweep, for a tracking localisation (`points` and `rejected` then count samples).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingReport>,
}

/// What a tracking localisation adds to its report: the time offset it found, its streams'
/// bookkeeping (nothing invented: every gap with its sample numbers) and both clock mappings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingReport {
    /// The prism positions swept through, base frame, m (the first measured statically).
    pub waypoints_base_m: Vec<[f64; 3]>,
    /// What the sweep's path was predicted to give when it was planned (absent in reports
    /// written before sweeps were planned for their path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planned: Option<PlannedSweepReport>,
    /// The time offset left between the two clocks after their mappings (the station's stamps
    /// plus this are the controller's instants), ms.
    pub time_offset_ms: f64,
    /// Its 1σ, ms.
    pub time_offset_sigma_ms: f64,
    /// The angle–distance lag found and its 1σ, ms, when it was modelled
    /// (`localize.angle_lag_sigma_ms`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_lag_ms: Option<[f64; 2]>,
    /// The sweeps the fit is of: the last and those before it fitted with it (a second round's
    /// sweep with the first's when that one's χ² test passed); 1 in reports written before
    /// second rounds.
    #[serde(default = "crate::procedures::one_sweep")]
    pub sweeps: usize,
    /// Station samples the last sweep read (new measurements); with [`Self::gaps`],
    /// [`Self::lock_losses`] and [`Self::robot_samples`], its own.
    pub samples: usize,
    /// Samples left out because the offset (or the lag) put them past an end of the pose
    /// stream.
    pub outside: usize,
    /// Readings that repeated a measurement.
    pub repeats: u32,
    /// Gaps in the station's stream: the sample before, measurements missed.
    pub gaps: Vec<(u32, u32)>,
    /// Times the lock was lost.
    pub lock_losses: usize,
    /// Pose samples the controller streamed.
    pub robot_samples: usize,
    /// The station's clock against the host's: drift, ppm, and its 1σ.
    pub station_drift_ppm: [f64; 2],
    /// The controller's clock against the host's: drift, ppm, and its 1σ.
    pub robot_drift_ppm: [f64; 2],
}

/// What a sweep's path is predicted to give before the arm moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedSweepReport {
    /// RMS over the targets of the predicted horizontal 1σ, mm.
    pub rms_horizontal_sigma_mm: f64,
    /// The time offset's predicted 1σ, ms.
    pub time_offset_sigma_ms: f64,
    /// The station samples the lines were predicted to give.
    pub samples: usize,
    /// The time the lines take in motion, s.
    pub duration_s: f64,
    /// The nearest the path comes to where the rough setup put the instrument, m.
    pub nearest_range_m: f64,
}

impl PlannedSweepReport {
    /// The report of `plan`.
    pub fn of(plan: &tsloc_solver::plan::SweepPlan) -> Self {
        Self {
            rms_horizontal_sigma_mm: plan.rms_horizontal_sigma * 1e3,
            time_offset_sigma_ms: plan.time_offset_sigma * 1e3,
            samples: plan.samples,
            duration_s: plan.duration_s,
            nearest_range_m: plan.nearest_range,
        }
    }
}

/// The pose station ← base with the 1σ of its covariance's diagonal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseReport {
    /// Translation, metres.
    pub translation_m: [f64; 3],
    /// Roll, pitch, yaw, radians.
    pub rotation_rpy_rad: [f64; 3],
    /// 1σ of the rotation about x, y, z, mrad.
    pub sigma_rotation_mrad: [f64; 3],
    /// 1σ of the translation along x, y, z, mm.
    pub sigma_translation_mm: [f64; 3],
}

/// One target's predicted error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetReport {
    /// The target, base frame, metres.
    pub base_m: [f64; 3],
    /// Its predicted horizontal 1σ, mm.
    pub horizontal_sigma_mm: f64,
}

/// The global χ² test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chi2Report {
    /// Ω.
    pub value: f64,
    /// Degrees of freedom.
    pub dof: u32,
    /// P(χ²(dof) > Ω).
    pub p: f64,
    /// Whether it passed.
    pub passed: bool,
}

impl From<&tsloc_solver::Fit> for Chi2Report {
    fn from(fit: &tsloc_solver::Fit) -> Self {
        Self {
            value: fit.chi2,
            dof: fit.dof,
            p: fit.p_value,
            passed: fit.passed,
        }
    }
}

/// The result of a localisation for `config`'s targets.
pub fn report(l: &Localization, config: &SessionConfig) -> Report {
    let fit = &l.registration.fit;
    Report {
        pose_station_from_base: pose_report(&l.registration.pose),
        targets: target_reports(config, &l.target_sigmas),
        points: l.measured.len(),
        rejected: l.registration.rejected().collect(),
        chi2: Chi2Report::from(fit),
        gate: l.gate.clone(),
        rounds: l.rounds,
        tracking: None,
    }
}

/// The predicted 1σ at each of `config`'s targets.
pub(crate) fn target_reports(config: &SessionConfig, sigmas: &[f64]) -> Vec<TargetReport> {
    config
        .task
        .targets
        .iter()
        .zip(sigmas)
        .map(|(t, s)| TargetReport {
            base_m: *t,
            horizontal_sigma_mm: s * 1e3,
        })
        .collect()
}

/// Three numbers, comma-separated, with `digits` decimals.
fn three(v: &[f64; 3], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A pose named `what` (e.g. "station ← base") with its 1σ, and the predicted error at each
/// target, for people.
pub fn pose_text(what: &str, p: &PoseReport, targets: &[TargetReport]) -> String {
    let mut s = format!(
        "pose ({what}): t = [{}] m, rpy = [{}] rad\n1σ translation [{}] mm, rotation [{}] mrad\n",
        three(&p.translation_m, 4),
        three(&p.rotation_rpy_rad, 5),
        three(&p.sigma_translation_mm, 2),
        three(&p.sigma_rotation_mrad, 2)
    );
    for t in targets {
        s += &format!(
            "target [{}]: predicted horizontal 1σ {:.2} mm\n",
            three(&t.base_m, 3),
            t.horizontal_sigma_mm
        );
    }
    s
}

/// A pose and the 1σ of its covariance's diagonal.
pub fn pose_report<F, T>(p: &PoseWithCovariance<F, T>) -> PoseReport {
    let t = p.pose.translation();
    let (roll, pitch, yaw) = p.pose.rotation().euler_angles();
    let sd = |i: usize, scale: f64| p.covariance[(i, i)].max(0.0).sqrt() * scale;
    PoseReport {
        translation_m: [t.x, t.y, t.z],
        rotation_rpy_rad: [roll, pitch, yaw],
        sigma_rotation_mrad: [sd(0, 1e3), sd(1, 1e3), sd(2, 1e3)],
        sigma_translation_mm: [sd(3, 1e3), sd(4, 1e3), sd(5, 1e3)],
    }
}

/// The result for people.
pub fn report_text(r: &Report) -> String {
    let mut s = pose_text("station ← base", &r.pose_station_from_base, &r.targets);
    s += &format!(
        "{} points, rejected {:?}, χ² {:.2} on {} dof ({}), quality gate {}\n",
        r.points,
        r.rejected,
        r.chi2.value,
        r.chi2.dof,
        if r.chi2.passed { "passed" } else { "failed" },
        if r.gate.passed { "PASSED" } else { "FAILED" }
    );
    if let Some(t) = &r.tracking {
        let fitted = if t.sweeps > 1 {
            format!(
                "; {} used of {} sweeps fitted together (round {})",
                r.points, t.sweeps, r.rounds
            )
        } else {
            format!(", {} used", r.points)
        };
        s += &format!(
            "tracking: {} sample(s) read{fitted}, {} gap(s), {} lost lock(s), {} pose sample(s); time offset {:.2} ms (1σ {:.2} ms)\n",
            t.samples,
            t.gaps.len(),
            t.lock_losses,
            t.robot_samples,
            t.time_offset_ms,
            t.time_offset_sigma_ms
        );
        if let Some([lag, sigma]) = t.angle_lag_ms {
            s += &format!("angle-distance lag {lag:.2} ms (1σ {sigma:.2} ms)\n");
        }
        if let Some(p) = &t.planned {
            s += &format!(
                "the sweep as planned: RMS 1σ {:.2} mm at the targets, time offset 1σ {:.2} ms, {} sample(s) in {:.1} s, no nearer than {:.2} m\n",
                p.rms_horizontal_sigma_mm,
                p.time_offset_sigma_ms,
                p.samples,
                p.duration_s,
                p.nearest_range_m
            );
        }
    }
    s
}

/// One line of progress for people, for the records that mark a step.
pub fn progress_line(record: &Record) -> Option<String> {
    match record {
        Record::Planned {
            round,
            remeasure,
            points,
        } => Some(format!(
            "round {round}: {} {} point(s)",
            if *remeasure {
                "measuring again"
            } else {
                "measuring"
            },
            points.len()
        )),
        Record::Moved { commanded, .. } => Some(format!(
            "moved to ({:.3}, {:.3}, {:.3}) m",
            commanded[0], commanded[1], commanded[2]
        )),
        Record::Observed(m) => Some(format!(
            "  measured: Hz {:.4}°, V {:.4}°, {:.4} m",
            m.observation[0].to_degrees(),
            m.observation[1].to_degrees(),
            m.observation[2]
        )),
        Record::Missed { reason, .. } => Some(format!("  missed: {reason}")),
        Record::Solved {
            points, rejected, ..
        } => Some(format!(
            "solved with {points} point(s), {} rejected",
            rejected.len()
        )),
        Record::Gate(g) => Some(format!(
            "quality gate {}: worst predicted 1σ {:.2} mm (tolerance {:.2} mm)",
            if g.passed { "passed" } else { "not passed" },
            g.worst_sigma_m * 1e3,
            g.tolerance_m * 1e3
        )),
        Record::Tie { tie, .. } => Some(format!("  tie {tie} measured")),
        Record::TieMissed { tie, reason, .. } => Some(format!(
            "  tie {tie} not measured ({reason}): this setup leans on the robot's points alone for it"
        )),
        Record::TrackingGap {
            after,
            missed,
            gap_ms,
        } => Some(format!(
            "  tracking gap after sample {after}: {missed} measurement(s) missed ({gap_ms} ms)"
        )),
        Record::LockLost { after } => Some(match after {
            Some(n) => format!("  lock lost after sample {n}"),
            None => "  lock lost before the first sample".to_string(),
        }),
        Record::Relocked { found, .. } => Some(
            if *found {
                "  prism found and locked onto again"
            } else {
                "  prism not found again: the sweep goes on without the lock"
            }
            .to_string(),
        ),
        Record::BaseShift(s) => Some(format!(
            "base shift: {:.2} mm horizontally (1σ {:.2} mm) over {} sample(s), at {:.2} s",
            s.horizontal_mm, s.horizontal_sigma_mm, s.samples, s.t
        )),
        Record::Refined {
            line,
            lines,
            pose,
            points,
            sweeps,
            ..
        } => {
            let c = &pose.covariance;
            let sigma = |i: usize| c[(i, i)].max(0.0).sqrt() * 1e3;
            let with = match sweeps.saturating_sub(1) {
                0 => String::new(),
                earlier => format!(" (with {earlier} sweep(s) before)"),
            };
            Some(format!(
                "  refined after line {line} of {lines}{with}: {points} sample(s), 1σ [{:.2}, {:.2}, {:.2}] mm",
                sigma(3),
                sigma(4),
                sigma(5)
            ))
        }
        Record::Control { .. } | Record::Tracked { .. } | Record::Streamed { .. } => None,
    }
}

/// A tie's adjusted position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TieReport {
    /// Its index in `[[network.ties]]`.
    pub tie: usize,
    /// Its position in the first setup's frame, m.
    pub site_m: [f64; 3],
    /// 1σ along x, y, z, mm.
    pub sigma_mm: [f64; 3],
}

/// The network's result after a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkReport {
    /// This run's setup.
    pub setup: usize,
    /// This run's stop.
    pub stop: usize,
    /// This stop's pose, first setup ← base, with its 1σ.
    pub pose_site_from_base: PoseReport,
    /// The predicted horizontal 1σ at each of the task's targets at this stop.
    pub targets: Vec<TargetReport>,
    /// Every stop so far, first setup ← base.
    pub stops: Vec<PoseReport>,
    /// Every tie measured so far.
    pub ties: Vec<TieReport>,
    /// Observations adjusted (robot points and tie sightings of every run).
    pub observations: usize,
    /// Observations the blunder tests removed (indices in the session's order).
    pub rejected: Vec<usize>,
    /// The global test of the adjustment.
    pub chi2: Chi2Report,
    /// What did not go as planned (a tie not measured; the adjustment failed and this stop is
    /// on the chain).
    pub warnings: Vec<String>,
}

/// The network's result for people.
pub fn network_report_text(r: &NetworkReport) -> String {
    let mut s = format!("network, setup {} stop {}: ", r.setup, r.stop);
    s += &pose_text("setup 0 ← base", &r.pose_site_from_base, &r.targets);
    s += &format!(
        "{} stops, {} ties, {} observations, rejected {:?}, χ² {:.2} on {} dof ({})\n",
        r.stops.len(),
        r.ties.len(),
        r.observations,
        r.rejected,
        r.chi2.value,
        r.chi2.dof,
        if r.chi2.passed { "passed" } else { "failed" }
    );
    for w in &r.warnings {
        s += &format!("warning: {w}\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tracking report as JSON, with or without what its sweep was planned to give.
    fn tracking_json(planned: bool) -> String {
        let planned = if planned {
            r#""planned": {"rms_horizontal_sigma_mm": 3.84, "time_offset_sigma_ms": 0.6,
                "samples": 169, "duration_s": 16.7, "nearest_range_m": 5.84},"#
        } else {
            ""
        };
        format!(
            r#"{{"pose_station_from_base": {{"translation_m": [1, 2, 3], "rotation_rpy_rad": [0, 0, 0],
                "sigma_rotation_mrad": [0.1, 0.1, 0.1], "sigma_translation_mm": [1, 1, 1]}},
              "targets": [], "points": 150, "rejected": [],
              "chi2": {{"value": 440.0, "dof": 443, "p": 0.5, "passed": true}},
              "gate": {{"chi2_passed": true, "worst_sigma_m": 0.004, "tolerance_m": 0.0095, "passed": true}},
              "rounds": 1,
              "tracking": {{"waypoints_base_m": [[0, 1, 1]], {planned} "time_offset_ms": -8.9,
                "time_offset_sigma_ms": 0.6, "samples": 150, "outside": 0, "repeats": 0, "gaps": [],
                "lock_losses": 0, "robot_samples": 2000, "station_drift_ppm": [50, 1],
                "robot_drift_ppm": [0, 1]}}}}"#
        )
    }

    #[test]
    fn a_tracking_report_says_what_its_sweep_was_planned_to_give_and_older_ones_still_read() {
        let older: Report = serde_json::from_str(&tracking_json(false)).unwrap();
        assert_eq!(older.tracking.as_ref().unwrap().planned, None);
        assert!(!report_text(&older).contains("the sweep as planned"));
        let planned: Report = serde_json::from_str(&tracking_json(true)).unwrap();
        let text = report_text(&planned);
        assert!(
            text.contains(
                "the sweep as planned: RMS 1σ 3.84 mm at the targets, time offset 1σ 0.60 ms, \
                 169 sample(s) in 16.7 s, no nearer than 5.84 m"
            ),
            "{text}"
        );
        // And back: the field written as it was read.
        let again = serde_json::to_value(&planned).unwrap();
        assert_eq!(again["tracking"]["planned"]["samples"], 169);
    }
}
