//! `tsloc localize` in continuous tracking (`[localize] mode = "tracking"`, `--tracking`): the
//! sweep's points planned for the task's targets, toured from where the arm is, swept with the
//! instrument locked on the prism and the controller's pose streamed, the kinematic fit gated
//! as a static localisation is, every sample into the journal as it comes.

use tsloc_robot::controller::RobotController;
use tsloc_robot::stream::PoseStream;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::plan::{self, SweepPlan};
use tsloc_station::tracking::TrackingStation;

use crate::error::SessionError;
use crate::journal::SessionRecord;
use crate::procedures::{
    DeviceClocks, Gate, ProcedureError, Record, Sink, SweepError, SweepLocalization,
    SweepRecordings, localize_tracking_after, sharpened_aim,
};
use crate::report::{
    Chi2Report, PlannedSweepReport, Report, TrackingReport, pose_report, target_reports,
};
use crate::session::{
    OpenedJournal, SessionControl, append_head, conclude_tracking, with_host_clock,
};
use crate::site::SessionConfig;

/// What a tracking localisation gave: the sweep and its fit, the points it swept through, the
/// predicted error at the task's targets and the gate.
#[derive(Debug, Clone)]
pub struct TrackingLocalization {
    /// The sweep: its fit, its streams' bookkeeping, both clock mappings.
    pub sweep: SweepLocalization,
    /// The prism positions swept through, base frame, m, in the order swept (the first
    /// measured statically).
    pub waypoints: Vec<Vector3<f64>>,
    /// The sweep's plan: what its path was predicted to give before the arm moved.
    pub planned: SweepPlan,
    /// The predicted horizontal 1σ at each target, metres.
    pub target_sigmas: Vec<f64>,
    /// The gate: the fit's χ² test and the worst predicted 1σ against the tolerance.
    pub gate: Gate,
    /// The sweeps made (a failed gate sweeps again, up to `[localize] max_sweeps`).
    pub rounds: usize,
}

/// Plans round `round`'s sweep for the task's targets (`[localize] sweep_points` waypoints and
/// two more each round after the first, seen from where `aim` puts the instrument, every line
/// beyond LOCK's range): the tour from where the arm is (from the plan's first end when its
/// pose cannot be read: the first move then says why) predicted to give the smallest error at
/// the targets.
fn sweep_plan<R: RobotController>(
    config: &SessionConfig,
    aim: &tsloc_solver::Pose<tsloc_solver::Base, tsloc_solver::Station>,
    round: usize,
    robot: &mut R,
    sink: &mut dyn Sink,
) -> Result<SweepPlan, ProcedureError> {
    let settings = config.localize_settings();
    let site = settings.plan_site(aim, config.noise());
    let at = robot
        .tcp_pose()
        .ok()
        .map(|p| Vector3::from(p.pose.translation));
    let design = config.sweep_design();
    let design = plan::SweepDesign {
        waypoints: (design.waypoints + 2 * round.saturating_sub(1)).min(plan::MAX_PLAN_POINTS),
        ..design
    };
    let planned = plan::plan_sweep(&site, &design, at).map_err(ProcedureError::Plan)?;
    sink.record(Record::Planned {
        round,
        remeasure: false,
        points: planned.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect(),
    })?;
    let column = config.localize.unwrap_or_default().column_radius_m;
    let tool = settings.end_effector.unwrap_or_else(Vector3::zeros);
    check_sweep_path(at, &planned.waypoints, &settings.obstacles, &tool, column)?;
    Ok(planned)
}

/// Refuses, before anything moves, a sweep whose lines would pass through an obstacle (the
/// end-effector's box `tool` along the lines between the points; the prism alone on the move
/// from where the arm is, `arm`, to the first point, line 0) or come closer than `column_m` to
/// the base's vertical axis (the lines between the points): the planner's own test
/// ([`plan::first_blocked_line`]), made again on what is about to move.
fn check_sweep_path(
    arm: Option<Vector3<f64>>,
    waypoints: &[Vector3<f64>],
    obstacles: &[tsloc_solver::plan::Aabb],
    tool: &Vector3<f64>,
    column_m: f64,
) -> Result<(), ProcedureError> {
    match plan::first_blocked_line(arm, waypoints, obstacles, tool, column_m) {
        Some((line, blocked)) => Err(ProcedureError::Sweep(SweepError::Path { line, blocked })),
        None => Ok(()),
    }
}

