//! `--ros2` on `tsloc solve` and `tsloc localize`: every localisation published for ROS 2 (see
//! `tsloc_ros2`), with the options both share.

use std::time::Duration;

use tsloc::network_localize::NetworkRun;
use tsloc::procedures::{Gate, Localization};
use tsloc::site::SessionConfig;
use tsloc::tracking_session::TrackingLocalization;
use tsloc_ros2::msg::GidLayout;
use tsloc_ros2::publish::{Bridge, BridgeConfig, Localisation, domain_from_env};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Pose, Registration, Site, Station};

/// The longest `--ros-linger`, seconds (an hour).
pub const MAX_LINGER_S: f64 = 3600.0;

/// The ROS 2 options.
#[derive(Debug, Clone, clap::Args)]
pub struct RosArgs {
    /// Publish every localisation for ROS 2: geometry_msgs/PoseWithCovarianceStamped on
    /// tsloc/pose (in the namespace), the station on /tf_static, the gate on
    /// /diagnostics.
    #[arg(long)]
    pub ros2: bool,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, requires = "ros2")]
    pub ros_domain: Option<u16>,
    /// ROS namespace of the topics (e.g. /robot1).
    #[arg(long, default_value = "", requires = "ros2")]
    pub ros_namespace: String,
    /// The fixed frame of the poses.
    #[arg(long, default_value = "map", requires = "ros2")]
    pub frame_id: String,
    /// The robot base frame.
    #[arg(long, default_value = "base_link", requires = "ros2")]
    pub base_frame: String,
    /// Keep the participant up this many seconds after the last result, for late subscribers.
    #[arg(long, default_value_t = 5.0, requires = "ros2")]
    pub ros_linger: f64,
    /// Publish poses that failed the quality gate too (the diagnostics always go out).
    #[arg(long, requires = "ros2")]
    pub ros_publish_failed: bool,
    /// Subtract this point (x,y,z, metres, map frame) from every published position, so that
    /// float32 consumers keep millimetres at national-grid coordinates.
    #[arg(
        long,
        value_name = "X,Y,Z",
        value_parser = parse_point,
        allow_hyphen_values = true,
        requires = "ros2"
    )]
    pub local_origin: Option<[f64; 3]>,
    /// Use and advertise only this local interface address for DDS (repeatable; e.g.
    /// 127.0.0.1 for loopback only).
    #[arg(long, requires = "ros2")]
    pub ros_interface: Vec<std::net::IpAddr>,
    /// Also publish map → this frame on /tf, from the robot's own odom → base on /tf (as AMCL
    /// does), never while another localiser publishes it.
    #[arg(long, requires = "ros2")]
    pub ros_odom_frame: Option<String>,
    /// The ROS 2 distribution of the peers, which decides the layout of the graph message
    /// (`ros_discovery_info`) that names the node: Humble's differs from every later one's.
    #[arg(long, value_enum, default_value_t = RosDistro::Jazzy, requires = "ros2")]
    pub ros_distro: RosDistro,
}

/// The ROS 2 distributions tsloc's node can appear in, by the layout of their graph message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RosDistro {
    /// Humble Hawksbill (24-byte Gid).
    Humble,
    /// Jazzy Jalisco, and Iron, Kilted and every later distribution (16-byte Gid).
    #[value(alias = "iron", alias = "kilted", alias = "rolling")]
    Jazzy,
}

impl RosDistro {
    /// The graph message's layout in this distribution.
    pub fn gid_layout(self) -> GidLayout {
        match self {
            RosDistro::Humble => GidLayout::Humble,
            RosDistro::Jazzy => GidLayout::IronOrLater,
        }
    }
}

impl RosArgs {
    /// The bridge these options ask for, or `None` without `--ros2`.
    pub fn bridge(&self) -> anyhow::Result<Option<Bridge>> {
        if !self.ros2 {
            return Ok(None);
        }
        if !(self.ros_linger >= 0.0 && self.ros_linger <= MAX_LINGER_S) {
            anyhow::bail!(
                "--ros-linger {} must be a number of seconds from 0 to {MAX_LINGER_S}",
                self.ros_linger
            );
        }
        let domain = match self.ros_domain {
            Some(d) => d,
            None => domain_from_env()?,
        };
        let origin = self.local_origin.map_or_else(Vector3::zeros, Vector3::from);
        let bridge = Bridge::new(BridgeConfig {
            domain,
            namespace: self.ros_namespace.clone(),
            frame_id: self.frame_id.clone(),
            base_frame: self.base_frame.clone(),
            origin,
            only_networks: self.ros_interface.clone(),
            odom_frame: self.ros_odom_frame.clone(),
            gid_layout: self.ros_distro.gid_layout(),
            ..BridgeConfig::default()
        })?;
        Ok(Some(bridge))
    }

