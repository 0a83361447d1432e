//! The simulated arm: a trapezoidal linear move of the reported TCP, the positioning error the
//! controller sees, the calibration error it does not, residual vibration after the stop, and
//! the scripted faults. State is a function of the controller clock.

use std::collections::VecDeque;

use tsloc_robot::primary::{PROGRAM_STARTED, PROGRAM_STOPPED, RobotMessage, write_robot_message};
use tsloc_robot::ur::recipe::{
    ROBOT_MODE_RUNNING, RUNTIME_PLAYING, RUNTIME_STOPPED, SAFETY_NORMAL, SAFETY_PROTECTIVE_STOP,
    STATUS_PROGRAM_RUNNING, UrSample,
};
use tsloc_robot::ur::script::{quaternion_to_rotation_vector, rotation_vector_to_quaternion};

use crate::SimRng;
use crate::ur::script::{Command, Program};

/// How the simulated arm moves and errs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmMotion {
    /// Actual speed and acceleration as a fraction of the commanded ones (1 = as commanded).
    pub speed_factor: f64,
    /// 1σ per axis of where the TCP stops relative to the target, as the controller reports
    /// it (visible to the client), metres.
    pub reached_sigma: f64,
    /// 1σ per axis of the prism's true position relative to the reported TCP that changes
    /// from move to move (invisible to the controller), metres.
    pub calibration_sigma: f64,
    /// Repeatable kinematic error (invisible to the controller): a fixed linear distortion of
    /// the base frame whose entries have this 1σ per metre of reach, so a point 2.5 m out errs
    /// by about 2.5 × this per axis.
    pub kinematic_sigma: f64,
    /// 1σ per axis of the reported pose's jitter in each sample, metres.
    pub settle_noise: f64,
    /// Amplitude of the decaying vibration after the stop, metres.
    pub residual_amplitude: f64,
    /// Its time constant, seconds.
    pub residual_tau: f64,
    /// From receiving a program to starting it, seconds.
    pub start_latency: f64,
}

impl Default for ArmMotion {
    /// A UR5e-like arm: ±0.03 mm repeatability, 0.2 mm calibration error, 5 µm jitter, a
    /// 0.3 mm vibration decaying over 40 ms, 20 ms start latency.
    fn default() -> Self {
        Self {
            speed_factor: 1.0,
            reached_sigma: 3e-5,
            calibration_sigma: 2e-4,
            kinematic_sigma: 0.0,
            settle_noise: 5e-6,
            residual_amplitude: 3e-4,
            residual_tau: 0.04,
            start_latency: 0.02,
        }
    }
}

/// A scripted fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UrFault {
    /// Moves run at this fraction of the commanded speed and acceleration.
    SlowMove {
        /// Fraction.
        factor: f64,
    },
    /// A protective stop halfway through the next move.
    ProtectiveStopMidMove,
    /// Every RTDE input setup is answered `IN_USE`.
    RtdeInUse,
    /// Both interfaces drop their connections halfway through the next move.
    DisconnectMidMove,
    /// One RTDE data package in `one_in` is not sent.
    DropDataPackages {
        /// Period of the drops.
        one_in: u32,
    },
}

#[derive(Debug, Clone)]
struct ActiveMove {
    name: String,
    from: [f64; 6],
    commanded: [f64; 6],
    end: [f64; 6],
    length: f64,
    speed: f64,
    acceleration: f64,
    start: f64,
    duration: f64,
    started_sent: bool,
    /// A `stopl`: braking from this speed at `acceleration` along `from` → `end`.
    braking_from: Option<f64>,
}