/// One tracking localisation into an opened journal: the sweep planned and made, its fit gated
/// (the χ² test, the worst predicted 1σ at the targets against the tolerance), the report
/// journalled. A resumed journal's earlier samples stay in it and the sweep is made again
/// (their clock mappings ended with the process that made them). A failure or a stop request
/// stops the arm and ends LOCK and the instrument's measurement.
pub fn localize_tracking_with_journal<S, R>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    opened: &mut OpenedJournal,
    control: &mut SessionControl<'_>,
) -> Result<TrackingLocalization, SessionError>
where
    S: TrackingStation + Send,
    R: PoseStream,
{
    append_head(config, opened)?;
    if opened.resumed {
        // A process that was killed mid-sweep left the instrument locked and tracking.
        let _ = station.stop_tracking();
    }
    let done = opened.done.clone();
    let result = with_host_clock(opened, control, |clock, sink| {
        sweep_and_gate(config, station, robot, &done, (clock, sink))
    });
    conclude_tracking((opened, control), station, robot, result, |t| {
        SessionRecord::Result {
            report: tracking_report(t, config),
        }
    })
}

/// The sweep through the planned points and its gate; `done`, the points a resumed journal
/// holds, sharpen the aim. A failed gate sweeps again, up to `[localize] max_sweeps` in all,
/// with two more waypoints each time (up to the planner's 16): planned from the pose the last
/// sweep gave and fitted with the sweeps before when their fit passed its χ² test (only the
/// predicted error was too large: more of the same data); planned as before, aimed with its
/// point measured at rest and fitted alone when it did not. A later round that cannot be
/// planned (no clear tour, none within the time budget) leaves the last round's result.
fn sweep_and_gate<S: TrackingStation + Send, R: PoseStream>(
    config: &SessionConfig,
    station: &mut S,
    robot: &mut R,
    done: &[crate::procedures::Measured],
    (clock, sink): (&dyn Fn() -> tsloc_time::Instant, &mut dyn Sink),
) -> Result<TrackingLocalization, ProcedureError> {
    let settings = config.localize_settings();
    let max_sweeps = config.localize.unwrap_or_default().max_sweeps;
    // The first round plans from the rough setup and aims from what the journal holds (a
    // resumed session starts again at round 1, its rounds counted afresh); later rounds plan
    // and aim from the last fit that passed its χ² test.
    let mut plan_from = config.guess();
    let mut aim = sharpened_aim(&plan_from, done, config.noise());
    // One mapping of each clock for the whole session: the sweeps fitted together share it.
    let mut clocks = DeviceClocks::new();
    let mut earlier: Vec<SweepRecordings> = Vec::new();
    let mut round = 0;
    // The last round's result, for a later round that cannot be planned.
    let mut last: Option<TrackingLocalization> = None;
    loop {
        round += 1;
        sink.checkpoint()?;
        let planned = match (
            sweep_plan(config, &plan_from, round, robot, sink),
            last.take(),
        ) {
            (Ok(planned), _) => planned,
            // A later round that cannot be planned (its waypoints beyond the time budget, a
            // path refused) leaves the last round's result, its gate failed.
            (
                Err(ProcedureError::Plan(_) | ProcedureError::Sweep(SweepError::Path { .. })),
                Some(done),
            ) => {
                return Ok(done);
            }
            (Err(e), _) => return Err(e),
        };
        let waypoints = planned.waypoints.to_vec();
        let sweep = localize_tracking_after(
            &earlier,
            station,
            robot,
            &aim,
            &config.sweep_settings(waypoints.clone()),
            &config.measure_settings(),
            (clock, &mut clocks),
            sink,
        )?;
        let (target_sigmas, gate) = settings.gate(&sweep.fit.pose, sweep.chi2_passed);
        sink.record(Record::Gate(gate.clone()))?;
        let passed = gate.passed;
        if sweep.chi2_passed {
            aim = sweep.fit.pose.pose;
            plan_from = aim;
            earlier.push(sweep.recordings.clone());
        } else {
            // A fit that failed its test is trusted for nothing: the next sweep is planned as
            // this one was, aimed with its point measured at rest, and fitted alone.
            aim = sharpened_aim(&aim, core::slice::from_ref(&sweep.start), config.noise());
            earlier.clear();
        }
        let this = TrackingLocalization {
            sweep,
            waypoints,
            planned,
            target_sigmas,
            gate,
            rounds: round,
        };
        if passed || round >= max_sweeps {
            return Ok(this);
        }
        last = Some(this);
    }
}