    /// How long to linger (checked by [`bridge`](Self::bridge); out of range, none).
    pub fn linger(&self) -> Duration {
        Duration::try_from_secs_f64(self.ros_linger).unwrap_or(Duration::ZERO)
    }
}

/// A solved registration as a localisation in the station's frame (the map is the station
/// frame; the station is at its origin): the gate is the global test, the diagnostics carry
/// the test and the predicted horizontal 1σ at each target.
pub fn registration_localisation(
    registration: &Registration,
    targets: &[Vector3<f64>],
    stamp: Duration,
) -> Localisation<Station> {
    let fit = &registration.fit;
    let sigmas = tsloc::procedures::target_sigmas(&registration.pose, targets);
    let values = figures(registration, targets, &sigmas);
    Localisation {
        stamp,
        pose: registration.pose,
        station: Pose::identity(),
        passed: fit.passed,
        message: if fit.passed {
            format!("global test passed (p = {:.3})", fit.p_value)
        } else {
            format!(
                "global test failed (p = {:.2e}): not a pose to navigate by",
                fit.p_value
            )
        },
        values,
    }
}

/// The diagnostics' figures of a localisation: the global test and the predicted error at each
/// target.
fn figures(
    registration: &Registration,
    targets: &[Vector3<f64>],
    sigmas: &[f64],
) -> Vec<(String, String)> {
    let fit = &registration.fit;
    let mut values = vec![
        ("method".to_string(), registration.method.name().to_string()),
        ("points".into(), registration.points.len().to_string()),
        (
            "rejected".into(),
            registration.rejected().count().to_string(),
        ),
        ("chi2".into(), format!("{:.4}", fit.chi2)),
        ("dof".into(), fit.dof.to_string()),
        ("p".into(), format!("{:.6}", fit.p_value)),
    ];
    values.extend(target_figures(targets, sigmas));
    values
}

/// The predicted horizontal 1σ at each target, one value each.
fn target_figures(targets: &[Vector3<f64>], sigmas: &[f64]) -> Vec<(String, String)> {
    targets
        .iter()
        .zip(sigmas)
        .enumerate()
        .map(|(i, (t, s))| {
            (
                format!("target_{i}_horizontal_sigma_mm"),
                format!("{:.3} at ({:.3}, {:.3}, {:.3}) m", s * 1e3, t.x, t.y, t.z),
            )
        })
        .collect()
}

/// The task's targets, base frame.
fn task_targets(config: &SessionConfig) -> Vec<Vector3<f64>> {
    config
        .task
        .targets
        .iter()
        .map(|t| Vector3::from(*t))
        .collect()
}

/// A registration in the station's frame gated by `gate`, with `values` and the gate's own.
fn gated_localisation(
    pose: tsloc_solver::PoseWithCovariance<tsloc_solver::Base, Station>,
    gate: &Gate,
    mut values: Vec<(String, String)>,
    stamp: Duration,
) -> Localisation<Station> {
    values.push((
        "worst_sigma_mm".into(),
        format!("{:.3}", gate.worst_sigma_m * 1e3),
    ));
    values.push((
        "tolerance_mm".into(),
        format!("{:.3}", gate.tolerance_m * 1e3),
    ));
    Localisation {
        stamp,
        pose,
        station: Pose::identity(),
        passed: gate.passed,
        message: if gate.passed {
            "quality gate passed".into()
        } else {
            format!(
                "quality gate failed (χ² {}, worst predicted 1σ {:.1} mm against {:.1} mm)",
                if gate.chi2_passed { "passed" } else { "failed" },
                gate.worst_sigma_m * 1e3,
                gate.tolerance_m * 1e3
            )
        },
        values,
    }
}

/// A `tsloc localize` run (single registration) as a localisation in the station's frame,
/// gated by its quality gate.
pub fn localize_localisation(
    l: &Localization,
    config: &SessionConfig,
    stamp: Duration,
) -> Localisation<Station> {
    let values = figures(&l.registration, &task_targets(config), &l.target_sigmas);
    gated_localisation(l.registration.pose, &l.gate, values, stamp)
}

