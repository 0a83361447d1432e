//! A simulated Universal Robots controller: RTDE on one loopback TCP port and the primary
//! interface on another, speaking the real wire formats, with a modelled arm and scripted
//! faults. Used by the tests, the demo and `tsloc sim robot --ur`.

pub mod arm;
pub mod primary_server;
pub mod rtde_server;
pub mod rtde_variables;
pub mod script;

use std::collections::HashMap;
use std::io;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use arm::{Arm, ArmMotion, UrFault};

/// Settings of the simulated controller.
#[derive(Debug, Clone, PartialEq)]
pub struct SimUrConfig {
    /// Address to bind.
    pub host: String,
    /// RTDE port (0 picks a free one).
    pub rtde_port: u16,
    /// Primary port (0 picks a free one).
    pub primary_port: u16,
    /// The arm's motion model.
    pub motion: ArmMotion,
    /// A scripted fault.
    pub fault: Option<UrFault>,
    /// Where the TCP starts (m, rotation vector).
    pub start_pose: [f64; 6],
    /// The URControl version reported.
    pub version: [u32; 4],
    /// Seed of the arm's errors.
    pub seed: u64,
    /// Controller seconds per host second (1 = real time; 20 runs moves, dwell and the
    /// controller clock 20× faster while RTDE keeps its host-time rate).
    pub time_scale: f64,
}

impl Default for SimUrConfig {
    /// Loopback, free ports, the default arm, no fault, TCP 0.4 m in front of the base pointing
    /// down, URControl 5.8.0.0.
    fn default() -> Self {
        Self {
            host: "127.0.0.1".into(),
            rtde_port: 0,
            primary_port: 0,
            motion: ArmMotion::default(),
            fault: None,
            start_pose: [0.0, -0.4, 0.4, 0.0, std::f64::consts::PI, 0.0],
            version: [5, 8, 0, 0],
            seed: 1,
            time_scale: 1.0,
        }
    }
}

/// The state shared by the controller's threads.
#[derive(Debug)]
pub struct ControllerState {
    /// The arm.
    pub arm: Arm,
    /// RTDE inputs and the connection owning each.
    pub inputs: HashMap<String, u64>,
    /// URControl version.
    pub version: [u32; 4],
    /// Set to stop every thread.
    pub shutdown: bool,
    epoch: Instant,
    time_scale: f64,
}

impl ControllerState {
    /// Controller time, seconds since start (host time × the time scale).
    pub fn now(&self) -> f64 {
        self.controller_time(self.host_now())
    }

    /// Host seconds since start.
    pub fn host_now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// The controller time at host time `host` (s).
    pub fn controller_time(&self, host: f64) -> f64 {
        host * self.time_scale
    }
}

pub(crate) type Controller = Arc<Mutex<ControllerState>>;

pub(crate) fn lock(c: &Controller) -> MutexGuard<'_, ControllerState> {
    c.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running simulated controller; dropping it stops every thread.
#[derive(Debug)]
pub struct SimUrController {
    state: Controller,
    rtde_port: u16,
    primary_port: u16,
    threads: Vec<JoinHandle<()>>,
}

fn accept_loop(
    listener: TcpListener,
    state: Controller,
    serve: impl Fn(TcpStream, Controller, u64) + Send + Sync + 'static,
) -> JoinHandle<()> {
    static CONNECTIONS: AtomicU64 = AtomicU64::new(1);
    std::thread::spawn(move || {
        let _ = listener.set_nonblocking(true);
        let serve = Arc::new(serve);
        let mut handlers: Vec<JoinHandle<()>> = Vec::new();
        while !lock(&state).shutdown {
            match listener.accept() {
                Ok((stream, _)) => {
                    let _ = stream.set_nonblocking(false);
                    let id = CONNECTIONS.fetch_add(1, Ordering::Relaxed);
                    let (s, serve) = (state.clone(), serve.clone());
                    handlers.push(std::thread::spawn(move || serve(stream, s, id)));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(2)),
            }
            handlers.retain(|h| !h.is_finished());
        }
        for h in handlers {
            let _ = h.join();
        }
    })
}

impl SimUrController {
    /// Binds both ports and starts the controller.
    pub fn start(config: SimUrConfig) -> io::Result<Self> {
        let rtde = TcpListener::bind((config.host.as_str(), config.rtde_port))?;
        let primary = TcpListener::bind((config.host.as_str(), config.primary_port))?;
        let (rtde_port, primary_port) = (rtde.local_addr()?.port(), primary.local_addr()?.port());
        let state: Controller = Arc::new(Mutex::new(ControllerState {
            arm: Arm::new(config.start_pose, config.motion, config.fault, config.seed),
            inputs: HashMap::new(),
            version: config.version,
            shutdown: false,
            epoch: Instant::now(),
            time_scale: if config.time_scale > 0.0 && config.time_scale.is_finite() {
                config.time_scale
            } else {
                1.0
            },
        }));
        let ticker = {
            let state = state.clone();
            std::thread::spawn(move || {
                loop {
                    {
                        let mut c = lock(&state);
                        if c.shutdown {
                            break;
                        }
                        let now = c.now();
                        c.arm.advance(now);
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
            })
        };
        let threads = vec![
            ticker,
            accept_loop(rtde, state.clone(), rtde_server::serve),
            accept_loop(primary, state.clone(), |s, c, _| {
                primary_server::serve(s, c)
            }),
        ];
        Ok(Self {
            state,
            rtde_port,
            primary_port,
            threads,
        })
    }

    /// The RTDE port.
    pub fn rtde_port(&self) -> u16 {
        self.rtde_port
    }

    /// The primary-interface port.
    pub fn primary_port(&self) -> u16 {
        self.primary_port
    }

    /// Runs `f` on the controller's state (to read the truth, change faults, clear a stop).
    pub fn with_state<R>(&self, f: impl FnOnce(&mut ControllerState) -> R) -> R {
        f(&mut lock(&self.state))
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

    /// The controller's clock (RTDE `timestamp`) at the real instant `at`, seconds.
    pub fn controller_time_at(&self, at: Instant) -> f64 {
        self.with_state(|c| c.controller_time(crate::seconds_between(c.epoch, at)))
    }

    /// Every program received, in order.
    pub fn scripts(&self) -> Vec<String> {
        self.with_state(|c| c.arm.scripts.clone())
    }
}

impl Drop for SimUrController {
    fn drop(&mut self) {
        lock(&self.state).shutdown = true;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
