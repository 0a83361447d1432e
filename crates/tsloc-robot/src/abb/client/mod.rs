//! The ABB client (feature `abb-client`): Robot Web Services 1.0 (RobotWare 6) or 2.0
//! (RobotWare 7) for state, poses and the RAPID move server, EGM over UDP for high-rate pose
//! feedback when configured; implements [`RobotController`], and with EGM [`PoseStream`]: a
//! move triggered without waiting for it, every EGM feedback handed over with its velocity
//! while it runs, RAPID stopped when the feedback stops.
//!
//! A move: the safety envelope first (nothing is sent past a refusal), then the controller
//! must be in `motoron` and `AUTO`; mastership is requested (RobotWare lets one client write
//! RAPID data at a time), the target and speed written, the request number written last as
//! the trigger, mastership released; then [`AbbMoveTracker`] follows the server's counters,
//! RAPID execution, the motors and the event log to the finish, and the pose samples (EGM, or
//! RWS robtargets) to the settle. Any failure after the trigger stops RAPID (best effort).

extern crate std;

#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::{format, vec};

mod config;
pub mod egm_listener;
mod error;
pub mod session;

use std::net::ToSocketAddrs;
use std::time::Instant;

use tsloc_time::host::{SinceStart, unix_now};

use crate::abb::egm::{self, StampUnwrapper, StampedFeedback};
use crate::abb::http::{Response, form_encode};
use crate::abb::rapid::{self, RapidMove, prepare_rapid_move};
use crate::abb::rws::{
    self, ControllerState, EventLogEntry, OperationMode, RwsDecodeError, RwsVersion, START_BODY,
};
use crate::abb::tracker::{AbbMoveEvent, AbbMoveTracker, AbbProgress, ServerState};
use crate::controller::expected_duration;
use crate::controller::{
    ArmState, ControllerInfo, FrameId, Motion, MoveReport, Phase, Pose, RobotController,
    RobotStatus, SafetyState, StampedPose, distance,
};
use crate::stop::StopRequest;
use crate::stream::{MotionProgress, MotionSample, PoseStream};

pub use config::{
    AbbConfig, DEFAULT_PASSWORD, DEFAULT_USER, EGM_AGREEMENT_M, EGM_FRESH, STOP_PATH_TIMEOUT,
    STOP_REQUEST_TIMEOUT,
};
pub use egm_listener::EgmListener;
pub use error::{AbbError, StopOutcome};
pub use session::{Fingerprint, RwsEndpoint, RwsSession, SessionError, parse_fingerprint};

/// A connected ABB controller.
#[derive(Debug)]
pub struct AbbClient {
    config: AbbConfig,
    session: RwsSession,
    egm: Option<EgmListener>,
    epoch: SinceStart,
    system: (String, Option<String>),
    mastership_held: bool,
    /// The move under way, started by [`RobotController::move_linear`] or
    /// [`PoseStream::start_linear`].
    active: Option<ActiveMove>,
    /// EGM's stamps on a clock that does not wrap.
    egm_clock: StampUnwrapper,
}

/// A move under way: its tracker and what following it needs.
#[derive(Debug)]
struct ActiveMove {
    tracker: AbbMoveTracker,
    /// The event log's newest sequence number before the move (errors after it are its own).
    mark: u32,
    /// Raised while the arm may move.
    motion_flag: StopRequest,
    /// Whether the settle's samples came from EGM (none yet: `None`).
    source: Option<bool>,
    /// A [`PoseStream`] move: every EGM feedback handed over, and EGM must keep coming.
    streamed: bool,
    /// The feedback the next one's velocity is taken against.
    previous: Option<StampedFeedback>,
    /// When the server and the controller were last polled.
    polled: Option<Instant>,
}

fn decode<T>(r: Result<T, RwsDecodeError>, what: &str) -> Result<T, AbbError> {
    r.map_err(|e| AbbError::Protocol(format!("{what}: {e}")))
}

/// RobotWare's version text ("6.15.00.00", "7.21.0+229") as four numbers.
fn version_numbers(text: &str) -> [u32; 4] {
    let mut out = [0u32; 4];
    for (o, part) in out.iter_mut().zip(
        text.split(|c: char| !c.is_ascii_digit())
            .filter(|p| !p.is_empty()),
    ) {
        *o = part.parse().unwrap_or(0);
    }
    out
}