/// A `tsloc localize --tracking` run as a localisation in the station's frame, gated by its
/// quality gate, with the sweep's time offset.
pub fn tracking_localisation(
    t: &TrackingLocalization,
    config: &SessionConfig,
    stamp: Duration,
) -> Localisation<Station> {
    let fit = &t.sweep.fit;
    let mut values = vec![
        ("method".to_string(), "kinematic".to_string()),
        ("points".into(), fit.used.to_string()),
        ("rejected".into(), fit.rejected.len().to_string()),
        ("chi2".into(), format!("{:.4}", fit.chi2)),
        ("dof".into(), fit.dof.to_string()),
        (
            "time_offset_ms".into(),
            format!(
                "{:.3} ± {:.3}",
                fit.time_offset * 1e3,
                fit.time_offset_sigma * 1e3
            ),
        ),
    ];
    values.extend(target_figures(&task_targets(config), &t.target_sigmas));
    gated_localisation(fit.pose, &t.gate, values, stamp)
}

/// A sweep's pose refined after one of its lines ([`Record::Refined`](tsloc::procedures::Record::Refined))
/// as a localisation in the station's frame, gated as the sweep's result will be (its χ² test
/// and the worst predicted 1σ at the targets against the tolerance); `None` for any other
/// record.
pub fn refined_localisation(
    record: &tsloc::procedures::Record,
    config: &SessionConfig,
    stamp: Duration,
) -> Option<Localisation<Station>> {
    let tsloc::procedures::Record::Refined {
        line,
        lines,
        pose,
        points,
        sweeps,
        chi2_passed,
        time_offset_ms,
        time_offset_sigma_ms,
    } = record
    else {
        return None;
    };
    let targets = task_targets(config);
    let (sigmas, gate) = config.localize_settings().gate(pose, *chi2_passed);
    let mut values = vec![
        ("method".to_string(), "kinematic".to_string()),
        ("refining".into(), format!("line {line} of {lines}")),
        ("sweeps".into(), sweeps.to_string()),
        ("points".into(), points.to_string()),
        (
            "time_offset_ms".into(),
            format!("{time_offset_ms:.3} ± {time_offset_sigma_ms:.3}"),
        ),
    ];
    values.extend(target_figures(&targets, &sigmas));
    let mut l = gated_localisation(**pose, &gate, values, stamp);
    l.message = format!("sweep line {line} of {lines}, refining: {}", l.message);
    Some(l)
}

/// A network run as a localisation in setup 0's frame (the map), the run's setup on
/// `/tf_static`, gated by the run's gate and the session's global test.
pub fn network_localisation(run: &NetworkRun, passed: bool, stamp: Duration) -> Localisation<Site> {
    let targets: Vec<Vector3<f64>> = run
        .report
        .targets
        .iter()
        .map(|t| Vector3::from(t.base_m))
        .collect();
    let sigmas: Vec<f64> = run
        .report
        .targets
        .iter()
        .map(|t| t.horizontal_sigma_mm * 1e-3)
        .collect();
    let mut values = figures(&run.localization.registration, &targets, &sigmas);
    let chi2 = &run.report.chi2;
    values.extend([
        ("network_chi2".to_string(), format!("{:.4}", chi2.value)),
        ("network_dof".into(), chi2.dof.to_string()),
        ("network_p".into(), format!("{:.6}", chi2.p)),
        ("setup".into(), run.report.setup.to_string()),
        ("stop".into(), run.report.stop.to_string()),
    ]);
    for (i, w) in run.report.warnings.iter().enumerate() {
        values.push((format!("warning_{i}"), w.clone()));
    }
    Localisation {
        stamp,
        pose: run.stop,
        station: run.setup,
        passed,
        message: if passed {
            format!("network of {} stop(s): passed", run.report.stops.len())
        } else {
            "the run's quality gate or the session's global test failed".into()
        },
        values,
    }
}

/// `x,y,z` as three finite numbers (`--local-origin`).
fn parse_point(text: &str) -> Result<[f64; 3], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("{v:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match values.as_slice() {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => Ok([*x, *y, *z]),
        [_, _, _] => Err("x, y and z must be finite".into()),
        _ => Err(format!("x,y,z: three numbers, not {}", values.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::parse_point;

    #[test]
    fn a_local_origin_is_three_finite_numbers_in_one_word() {
        assert_eq!(parse_point("1,2.5,-3e3"), Ok([1.0, 2.5, -3000.0]));
        assert!(parse_point("1,2").unwrap_err().contains("three numbers"));
        assert!(parse_point("1,2,3,4").is_err());
        assert!(parse_point("1,NaN,3").unwrap_err().contains("finite"));
        assert!(parse_point("1,,3").is_err());
    }
}
