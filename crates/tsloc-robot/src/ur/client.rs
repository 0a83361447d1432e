//! The Universal Robots client (`std`): RTDE on one TCP connection, the primary interface on
//! another, a reader thread on each that always drains, and [`RobotController`] on top.
//!
//! Both readers push what they receive, in arrival order, into one bounded inbox; a move feeds
//! that inbox to a [`MoveTracker`]. Memory stays flat however long the client runs: the inbox
//! keeps the newest [`INBOX_CAPACITY`] items and counts what it dropped.

extern crate std;

use std::boxed::Box;
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::string::{String, ToString};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use std::vec::Vec;

use std::{fmt, format, vec};
use tsloc_time as clock;
use tsloc_time::host::{SinceStart, unix_now};

use crate::assembler::{FrameAssembler, FrameLength, primary_packet_length, rtde_frame_length};
use crate::controller::{
    ControllerInfo, FrameId, Motion, MoveReport, Phase, Pose, REACH_TOLERANCE_M, RobotController,
    RobotStatus, SafetyState, StampedPose,
};
use crate::envelope::SafetyEnvelope;
use crate::primary::{
    ConfigurationData, MAX_PACKET, ROBOT_MESSAGE, ROBOT_STATE, RobotMessage, RobotState,
    decode_robot_message, decode_robot_state, model_name,
};
use crate::rtde::{Reply, decode_reply};
use crate::stop::StopRequest;
use crate::ur::handshake::{Handshake, HandshakeError, write_names};
use crate::ur::prepare::{PrepareError, prepare_move};
use crate::ur::recipe::{
    INPUT_NAMES, OUTPUT_NAMES, OUTPUT_TYPES, ROBOT_MODE_RUNNING, UrSample, arm_state, safety_state,
};
use crate::ur::tracker::{
    MoveError, MoveEvent, MoveTracker, PhaseTimeouts, Progress, expected_duration,
};

/// How long an interrupted move waits for the arm to come to rest after `stopl`.
pub const STOP_SETTLE_TIMEOUT: Duration = Duration::from_secs(2);

/// The longest a script (a move, the stop) may take to be written to the primary interface.
pub const SCRIPT_WRITE_TIMEOUT: Duration = Duration::from_secs(2);

/// Items the inbox keeps before it drops the oldest.
pub const INBOX_CAPACITY: usize = 4096;

/// Where the controller listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UrEndpoint {
    /// Host name or address.
    pub host: String,
    /// RTDE port (30004).
    pub rtde_port: u16,
    /// Primary interface port (30001; 30002 carries no KEY messages).
    pub primary_port: u16,
}

impl UrEndpoint {
    /// The standard ports on `host`.
    pub fn new(host: &str) -> Self {
        Self {
            host: host.to_string(),
            rtde_port: 30004,
            primary_port: 30001,
        }
    }
}

/// Client settings.
#[derive(Debug, Clone, PartialEq)]
pub struct UrConfig {
    /// Where.
    pub endpoint: UrEndpoint,
    /// RTDE output frequency asked for, Hz (≤ 125 on CB3, ≤ 500 on e-Series).
    pub frequency: f64,
    /// Connecting, per port.
    pub connect_timeout: Duration,
    /// Each handshake reply, and a fresh sample for `tcp_pose`.
    pub handshake_timeout: Duration,
    /// The phases of a move.
    pub phases: PhaseTimeouts,
    /// Checked before any move is sent.
    pub envelope: SafetyEnvelope,
    /// When raised, a running move is stopped (`stopl`) and ends in [`UrError::Interrupted`],
    /// and no further move is sent.
    pub stop: Option<StopRequest>,
}

impl UrConfig {
    /// Defaults for `endpoint`: 125 Hz, 3 s connect, 2 s handshake, the default phases and
    /// envelope.
    pub fn new(endpoint: UrEndpoint) -> Self {
        Self {
            endpoint,
            frequency: 125.0,
            connect_timeout: Duration::from_secs(3),
            handshake_timeout: Duration::from_secs(2),
            phases: PhaseTimeouts::default(),
            envelope: SafetyEnvelope::default(),
            stop: None,
        }
    }
}