impl AbbClient {
    /// Opens the session (reads the system, which authenticates) and the EGM socket when
    /// configured.
    pub fn connect(config: AbbConfig) -> Result<Self, AbbError> {
        let mut session = RwsSession::new(
            config.endpoint.clone(),
            &config.user,
            &config.password,
            config.fingerprint,
            config.connect_timeout,
            config.request_timeout,
        );
        session.set_cancel(config.stop.clone());
        let mut client = Self {
            config,
            session,
            egm: None,
            epoch: SinceStart::new(),
            system: (String::new(), None),
            mastership_held: false,
            active: None,
            egm_clock: StampUnwrapper::default(),
        };
        let version = client.version();
        let body = client.get(&version.system(), Phase::Connect)?;
        client.system = decode(rws::decode_system(version, &body), "system")?;
        // EGM from the address the RWS connection reached (not the first a name resolves to).
        if let Some(port) = client.config.egm_port {
            client.egm = Some(start_egm(&client.config, port, client.session.peer())?);
        }
        Ok(client)
    }

    /// Whether this client's session may still hold mastership (a release failed).
    pub fn mastership_held(&self) -> bool {
        self.mastership_held
    }

    /// The settings in use.
    pub fn config(&self) -> &AbbConfig {
        &self.config
    }

    /// The EGM listener, when configured.
    pub fn egm(&self) -> Option<&EgmListener> {
        self.egm.as_ref()
    }

    /// RWS requests sent so far.
    pub fn requests(&self) -> u64 {
        self.session.requests
    }

    fn version(&self) -> RwsVersion {
        self.config.endpoint.version
    }

    fn now(&self) -> tsloc_time::Instant {
        self.epoch.now()
    }

    /// Sends a form (typed as this generation wants it), or nothing.
    fn send(
        &mut self,
        method: &str,
        target: &str,
        form: Option<&str>,
        phase: Phase,
    ) -> Result<Response, AbbError> {
        let content_type = form.map(|_| self.version().form_type());
        let body = form.unwrap_or("").as_bytes();
        self.send_body(method, target, content_type, body, phase)
    }

    /// Sends `body` of `content_type`; the session's failures as the client's errors.
    fn send_body(
        &mut self,
        method: &str,
        target: &str,
        content_type: Option<&str>,
        body: &[u8],
        phase: Phase,
    ) -> Result<Response, AbbError> {
        self.session
            .request(method, target, content_type, body)
            .map_err(|e| match e {
                SessionError::Connect(e) => AbbError::Connect(e.to_string()),
                SessionError::Lost(detail) => AbbError::ConnectionLost { phase, detail },
                SessionError::Garbled(d) => AbbError::Protocol(d),
                SessionError::Unauthorized(d) => AbbError::Unauthorized(d),
                SessionError::Cancelled => AbbError::Interrupted { phase, stop: None },
                e @ SessionError::Tls { .. } => AbbError::Tls(e.to_string()),
            })
    }

    fn checked(method: &str, target: &str, r: Response) -> Result<Response, AbbError> {
        if (200..300).contains(&r.status) {
            Ok(r)
        } else {
            Err(AbbError::Http {
                request: format!("{method} {target}"),
                status: r.status,
                rws: rws::decode_error(&r.body),
            })
        }
    }

    fn get(&mut self, target: &str, phase: Phase) -> Result<Vec<u8>, AbbError> {
        let r = self.send("GET", target, None, phase)?;
        Ok(Self::checked("GET", target, r)?.body)
    }

    fn post(&mut self, target: &str, form: &str, phase: Phase) -> Result<(), AbbError> {
        let r = self.send("POST", target, Some(form), phase)?;
        Self::checked("POST", target, r).map(|_| ())
    }

    /// The controller state.
    pub fn controller_state(&mut self) -> Result<ControllerState, AbbError> {
        self.read_controller_state(Phase::Handshake)
    }

    fn read_controller_state(&mut self, phase: Phase) -> Result<ControllerState, AbbError> {
        let t = self.version().controller_state();
        let body = self.get(&t, phase)?;
        decode(rws::decode_controller_state(&body), "controller state")
    }

    /// The operation mode.
    pub fn operation_mode(&mut self) -> Result<OperationMode, AbbError> {
        let t = self.version().operation_mode();
        let body = self.get(&t, Phase::Handshake)?;
        decode(rws::decode_operation_mode(&body), "operation mode")
    }