/// The result of a tracking localisation for `config`'s targets.
pub fn tracking_report(t: &TrackingLocalization, config: &SessionConfig) -> Report {
    let s = &t.sweep;
    let fit = &s.fit;
    let dof = fit.dof as u32;
    Report {
        pose_station_from_base: pose_report(&fit.pose),
        targets: target_reports(config, &t.target_sigmas),
        points: fit.used,
        rejected: fit.rejected.iter().copied().collect(),
        chi2: Chi2Report {
            value: fit.chi2,
            dof,
            p: tsloc_solver::stats::chi2_sf(fit.chi2, dof),
            passed: s.chi2_passed,
        },
        gate: t.gate.clone(),
        rounds: t.rounds,
        tracking: Some(TrackingReport {
            waypoints_base_m: t.waypoints.iter().map(|p| [p.x, p.y, p.z]).collect(),
            planned: Some(PlannedSweepReport::of(&t.planned)),
            time_offset_ms: fit.time_offset * 1e3,
            time_offset_sigma_ms: fit.time_offset_sigma * 1e3,
            angle_lag_ms: (fit.angle_lag_sigma > 0.0)
                .then_some([fit.angle_lag * 1e3, fit.angle_lag_sigma * 1e3]),
            sweeps: s.sweeps,
            samples: s.samples,
            outside: fit.outside.len(),
            repeats: s.repeats,
            gaps: s.gaps.clone(),
            lock_losses: s.lock_losses,
            robot_samples: s.robot_samples,
            station_drift_ppm: [s.station_clock.drift_ppm, s.station_clock.drift_sigma_ppm],
            robot_drift_ppm: [s.robot_clock.drift_ppm, s.robot_clock.drift_sigma_ppm],
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedures::PathBlock;
    use tsloc_solver::plan::{Aabb, distance_from_axis};

    fn at(azimuth_deg: f64, r: f64) -> Vector3<f64> {
        let a = azimuth_deg.to_radians();
        Vector3::new(r * a.cos(), r * a.sin(), 1.0)
    }

    #[test]
    fn the_tour_goes_around_the_base_never_across_its_widest_gap() {
        // Points on both sides of the base, given in the planner's order (across, and back).
        let points = [at(0.0, 2.0), at(170.0, 2.0), at(20.0, 2.0), at(150.0, 2.0)];
        let toured = plan::around_the_base(&points, None);
        assert_eq!(
            toured.as_slice(),
            [at(0.0, 2.0), at(20.0, 2.0), at(150.0, 2.0), at(170.0, 2.0)]
        );
        // Every line keeps well clear of the axis: the nearest, 20° to 150°, at 2 cos 65°.
        let nearest = toured
            .windows(2)
            .map(|w| distance_from_axis(&w[0], &w[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            (nearest - 2.0 * 65f64.to_radians().cos()).abs() < 1e-9,
            "{nearest}"
        );
        assert!(check_sweep_path(None, &toured, &[], &Vector3::zeros(), 0.3).is_ok());
        // The planner's order crosses the column (0° to 170° passes 0.17 m from the axis).
        let across = check_sweep_path(None, &points, &[], &Vector3::zeros(), 0.3);
        assert!(
            matches!(
                across,
                Err(ProcedureError::Sweep(SweepError::Path {
                    line: 1,
                    blocked: PathBlock::Column { .. }
                }))
            ),
            "{across:?}"
        );
        // From an arm nearer the other end, the same tour the other way round.
        let back = plan::around_the_base(&points, Some(at(175.0, 1.5)));
        assert_eq!(back[0], at(170.0, 2.0));
        assert_eq!(back[3], at(0.0, 2.0));
    }

    #[test]
    fn a_sweep_through_an_obstacle_is_refused_before_anything_moves() {
        let wall = Aabb::new(Vector3::new(1.8, -0.1, 0.0), Vector3::new(2.1, 0.1, 2.0));
        let points = [at(-20.0, 2.0), at(20.0, 2.0)];
        let refused = check_sweep_path(None, &points, &[wall], &Vector3::zeros(), 0.3);
        assert!(
            matches!(
                refused,
                Err(ProcedureError::Sweep(SweepError::Path {
                    line: 1,
                    blocked: PathBlock::Obstacle(0)
                }))
            ),
            "{refused:?}"
        );
        // The move from where the arm is to the first point is line 0.
        let from = Some(Vector3::new(2.0, -1.0, 1.0));
        let refused = check_sweep_path(
            from,
            &[Vector3::new(2.0, 1.0, 1.0)],
            &[wall],
            &Vector3::zeros(),
            0.3,
        );
        assert!(
            matches!(
                refused,
                Err(ProcedureError::Sweep(SweepError::Path { line: 0, .. }))
            ),
            "{refused:?}"
        );
        // An arm at rest above the base (inside the column's radius) may leave it.
        let home = Some(Vector3::new(0.0, 0.1, 1.5));
        assert!(check_sweep_path(home, &points, &[], &Vector3::zeros(), 0.3).is_ok());
    }
}