/// What went wrong, and in which phase.
#[derive(Debug)]
#[non_exhaustive]
pub enum UrError {
    /// Could not connect to a port.
    Connect {
        /// The port.
        port: u16,
        /// Why.
        source: std::io::Error,
    },
    /// A connection closed or failed.
    ConnectionLost {
        /// Which interface.
        interface: &'static str,
        /// The phase it was lost in.
        phase: Phase,
        /// What the reader saw.
        detail: String,
    },
    /// No answer within a phase's timeout.
    Timeout {
        /// The phase.
        phase: Phase,
        /// Waited, ms.
        waited_ms: u64,
    },
    /// The controller refused RTDE protocol 2.
    Unsupported(String),
    /// An RTDE input is owned by another client (`IN_USE`).
    ResourceInUse(String),
    /// An RTDE output name is unknown to the controller (`NOT_FOUND`).
    NotFound(String),
    /// The controller sent something that does not fit the protocol.
    Protocol(String),
    /// The robot is not ready to move: the status and why.
    NotReady(RobotStatus, &'static str),
    /// Refused before sending: envelope or program.
    Refused(PrepareError),
    /// The move failed.
    Move(MoveError),
    /// A stop was requested: the move was stopped (or never sent).
    Interrupted {
        /// The phase the move was in.
        phase: Phase,
        /// Whether the arm was seen at rest (TCP speed below 1 mm/s) after the stop.
        at_rest: bool,
    },
    /// The move settled farther from its target than [`REACH_TOLERANCE_M`].
    OffTarget {
        /// The distance, m.
        distance_m: f64,
    },
}

impl fmt::Display for UrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrError::Connect { port, source } => {
                write!(f, "cannot connect to port {port}: {source}")
            }
            UrError::ConnectionLost {
                interface,
                phase,
                detail,
            } => write!(f, "{interface} connection lost during {phase}: {detail}"),
            UrError::Timeout { phase, waited_ms } => {
                write!(f, "timed out waiting for {phase} after {waited_ms} ms")
            }
            UrError::Unsupported(what) => write!(f, "unsupported: {what}"),
            UrError::ResourceInUse(names) => {
                write!(f, "RTDE inputs in use by another client: {names}")
            }
            UrError::NotFound(names) => {
                write!(f, "RTDE outputs unknown to the controller: {names}")
            }
            UrError::Protocol(what) => write!(f, "protocol error: {what}"),
            UrError::NotReady(s, why) => write!(
                f,
                "robot not ready ({why}): arm {}, program running {}, safety {}",
                s.arm.name(),
                s.program_running,
                s.safety.name()
            ),
            UrError::Refused(e) => write!(f, "move refused, nothing sent: {e}"),
            UrError::Move(e) => write!(f, "move failed: {e}"),
            UrError::Interrupted { phase, at_rest } => write!(
                f,
                "interrupted during {phase}: the arm was stopped{}",
                if *at_rest {
                    " and is at rest"
                } else {
                    ", but was not seen at rest"
                }
            ),
            UrError::OffTarget { distance_m } => write!(
                f,
                "the move settled {:.2} mm from its target (more than {:.1} mm)",
                distance_m * 1e3,
                REACH_TOLERANCE_M * 1e3
            ),
        }
    }
}