    /// Whether RAPID is running.
    pub fn rapid_running(&mut self) -> Result<bool, AbbError> {
        self.read_rapid_running(Phase::Handshake)
    }

    fn read_rapid_running(&mut self, phase: Phase) -> Result<bool, AbbError> {
        let t = self.version().execution();
        let body = self.get(&t, phase)?;
        Ok(decode(rws::decode_execution(&body), "execution state")?.running)
    }

    /// The joints of ROB_1, radians.
    pub fn joints(&mut self) -> Result<[f64; 6], AbbError> {
        let t = self.version().jointtarget(rapid::MECHUNIT);
        let body = self.get(&t, Phase::Handshake)?;
        Ok(decode(rws::decode_jointtarget(&body), "joint target")?.map(f64::to_radians))
    }

    /// The event log's messages (domain 0), newest first.
    pub fn event_log(&mut self) -> Result<Vec<EventLogEntry>, AbbError> {
        let t = self.version().event_log(0);
        let body = self.get(&t, Phase::Handshake)?;
        decode(rws::decode_event_log(&body), "event log")
    }

    fn robtarget(&mut self, phase: Phase) -> Result<Pose, AbbError> {
        let t = self
            .version()
            .robtarget(rapid::MECHUNIT, rapid::TOOL, rapid::WOBJ, "Base");
        let body = self.get(&t, phase)?;
        let r = decode(rws::decode_robtarget(&body), "robtarget")?;
        let norm = r.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
        Ok(Pose {
            translation: r.position_mm.map(|mm| mm / 1e3),
            rotation: r.orientation.map(|c| c / norm),
        })
    }

    fn symbol(&mut self, name: &str, phase: Phase) -> Result<String, AbbError> {
        let t = self.version().symbol_read(rapid::TASK, rapid::MODULE, name);
        let r = self.send("GET", &t, None, phase)?;
        if r.status == 404 || r.status == 400 {
            return Err(AbbError::ServerMissing(format!(
                "{name}: HTTP {}",
                r.status
            )));
        }
        let body = Self::checked("GET", &t, r)?.body;
        decode(rws::decode_symbol(&body), name)
    }

    fn num(&mut self, name: &str, phase: Phase) -> Result<f64, AbbError> {
        let text = self.symbol(name, phase)?;
        rapid::parse_num(&text)
            .ok_or_else(|| AbbError::Protocol(format!("{name} = {text:?} is not a num")))
    }

    fn write_symbol(&mut self, name: &str, value: &str, phase: Phase) -> Result<(), AbbError> {
        let t = self
            .version()
            .symbol_write(rapid::TASK, rapid::MODULE, name);
        self.post(&t, &form_encode(&[("value", value)]), phase)
    }

    fn request_mastership(&mut self, phase: Phase) -> Result<(), AbbError> {
        let t = self.version().mastership_request();
        match self.post(&t, "", phase) {
            Ok(()) => Ok(()),
            Err(AbbError::Http {
                status,
                rws,
                request,
            }) if status == 403 || status == 409 || status == 503 => {
                Err(AbbError::MastershipHeld(match rws {
                    Some((code, msg)) => {
                        format!("{request}: HTTP {status}, RobotWare {code}: {msg}")
                    }
                    None => format!("{request}: HTTP {status}"),
                }))
            }
            Err(e) => Err(e),
        }
    }

    fn release_mastership(&mut self, phase: Phase) -> Result<(), AbbError> {
        let t = self.version().mastership_release();
        self.post(&t, "", phase)
    }

    /// Runs `f` holding mastership, and releases it whatever `f` returns (a failed release
    /// is remembered: see [`mastership_held`](Self::mastership_held)).
    fn with_mastership<T>(
        &mut self,
        phase: Phase,
        f: impl FnOnce(&mut Self) -> Result<T, AbbError>,
    ) -> Result<T, AbbError> {
        if let Err(e) = self.request_mastership(phase) {
            // An answer lost on the way may hide a grant: the stop path releases it.
            if matches!(e, AbbError::ConnectionLost { .. }) {
                self.mastership_held = true;
            }
            return Err(e);
        }
        self.mastership_held = true;
        let result = f(self);
        let released = self.release_mastership(phase);
        if released.is_ok() {
            self.mastership_held = false;
        }
        let value = result?;
        released.map(|()| value)
    }