/// Distance and speed along a trapezoidal (or triangular) profile of `length` at time `t`.
fn profile(length: f64, speed: f64, acceleration: f64, t: f64) -> (f64, f64) {
    let ramp_t = speed / acceleration;
    let (v_peak, ramp_t, cruise_t) = if speed * ramp_t >= length {
        let v = (length * acceleration).sqrt();
        (v, v / acceleration, 0.0)
    } else {
        (speed, ramp_t, (length - speed * ramp_t) / speed)
    };
    let total = 2.0 * ramp_t + cruise_t;
    let t = t.clamp(0.0, total);
    if t < ramp_t {
        (0.5 * acceleration * t * t, acceleration * t)
    } else if t < ramp_t + cruise_t {
        let s0 = 0.5 * acceleration * ramp_t * ramp_t;
        (s0 + v_peak * (t - ramp_t), v_peak)
    } else {
        let td = total - t;
        (length - 0.5 * acceleration * td * td, acceleration * td)
    }
}

fn profile_duration(length: f64, speed: f64, acceleration: f64) -> f64 {
    let ramp_t = speed / acceleration;
    if speed * ramp_t >= length {
        2.0 * (length / acceleration).sqrt()
    } else {
        2.0 * ramp_t + (length - speed * ramp_t) / speed
    }
}

/// Interpolates two UR poses by `f` in [0, 1]: straight line, normalised quaternion lerp.
fn interpolate(a: &[f64; 6], b: &[f64; 6], f: f64) -> [f64; 6] {
    let qa = rotation_vector_to_quaternion([a[3], a[4], a[5]]);
    let mut qb = rotation_vector_to_quaternion([b[3], b[4], b[5]]);
    if qa.iter().zip(qb).map(|(x, y)| x * y).sum::<f64>() < 0.0 {
        qb = qb.map(|c| -c);
    }
    let q: [f64; 4] = std::array::from_fn(|k| qa[k] + f * (qb[k] - qa[k]));
    let r = quaternion_to_rotation_vector(q).unwrap_or([a[3], a[4], a[5]]);
    [
        a[0] + f * (b[0] - a[0]),
        a[1] + f * (b[1] - a[1]),
        a[2] + f * (b[2] - a[2]),
        r[0],
        r[1],
        r[2],
    ]
}

/// The arm and its controller state.
#[derive(Debug)]
pub struct Arm {
    motion: ArmMotion,
    fault: Option<UrFault>,
    rest: [f64; 6],
    calibration_error: [f64; 3],
    distortion: [[f64; 3]; 3],
    residual: Option<(f64, [f64; 3])>,
    active: Option<ActiveMove>,
    /// The running program's name and the statements after the one under way.
    program: String,
    queued: VecDeque<Command>,
    safety_bits: u32,
    runtime_state: u32,
    rng: SimRng,
    seed: u64,
    messages: VecDeque<(u64, Vec<u8>)>,
    next_message: u64,
    /// Bumped when the interfaces must drop their connections.
    pub disconnect_generation: u64,
    /// Every program text received, in order.
    pub scripts: Vec<String>,
    /// Programs received during a protective stop, which a controller does not start.
    pub refused_in_stop: u64,
    /// The TCP offset reported.
    pub tcp_offset: [f64; 6],
}

impl Arm {
    /// An arm resting at `start` (m, rotation vector).
    pub fn new(start: [f64; 6], motion: ArmMotion, fault: Option<UrFault>, seed: u64) -> Self {
        let mut kinematics = SimRng::new(seed ^ 0x6b69_6e65_6d61_7469);
        let k = motion.kinematic_sigma;
        let distortion = [[0.0; 3]; 3].map(|row| row.map(|_| k * kinematics.normal()));
        Self {
            motion,
            fault,
            rest: start,
            calibration_error: [0.0; 3],
            distortion,
            residual: None,
            active: None,
            program: String::new(),
            queued: VecDeque::new(),
            safety_bits: SAFETY_NORMAL,
            runtime_state: RUNTIME_STOPPED,
            rng: SimRng::new(seed),
            seed,
            messages: VecDeque::new(),
            next_message: 0,
            disconnect_generation: 0,
            scripts: Vec::new(),
            refused_in_stop: 0,
            tcp_offset: [0.0; 6],
        }
    }

    /// The scripted fault in force.
    pub fn fault(&self) -> Option<UrFault> {
        self.fault
    }

