//! # tsloc-sim
//!
//! Simulation for tsloc: a seeded generator, simulated total-station measurements with the
//! polar noise model, site geometry, and a minimal GeoCOM device for tests (robot placement, target rings, reference designs).
//! Every result is reproducible from its seed.

pub mod geocom_device;
pub mod geometry;
pub mod measure;
pub mod rng;
pub mod study;

pub use rng::SimRng;
