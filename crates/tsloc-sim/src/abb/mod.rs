//! A simulated ABB controller: Robot Web Services on one TCP port — RWS 1.0 as RobotWare 6
//! serves it (HTTP, Digest authentication, `?json=1` representations, `?action=` actions) or
//! RWS 2.0 as RobotWare 7 does (HTTPS with a self-signed certificate made at start, Basic
//! authentication, `application/hal+json;v=2.0`) — with the RAPID move server's semantics
//! (`TslocServer.mod`: PERS target, request, started, done), EGM feedback streamed over UDP,
//! the same modelled arm as the UR simulator, and scripted faults. Written from ABB's public
//! RWS material as abb_robot_client 0.4.0 and abb_librws use it, not from tsloc's client.

pub mod controller;
pub mod program;
pub mod server;

use std::collections::HashMap;
use std::io;
use std::net::{SocketAddr, TcpListener};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tsloc_robot::abb::rws::{ControllerState, OperationMode, RwsVersion};

use crate::ur::{Arm, ArmMotion};

pub use controller::{AbbFault, ElogMessage};

/// Settings of the simulated controller.
#[derive(Debug, Clone, PartialEq)]
pub struct SimAbbConfig {
    /// Address to bind.
    pub host: String,
    /// RWS port (0 picks a free one).
    pub rws_port: u16,
    /// RWS 1.0 (RobotWare 6) or 2.0 (RobotWare 7).
    pub version: RwsVersion,
    /// Where to stream EGM feedback (250 Hz), if anywhere.
    pub egm_to: Option<SocketAddr>,
    /// The arm's motion model.
    pub motion: ArmMotion,
    /// A scripted fault.
    pub fault: Option<AbbFault>,
    /// Where the TCP starts (m, rotation vector).
    pub start_pose: [f64; 6],
    /// Seed of the arm's errors.
    pub seed: u64,
    /// Controller seconds per host second.
    pub time_scale: f64,
    /// The user accepted.
    pub user: String,
    /// Its password.
    pub password: String,
    /// The RAPID move server is loaded and running at start (else an empty task).
    pub server_loaded: bool,
}

impl Default for SimAbbConfig {
    /// Loopback, a free port, RWS 1.0, no EGM, an arm like the UR simulator's but with 1 µm
    /// of pose jitter (resolver feedback), RobotWare's default user, the server running.
    fn default() -> Self {
        Self {
            host: "127.0.0.1".into(),
            rws_port: 0,
            version: RwsVersion::V1,
            egm_to: None,
            motion: ArmMotion {
                settle_noise: 1e-6,
                ..ArmMotion::default()
            },
            fault: None,
            start_pose: [0.6, 0.0, 0.8, 0.0, std::f64::consts::PI, 0.0],
            seed: 1,
            time_scale: 1.0,
            user: "Default User".into(),
            password: "robotics".into(),
            server_loaded: true,
        }
    }
}

/// The RobotWare version each generation reports.
pub fn robotware_version(version: RwsVersion) -> &'static str {
    match version {
        RwsVersion::V1 => "6.15.00.00",
        RwsVersion::V2 => "7.18.0+212",
    }
}

/// The controller's state, shared by its threads.
#[derive(Debug)]
pub struct AbbState {
    /// The arm.
    pub arm: Arm,
    /// Which generation is served.
    pub version: RwsVersion,
    /// `ctrlstate`.
    pub controller_state: ControllerState,
    /// `opmode`.
    pub operation_mode: OperationMode,
    /// RAPID execution running.
    pub running: bool,
    /// Whether the move server's module is in the task.
    pub module_loaded: bool,
    /// The move server's module as read from its source, once loaded.
    pub server_module: Option<program::LoadedModule>,
    /// The routine the program pointer is in (`main` of MainModule after a reset), if any.
    pub program_pointer: Option<String>,
    /// The session holding motion mastership (never granted while RAPID runs: the running
    /// program holds it).
    pub motion_mastership: Option<String>,
    /// The EGM stream the module started, and the frame it reports (it goes on until the
    /// module is replaced, as a stream does until EGMReset or a restart).
    pub egm_stream: Option<program::EgmFrame>,
    /// RAPID data of the module, by name, as RAPID literals.
    pub data: HashMap<String, String>,
    /// The session holding mastership.
    pub mastership: Option<String>,
    /// Files in HOME.
    pub files: HashMap<String, Vec<u8>>,
    /// The event log, oldest first.
    pub elog: Vec<ElogMessage>,
    /// A scripted fault in force.
    pub fault: Option<AbbFault>,
    /// The request the arm is moving for.
    pub moving: Option<f64>,
    /// The network is gone (the drop fault): connections close, new ones are refused.
    pub dropped: bool,
    /// Set to stop every thread.
    pub shutdown: bool,
    /// Requests answered.
    pub requests: u64,
    epoch: Instant,
    time_scale: f64,
}

impl AbbState {
    /// Whether RAPID runs the move server's loop: running, from its entry routine.
    pub fn serving(&self) -> bool {
        self.running
            && self.module_loaded
            && self.program_pointer.as_deref() == Some(tsloc_robot::abb::rapid::ENTRY)
    }

