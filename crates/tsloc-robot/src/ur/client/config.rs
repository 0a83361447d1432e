//! What the client is told: where the controller listens ([`UrEndpoint`]) and how to
//! talk to it ([`UrConfig`]), with the time limits every client shares.

extern crate std;

use std::string::{String, ToString};
use std::time::Duration;

use crate::envelope::SafetyEnvelope;
use crate::stop::StopRequest;
use crate::ur::tracker::PhaseTimeouts;

/// How long an interrupted move waits for the arm to come to rest after `stopl`.
pub const STOP_SETTLE_TIMEOUT: Duration = Duration::from_secs(2);

/// The longest a script (a move, the stop) may take to be written to the primary interface.
pub const SCRIPT_WRITE_TIMEOUT: Duration = Duration::from_secs(2);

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
    /// When raised, a running move is stopped (`stopl`) and ends in [`UrError::Interrupted`](super::UrError::Interrupted),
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
