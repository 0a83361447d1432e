//! `tsloc sim robot` and `tsloc sim station`: the simulated devices in the foreground, for any
//! client to talk to.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tsloc_robot::stop::StopRequest;
use tsloc_sim::site::{ExperimentSite, SiteParams};
use tsloc_sim::station::pty::serve_lines;
use tsloc_sim::station::{StaticScene, VirtualStation, VirtualStationConfig};
use tsloc_sim::ur::{SimUrConfig, SimUrController};

/// Waits until `stop` is raised (a signal), polling every 50 ms.
fn until_stopped(stop: &StopRequest) {
    while !stop.is_raised() {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A symlink to a pseudo-terminal that this process made, removed when dropped (if it still
/// points there).
#[derive(Debug)]
pub struct PtyLink {
    link: PathBuf,
    target: PathBuf,
}

impl PtyLink {
    /// Links `link` to `target`. An existing path is replaced only when it is a stale link of
    /// this kind (a symlink to a pseudo-terminal that no longer exists); anything else, a regular
    /// file above all, is refused and left as it is.
    pub fn create(link: &Path, target: &str) -> Result<Self, String> {
        match std::fs::symlink_metadata(link) {
            Ok(meta) if meta.file_type().is_symlink() => {
                let points_to = std::fs::read_link(link)
                    .map_err(|e| format!("cannot read the link {}: {e}", link.display()))?;
                let pty_like = points_to.starts_with("/dev/pts/");
                if !pty_like || points_to.exists() {
                    return Err(format!(
                        "{} already links to {}, which is not a stale pseudo-terminal: choose another --link path or remove it",
                        link.display(),
                        points_to.display()
                    ));
                }
                std::fs::remove_file(link).map_err(|e| {
                    format!("cannot replace the stale link {}: {e}", link.display())
                })?;
            }
            Ok(_) => {
                return Err(format!(
                    "{} exists and is not a link: refusing to replace it (choose another --link path)",
                    link.display()
                ));
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("cannot check {}: {e}", link.display())),
        }
        std::os::unix::fs::symlink(target, link)
            .map_err(|e| format!("cannot link {}: {e}", link.display()))?;
        Ok(Self {
            link: link.to_path_buf(),
            target: PathBuf::from(target),
        })
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.target) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

/// Runs the simulated UR controller until `stop` is raised; `ready` gets the line to print
/// once both ports listen.
pub fn run_simulated_ur(
    config: SimUrConfig,
    stop: &StopRequest,
    ready: impl FnOnce(String),
) -> std::io::Result<()> {
    let host = config.host.clone();
    let sim = SimUrController::start(config)?;
    ready(format!(
        "simulated UR controller: RTDE {host}:{} primary {host}:{}",
        sim.rtde_port(),
        sim.primary_port()
    ));
    until_stopped(stop);
    Ok(())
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
/// at the robot's working point in view) on a pseudo-terminal until `stop` is raised. `ready`
/// gets the pty path first; with `link`, a symlink to it is made there (see [`PtyLink`]) and
/// removed on the way out.
pub fn run_simulated_station(
    protocol: SimProtocol,
    instrument: &str,
    seed: u64,
    link: Option<&Path>,
    stop: &StopRequest,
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
    let _link = link
        .map(|link| PtyLink::create(link, &device.path))
        .transpose()?;
    ready(device.path.clone());
    until_stopped(stop);
    Ok(())
}
