//! The devices of a site file, opened for a session: the GeoCOM driver over serial or TCP and
//! the Universal Robots client.

use std::time::Duration;

use tsloc_robot::envelope::SafetyEnvelope;
use tsloc_robot::stop::StopRequest;
use tsloc_robot::ur::client::{UrConfig, UrEndpoint};
use tsloc_station::TotalStation;

use crate::session::{SessionConfig, SessionError};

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

/// Opens the devices of a site file (GeoCOM over serial or TCP, the UR client, which stops
/// its move when `stop` is raised).
pub fn open_devices(
    config: &SessionConfig,
    stop: Option<StopRequest>,
) -> Result<
    (
        tsloc_station::geocom::GeoCom<tsloc_station::host::HostPort>,
        tsloc_robot::ur::client::UrClient,
    ),
    SessionError,
> {
    use tsloc_station::geocom::{Framing, GeoCom, Timeouts};
    use tsloc_station::host::{HostPort, SerialSettings};
    let port = HostPort::open(
        &config.station.port,
        &SerialSettings {
            baud: config.station.baud,
            ..SerialSettings::default()
        },
        Duration::from_secs(5),
    )
    .map_err(|e| SessionError::Device(format!("{}: {e}", config.station.port)))?;
    let mut station = GeoCom::new(port, Framing::default(), Timeouts::default());
    station
        .identify()
        .map_err(|e| SessionError::Device(format!("{}: {e}", config.station.port)))?;
    let ur = ur_config(
        &config.robot.host,
        config.robot.rtde_port,
        config.robot.primary_port,
        config.envelope(),
    );
    let ur = tsloc_robot::ur::client::UrConfig { stop, ..ur };
    let robot = tsloc_robot::ur::client::UrClient::connect(ur)
        .map_err(|e| SessionError::Device(format!("{}: {e}", config.robot.host)))?;
    Ok((station, robot))
}
