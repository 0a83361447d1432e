//! `tsloc sim robot` and `tsloc sim station`: the simulated devices in the foreground, for any
//! client to talk to.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use tsloc_sim::site::{ExperimentSite, SiteParams};
use tsloc_sim::station::pty::serve_lines;
use tsloc_sim::station::{StaticScene, VirtualStation, VirtualStationConfig};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

fn forever() -> ! {
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}

/// Runs the simulated UR controller until the process is interrupted; `ready` gets the line
/// to print once both ports listen.
pub fn run_simulated_ur(config: SimUrConfig, ready: impl FnOnce(String)) -> std::io::Result<()> {
    let host = config.host.clone();
    let sim = SimUrController::start(config)?;
    ready(format!(
        "simulated UR controller: RTDE {host}:{} primary {host}:{}",
        sim.rtde_port(),
        sim.primary_port()
    ));
    forever()
}

/// Which protocol the virtual station speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimProtocol {
    /// GeoCOM ASCII.
    GeoCom,
    /// GSI Online.
    Gsi,
}

/// Runs the virtual station of the demo site's first setup (its control prisms and a prism
/// at the robot's working point in view) on a pseudo-terminal until interrupted. `ready` gets
/// the pty path first; with `link`, a symlink to it is made there.
pub fn run_simulated_station(
    protocol: SimProtocol,
    instrument: &str,
    seed: u64,
    link: Option<&std::path::Path>,
    ready: impl FnOnce(String),
) -> Result<(), String> {
    let mut config = VirtualStationConfig::preset(instrument, seed)
        .ok_or_else(|| format!("unknown instrument {instrument:?} (expected pos150 or ts16)"))?;
    config.time_scale = 1.0;
    let site = ExperimentSite::generate(SiteParams {
        seed,
        ..SiteParams::default()
    });
    let mut prisms = site.control_true.clone();
    let robot_prism = site.robot_true[0].transform_point(&site.working_point);
    prisms.push(robot_prism);
    let scene = Arc::new(StaticScene {
        prisms,
        obstacles: site.obstacles.clone(),
    });
    let placement = Arc::new(Mutex::new(site.stations[0]));
    // The telescope starts on the robot's prism, as an operator would leave it.
    let local = site.stations[0]
        .station_to_site()
        .inverse()
        .transform_point(&robot_prism);
    let mut station = VirtualStation::new(config, placement, scene);
    if let Some(p) = tsloc_solver::PolarObservation::from_cartesian(&local) {
        station.point(p.hz, p.v);
    }
    let device = serve_lines(move |line| {
        match protocol {
            SimProtocol::GeoCom => station.answer(line),
            SimProtocol::Gsi => station.answer_gsi(line),
        }
        .map(String::into_bytes)
    })
    .map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    if let Some(link) = link {
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(&device.path, link)
            .map_err(|e| format!("cannot link {}: {e}", link.display()))?;
    }
    ready(device.path.clone());
    forever()
}
