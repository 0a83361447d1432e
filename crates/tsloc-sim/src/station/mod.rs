//! A virtual robotic total station: a levelled instrument placed on a simulated site, with the
//! polar noise model, ATR that finds a prism only inside its search window, range and an
//! unblocked line of sight, and GeoCOM on a real pseudo-terminal.

pub mod dialect;
pub mod faults;
pub mod geocom;
pub mod gsi;
pub mod instrument;
pub mod pair;
pub mod pty;
pub mod uart;

use std::sync::{Arc, Mutex};

use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::plan::Aabb;
use tsloc_solver::{Pose, Site, Station};

pub use instrument::{VirtualStation, VirtualStationConfig};

/// What the instrument can see: the prisms on the site now, other reflectors, and the
/// structure.
pub trait Scene: Send + Sync {
    /// Every prism's centre in the site frame now (robot prisms included), each with the
    /// station's configured prism error.
    fn prisms(&self) -> Vec<Vector3<f64>>;
    /// Every prism's centre where it was at the real instant `at` (a tracking measurement's
    /// angles and distance are not taken at the same instant); a scene whose prisms do not move
    /// answers [`Scene::prisms`].
    fn prisms_at(&self, at: std::time::Instant) -> Vec<Vector3<f64>> {
        let _ = at;
        self.prisms()
    }
    /// The structure as boxes in the site frame; a line of sight through one is blocked.
    fn obstacles(&self) -> Vec<Aabb>;
    /// Reflectors with their own error and limits (tie points); none by default. They come
    /// after the prisms in the instrument's numbering.
    fn reflectors(&self) -> Vec<Reflector> {
        Vec::new()
    }
}

/// A reflector with its own error, range and acceptance angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflector {
    /// Its centre, site frame, metres.
    pub position: Vector3<f64>,
    /// 1σ per axis of its error per measurement, metres.
    pub sigma: f64,
    /// Longest distance the ATR finds it at, metres.
    pub max_range: f64,
    /// The unit direction it faces and the largest angle of incidence it is seen at, radians
    /// (`None`: seen from everywhere).
    pub facing: Option<(Vector3<f64>, f64)>,
}

/// Fixed prisms and boxes.
#[derive(Debug, Clone, Default)]
pub struct StaticScene {
    /// Prisms, site frame.
    pub prisms: Vec<Vector3<f64>>,
    /// Boxes, site frame.
    pub obstacles: Vec<Aabb>,
}

impl Scene for StaticScene {
    fn prisms(&self) -> Vec<Vector3<f64>> {
        self.prisms.clone()
    }
    fn obstacles(&self) -> Vec<Aabb> {
        self.obstacles.clone()
    }
}

/// Where the instrument stands: its trunnion axis in the site frame and the site direction of
/// its Hz zero. Levelled: the station frame is the site frame turned about z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Trunnion axis, site frame, metres.
    pub position: Vector3<f64>,
    /// Rotation of the station frame about z relative to the site frame, radians.
    pub yaw: f64,
}

impl Placement {
    /// `p_site = R_z(yaw) p_station + position`.
    pub fn station_to_site(&self) -> Pose<Station, Site> {
        Pose::new(
            Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw),
            self.position,
        )
    }
}

/// A placement the site can change while the instrument runs (re-placing it between setups).
pub type SharedPlacement = Arc<Mutex<Placement>>;

/// A TS16 at the origin with one prism 10 m along +y (Hz 0, V 90°), the telescope on it, ATR
/// off, its device time standing still (every answer at once): the instrument the dialect,
/// pair and driver tests talk to.
pub fn one_prism_station() -> VirtualStation {
    let mut config =
        VirtualStationConfig::new("Virtual TS16", tsloc_solver::InstrumentModel::TS16, 1);
    config.time_scale = 0.0;
    let scene = Arc::new(StaticScene {
        prisms: vec![Vector3::new(0.0, 10.0, 0.0)],
        obstacles: Vec::new(),
    });
    let placement = Arc::new(Mutex::new(Placement {
        position: Vector3::zeros(),
        yaw: 0.0,
    }));
    VirtualStation::new(config, placement, scene)
}