    /// Replaces the scripted fault.
    pub fn set_fault(&mut self, fault: Option<UrFault>) {
        self.fault = fault;
    }

    /// Replaces the motion model.
    pub fn set_motion(&mut self, motion: ArmMotion) {
        self.motion = motion;
    }

    /// Whether a move (or a braking stop) is under way.
    pub fn is_moving(&self) -> bool {
        self.active.is_some()
    }

    /// How far the move under way is at `now`, 0 at its start to 1 at its end.
    pub fn move_progress(&self, now: f64) -> Option<f64> {
        self.active
            .as_ref()
            .map(|m| ((now - m.start) / m.duration.max(1e-9)).clamp(0.0, 1.0))
    }

    /// Clears a protective stop (as the operator's "unlock" does).
    pub fn clear_stop(&mut self) {
        self.safety_bits = SAFETY_NORMAL;
    }

    fn emit(&mut self, now: f64, message: RobotMessage<'_>) {
        let mut buf = vec![0u8; 512];
        let timestamp = (now * 1e6) as u64;
        if let Some(n) = write_robot_message(timestamp, -2, &message, &mut buf) {
            buf.truncate(n);
            self.messages.push_back((self.next_message, buf));
            self.next_message += 1;
            while self.messages.len() > 256 {
                self.messages.pop_front();
            }
        }
    }

    fn key(&mut self, now: f64, title: &str, name: &str) {
        self.emit(
            now,
            RobotMessage::Key {
                code: 0,
                argument: 0,
                title,
                text: name,
            },
        );
    }

    /// Robot messages with sequence numbers at or after `from`, and the next number.
    pub fn messages_since(&self, from: u64) -> (Vec<Vec<u8>>, u64) {
        let out = self
            .messages
            .iter()
            .filter(|(seq, _)| *seq >= from)
            .map(|(_, m)| m.clone())
            .collect();
        (out, self.next_message)
    }

    /// The next message number (a new connection starts there).
    pub fn message_cursor(&self) -> u64 {
        self.next_message
    }

    /// Reports a program that could not be parsed as a runtime exception.
    pub fn reject(&mut self, now: f64, line: i32, text: &str) {
        self.emit(
            now,
            RobotMessage::RuntimeException {
                line,
                column: 1,
                text,
            },
        );
    }

    /// Runs a received program (replacing a running one, as a real controller does); during a
    /// protective stop nothing starts until the stop is cleared.
    pub fn submit(&mut self, now: f64, program: Program, text: String) {
        self.scripts.push(text);
        if self.safety_bits != SAFETY_NORMAL {
            self.refused_in_stop += 1;
            return;
        }
        let (current, speed_now) = self.reported_with_speed(now);
        let moving = self
            .active
            .as_ref()
            .filter(|m| m.length > 0.0 && speed_now > 0.0)
            .map(|m| [0, 1, 2].map(|k| (m.end[k] - m.from[k]) / m.length));
        if let Some(old) = self.active.take() {
            self.key(now, PROGRAM_STOPPED, &old.name);
            self.rest = current;
            self.runtime_state = RUNTIME_STOPPED;
        }
        self.program = program.name.unwrap_or_else(|| "<unnamed>".to_string());
        self.queued = program.commands.into();
        self.run_next(now, current, speed_now, moving, false);
    }

