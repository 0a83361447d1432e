//! One setup on the MCU: the instrument identified, the helper's planned points measured (the
//! arm moving and the telescope turning at once), the ML registration with its blunder test,
//! the pose reported — what `tsloc localize` does for its first round, with the async GeoCOM
//! driver over the board's UART.

use defmt::info;
use embassy_futures::join::join;
use embassy_time::{Delay, Instant};
use embedded_io_async::{Read, Write};
use heapless::Vec;
use libm::sqrt;
use tsloc_solver::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use tsloc_solver::{
    Base, InstrumentModel, Method, NoiseModel, PointPair, PolarObservation, Pose, SolverConfig,
    Station, StationPoint, solve_with_capacity,
};
use tsloc_station::geocom::asynch::GeoCom;
use tsloc_station::geocom::{Framing, Timeouts};
use tsloc_station::{AsyncTotalStation, FailureKind, SearchWindow, StationError};

use crate::executor::Busy;
use crate::robot_link::{LinkError, MAX_POINTS, Plan, Request, RobotLink};

/// Why the setup stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum SetupError {
    /// The station failed (not a missed point): its kind.
    Station(FailureKind),
    /// The robot's link failed.
    Robot(LinkError),
    /// Fewer than three points measured, or the solve failed.
    Solve,
    /// A planned point at the instrument itself.
    PointAtInstrument,
}

/// What the setup measured and solved, for the run script's checks.
pub struct SetupReport {
    /// Points measured.
    pub measured: usize,
    /// Points missed (no target, wrong distance).
    pub missed: usize,
    /// The ML solve succeeded.
    pub solved: bool,
}

/// The plan's settings, by name.
struct Settings {
    initial_window: f64,
    refined_window: f64,
    initial_gate: f64,
    refined_gate: f64,
    noise: NoiseModel,
}

impl Settings {
    fn from_plan(plan: &Plan) -> Self {
        let [w0, w1, g0, g1, angle, distance, ppm, point] = plan.settings;
        Self {
            initial_window: w0,
            refined_window: w1,
            initial_gate: g0,
            refined_gate: g1,
            noise: NoiseModel::new(
                InstrumentModel {
                    angle_sigma: angle,
                    distance_sigma_constant: distance,
                    distance_sigma_ppm: ppm,
                },
                point,
            ),
        }
    }
}