    /// Uploads the RAPID move server to HOME and loads it into the motion task beside the
    /// task's own program (mastership held, RAPID stopped, as RobotWare requires), replacing
    /// an older copy, and sets the program pointer to its entry routine.
    pub fn install_server(&mut self) -> Result<(), AbbError> {
        let v = self.version();
        let file = v.home_file(rapid::MODULE_FILE);
        let r = self.send_body(
            "PUT",
            &file,
            Some(v.text_type()),
            rapid::MODULE_SOURCE.as_bytes(),
            Phase::Handshake,
        )?;
        Self::checked("PUT", &file, r)?;
        let path = v.home_module_path(rapid::MODULE_FILE);
        self.with_mastership(Phase::Handshake, |c| {
            c.post(&v.execution_stop(), "stopmode=stop", Phase::Handshake)?;
            c.post(
                &v.load_module(rapid::TASK),
                &form_encode(&[("modulepath", &path), ("replace", "true")]),
                Phase::Handshake,
            )?;
            c.set_pp_to_entry(Phase::Handshake)
        })
    }

    /// Sets the motion task's program pointer to the server's entry routine (RAPID stopped,
    /// mastership held).
    fn set_pp_to_entry(&mut self, phase: Phase) -> Result<(), AbbError> {
        let t = self.version().set_pp_to_routine(rapid::TASK);
        let form = form_encode(&[
            ("module", rapid::MODULE),
            ("routine", rapid::ENTRY),
            ("userlevel", "false"),
        ]);
        self.post(&t, &form, phase)
    }

    fn stop_requested(&self) -> bool {
        self.config
            .stop
            .as_ref()
            .is_some_and(StopRequest::is_raised)
    }

    /// Checks that the controller may run the move: motors on, AUTO.
    fn check_ready(&mut self) -> Result<(), AbbError> {
        let state = self.controller_state()?;
        if state != ControllerState::MotorOn {
            return Err(AbbError::MotorsOff(state));
        }
        let mode = self.operation_mode()?;
        if mode != OperationMode::Auto {
            return Err(AbbError::NotAuto(mode));
        }
        Ok(())
    }

    /// The newest event-log sequence number (errors after it belong to the coming move).
    fn event_log_mark(&mut self) -> Result<u32, AbbError> {
        Ok(self
            .event_log()?
            .iter()
            .map(|e| e.seqnum)
            .max()
            .unwrap_or(0))
    }

    /// Writes the move and triggers it: mastership held for the writes, RAPID started when it
    /// is not running. Returns the request number.
    fn trigger(&mut self, m: &RapidMove) -> Result<f64, AbbError> {
        let v = self.version();
        self.with_mastership(Phase::Started, |c| {
            let done = c.num(rapid::DONE, Phase::Started)?;
            let requested = c.num(rapid::REQUEST, Phase::Started)?;
            let request = done.max(requested).floor() + 1.0;
            c.write_symbol(rapid::TARGET, &m.target, Phase::Started)?;
            c.write_symbol(rapid::SPEED, &m.speed, Phase::Started)?;
            if !c.rapid_running()? {
                // From the server's entry routine: the task's own main is the user's program.
                c.set_pp_to_entry(Phase::Started)?;
                c.post(
                    &v.execution_start(),
                    &form_encode(START_BODY),
                    Phase::Started,
                )?;
            }
            c.write_symbol(rapid::REQUEST, &format!("{request}"), Phase::Started)?;
            Ok(request)
        })
    }

    fn server_state(&mut self, phase: Phase) -> Result<ServerState, AbbError> {
        let started = self.num(rapid::STARTED, phase)?;
        let done = self.num(rapid::DONE, phase)?;
        let error = self.num(rapid::ERROR, phase)?;
        Ok(ServerState {
            started,
            done,
            error,
            running: self.read_rapid_running(phase)?,
            motors_on: self.read_controller_state(phase)? == ControllerState::MotorOn,
        })
    }