    /// Starts the program's next statement from `current` (moving at `speed_now` along
    /// `moving`, or at rest); `started` once the program's start was reported. A program whose
    /// statements are all done reports its stop.
    fn run_next(
        &mut self,
        now: f64,
        current: [f64; 6],
        speed_now: f64,
        moving: Option<[f64; 3]>,
        mut started: bool,
    ) {
        let name = self.program.clone();
        while let Some(command) = self.queued.pop_front() {
            match command {
                // A real controller brakes along the path at the given deceleration: the tool
                // goes on v²/2a before it rests.
                Command::Stop { deceleration } if moving.is_some() => {
                    let direction = moving.unwrap_or([0.0; 3]);
                    let length = speed_now * speed_now / (2.0 * deceleration);
                    let mut end = current;
                    for k in 0..3 {
                        end[k] += direction[k] * length;
                    }
                    if !started {
                        self.key(now, PROGRAM_STARTED, &name);
                    }
                    self.runtime_state = RUNTIME_PLAYING;
                    self.active = Some(ActiveMove {
                        name,
                        from: current,
                        commanded: end,
                        end,
                        length,
                        speed: speed_now,
                        acceleration: deceleration,
                        start: now,
                        duration: speed_now / deceleration,
                        started_sent: true,
                        braking_from: Some(speed_now),
                    });
                    return;
                }
                // At rest there is nothing to brake.
                Command::Stop { .. } => {
                    if !started {
                        self.key(now, PROGRAM_STARTED, &name);
                        self.runtime_state = RUNTIME_PLAYING;
                        started = true;
                    }
                }
                Command::MoveLinear {
                    pose,
                    acceleration,
                    speed,
                } => {
                    self.begin_move(now, current, pose, (speed, acceleration), started);
                    return;
                }
            }
        }
        if started {
            self.runtime_state = RUNTIME_STOPPED;
            self.key(now, PROGRAM_STOPPED, &name);
        }
    }

