//! The instrument's setups: a registration of measured points, the free station on control
//! points (Procedure B), Procedure A's open chain and the robot in the site frame.

use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{
    Base, Method, PointPair, Pose, PoseWithCovariance, Registration, Site, SolverConfig, Station,
    solve,
};
use tsloc_station::TotalStation;

use super::error::ProcedureError;
use super::measure::{MeasureSettings, measure_station_point};
use super::record::{Measured, Record, Sink};

/// Solves the registration of the measured points.
pub fn register(
    measured: &[Measured],
    method: Method,
    config: &SolverConfig,
    sink: &mut dyn Sink,
) -> Result<Registration, ProcedureError> {
    if measured.len() < 3 {
        return Err(ProcedureError::NotEnoughPoints {
            measured: measured.len(),
            needed: 3,
        });
    }
    let pairs: Vec<PointPair> = measured.iter().map(Measured::pair).collect();
    let reg = solve(&pairs, method, config).map_err(ProcedureError::Solve)?;
    sink.record(Record::Solved {
        method: method.name().to_string(),
        points: measured.len(),
        rejected: reg.rejected().collect(),
        chi2_passed: reg.fit.passed,
    })?;
    Ok(reg)
}

/// The instrument set up on fixed control points with published site coordinates (a free
/// station, Procedure B): aims from `guess` (station ← site) and returns station ← site.
pub fn free_station<S: TotalStation>(
    station: &mut S,
    control: &[Vector3<f64>],
    guess: &Pose<Site, Station>,
    config: &SolverConfig,
    settings: &MeasureSettings,
    sink: &mut dyn Sink,
) -> Result<PoseWithCovariance<Site, Station>, ProcedureError> {
    let mut pairs = Vec::new();
    for (index, p) in control.iter().enumerate() {
        let predicted = guess.transform_point(p);
        let window = settings.initial_window;
        sink.checkpoint()?;
        if let Ok(o) =
            measure_station_point(station, &predicted, window, settings.initial_distance_gate)?
        {
            sink.record(Record::Control {
                index,
                observation: [o.hz, o.v, o.sd],
            })?;
            pairs.push(PointPair::polar(*p, o));
        }
    }
    if pairs.len() < 3 {
        return Err(ProcedureError::NotEnoughPoints {
            measured: pairs.len(),
            needed: 3,
        });
    }
    let reg = solve(&pairs, Method::Ml, config).map_err(ProcedureError::Solve)?;
    Ok(reg.pose.cast_frames())
}

/// Procedure A's step: the robot's new pose in the site from its previous one and two
/// registrations from the same instrument setup, `before` (the robot at its previous stop) and
/// `after` (at the new stop): B̂ₖ₊₁ = B̂ₖ ∘ Âₖ⁻¹ ∘ Ĉₖ, with the covariance propagated.
pub fn chain_step(
    previous: &PoseWithCovariance<Base, Site>,
    before: &PoseWithCovariance<Base, Station>,
    after: &PoseWithCovariance<Base, Station>,
) -> PoseWithCovariance<Base, Site> {
    let step: PoseWithCovariance<Base, Base> = before.inverse().compose(after);
    previous.compose(&step)
}

/// Procedure B's localisation: the robot in the site from a free station and a registration
/// from the same setup.
pub fn robot_in_site(
    station: &PoseWithCovariance<Site, Station>,
    robot: &PoseWithCovariance<Base, Station>,
) -> PoseWithCovariance<Base, Site> {
    station.inverse().compose(robot)
}
