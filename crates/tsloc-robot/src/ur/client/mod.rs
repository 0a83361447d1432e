//! The Universal Robots client (`std`): RTDE on one TCP connection, the primary interface on
//! another, a reader thread on each that always drains, and [`RobotController`] on top.
//!
//! Both readers push what they receive, in arrival order, into one bounded inbox; a move feeds
//! that inbox to a [`MoveTracker`]. Memory stays flat however long the client runs: the inbox
//! keeps the newest [`INBOX_CAPACITY`] items and counts what it dropped.

mod config;
mod error;
mod inbox;
mod reader;

pub use config::{SCRIPT_WRITE_TIMEOUT, STOP_SETTLE_TIMEOUT, UrConfig, UrEndpoint};
pub use error::UrError;
pub use inbox::{INBOX_CAPACITY, LinkStatistics};
use inbox::{Inbox, Item, Message, Shared, lock};
use reader::{FrameStream, RTDE_MAX_FRAME, spawn_primary_reader, spawn_rtde_reader};

extern crate std;

use std::io::Write;
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::string::{String, ToString};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use std::vec::Vec;

use std::{format, vec};
use tsloc_time as clock;
use tsloc_time::host::{SinceStart, unix_now};

use crate::assembler::rtde_frame_length;
use crate::controller::{
    ControllerInfo, FrameId, Motion, MoveReport, Phase, Pose, RobotController, RobotStatus,
    SafetyState, StampedPose,
};
use crate::primary::model_name;
use crate::stop::StopRequest;
use crate::stream::{MotionProgress, MotionSample, PoseStream};
use crate::ur::handshake::{Handshake, HandshakeError, write_names};
use crate::ur::prepare::prepare_move;
use crate::ur::recipe::{
    INPUT_NAMES, OUTPUT_NAMES, ROBOT_MODE_RUNNING, UrSample, arm_state, safety_state,
};
use crate::ur::tracker::{MoveEvent, MoveTracker, Progress, expected_duration};

/// A connected Universal Robots controller.
#[derive(Debug)]
pub struct UrClient {
    config: UrConfig,
    rtde: TcpStream,
    primary: TcpStream,
    shared: Shared,
    readers: Vec<JoinHandle<()>>,
    software: [u32; 4],
    seq: u32,
    epoch: SinceStart,
    /// The move under way, started by [`PoseStream::start_linear`] or
    /// [`RobotController::move_linear`].
    active: Option<ActiveMove>,
}

/// A move sent and not yet ended: its tracker and the stop request told of it.
#[derive(Debug)]
struct ActiveMove {
    tracker: MoveTracker,
    stop: StopRequest,
}

fn connect(endpoint: &UrEndpoint, port: u16, timeout: Duration) -> Result<TcpStream, UrError> {
    let err = |source| UrError::Connect { port, source };
    let addrs = (endpoint.host.as_str(), port)
        .to_socket_addrs()
        .map_err(err)?;
    let mut last = std::io::Error::new(std::io::ErrorKind::NotFound, "no address");
    for addr in addrs {
        match TcpStream::connect_timeout(&addr, timeout) {
            Ok(s) => {
                let _ = s.set_nodelay(true);
                return Ok(s);
            }
            Err(e) => last = e,
        }
    }
    Err(err(last))
}

/// A failed RTDE setup as the client's error: refusals the caller can act on keep their own
/// kind.
fn handshake_error(e: HandshakeError) -> UrError {
    let names = |all: &str, set: u32| {
        let mut text = String::new();
        let _ = write_names(&mut text, all, set);
        text
    };
    match e {
        HandshakeError::Timeout => UrError::Timeout {
            phase: Phase::Handshake,
            waited_ms: 0,
        },
        HandshakeError::VersionRefused | HandshakeError::Frequency { .. } => {
            UrError::Unsupported(e.to_string())
        }
        HandshakeError::OutputsNotFound { names: set } => {
            UrError::NotFound(names(OUTPUT_NAMES, set))
        }
        HandshakeError::InputsInUse { names: set } => {
            UrError::ResourceInUse(names(INPUT_NAMES, set))
        }
        other => UrError::Protocol(other.to_string()),
    }
}

