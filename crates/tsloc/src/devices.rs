//! The devices of a site file, opened for a session: the GeoCOM driver over serial or TCP and
//! the robot of its vendor ([`crate::robot`]).

use std::time::Duration;

use tsloc_robot::controller::{RobotError, RobotFailureKind};
use tsloc_robot::stop::StopRequest;
use tsloc_station::{FailureKind, StationError, TotalStation};

use crate::choice::Vendor;
use crate::error::SessionError;
use crate::procedures::DeviceFailure;
use crate::robot::{Robot, RobotConfig, abb_config, ur_config};
use crate::site::SessionConfig;
use crate::station::{StationDriver, StationSettings};
use tsloc_station::host::{HostPort, SerialSettings};

/// The robot configuration of a site file.
pub fn robot_config(config: &SessionConfig) -> Result<RobotConfig, SessionError> {
    let r = &config.robot;
    Ok(match r.vendor {
        Vendor::Ur => RobotConfig::Ur(ur_config(
            &r.host,
            r.rtde_port,
            r.primary_port,
            config.envelope(),
        )),
        Vendor::Abb => RobotConfig::Abb(
            abb_config(
                &r.host,
                &r.user,
                &r.password,
                r.fingerprint.as_deref(),
                r.egm_port,
                config.envelope(),
            )
            .map_err(|e| {
                SessionError::Robot(DeviceFailure::new(
                    RobotFailureKind::Refused,
                    format!("robot: {e}"),
                ))
            })?,
        ),
    })
}

/// Opens the devices of a site file (GeoCOM over serial or TCP, the vendor's robot client,
/// which stops its move when `stop` is raised).
pub fn open_devices(
    config: &SessionConfig,
    stop: Option<StopRequest>,
) -> Result<(StationDriver<HostPort>, Robot), SessionError> {
    let mut station = StationDriver::open(
        &config.station.port,
        &SerialSettings {
            baud: config.station.baud,
            ..SerialSettings::default()
        },
        Duration::from_secs(5),
        &StationSettings::new(config.station.protocol),
    )
    .map_err(|e| {
        SessionError::Station(DeviceFailure::new(
            FailureKind::Link,
            format!("{}: {e}", config.station.port),
        ))
    })?;
    station.identify().map_err(|e| {
        SessionError::Station(DeviceFailure::new(
            e.kind(),
            format!("{}: {e}", config.station.port),
        ))
    })?;
    let robot = robot_config(config)?
        .with_stop(stop)
        .connect()
        .map_err(|e| {
            SessionError::Robot(DeviceFailure::new(
                e.kind(),
                format!("{}: {e}", config.robot.host),
            ))
        })?;
    Ok((station, robot))
}
