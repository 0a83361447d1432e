//! `--ros2` on `tsloc solve`: every localisation published for ROS 2 (see `tsloc_ros2`), with
//! the options `tsloc solve` and `tsloc localize` share.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tsloc_ros2::publish::{Bridge, BridgeConfig, Localisation, domain_from_env};
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Pose, Registration, Station};

/// The ROS 2 options.
#[derive(Debug, Clone, clap::Args)]
pub struct RosArgs {
    /// Publish every localisation for ROS 2: geometry_msgs/PoseWithCovarianceStamped on
    /// tsloc/pose (in the namespace), the station on /tf_static, the gate on
    /// tsloc/diagnostics.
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
    #[arg(long, value_delimiter = ',', num_args = 3, requires = "ros2")]
    pub local_origin: Option<Vec<f64>>,
    /// Use and advertise only this local interface address for DDS (repeatable; e.g.
    /// 127.0.0.1 for loopback only).
    #[arg(long, requires = "ros2")]
    pub ros_interface: Vec<std::net::IpAddr>,
}

impl RosArgs {
    /// The bridge these options ask for, or `None` without `--ros2`.
    pub fn bridge(&self) -> anyhow::Result<Option<Bridge>> {
        if !self.ros2 {
            return Ok(None);
        }
        if !(self.ros_linger.is_finite() && self.ros_linger >= 0.0) {
            anyhow::bail!(
                "--ros-linger {} must be a number of seconds ≥ 0",
                self.ros_linger
            );
        }
        let domain = match self.ros_domain {
            Some(d) => d,
            None => domain_from_env()?,
        };
        let origin = match &self.local_origin {
            Some(v) if v.len() == 3 => Vector3::new(v[0], v[1], v[2]),
            Some(_) => anyhow::bail!("--local-origin takes x,y,z"),
            None => Vector3::zeros(),
        };
        let bridge = Bridge::new(BridgeConfig {
            domain,
            namespace: self.ros_namespace.clone(),
            frame_id: self.frame_id.clone(),
            base_frame: self.base_frame.clone(),
            origin,
            only_networks: self.ros_interface.clone(),
            ..BridgeConfig::default()
        })?;
        Ok(Some(bridge))
    }

    /// How long to linger.
    pub fn linger(&self) -> Duration {
        Duration::from_secs_f64(self.ros_linger.max(0.0))
    }
}

/// Now, since the Unix epoch.
pub fn now() -> Duration {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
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
    for (i, (t, s)) in targets.iter().zip(&sigmas).enumerate() {
        values.push((
            format!("target_{i}_horizontal_sigma_mm"),
            format!("{:.3} at ({:.3}, {:.3}, {:.3}) m", s * 1e3, t.x, t.y, t.z),
        ));
    }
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