fn vector(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

fn guess_pose(guess: &[f64; 7]) -> Pose<Base, Station> {
    let [tx, ty, tz, w, x, y, z] = *guess;
    let rotation = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
    Pose::new(rotation.to_rotation_matrix(), Vector3::new(tx, ty, tz))
}

/// The aim sharpened by the points so far, as the host's procedure does: from three points a
/// Kabsch fit; with one or two, the guess shifted to predict the first point where it was seen.
fn sharpened(
    guess: &Pose<Base, Station>,
    pairs: &[PointPair],
    noise: NoiseModel,
) -> Pose<Base, Station> {
    let config = SolverConfig::new(noise);
    if pairs.len() >= 3
        && let Ok(fit) = solve_with_capacity::<MAX_POINTS>(pairs, Method::Kabsch, &config)
    {
        return fit.pose.pose;
    }
    let Some(first) = pairs.first() else {
        return *guess;
    };
    let seen = match first.station {
        StationPoint::Polar(o) => o.to_cartesian(),
        StationPoint::Cartesian(p) | StationPoint::WithCovariance { position: p, .. } => p,
    };
    let shift = seen - guess.transform_point(&first.robot);
    Pose::new(*guess.rotation(), guess.translation() + shift)
}

fn station_error<E: StationError>(e: E) -> SetupError {
    SetupError::Station(e.kind())
}

/// Runs the setup: the station on `station_uart`, the robot's helper on `robot_uart`.
pub async fn run<S, R>(station_uart: S, robot_uart: R) -> Result<SetupReport, SetupError>
where
    S: Read + Write,
    R: Read + Write,
{
    let started = Instant::now();
    let mut robot = RobotLink::new(robot_uart);
    let mut station = GeoCom::new(station_uart, Delay, Framing::default(), Timeouts::default());
    let result = measure_and_solve(&mut station, &mut robot).await;
    if let Err(e) = result {
        info!("error=setup {}", e);
        robot.stop("the firmware's setup failed").await;
    }
    info!("setup_ms={}", started.elapsed().as_millis());
    result
}

async fn measure_and_solve<S, R>(
    station: &mut GeoCom<S, Delay>,
    robot: &mut RobotLink<R>,
) -> Result<SetupReport, SetupError>
where
    S: Read + Write,
    R: Read + Write,
{
    let busy = Busy::now();
    let info = station.identify().await.map_err(station_error)?;
    info!("identify_instructions={}", busy.instructions());
    info!("identify_name={=str}", info.name.as_str());
    info!("identify_serial={}", info.serial);

    let plan = robot.plan().await.map_err(SetupError::Robot)?;
    let settings = Settings::from_plan(&plan);
    let guess = guess_pose(&plan.guess);
    info!("plan_points={}", plan.points.len());

    let mut pairs: Vec<PointPair, MAX_POINTS> = Vec::new();
    let mut missed = 0;
    for (k, p) in plan.points.iter().enumerate() {
        let aim = sharpened(&guess, &pairs, settings.noise);
        let predicted = PolarObservation::from_cartesian(&aim.transform_point(&vector(p)))
            .ok_or(SetupError::PointAtInstrument)?;
        let (window, gate) = if pairs.len() >= 3 {
            (settings.refined_window, settings.refined_gate)
        } else {
            (settings.initial_window, settings.initial_gate)
        };
        // The arm moves while the telescope turns to where the point will be.
        let (moved, turned) = join(robot.move_to(p), station.aim(predicted.hz, predicted.v)).await;
        let reached = moved.map_err(SetupError::Robot)?;
        turned.map_err(station_error)?;
        let busy = Busy::now();
        let outcome = acquire_and_measure(station, window, predicted.sd, gate).await?;
        let measure_instructions = busy.instructions();
        match outcome {
            Ok(observation) => {
                let line = Request::new("OBS")
                    .and_then(|r| r.number(observation.hz, 9))
                    .and_then(|r| r.number(observation.v, 9))
                    .and_then(|r| r.number(observation.sd, 6))
                    .map_err(SetupError::Robot)?;
                robot.report(line).await.map_err(SetupError::Robot)?;
                info!(
                    "point k={} hz_rad={} v_rad={} sd_m={} instructions={}",
                    k, observation.hz, observation.v, observation.sd, measure_instructions
                );
                if pairs.is_empty() {
                    info!("measure_instructions={}", measure_instructions);
                }
                let _ = pairs.push(PointPair::polar(vector(&reached), observation));
            }
            Err(reason) => {
                missed += 1;
                let line = Request::new("MISS")
                    .and_then(|r| r.word(reason))
                    .map_err(SetupError::Robot)?;
                robot.report(line).await.map_err(SetupError::Robot)?;
                info!("missed k={} reason={=str}", k, reason);
            }
        }
    }
    info!("points_measured={}", pairs.len());

    let config = SolverConfig::new(settings.noise);
    let busy = Busy::now();
    let solved = solve_with_capacity::<MAX_POINTS>(&pairs, Method::Ml, &config);
    info!("solve_instructions={}", busy.instructions());
    let Ok(registration) = solved else {
        info!("solve_ok=0");
        return Err(SetupError::Solve);
    };
    let rejected = registration.rejected().fold(0u32, |set, i| set | 1 << i);
    let pose = &registration.pose;
    let t = pose.pose.translation();
    let q = UnitQuaternion::from_rotation_matrix(pose.pose.rotation());
    // The base origin's horizontal 1σ in the station frame (the translation block).
    let sx = sqrt(pose.covariance[(3, 3)]) * 1e3;
    let sy = sqrt(pose.covariance[(4, 4)]) * 1e3;
    info!("solve_ok=1");
    info!("solve_rejected_mask={}", rejected);
    info!("solve_sigma0={}", registration.fit.sigma0());
    info!("pose_m={} {} {}", t.x, t.y, t.z);
    info!("pose_sigma_mm={} {}", sx, sy);
    let line = pose_request(t, &q, sx, sy, pairs.len(), rejected).map_err(SetupError::Robot)?;
    robot.report(line).await.map_err(SetupError::Robot)?;
    robot.done().await.map_err(SetupError::Robot)?;
    Ok(SetupReport {
        measured: pairs.len(),
        missed,
        solved: true,
    })
}

/// The `POSE` line: translation (m), quaternion, horizontal 1σ (mm), points, rejected mask.
fn pose_request(
    t: &Vector3<f64>,
    q: &UnitQuaternion<f64>,
    sx: f64,
    sy: f64,
    points: usize,
    rejected: u32,
) -> Result<Request, LinkError> {
    Request::new("POSE")?
        .number(t.x, 6)?
        .number(t.y, 6)?
        .number(t.z, 6)?
        .number(q.w, 9)?
        .number(q.i, 9)?
        .number(q.j, 9)?
        .number(q.k, 9)?
        .number(sx, 3)?
        .number(sy, 3)?
        .integer(points as u32)?
        .integer(rejected)
}

/// ATR inside ± `window`, then the measurement gated on its distance; `Ok(Err(reason))` for a
/// point the instrument could not see (no target, no distance, another prism).
async fn acquire_and_measure<S: Read + Write>(
    station: &mut GeoCom<S, Delay>,
    window: f64,
    expected_sd: f64,
    gate: f64,
) -> Result<Result<PolarObservation, &'static str>, SetupError> {
    match station
        .acquire(SearchWindow {
            hz: window,
            v: window,
        })
        .await
    {
        Ok(()) => {}
        Err(e) if e.kind() == FailureKind::NoTarget => return Ok(Err("no-target")),
        Err(e) => return Err(station_error(e)),
    }
    let observation = station.measure().await.map_err(station_error)?;
    let Some(sd) = observation.sd else {
        return Ok(Err("angles-only"));
    };
    if (sd - expected_sd).abs() > gate {
        return Ok(Err("wrong-target"));
    }
    Ok(Ok(PolarObservation::new(observation.hz, observation.v, sd)))
}
