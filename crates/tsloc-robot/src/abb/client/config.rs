//! What the ABB client is told: the endpoint, the credentials, the pinned certificate, EGM,
//! the time limits and the envelope ([`AbbConfig`]), and RobotWare's defaults.

extern crate std;

#[allow(unused_imports)]
use std::prelude::rust_2024::*;

use std::time::Duration;

use crate::abb::tracker::PhaseTimeouts;
use crate::envelope::SafetyEnvelope;
use crate::stop::StopRequest;

use super::{Fingerprint, RwsEndpoint};

/// RobotWare's default user, as it ships.
pub const DEFAULT_USER: &str = "Default User";
/// Its default password.
pub const DEFAULT_PASSWORD: &str = "robotics";

/// EGM feedback younger than this is used for settling; older, the client polls RWS.
pub const EGM_FRESH: Duration = Duration::from_millis(200);

/// The farthest a pose settled from EGM may lie from the controller's own RWS robtarget read
/// right after, metres (both are the same TCP in the same frame when EGM is set up as the
/// RAPID server does it).
pub const EGM_AGREEMENT_M: f64 = 0.001;

/// Each request of the stop path (mastership, stop, release) waits at most this long.
pub const STOP_REQUEST_TIMEOUT: Duration = Duration::from_secs(1);

/// The whole stop path, on a fresh connection when the session's was stuck, takes at most
/// this long.
pub const STOP_PATH_TIMEOUT: Duration = Duration::from_millis(3000);

/// Client settings.
#[derive(Debug, Clone)]
pub struct AbbConfig {
    /// Where, and which generation.
    pub endpoint: RwsEndpoint,
    /// User.
    pub user: String,
    /// Password.
    pub password: String,
    /// The controller certificate's SHA-256 fingerprint (RWS 2.0); without it HTTPS is
    /// refused, with the fingerprint seen in the error.
    pub fingerprint: Option<Fingerprint>,
    /// Listen for EGM feedback on this UDP port (the controller's UdpUc device sends to it).
    pub egm_port: Option<u16>,
    /// Address the EGM socket binds; by default the local address that faces the
    /// controller (the one a datagram to it would leave from), never every interface.
    pub egm_bind: Option<std::net::IpAddr>,
    /// Connecting.
    pub connect_timeout: Duration,
    /// Each request's answer.
    pub request_timeout: Duration,
    /// Between polls of a move.
    pub poll_interval: Duration,
    /// The phases of a move.
    pub phases: PhaseTimeouts,
    /// Checked before any move is sent.
    pub envelope: SafetyEnvelope,
    /// When raised, a running move is stopped and ends in [`AbbError::Interrupted`](super::AbbError::Interrupted).
    pub stop: Option<StopRequest>,
}

impl AbbConfig {
    /// Defaults for `endpoint`: RobotWare's default user, no EGM, 3 s connect, 5 s per
    /// request, 20 ms between polls, the default phases and envelope.
    pub fn new(endpoint: RwsEndpoint) -> Self {
        Self {
            endpoint,
            user: DEFAULT_USER.into(),
            password: DEFAULT_PASSWORD.into(),
            fingerprint: None,
            egm_port: None,
            egm_bind: None,
            connect_timeout: Duration::from_secs(3),
            request_timeout: Duration::from_secs(5),
            poll_interval: Duration::from_millis(20),
            phases: PhaseTimeouts::default(),
            envelope: SafetyEnvelope::default(),
            stop: None,
        }
    }
}