    /// Controller time, seconds since start.
    pub fn now(&self) -> f64 {
        self.time_at(Instant::now())
    }

    /// The controller's time at the real instant `at`, seconds since start (EGM's `tm` is it
    /// in whole milliseconds).
    pub fn time_at(&self, at: Instant) -> f64 {
        crate::seconds_between(self.epoch, at) * self.time_scale
    }
}

pub(crate) type Shared = Arc<Mutex<AbbState>>;

pub(crate) fn lock(c: &Shared) -> MutexGuard<'_, AbbState> {
    c.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running simulated controller; dropping it stops every thread.
#[derive(Debug)]
pub struct SimAbbController {
    state: Shared,
    port: u16,
    fingerprint: Option<String>,
    threads: Vec<JoinHandle<()>>,
}

impl SimAbbController {
    /// Binds the RWS port (and makes the certificate for RWS 2.0) and starts the controller.
    pub fn start(config: SimAbbConfig) -> io::Result<Self> {
        let listener = TcpListener::bind((config.host.as_str(), config.rws_port))?;
        let port = listener.local_addr()?.port();
        let tls = match config.version {
            RwsVersion::V1 => None,
            RwsVersion::V2 => Some(server::self_signed(&config.host)?),
        };
        let fingerprint = tls.as_ref().map(|t| t.fingerprint.clone());
        let mut data = HashMap::new();
        let source = tsloc_robot::abb::rapid::MODULE_SOURCE;
        let server_module = if config.server_loaded {
            data = controller::module_defaults(source);
            if config.egm_to.is_some() {
                // The integrator switched the module's feedback on.
                data.insert("tsloc_egm".into(), "TRUE".into());
            }
            Some(program::read_module(source).map_err(io::Error::other)?)
        } else {
            None
        };
        // Started by an operator from the server's entry routine; without the server, the
        // task's own program is reset to its main.
        let program_pointer = Some(if config.server_loaded {
            tsloc_robot::abb::rapid::ENTRY.to_string()
        } else {
            program::MAIN.to_string()
        });
        let fault = config.fault;
        let state: Shared = Arc::new(Mutex::new(AbbState {
            arm: Arm::new(config.start_pose, config.motion, None, config.seed),
            version: config.version,
            controller_state: if fault == Some(AbbFault::MotorsOff) {
                ControllerState::MotorOff
            } else {
                ControllerState::MotorOn
            },
            operation_mode: if fault == Some(AbbFault::ManualMode) {
                OperationMode::ManualReduced
            } else {
                OperationMode::Auto
            },
            running: config.server_loaded,
            module_loaded: config.server_loaded,
            server_module,
            program_pointer,
            motion_mastership: None,
            egm_stream: None,
            data,
            mastership: None,
            files: HashMap::new(),
            elog: controller::boot_log(),
            fault,
            moving: None,
            dropped: false,
            shutdown: false,
            requests: 0,
            epoch: Instant::now(),
            time_scale: if config.time_scale.is_finite() && config.time_scale > 0.0 {
                config.time_scale
            } else {
                1.0
            },
        }));
        let mut threads = vec![controller::spawn_ticker(state.clone())];
        if let Some(to) = config.egm_to {
            threads.push(controller::spawn_egm(state.clone(), to)?);
        }
        threads.push(server::spawn_listener(
            listener,
            state.clone(),
            server::Auth {
                user: config.user,
                password: config.password,
            },
            tls.map(|t| t.config),
        ));
        Ok(Self {
            state,
            port,
            fingerprint,
            threads,
        })
    }

    /// The RWS port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The base URL clients use.
    pub fn url(&self, host: &str) -> String {
        match self.fingerprint {
            Some(_) => format!("https://{host}:{}", self.port),
            None => format!("http://{host}:{}", self.port),
        }
    }

    /// The SHA-256 fingerprint of the certificate (RWS 2.0), colon-separated hex.
    pub fn fingerprint(&self) -> Option<&str> {
        self.fingerprint.as_deref()
    }

    /// Runs `f` on the controller's state (to read the truth, set faults, switch modes).
    pub fn with_state<R>(&self, f: impl FnOnce(&mut AbbState) -> R) -> R {
        f(&mut lock(&self.state))
    }

    /// The controller's clock at the real instant `at`, seconds (the truth its EGM stamps
    /// are taken from).
    pub fn controller_time_at(&self, at: Instant) -> f64 {
        self.with_state(|c| c.time_at(at))
    }

    /// The prism's true position now (reported TCP plus the hidden calibration error).
    pub fn true_tcp_position(&self) -> [f64; 3] {
        self.true_tcp_position_at(Instant::now())
    }

    /// The prism's true position at the real instant `at` (within the move under way, or
    /// where the arm rests).
    pub fn true_tcp_position_at(&self, at: Instant) -> [f64; 3] {
        let then = self.controller_time_at(at);
        self.with_state(|c| c.arm.true_tcp_position(then))
    }

    /// Waits until the arm is at rest and no move is pending, up to `timeout`.
    pub fn wait_idle(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.with_state(|c| c.moving.is_none() && !c.arm.is_moving()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
}

impl Drop for SimAbbController {
    fn drop(&mut self) {
        lock(&self.state).shutdown = true;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