impl crate::controller::RobotError for UrError {
    fn kind(&self) -> crate::controller::RobotFailureKind {
        use crate::controller::RobotFailureKind as K;
        use crate::ur::tracker::MoveError as M;
        match self {
            UrError::Connect { .. } | UrError::ConnectionLost { .. } => K::Link,
            UrError::Timeout { .. } | UrError::Move(M::Timeout { .. }) => K::Timeout,
            UrError::Unsupported(_) | UrError::NotFound(_) | UrError::ResourceInUse(_) => {
                K::Unsupported
            }
            UrError::Protocol(_) => K::Garbled,
            UrError::NotReady(..) | UrError::Refused(_) | UrError::Move(M::BadSettleRule) => {
                K::Refused
            }
            UrError::Move(
                M::ProtectiveStop { .. } | M::EmergencyStop { .. } | M::SafetyStop { .. },
            ) => K::SafetyStop,
            UrError::Move(_) | UrError::OffTarget { .. } => K::Fault,
            UrError::Interrupted { .. } => K::Interrupted,
        }
    }
}

impl std::error::Error for UrError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            UrError::Connect { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A controller message kept in the inbox.
#[derive(Debug, Clone, PartialEq)]
enum Message {
    Key {
        title: String,
        text: String,
    },
    RuntimeException {
        line: i32,
        column: i32,
        text: String,
    },
    ErrorCode {
        code: i32,
        level: i32,
        text: String,
    },
}

#[derive(Debug, Clone, PartialEq)]
enum Item {
    Sample(UrSample),
    Message(Message),
}

/// Counters of what the readers received.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStatistics {
    /// RTDE data packages received.
    pub samples: u64,
    /// Packages missing by the controller timestamps (gaps longer than 1.5 periods).
    pub missed_samples: u64,
    /// Primary packets received.
    pub primary_packets: u64,
    /// Inbox items dropped because nobody read them.
    pub dropped_items: u64,
}

#[derive(Debug, Default)]
struct Inbox {
    items: VecDeque<(clock::Instant, Item)>,
    latest: Option<(clock::Instant, UrSample)>,
    configuration: Option<ConfigurationData>,
    rtde_lost: Option<ReaderEnd>,
    primary_lost: Option<ReaderEnd>,
    stats: LinkStatistics,
}

impl Inbox {
    fn push(&mut self, at: clock::Instant, item: Item) {
        if self.items.len() >= INBOX_CAPACITY {
            self.items.pop_front();
            self.stats.dropped_items += 1;
        }
        self.items.push_back((at, item));
    }
}

type Shared = Arc<(Mutex<Inbox>, Condvar)>;

fn lock(shared: &Shared) -> MutexGuard<'_, Inbox> {
    // A reader thread that panicked leaves its data valid: keep using it.
    shared.0.lock().unwrap_or_else(|p| p.into_inner())
}

/// Whole frames (RTDE frames, primary packets) from a blocking stream, reassembled by the
/// no_std [`FrameAssembler`]; one reader serves both interfaces.
struct FrameStream<const N: usize> {
    stream: TcpStream,
    frames: Box<FrameAssembler<N>>,
    chunk: Vec<u8>,
    /// Bytes read but not yet taken by the assembler.
    unread: core::ops::Range<usize>,
    /// The frame handed out last, dropped at the next call.
    handed: bool,
    /// What a frame is called in errors.
    what: &'static str,
}

/// Longest RTDE frame the client takes (its replies and data packages are far shorter).
const RTDE_MAX_FRAME: usize = 8192;

impl<const N: usize> FrameStream<N> {
    fn new(stream: TcpStream, length: FrameLength, what: &'static str) -> Self {
        Self {
            stream,
            frames: Box::new(FrameAssembler::new(length)),
            chunk: vec![0; 8192],
            unread: 0..0,
            handed: false,
            what,
        }
    }

