//! ABB robot controllers (feature `abb`, needs `alloc`): IRC5 with RobotWare 6 (Robot Web
//! Services 1.0) and OmniCore with RobotWare 7 (RWS 2.0), moved through tsloc's RAPID move
//! server and watched over RWS or EGM.
//!
//! * [`egm`]: EGM's protobuf messages and the feedback they carry in tsloc's units.
//! * [`http`]: HTTP/1.1 framing, sans-IO.
//! * [`auth`]: Digest (RWS 1.0) and Basic (RWS 2.0) authentication.
//! * [`rws`]: the RWS resources of both generations and their JSON representations.
//! * [`rapid`]: the RAPID move server's protocol and RAPID data literals.
//! * [`tracker`]: one move, started → finished → settled, sans-IO.
//! * `client` (feature `abb-client`): the blocking client implementing
//!   [`crate::controller::RobotController`].

pub mod auth;
#[cfg(feature = "abb-client")]
pub mod client;
pub mod egm;
pub mod http;
pub mod rapid;
pub mod rws;
pub mod tracker;