    /// Checks and triggers a linear move and keeps it as the move under way. `streamed`: a
    /// [`PoseStream`] move, which needs fresh EGM feedback before anything is sent.
    fn begin_move(
        &mut self,
        target: &Pose,
        motion: &Motion,
        streamed: bool,
    ) -> Result<(), AbbError> {
        if self.active.is_some() {
            return Err(AbbError::MoveSequence { under_way: true });
        }
        let m =
            prepare_rapid_move(&self.config.envelope, target, motion).map_err(AbbError::Refused)?;
        if streamed {
            self.egm_ready()?;
        }
        if self.stop_requested() {
            return Err(AbbError::Interrupted {
                phase: Phase::Started,
                stop: None,
            });
        }
        self.check_ready()?;
        let current = self.robtarget(Phase::Started)?;
        let mark = self.event_log_mark()?;
        let length = distance(current.translation, m.checked.translation);
        let expected = expected_duration(length, motion.speed, motion.acceleration);
        // Only feedback that arrives from now on belongs to the move; the newest before it is
        // the first velocity's other end.
        let previous = self
            .egm
            .as_ref()
            .and_then(|egm| {
                egm.with_inbox(|i| {
                    i.queue.clear();
                    i.latest.as_ref().map(|(_, f)| f.clone())
                })
            })
            .and_then(|f| self.egm_clock.stamp(f));
        // From the trigger's first write the arm may move: a stop is owed until RAPID is
        // stopped or the move is over.
        let motion_flag = self.config.stop.clone().unwrap_or_default();
        motion_flag.motion_sent();
        let tracker = self.trigger(&m).and_then(|request| {
            AbbMoveTracker::new(
                request,
                *target,
                motion.settle,
                self.config.phases,
                expected,
                self.now(),
            )
            .map_err(AbbError::Move)
        });
        match tracker {
            Ok(tracker) => {
                self.active = Some(ActiveMove {
                    tracker,
                    mark,
                    motion_flag,
                    source: None,
                    streamed,
                    previous,
                    polled: None,
                });
                Ok(())
            }
            Err(e) => self.end_move(&motion_flag, Err(e)).map(drop),
        }
    }

