//! One robot, whatever its vendor: the configuration of the Universal Robots client or the ABB
//! client from plain values, and the [`Robot`] the procedures, the robot commands and the demo
//! drive.

use tsloc_robot::abb::client::{AbbClient, AbbConfig, AbbError, RwsEndpoint, parse_fingerprint};
use tsloc_robot::controller::{
    ControllerInfo, Motion, MoveReport, Pose, RobotController, RobotError, RobotFailureKind,
    RobotStatus, StampedPose,
};
use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::stop::StopRequest;
use tsloc_robot::stream::{MotionProgress, MotionSample, PoseStream};
use tsloc_robot::ur::client::{UrClient, UrConfig, UrEndpoint, UrError};

/// The UR client configuration for a host with the given ports and envelope.
pub fn ur_config(
    host: &str,
    rtde_port: u16,
    primary_port: u16,
    envelope: SafetyEnvelope,
) -> UrConfig {
    let mut c = UrConfig::new(UrEndpoint {
        host: host.to_string(),
        rtde_port,
        primary_port,
    });
    c.envelope = envelope;
    c
}

/// The ABB client configuration for an RWS URL (`http://` RobotWare 6, `https://`
/// RobotWare 7), credentials, the certificate fingerprint to pin, EGM and the envelope; the
/// error names what is wrong.
pub fn abb_config(
    url: &str,
    user: &str,
    password: &str,
    fingerprint: Option<&str>,
    egm_port: Option<u16>,
    envelope: SafetyEnvelope,
) -> Result<AbbConfig, String> {
    let mut c = AbbConfig::new(RwsEndpoint::parse(url)?);
    tsloc_robot::abb::auth::check_credentials(user, password)
        .map_err(|e| format!("credentials: {e}"))?;
    if fingerprint.is_some() && !c.endpoint.tls {
        return Err(format!(
            "a certificate fingerprint pins an https:// controller (RobotWare 7); {} is http:// and has no certificate",
            tsloc_robot::controller::truncated::<96>(url)
        ));
    }
    c.user = user.to_string();
    c.password = password.to_string();
    c.fingerprint = fingerprint.map(parse_fingerprint).transpose()?;
    c.egm_port = egm_port;
    c.envelope = envelope;
    Ok(c)
}

/// How to reach a controller, whatever its vendor.
#[derive(Debug, Clone)]
pub enum RobotConfig {
    /// Universal Robots.
    Ur(UrConfig),
    /// ABB.
    Abb(AbbConfig),
}

impl RobotConfig {
    /// The same settings with `stop` as the stop request.
    pub fn with_stop(self, stop: Option<StopRequest>) -> Self {
        match self {
            RobotConfig::Ur(c) => RobotConfig::Ur(UrConfig { stop, ..c }),
            RobotConfig::Abb(mut c) => {
                c.stop = stop;
                RobotConfig::Abb(c)
            }
        }
    }

    /// Connects.
    pub fn connect(self) -> Result<Robot, RobotFailure> {
        Ok(match self {
            RobotConfig::Ur(c) => {
                Robot::Ur(Box::new(UrClient::connect(c).map_err(RobotFailure::Ur)?))
            }
            RobotConfig::Abb(c) => {
                Robot::Abb(Box::new(AbbClient::connect(c).map_err(RobotFailure::Abb)?))
            }
        })
    }
}

/// A connected robot controller of either vendor.
#[derive(Debug)]
pub enum Robot {
    /// Universal Robots.
    Ur(Box<UrClient>),
    /// ABB.
    Abb(Box<AbbClient>),
}

/// A controller error of either vendor.
#[derive(Debug)]
pub enum RobotFailure {
    /// From the UR client.
    Ur(UrError),
    /// From the ABB client.
    Abb(AbbError),
}

impl RobotFailure {
    /// Whether the controller could not be reached: no connection could be made, or the
    /// one made was lost ([`RobotFailureKind::Link`]).
    pub fn unreachable(&self) -> bool {
        self.kind() == RobotFailureKind::Link
    }
}

impl std::fmt::Display for RobotFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotFailure::Ur(e) => e.fmt(f),
            RobotFailure::Abb(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for RobotFailure {}

impl RobotError for RobotFailure {
    fn kind(&self) -> RobotFailureKind {
        match self {
            RobotFailure::Ur(e) => e.kind(),
            RobotFailure::Abb(e) => e.kind(),
        }
    }
}

/// Calls `$method` on whichever client `$robot` holds, wrapping its error.
macro_rules! dispatch {
    ($robot:expr, $method:ident($($arg:expr),*)) => {
        match $robot {
            Robot::Ur(c) => c.$method($($arg),*).map_err(RobotFailure::Ur),
            Robot::Abb(c) => c.$method($($arg),*).map_err(RobotFailure::Abb),
        }
    };
}

impl RobotController for Robot {
    type Error = RobotFailure;

    fn info(&mut self) -> Result<ControllerInfo, RobotFailure> {
        dispatch!(self, info())
    }

    fn status(&mut self) -> Result<RobotStatus, RobotFailure> {
        dispatch!(self, status())
    }

    fn tcp_pose(&mut self) -> Result<StampedPose, RobotFailure> {
        dispatch!(self, tcp_pose())
    }

    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, RobotFailure> {
        dispatch!(self, move_linear(target, motion))
    }

    fn stop(&mut self) -> Result<(), RobotFailure> {
        dispatch!(self, stop())
    }
}

impl PoseStream for Robot {
    fn stream_ready(&mut self) -> Result<(), RobotFailure> {
        dispatch!(self, stream_ready())
    }

    fn start_linear(&mut self, target: &Pose, motion: &Motion) -> Result<(), RobotFailure> {
        dispatch!(self, start_linear(target, motion))
    }

    fn poll_motion(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Result<MotionProgress, RobotFailure> {
        dispatch!(self, poll_motion(sample))
    }
}