impl UrClient {
    /// Connects both interfaces, negotiates RTDE protocol 2, sets up the output recipe and the
    /// claimed input, starts streaming and starts both readers.
    pub fn connect(config: UrConfig) -> Result<Self, UrError> {
        let rtde = connect(
            &config.endpoint,
            config.endpoint.rtde_port,
            config.connect_timeout,
        )?;
        let primary = connect(
            &config.endpoint,
            config.endpoint.primary_port,
            config.connect_timeout,
        )?;
        let lost = |e: std::io::Error| UrError::ConnectionLost {
            interface: "RTDE",
            phase: Phase::Handshake,
            detail: e.to_string(),
        };
        rtde.set_read_timeout(Some(config.handshake_timeout))
            .map_err(lost)?;
        primary
            .set_write_timeout(Some(SCRIPT_WRITE_TIMEOUT))
            .map_err(|e| UrError::ConnectionLost {
                interface: "primary",
                phase: Phase::Handshake,
                detail: e.to_string(),
            })?;
        let mut reader = FrameStream::<RTDE_MAX_FRAME>::new(
            rtde.try_clone().map_err(lost)?,
            rtde_frame_length,
            "RTDE frame",
        );
        let mut writer = rtde.try_clone().map_err(lost)?;
        let started = SinceStart::new();
        let mut handshake = Handshake::new(
            config.frequency,
            started.now(),
            clock::Duration::from_core(config.handshake_timeout),
        );
        let mut request = vec![0u8; 4096];
        while let Some(n) = handshake
            .next_request(&mut request)
            .map_err(handshake_error)?
        {
            writer
                .write_all(request.get(..n).unwrap_or(&[]))
                .map_err(lost)?;
            loop {
                handshake
                    .handle_timeout(started.now())
                    .map_err(handshake_error)?;
                let Some(frame) = reader.next().map_err(lost)? else {
                    return Err(handshake_error(HandshakeError::Timeout));
                };
                if handshake.handle_reply(frame).map_err(handshake_error)? {
                    break;
                }
            }
        }
        let software = handshake.software();
        let output_recipe = handshake.output_recipe();
        let epoch = SinceStart::new();
        let shared: Shared = Arc::default();
        reader.stream.set_read_timeout(None).map_err(lost)?;
        let readers = vec![
            spawn_rtde_reader(reader, output_recipe, shared.clone(), epoch),
            spawn_primary_reader(
                primary.try_clone().map_err(|e| UrError::ConnectionLost {
                    interface: "primary",
                    phase: Phase::Handshake,
                    detail: e.to_string(),
                })?,
                shared.clone(),
                epoch,
            ),
        ];
        Ok(Self {
            config,
            rtde,
            primary,
            shared,
            readers,
            software,
            seq: 0,
            epoch,
            active: None,
        })
    }

    fn now(&self) -> clock::Instant {
        self.epoch.now()
    }

    /// What the readers have counted so far.
    pub fn statistics(&self) -> LinkStatistics {
        lock(&self.shared).stats
    }

    /// The settings in use.
    pub fn config(&self) -> &UrConfig {
        &self.config
    }