    /// One pass over the move under way ([`AbbClient::step_move`]), or `None` when none is; a
    /// move that ended is checked and ended ([`AbbClient::end_move`]).
    fn step_active(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Option<Result<Option<MoveReport>, AbbError>> {
        let mut active = self.active.take()?;
        let result = match self.step_move(&mut active, sample) {
            Ok(None) => {
                self.active = Some(active);
                return Some(Ok(None));
            }
            Ok(Some((report, from_egm))) => self.checked_report(report, from_egm),
            Err(e) => Err(e),
        };
        Some(self.end_move(&active.motion_flag, result).map(Some))
    }

    /// One pass: the stop request; the EGM feedback received since the last pass (a streamed
    /// move hands each one over as a [`MotionSample`] and fails when none is fresh); the server
    /// and the controller polled (at most once per `poll_interval`); the settle's samples
    /// (EGM's, or one RWS robtarget when EGM is not fresh). The report and whether EGM settled
    /// it, once the move is over.
    fn step_move(
        &mut self,
        a: &mut ActiveMove,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Result<Option<(MoveReport, bool)>, AbbError> {
        let phase = a.tracker.phase();
        if self.stop_requested() {
            return Err(AbbError::Interrupted { phase, stop: None });
        }
        let received = self.drain_egm();
        let fresh = self
            .egm
            .as_ref()
            .is_some_and(|egm| egm.fresh(EGM_FRESH).is_some());
        if a.streamed {
            if !fresh {
                let silent_ms = self.egm.as_ref().map_or(0, |egm| {
                    egm.with_inbox(|i| {
                        i.latest
                            .as_ref()
                            .map_or(0, |(t, _)| t.elapsed().as_millis() as u64)
                    })
                });
                let stop = self.stop_rapid();
                return Err(AbbError::StreamStopped {
                    phase,
                    silent_ms,
                    stop,
                });
            }
            hand_over(a, &received, sample);
        }
        let due = a
            .polled
            .is_none_or(|t| t.elapsed() >= self.config.poll_interval);
        if due {
            let state = self.server_state(phase)?;
            // The interval counts from the answer: a slow controller is not polled back to back.
            a.polled = Some(Instant::now());
            let now = self.now();
            if !state.running && state.done < a.tracker.request() {
                let errors: Vec<_> = self
                    .event_log()?
                    .into_iter()
                    .filter(|e| e.seqnum > a.mark && e.msgtype >= 3)
                    .collect();
                a.tracker
                    .on_event(AbbMoveEvent::Errors(&errors), now)
                    .map_err(AbbError::Move)?;
            }
            if let AbbProgress::Done(r) = a
                .tracker
                .on_event(AbbMoveEvent::Server(state), now)
                .map_err(AbbError::Move)?
            {
                return Ok(Some((r, false)));
            }
        }
        if phase != Phase::Settled && a.tracker.phase() == Phase::Settled {
            // Feedback received before the finish was seen, during the polls that saw it
            // included, is not the arm at rest: handed over, not settled on.
            let late = self.drain_egm();
            if a.streamed {
                hand_over(a, &late, sample);
            }
        }
        if a.tracker.phase() == Phase::Settled {
            // EGM feedback settles the move when it is fresh, else an RWS robtarget stamped
            // with the host time.
            let samples: Vec<(f64, Pose)> = if fresh {
                if phase == Phase::Settled {
                    received
                        .iter()
                        .map(|f| {
                            (
                                f.time,
                                Pose {
                                    translation: f.feedback.position,
                                    rotation: f.feedback.orientation,
                                },
                            )
                        })
                        .collect()
                } else {
                    Vec::new()
                }
            } else {
                vec![(self.epoch.elapsed_seconds(), self.robtarget(phase)?)]
            };
            if a.source.is_some_and(|s| s != fresh) {
                // EGM went stale or came back: its controller clock and the host clock of RWS
                // reads never meet in one settle.
                a.tracker.restart_settle();
            }
            a.source = Some(fresh);
            for (time, pose) in samples {
                let now = self.now();
                if let AbbProgress::Done(r) = a
                    .tracker
                    .on_event(AbbMoveEvent::Sample { time, pose }, now)
                    .map_err(AbbError::Move)?
                {
                    return Ok(Some((r, fresh)));
                }
            }
        }
        a.tracker.poll(self.now()).map_err(AbbError::Move)?;
        Ok(None)
    }

    /// Ends the move with `result`: a reached pose stamped with the host time; an
    /// interrupted or failed move stops RAPID so that no move runs untracked (on a fresh
    /// connection when the session's is stuck or lost), except when the arm settled (off its
    /// target, or where EGM and RWS disagree) or RAPID was stopped already; the stop request
    /// hears the motion is over.
    fn end_move(
        &mut self,
        motion_flag: &StopRequest,
        result: Result<MoveReport, AbbError>,
    ) -> Result<MoveReport, AbbError> {
        let result = match result {
            Ok(mut r) => {
                r.reached.host_time_ms = Some(unix_now().as_millis());
                Ok(r)
            }
            Err(AbbError::Interrupted { phase, .. }) => Err(AbbError::Interrupted {
                phase,
                stop: Some(self.stop_rapid()),
            }),
            Err(
                e @ (AbbError::FeedbackDisagrees { .. }
                | AbbError::OffTarget { .. }
                | AbbError::StreamStopped { .. }),
            ) => Err(e),
            Err(e) => {
                let _ = self.stop_rapid();
                Err(e)
            }
        };
        motion_flag.motion_over();
        result
    }

    /// The EGM feedback received since the last drain, stamped on the unwrapped clock (one
    /// without a stamp is left out).
    fn drain_egm(&mut self) -> Vec<StampedFeedback> {
        let Some(egm) = &self.egm else {
            return Vec::new();
        };
        let queued: Vec<_> = egm.with_inbox(|i| i.queue.drain(..).collect());
        queued
            .into_iter()
            .filter_map(|f| self.egm_clock.stamp(f))
            .collect()
    }

    /// Whether a streamed move could be followed now: EGM configured, its feedback fresh.
    fn egm_ready(&self) -> Result<(), AbbError> {
        match &self.egm {
            None => Err(AbbError::NoPoseStream { configured: false }),
            Some(egm) if egm.fresh_or_wait(EGM_FRESH).is_none() => {
                Err(AbbError::NoPoseStream { configured: true })
            }
            Some(_) => Ok(()),
        }
    }

    /// Stops RAPID execution: mastership asked for (the stop is sent even when it is
    /// refused), the stop, mastership released. Bounded by [`STOP_PATH_TIMEOUT`] however slow
    /// the controller, never cancelled by the stop request it serves, and on a fresh
    /// connection when the session's was left stuck.
    fn stop_rapid(&mut self) -> StopOutcome {
        let cancel = self.session.set_cancel(None);
        self.session.set_bound(Some((
            STOP_REQUEST_TIMEOUT,
            Instant::now() + STOP_PATH_TIMEOUT,
        )));
        let t = self.version().execution_stop();
        let mastership = self.request_mastership(Phase::Finished);
        // Granted, or perhaps granted with the answer lost: held until a release succeeds.
        if !matches!(mastership, Err(AbbError::MastershipHeld(_))) {
            self.mastership_held = true;
        }
        let stopped = self.post(&t, "stopmode=stop", Phase::Finished);
        if self.mastership_held && self.release_mastership(Phase::Finished).is_ok() {
            self.mastership_held = false;
        }
        self.session.set_bound(None);
        self.session.set_cancel(cancel);
        StopOutcome {
            rapid_stopped: match (stopped, mastership) {
                (Ok(()), _) => Ok(()),
                (Err(e), Ok(())) => Err(e.to_string()),
                (Err(e), Err(m)) => Err(format!("{e}; mastership: {m}")),
            },
            mastership_held: self.mastership_held,
        }
    }

    /// A settled move checked: near its target, and, when EGM settled it, where the
    /// controller's robtarget says the TCP is.
    fn checked_report(
        &mut self,
        report: MoveReport,
        from_egm: bool,
    ) -> Result<MoveReport, AbbError> {
        if from_egm {
            let rws = self.robtarget(Phase::Settled)?.translation;
            let egm = report.reached.pose.translation;
            if !(distance(egm, rws) <= EGM_AGREEMENT_M) {
                return Err(AbbError::FeedbackDisagrees { egm, rws });
            }
        }
        report
            .within_reach_tolerance()
            .map_err(|distance_m| AbbError::OffTarget { distance_m })
    }
}

/// Hands each feedback over as a [`MotionSample`], its velocity against the one before.
fn hand_over(
    a: &mut ActiveMove,
    received: &[StampedFeedback],
    sample: &mut dyn FnMut(MotionSample),
) {
    for f in received {
        let next = a.previous.as_ref().and_then(|p| egm::motion_sample(p, f));
        if let Some(s) = next {
            sample(s);
        }
        // A feedback is the next one's other end unless it was not after this one.
        if next.is_some() || a.previous.is_none() {
            a.previous = Some(f.clone());
        }
    }
}

/// Opens the EGM listener for `config`: bound to the configured address or the one facing
/// the controller (`peer`, the address its RWS connection reached, else the first its name
/// resolves to), taking datagrams from the controller's addresses only.
fn start_egm(
    config: &AbbConfig,
    port: u16,
    peer: Option<std::net::SocketAddr>,
) -> Result<EgmListener, AbbError> {
    let egm = |what: &str, e: std::io::Error| AbbError::Egm(format!("{what}: {e}"));
    let mut controller: Vec<std::net::IpAddr> = peer.map(|p| p.ip()).into_iter().collect();
    controller.extend(
        (config.endpoint.host.as_str(), config.endpoint.port)
            .to_socket_addrs()
            .map_err(|e| egm("cannot resolve the controller's address", e))?
            .map(|a| a.ip()),
    );
    let Some(first) = controller.first().copied() else {
        return Err(AbbError::Egm("the controller's host has no address".into()));
    };
    let bind = match config.egm_bind {
        Some(ip) => ip,
        None => facing(first).map_err(|e| egm("no local address faces the controller", e))?,
    };
    EgmListener::start(bind, port, controller)
        .map_err(|e| egm(&format!("cannot listen on UDP {bind} port {port}"), e))
}

/// The local address a datagram to `peer` would leave from (nothing is sent).
fn facing(peer: std::net::IpAddr) -> std::io::Result<std::net::IpAddr> {
    let any: std::net::IpAddr = if peer.is_ipv4() {
        std::net::Ipv4Addr::UNSPECIFIED.into()
    } else {
        std::net::Ipv6Addr::UNSPECIFIED.into()
    };
    let probe = std::net::UdpSocket::bind((any, 0))?;
    probe.connect((peer, 9))?;
    Ok(probe.local_addr()?.ip())
}

impl RobotController for AbbClient {
    type Error = AbbError;

    fn info(&mut self) -> Result<ControllerInfo, AbbError> {
        let (version, name) = self.system.clone();
        let software = version_numbers(&version);
        let cabinet = if software[0] >= 7 { "OmniCore" } else { "IRC5" };
        let text = match name {
            Some(n) => format!("{cabinet} {n}"),
            None => cabinet.to_string(),
        };
        let model = crate::controller::truncated(&text);
        let tool = self.symbol(rapid::PRISM_TOOL, Phase::Handshake)?;
        let frame = rapid::parse_tool_frame(&tool).ok_or_else(|| {
            AbbError::Protocol(format!(
                "{} = {tool:?} is not a tooldata",
                rapid::PRISM_TOOL
            ))
        })?;
        let r =
            crate::ur::script::quaternion_to_rotation_vector(frame.rotation).unwrap_or([0.0; 3]);
        let t = frame.translation;
        Ok(ControllerInfo {
            vendor: "ABB",
            model,
            software,
            tcp_offset: [t[0], t[1], t[2], r[0], r[1], r[2]],
        })
    }

    fn status(&mut self) -> Result<RobotStatus, AbbError> {
        let state = self.controller_state()?;
        let running = self.rapid_running()?;
        let (arm, safety) = match state {
            ControllerState::MotorOn => (ArmState::Running, SafetyState::Normal),
            ControllerState::MotorOff => (ArmState::PoweredOff, SafetyState::Normal),
            ControllerState::Init => (ArmState::Starting, SafetyState::Normal),
            ControllerState::GuardStop => (ArmState::PoweredOff, SafetyState::ProtectiveStop),
            ControllerState::EmergencyStop | ControllerState::EmergencyStopReset => {
                (ArmState::PoweredOff, SafetyState::EmergencyStop)
            }
            ControllerState::SysFail => (ArmState::Unavailable, SafetyState::OtherStop),
        };
        Ok(RobotStatus {
            arm,
            program_running: running,
            safety,
        })
    }

    fn tcp_pose(&mut self) -> Result<StampedPose, AbbError> {
        let pose = self.robtarget(Phase::Handshake)?;
        Ok(StampedPose {
            frame: FrameId::ControllerBase,
            pose,
            controller_time: None,
            host_time_ms: Some(unix_now().as_millis()),
        })
    }

    fn move_linear(&mut self, target: &Pose, motion: &Motion) -> Result<MoveReport, AbbError> {
        self.begin_move(target, motion, false)?;
        loop {
            match self.step_active(&mut |_| {}) {
                None => return Err(AbbError::MoveSequence { under_way: false }),
                Some(Ok(None)) => std::thread::sleep(self.config.poll_interval),
                Some(Ok(Some(report))) => return Ok(report),
                Some(Err(e)) => return Err(e),
            }
        }
    }

    /// Stops RAPID; once its stop is confirmed, a move under way (a streamed one whose
    /// follower failed) is over.
    fn stop(&mut self) -> Result<(), AbbError> {
        let outcome = self.stop_rapid();
        match outcome.rapid_stopped {
            Ok(()) => {
                if let Some(a) = self.active.take() {
                    a.motion_flag.motion_over();
                }
                Ok(())
            }
            Err(_) => Err(AbbError::StopUnconfirmed(outcome)),
        }
    }
}

impl PoseStream for AbbClient {
    /// EGM configured; and, while RAPID runs the server (which starts the stream), its
    /// feedback fresh. Before RAPID runs no stream can be, and the first streamed move finds
    /// out.
    fn stream_ready(&mut self) -> Result<(), AbbError> {
        if self.egm.is_some() && !self.rapid_running()? {
            return Ok(());
        }
        self.egm_ready()
    }

    fn start_linear(&mut self, target: &Pose, motion: &Motion) -> Result<(), AbbError> {
        self.begin_move(target, motion, true)
    }

    fn poll_motion(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Result<MotionProgress, AbbError> {
        match self.step_active(sample) {
            None => Err(AbbError::MoveSequence { under_way: false }),
            Some(Ok(None)) => Ok(MotionProgress::Moving),
            Some(Ok(Some(report))) => Ok(MotionProgress::Done(report)),
            Some(Err(e)) => Err(e),
        }
    }
}

impl Drop for AbbClient {
    fn drop(&mut self) {
        // A move nobody follows any more does not go on.
        if self.active.is_some() {
            let _ = RobotController::stop(self);
        }
        self.session.logout();
    }
}
