//! # tsloc-sim
//!
//! Simulation for tsloc: a seeded generator, simulated total-station measurements with the
//! polar noise model, site geometry, a minimal GeoCOM device for tests (robot placement, target rings, reference designs), and a
//! simulated Universal Robots controller on loopback TCP ([`ur`]), a simulated ABB controller
//! (Robot Web Services 1.0 / 2.0 and EGM, [`abb`]), and both coupled over one
//! site ([`live`]: the prism the station sees is the one on the simulated arm).
//! Every result is reproducible from its seed.

pub mod abb;
pub mod geocom_device;
pub mod geometry;
pub mod live;
pub mod measure;
pub mod rng;
pub mod site;
pub mod station;
pub mod study;
pub mod ur;

pub use rng::SimRng;