    /// Waits up to the handshake timeout until `ready` finds what it needs in the inbox.
    fn wait_for<T>(&self, mut ready: impl FnMut(&Inbox) -> Option<T>) -> Result<T, UrError> {
        let deadline = Instant::now() + self.config.handshake_timeout;
        let mut inbox = lock(&self.shared);
        loop {
            if let Some(found) = ready(&inbox) {
                return Ok(found);
            }
            if let Some(e) = lost(&inbox, Phase::Handshake) {
                return Err(e);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(UrError::Timeout {
                    phase: Phase::Handshake,
                    waited_ms: self.config.handshake_timeout.as_millis() as u64,
                });
            }
            inbox = self
                .shared
                .1
                .wait_timeout(inbox, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// A sample received after this call began.
    fn fresh_sample(&self) -> Result<UrSample, UrError> {
        let seen = lock(&self.shared).stats.samples;
        self.wait_for(|inbox| {
            inbox
                .latest
                .filter(|_| inbox.stats.samples > seen)
                .map(|(_, s)| s)
        })
    }

    fn send_script(&mut self, script: &str, phase: Phase) -> Result<(), UrError> {
        self.primary
            .write_all(script.as_bytes())
            .and_then(|()| self.primary.flush())
            .map_err(|e| UrError::ConnectionLost {
                interface: "primary",
                phase,
                detail: e.to_string(),
            })
    }

    fn stop_requested(&self) -> bool {
        self.config
            .stop
            .as_ref()
            .is_some_and(StopRequest::is_raised)
    }

    /// Waits up to `timeout` for a sample with the TCP at rest (below 1 mm/s).
    fn wait_at_rest(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let mut inbox = lock(&self.shared);
        loop {
            let still = inbox.latest.is_some_and(|(_, s)| {
                let v = &s.actual_tcp_speed;
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() < 1e-3
            });
            let now = Instant::now();
            if still || now >= deadline || inbox.rtde_lost.is_some() {
                return still;
            }
            inbox = self
                .shared
                .1
                .wait_timeout(inbox, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

/// How a reader's end shows to the caller, if one ended.
fn lost(inbox: &Inbox, phase: Phase) -> Option<UrError> {
    let (interface, end) = match (&inbox.rtde_lost, &inbox.primary_lost) {
        (Some(d), _) => ("RTDE", d),
        (None, Some(d)) => ("primary", d),
        (None, None) => return None,
    };
    Some(if end.garbled {
        UrError::Protocol(format!("{interface}: {}", end.detail))
    } else {
        UrError::ConnectionLost {
            interface,
            phase,
            detail: end.detail.clone(),
        }
    })
}

/// One pass over the inbox for the move `tracker` follows: every item fed to it, every
/// sample handed to `sample`; `Some` once the move ended (done, failed, lost or stopped).
fn step_move(
    inbox: &mut Inbox,
    tracker: &mut MoveTracker,
    stop_requested: bool,
    now: clock::Instant,
    sample: &mut dyn FnMut(MotionSample),
) -> Option<Result<MoveReport, UrError>> {
    while let Some((t, item)) = inbox.items.pop_front() {
        let event = match &item {
            Item::Sample(s) => {
                sample(MotionSample {
                    controller_time: s.timestamp,
                    pose: s.pose(),
                    velocity: s.actual_tcp_speed,
                });
                MoveEvent::Sample(s)
            }
            Item::Message(Message::Key { title, text }) => MoveEvent::Key { title, text },
            Item::Message(Message::RuntimeException { line, column, .. }) => {
                MoveEvent::RuntimeException {
                    line: *line,
                    column: *column,
                }
            }
            Item::Message(Message::ErrorCode { code, level, .. }) => MoveEvent::ErrorCode {
                code: *code,
                level: *level,
            },
        };
        match tracker.on_event(event, t) {
            Ok(Progress::Done(report)) => return Some(Ok(report)),
            Ok(_) => {}
            Err(e) => return Some(Err(UrError::Move(e))),
        }
    }
    if let Some(e) = lost(inbox, tracker.phase()) {
        return Some(Err(e));
    }
    if stop_requested {
        return Some(Err(UrError::Interrupted {
            phase: tracker.phase(),
            at_rest: false,
        }));
    }
    tracker.poll(now).map_err(UrError::Move).err().map(Err)
}

impl UrClient {
    /// Checks and sends a linear move, and keeps its tracker as the move under way.
    fn begin_move(&mut self, target: &Pose, motion: &Motion) -> Result<(), UrError> {
        if self.active.is_some() {
            return Err(UrError::MoveSequence { under_way: true });
        }
        let prepared = prepare_move(&self.config.envelope, self.seq, target, motion)
            .map_err(UrError::Refused)?;
        if self.stop_requested() {
            return Err(UrError::Interrupted {
                phase: Phase::Started,
                at_rest: true,
            });
        }
        let current = self.fresh_sample()?;
        let status = status_of(&current);
        if current.robot_mode != ROBOT_MODE_RUNNING {
            return Err(UrError::NotReady(status, "robot mode is not RUNNING"));
        }
        if safety_state(current.safety_status_bits) != SafetyState::Normal {
            return Err(UrError::NotReady(status, "a safety stop is active"));
        }
        let length = current
            .pose()
            .translation
            .iter()
            .zip(target.translation)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let tracker = MoveTracker::new(
            &prepared.name,
            *target,
            motion.settle,
            self.config.phases,
            expected_duration(length, motion.speed, motion.acceleration),
            self.now(),
        )
        .map_err(UrError::Move)?;
        // Only what arrives after the program is sent belongs to this move.
        lock(&self.shared).items.clear();
        self.seq = self.seq.wrapping_add(1);
        let stop = self.config.stop.clone().unwrap_or_default();
        stop.motion_sent();
        self.active = Some(ActiveMove { tracker, stop });
        if let Err(e) = self.send_script(&prepared.script, Phase::Started) {
            // A failed send ends the move as any failure does (a lost link stops nothing).
            return self.finish_move(Err(e)).map(drop);
        }
        Ok(())
    }

    /// Ends the move under way with `result`: a settled pose off its target is a failure; a
    /// failure stops the arm (an interrupted one waits for it to come to rest), a lost link
    /// cannot; the stop request hears the motion is over.
    fn finish_move(&mut self, result: Result<MoveReport, UrError>) -> Result<MoveReport, UrError> {
        let stop = self.active.take().map(|a| a.stop).unwrap_or_default();
        let mut result = result.and_then(|r| {
            r.within_reach_tolerance()
                .map_err(|distance_m| UrError::OffTarget { distance_m })
        });
        match &mut result {
            Ok(report) => report.reached.host_time_ms = Some(unix_now().as_millis()),
            Err(UrError::ConnectionLost { .. }) => {}
            Err(UrError::Interrupted { at_rest, .. }) => {
                let _ = self.stop();
                stop.motion_over();
                *at_rest = self.wait_at_rest(STOP_SETTLE_TIMEOUT);
            }
            Err(UrError::OffTarget { .. }) => {}
            Err(_) => {
                let _ = self.stop();
            }
        }
        stop.motion_over();
        result
    }

    /// One pass over the inbox for the move under way (see [`step_move`]), or `None` when
    /// none is. With `wait`, a pass that did not end the move then waits on the inbox (the lock
    /// held from the pass into the wait, so nothing that arrives between is missed) until the
    /// next item, the phase's deadline, or the next look at the stop request.
    fn step_active(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
        wait: bool,
    ) -> Option<Option<Result<MoveReport, UrError>>> {
        let now = self.now();
        let stop_requested = self.stop_requested();
        let active = self.active.as_mut()?;
        let mut inbox = lock(&self.shared);
        let ended = step_move(&mut inbox, &mut active.tracker, stop_requested, now, sample);
        if ended.is_none() && wait {
            let wait = (active.tracker.deadline() - now).as_millis().clamp(1, 20);
            let _unused = self
                .shared
                .1
                .wait_timeout(inbox, Duration::from_millis(wait))
                .unwrap_or_else(|p| p.into_inner());
        }
        Some(ended)
    }

    /// Follows the move under way to its end, waiting on the inbox between passes.
    fn run_move(&mut self) -> Result<MoveReport, UrError> {
        loop {
            match self.step_active(&mut |_| {}, true) {
                None => return Err(UrError::MoveSequence { under_way: false }),
                Some(None) => {}
                Some(Some(result)) => return self.finish_move(result),
            }
        }
    }
}

pub use crate::ur::handshake::max_frequency;

impl RobotController for UrClient {
    type Error = UrError;

    fn info(&mut self) -> Result<ControllerInfo, UrError> {
        let sample = self.fresh_sample()?;
        // The primary interface reports the robot type at 10 Hz; wait for one.
        let configuration = self.wait_for(|inbox| inbox.configuration).ok();
        let name = match configuration {
            Some(c) => model_name(&c)
                .map(str::to_string)
                .unwrap_or_else(|| format!("UR type {}/{}", c.robot_type, c.robot_sub_type)),
            None => "UR (model not reported)".to_string(),
        };
        Ok(ControllerInfo {
            vendor: "Universal Robots",
            model: crate::controller::truncated(&name),
            software: self.software,
            tcp_offset: sample.tcp_offset,
        })
    }

    fn status(&mut self) -> Result<RobotStatus, UrError> {
        Ok(status_of(&self.fresh_sample()?))
    }

    fn tcp_pose(&mut self) -> Result<StampedPose, UrError> {
        let s = self.fresh_sample()?;
        Ok(StampedPose {
            frame: FrameId::ControllerBase,
            pose: s.pose(),
            controller_time: Some(s.timestamp),
            host_time_ms: Some(unix_now().as_millis()),
        })
    }

    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, UrError> {
        self.begin_move(target, motion)?;
        self.run_move()
    }

    /// Sends `stopl`; once it is sent, a move under way (a streamed one whose follower
    /// failed) is over.
    fn stop(&mut self) -> Result<(), UrError> {
        self.send_script("def tsloc_stop():\n  stopl(1.2)\nend\n", Phase::Finished)?;
        if let Some(a) = self.active.take() {
            a.stop.motion_over();
        }
        Ok(())
    }
}

impl PoseStream for UrClient {
    fn stream_ready(&mut self) -> Result<(), UrError> {
        self.fresh_sample().map(drop)
    }

    fn start_linear(&mut self, target: &Pose, motion: &Motion) -> Result<(), UrError> {
        self.begin_move(target, motion)
    }

    fn poll_motion(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Result<MotionProgress, UrError> {
        match self.step_active(sample, false) {
            None => Err(UrError::MoveSequence { under_way: false }),
            Some(None) => Ok(MotionProgress::Moving),
            Some(Some(result)) => self.finish_move(result).map(MotionProgress::Done),
        }
    }
}

fn status_of(s: &UrSample) -> RobotStatus {
    RobotStatus {
        arm: arm_state(s.robot_mode),
        program_running: s.program_running(),
        safety: safety_state(s.safety_status_bits),
    }
}

impl Drop for UrClient {
    fn drop(&mut self) {
        // A move nobody follows any more does not go on.
        if self.active.is_some() {
            let _ = self.stop();
        }
        let _ = self.rtde.shutdown(Shutdown::Both);
        let _ = self.primary.shutdown(Shutdown::Both);
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}