    /// A `movel` of the running program from `current` to `pose` at (speed, acceleration); the
    /// first statement of a program starts after the controller's start latency.
    fn begin_move(
        &mut self,
        now: f64,
        current: [f64; 6],
        pose: [f64; 6],
        (speed, acceleration): (f64, f64),
        started: bool,
    ) {
        let factor = match self.fault {
            Some(UrFault::SlowMove { factor }) => factor,
            _ => 1.0,
        } * self.motion.speed_factor;
        // The errors of a move depend on its target, not on the moves before it.
        let mut rng = SimRng::keyed(self.seed, &pose);
        let sigma = self.motion.reached_sigma;
        let mut end = pose;
        for e in end.iter_mut().take(3) {
            *e += sigma * rng.normal();
        }
        let length = (0..3)
            .map(|k| (end[k] - current[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let (v, a) = (speed * factor, acceleration * factor);
        let c = self.motion.calibration_sigma;
        self.calibration_error = [0; 3].map(|_| c * rng.normal());
        self.residual = None;
        self.active = Some(ActiveMove {
            name: self.program.clone(),
            from: current,
            commanded: pose,
            end,
            length,
            speed: v,
            acceleration: a,
            start: if started {
                now
            } else {
                now + self.motion.start_latency
            },
            duration: profile_duration(length, v, a).max(0.008),
            started_sent: started,
            braking_from: None,
        });
    }

    /// Advances the controller to time `now` (s): program start, faults, finish.
    pub fn advance(&mut self, now: f64) {
        let Some(m) = self.active.clone() else {
            return;
        };
        if !m.started_sent && now >= m.start {
            self.key(now, PROGRAM_STARTED, &m.name);
            self.runtime_state = RUNTIME_PLAYING;
            if let Some(a) = self.active.as_mut() {
                a.started_sent = true;
            }
        }
        let half = m.start + m.duration / 2.0;
        match self.fault {
            Some(UrFault::ProtectiveStopMidMove) if now >= half => {
                self.rest = self.reported(now);
                self.active = None;
                self.queued.clear();
                self.safety_bits = SAFETY_PROTECTIVE_STOP;
                self.runtime_state = RUNTIME_STOPPED;
                self.key(now, PROGRAM_STOPPED, &m.name);
                self.fault = None;
                return;
            }
            Some(UrFault::DisconnectMidMove) if now >= half => {
                self.disconnect_generation += 1;
                self.fault = None;
            }
            _ => {}
        }
        if now >= m.start + m.duration {
            self.rest = m.end;
            self.active = None;
            let amp = self.motion.residual_amplitude;
            let dir = SimRng::keyed(self.seed ^ 1, &m.commanded).unit_vector();
            self.residual = Some((now, dir.map(|d| d * amp)));
            let ended = m.start + m.duration;
            // The next statement starts where and when this one ended, not at the tick.
            self.run_next(ended, m.end, 0.0, None, true);
        }
    }

    /// The pose the controller reports at `now`, without jitter, and the linear speed.
    fn reported_with_speed(&self, now: f64) -> ([f64; 6], f64) {
        if let Some(m) = &self.active {
            let t = now - m.start;
            let (s, v) = match m.braking_from {
                Some(v0) => {
                    let t = t.clamp(0.0, m.duration);
                    (
                        v0 * t - 0.5 * m.acceleration * t * t,
                        v0 - m.acceleration * t,
                    )
                }
                None => profile(m.length, m.speed, m.acceleration, t),
            };
            let f = if m.length > 0.0 { s / m.length } else { 1.0 };
            let f = if t <= 0.0 { 0.0 } else { f };
            let v = if t <= 0.0 { 0.0 } else { v };
            return (interpolate(&m.from, &m.end, f), v);
        }
        let mut p = self.rest;
        let mut speed = 0.0;
        if let Some((t0, offset)) = self.residual {
            let tau = self.motion.residual_tau;
            let decay = (-(now - t0).max(0.0) / tau).exp();
            for k in 0..3 {
                p[k] += offset[k] * decay;
            }
            speed = offset.iter().map(|o| o * o).sum::<f64>().sqrt() * decay / tau;
        }
        (p, speed)
    }

    fn reported(&self, now: f64) -> [f64; 6] {
        self.reported_with_speed(now).0
    }

    /// The prism's true position: the reported TCP plus the repeatable kinematic error and the
    /// per-move calibration error.
    pub fn true_tcp_position(&self, now: f64) -> [f64; 3] {
        let p = self.reported(now);
        let d = &self.distortion;
        [0, 1, 2].map(|k| {
            p[k] + d[k][0] * p[0] + d[k][1] * p[1] + d[k][2] * p[2] + self.calibration_error[k]
        })
    }

    /// An RTDE sample at `now`.
    pub fn sample(&mut self, now: f64) -> UrSample {
        let (mut pose, speed) = self.reported_with_speed(now);
        let n = self.motion.settle_noise;
        for p in pose.iter_mut().take(3) {
            *p += n * self.rng.normal();
        }
        let direction = match &self.active {
            Some(m) if m.length > 0.0 => [0, 1, 2].map(|k| (m.end[k] - m.from[k]) / m.length),
            _ => self.residual.map_or([0.0; 3], |(_, o)| {
                let norm = o.iter().map(|c| c * c).sum::<f64>().sqrt().max(1e-300);
                o.map(|c| -c / norm)
            }),
        };
        let running = self.runtime_state == RUNTIME_PLAYING;
        UrSample {
            timestamp: now,
            actual_tcp_pose: pose,
            target_tcp_pose: self.active.as_ref().map_or(self.rest, |m| m.commanded),
            actual_tcp_speed: [
                direction[0] * speed,
                direction[1] * speed,
                direction[2] * speed,
                0.0,
                0.0,
                0.0,
            ],
            tcp_offset: self.tcp_offset,
            robot_mode: ROBOT_MODE_RUNNING,
            safety_status_bits: self.safety_bits,
            robot_status_bits: 1 | if running { STATUS_PROGRAM_RUNNING } else { 0 },
            runtime_state: self.runtime_state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ur::script::parse_program;

    fn still() -> ArmMotion {
        ArmMotion {
            reached_sigma: 0.0,
            calibration_sigma: 0.0,
            kinematic_sigma: 0.0,
            residual_amplitude: 0.0,
            settle_noise: 0.0,
            ..ArmMotion::default()
        }
    }

    #[test]
    fn stopl_brakes_along_the_path_over_v_squared_over_2a() {
        let start = [0.0, -0.4, 0.4, 0.0, std::f64::consts::PI, 0.0];
        let mut arm = Arm::new(start, still(), None, 1);
        let go = "def m():\n  movel(p[0.4,0.3,0.4,0,3.14159,0], a=1.2, v=0.1)\nend\n";
        arm.submit(0.0, parse_program(go).unwrap(), go.into());
        // Well into the cruise at 0.1 m/s.
        let t = 2.0;
        arm.advance(t);
        let (at_stop, v) = arm.reported_with_speed(t);
        assert!((v - 0.1).abs() < 1e-9, "{v}");
        let stop = "def s():\n  stopl(1.2)\nend\n";
        arm.submit(t, parse_program(stop).unwrap(), stop.into());
        for k in 1..=200 {
            arm.advance(t + f64::from(k) * 0.001);
        }
        let (rest, v) = arm.reported_with_speed(t + 0.2);
        let d = (0..3)
            .map(|k| (rest[k] - at_stop[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(v.abs() < 1e-12, "{v}");
        assert!((d - 0.1 * 0.1 / 2.4).abs() < 1e-9, "braked over {d} m");
        assert!(arm.active.is_none());
    }

    /// The program keys the arm reported, as (title, program name).
    fn keys(arm: &Arm) -> Vec<(String, String)> {
        use tsloc_robot::primary::decode_robot_message;
        arm.messages_since(0)
            .0
            .iter()
            .filter_map(|m| match decode_robot_message(m) {
                Ok((_, _, RobotMessage::Key { title, text, .. })) => {
                    Some((title.to_string(), text.to_string()))
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_program_s_statements_run_in_order_between_one_start_and_one_stop() {
        let start = [0.0, -0.4, 0.4, 0.0, std::f64::consts::PI, 0.0];
        let mut arm = Arm::new(start, still(), None, 1);
        let two = "def two():\n  movel(p[0.1,-0.4,0.4,0,3.14159,0], a=1.2, v=0.25)\n  movel(p[0.1,-0.3,0.4,0,3.14159,0], a=1.2, v=0.25)\nend\n";
        arm.submit(0.0, parse_program(two).unwrap(), two.into());
        let mut t = 0.0;
        while t < 10.0 && (arm.is_moving() || t < 0.1) {
            t += 0.004;
            arm.advance(t);
        }
        let end = arm.reported(t);
        assert!(
            (end[0] - 0.1).abs() < 1e-9 && (end[1] + 0.3).abs() < 1e-9,
            "{end:?}"
        );
        assert_eq!(
            keys(&arm),
            [
                (PROGRAM_STARTED.to_string(), "two".to_string()),
                (PROGRAM_STOPPED.to_string(), "two".to_string())
            ]
        );
        // Two 0.1 m moves at 0.25 m/s with 1.2 m/s² ramps: 2 × (0.1/0.25 + 0.25/1.2) s.
        assert!(t > 2.0 * (0.4 + 0.25 / 1.2), "ended at {t} s");
    }

    #[test]
    fn nothing_starts_during_a_protective_stop() {
        let start = [0.0, -0.4, 0.4, 0.0, std::f64::consts::PI, 0.0];
        let mut arm = Arm::new(start, still(), Some(UrFault::ProtectiveStopMidMove), 1);
        let go = "def go():\n  movel(p[0.2,-0.4,0.4,0,3.14159,0], a=1.2, v=0.25)\nend\n";
        arm.submit(0.0, parse_program(go).unwrap(), go.into());
        for k in 1..=2000 {
            arm.advance(f64::from(k) * 0.001);
        }
        assert_eq!(arm.safety_bits, SAFETY_PROTECTIVE_STOP);
        let stopped_at = arm.reported(2.0);
        arm.submit(2.0, parse_program(go).unwrap(), go.into());
        for k in 1..=2000 {
            arm.advance(2.0 + f64::from(k) * 0.001);
        }
        assert_eq!(arm.refused_in_stop, 1);
        assert_eq!(arm.reported(4.0), stopped_at);
        // Unlocked, the same program runs.
        arm.clear_stop();
        arm.submit(4.0, parse_program(go).unwrap(), go.into());
        for k in 1..=3000 {
            arm.advance(4.0 + f64::from(k) * 0.001);
        }
        assert!((arm.reported(7.0)[0] - 0.2).abs() < 1e-9);
    }
}