    /// The next whole frame (the previous one is dropped); `Ok(None)` at a read timeout.
    fn next(&mut self) -> std::io::Result<Option<&[u8]>> {
        if std::mem::take(&mut self.handed) {
            self.frames.pop();
        }
        loop {
            let complete = self.frames.frame().map_err(|e| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("{}: {e}", self.what),
                )
            })?;
            if complete.is_some() {
                break;
            }
            if !self.unread.is_empty() {
                let taken = self
                    .frames
                    .push(self.chunk.get(self.unread.clone()).unwrap_or(&[]));
                self.unread.start += taken;
                continue;
            }
            match self.stream.read(&mut self.chunk) {
                Ok(0) => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "closed by the controller",
                    ));
                }
                Ok(n) => self.unread = 0..n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.handed = true;
        Ok(self.frames.frame().ok().flatten())
    }
}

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

    fn lost(&self, inbox: &Inbox, phase: Phase) -> Option<UrError> {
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

    /// Waits up to the handshake timeout until `ready` finds what it needs in the inbox.
    fn wait_for<T>(&self, mut ready: impl FnMut(&Inbox) -> Option<T>) -> Result<T, UrError> {
        let deadline = Instant::now() + self.config.handshake_timeout;
        let mut inbox = lock(&self.shared);
        loop {
            if let Some(found) = ready(&inbox) {
                return Ok(found);
            }
            if let Some(e) = self.lost(&inbox, Phase::Handshake) {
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

    fn run_move(&mut self, tracker: &mut MoveTracker) -> Result<MoveReport, UrError> {
        let mut inbox = lock(&self.shared);
        loop {
            while let Some((t, item)) = inbox.items.pop_front() {
                let event = match &item {
                    Item::Sample(s) => MoveEvent::Sample(s),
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
                if let Progress::Done(report) = tracker.on_event(event, t).map_err(UrError::Move)? {
                    return Ok(report);
                }
            }
            if let Some(e) = self.lost(&inbox, tracker.phase()) {
                return Err(e);
            }
            if self.stop_requested() {
                return Err(UrError::Interrupted {
                    phase: tracker.phase(),
                    at_rest: false,
                });
            }
            let now = self.now();
            tracker.poll(now).map_err(UrError::Move)?;
            // Until the next event, the phase's deadline, or the next look at the stop request.
            let wait = (tracker.deadline() - now).as_millis().clamp(1, 20);
            inbox = self
                .shared
                .1
                .wait_timeout(inbox, Duration::from_millis(wait))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

pub use crate::ur::handshake::max_frequency;

fn spawn_rtde_reader(
    mut reader: FrameStream<RTDE_MAX_FRAME>,
    recipe: u8,
    shared: Shared,
    epoch: SinceStart,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        // The controller's period as its timestamps show it (the smallest gap seen; a
        // simulated controller may run its clock faster than the host's): a gap of k periods
        // means k − 1 packages were not received.
        let mut period: Option<f64> = None;
        let mut last_time: Option<f64> = None;
        let outcome = loop {
            let frame = match reader.next() {
                Ok(Some(f)) => f,
                Ok(None) => continue,
                Err(e) => break ReaderEnd::of(&e),
            };
            let sample = match decode_reply(frame) {
                Ok((Reply::Data { recipe_id, values }, _)) if recipe_id == recipe => {
                    match UrSample::decode(OUTPUT_TYPES, values) {
                        Ok(s) => s,
                        Err(e) => break ReaderEnd::garbled(format!("data package: {e}")),
                    }
                }
                Ok(_) => continue,
                Err(e) => break ReaderEnd::garbled(format!("RTDE frame: {e}")),
            };
            let t = epoch.now();
            let mut inbox = lock(&shared);
            inbox.stats.samples += 1;
            if let Some(prev) = last_time {
                let dt = sample.timestamp - prev;
                if dt > 0.0 && period.is_none_or(|p| dt < p * 0.75) {
                    period = Some(dt);
                }
                let gap = period.map_or(1.0, |p| (dt / p).round());
                if gap > 1.5 {
                    inbox.stats.missed_samples += gap as u64 - 1;
                }
            }
            last_time = Some(sample.timestamp);
            inbox.latest = Some((t, sample));
            inbox.push(t, Item::Sample(sample));
            drop(inbox);
            shared.1.notify_all();
        };
        lock(&shared).rtde_lost = Some(outcome);
        shared.1.notify_all();
    })
}

/// Why a reader thread ended: the link failed or closed, or the controller sent what its
/// protocol does not allow (a frame too large, a package that does not decode).
#[derive(Debug, Clone)]
struct ReaderEnd {
    detail: String,
    garbled: bool,
}

impl ReaderEnd {
    /// From the stream's error: `InvalidData` is a malformed frame, anything else the link.
    fn of(e: &std::io::Error) -> Self {
        Self {
            detail: e.to_string(),
            garbled: e.kind() == std::io::ErrorKind::InvalidData,
        }
    }

    fn garbled(detail: String) -> Self {
        Self {
            detail,
            garbled: true,
        }
    }
}

fn spawn_primary_reader(stream: TcpStream, shared: Shared, epoch: SinceStart) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut packets =
            FrameStream::<MAX_PACKET>::new(stream, primary_packet_length, "primary packet");
        let outcome = loop {
            let packet = match packets.next() {
                Ok(Some(p)) => p,
                Ok(None) => continue,
                Err(e) => break ReaderEnd::of(&e),
            };
            let t = epoch.now();
            let mut inbox = lock(&shared);
            inbox.stats.primary_packets += 1;
            match packet.get(4) {
                Some(&ROBOT_STATE) => {
                    if let Ok(RobotState {
                        configuration: Some(c),
                        ..
                    }) = decode_robot_state(packet)
                    {
                        inbox.configuration = Some(c);
                    }
                }
                Some(&ROBOT_MESSAGE) => {
                    if let Some(m) = message_of(packet) {
                        inbox.push(t, Item::Message(m));
                    }
                }
                _ => {}
            }
            drop(inbox);
            shared.1.notify_all();
        };
        lock(&shared).primary_lost = Some(outcome);
        shared.1.notify_all();
    })
}

/// The messages of a ROBOT_MESSAGE packet that a move acts on.
fn message_of(packet: &[u8]) -> Option<Message> {
    match decode_robot_message(packet).ok()?.2 {
        RobotMessage::Key { title, text, .. } => Some(Message::Key {
            title: title.to_string(),
            text: text.to_string(),
        }),
        RobotMessage::RuntimeException { line, column, text } => Some(Message::RuntimeException {
            line,
            column,
            text: text.to_string(),
        }),
        RobotMessage::ErrorCode {
            code, level, text, ..
        } => Some(Message::ErrorCode {
            code,
            level,
            text: text.to_string(),
        }),
        _ => None,
    }
}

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
        let sent = self.now();
        let mut tracker = MoveTracker::new(
            &prepared.name,
            *target,
            motion.settle,
            self.config.phases,
            expected_duration(length, motion.speed, motion.acceleration),
            sent,
        )
        .map_err(UrError::Move)?;
        // Only what arrives after the program is sent belongs to this move.
        lock(&self.shared).items.clear();
        self.seq = self.seq.wrapping_add(1);
        let motion = self.config.stop.clone().unwrap_or_default();
        motion.motion_sent();
        let sent = self.send_script(&prepared.script, Phase::Started);
        let mut result = sent
            .and_then(|()| self.run_move(&mut tracker))
            .and_then(|r| {
                r.within_reach_tolerance()
                    .map_err(|distance_m| UrError::OffTarget { distance_m })
            });
        match &mut result {
            Ok(report) => report.reached.host_time_ms = Some(unix_now().as_millis()),
            Err(UrError::ConnectionLost { .. }) => {}
            Err(UrError::Interrupted { at_rest, .. }) => {
                let _ = self.stop();
                motion.motion_over();
                *at_rest = self.wait_at_rest(STOP_SETTLE_TIMEOUT);
            }
            Err(UrError::OffTarget { .. }) => {}
            Err(_) => {
                let _ = self.stop();
            }
        }
        motion.motion_over();
        result
    }

    fn stop(&mut self) -> Result<(), UrError> {
        self.send_script("def tsloc_stop():\n  stopl(1.2)\nend\n", Phase::Finished)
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
        let _ = self.rtde.shutdown(Shutdown::Both);
        let _ = self.primary.shutdown(Shutdown::Both);
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}
