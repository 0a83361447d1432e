//! The example's tracking: a device clock mapped onto the host's from 200 exchanges, and the
//! base pose with the residual time offset from a 10 s sweep of the prism that a station in
//! LOCK sampled at 6 Hz, its stamps 20 ms early.

use libm::{cos, floor, round, sin};
use tsloc_solver::kinematic::{
    KinematicConfig, KinematicError, TrackSample, TrackedObservation,
    register_kinematic_with_capacity,
};
use tsloc_solver::nalgebra::{Rotation3, Vector3};
use tsloc_solver::{InstrumentModel, NoiseModel, PolarObservation};
use tsloc_time::Instant;
use tsloc_time::clock_map::{ClockError, ClockMap, ClockMapConfig, Exchange};

use crate::scene::Normal;

/// Pose stream samples (25 Hz for 10 s).
pub const TRACK: usize = 251;
/// Station samples (6 Hz from 1 s to 9 s).
pub const SAMPLES: usize = 48;
/// Station samples per line of the sweep (their group).
const LINE: usize = 8;
/// The time offset the station's stamps carry, seconds.
pub const OFFSET_S: f64 = 0.020;
/// Exchanges the clock mapping takes.
pub const EXCHANGES: usize = 200;

/// The true base pose in the station frame, 10 m out.
fn truth() -> (Rotation3<f64>, Vector3<f64>) {
    (
        Rotation3::from_euler_angles(0.01, -0.02, 0.6),
        Vector3::new(8.0, 5.5, -1.2),
    )
}

/// The sweep: a Lissajous path of ±0.35/0.30/0.20 m, and its velocity.
fn path(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (a, w, phase) = ([0.35, 0.30, 0.20], [0.9, 1.3, 0.7], [0.0, 0.8, 1.9]);
    let centre = [0.6, 0.1, 0.9];
    let p = Vector3::from_fn(|i, _| centre[i] + a[i] * sin(w[i] * t + phase[i]));
    let v = Vector3::from_fn(|i, _| a[i] * w[i] * cos(w[i] * t + phase[i]));
    (p, v)
}

/// The robot's pose stream.
pub fn track() -> heapless::Vec<TrackSample, TRACK> {
    (0..TRACK)
        .map(|k| {
            let t = k as f64 / 25.0;
            let (position, velocity) = path(t);
            TrackSample {
                t,
                position,
                velocity,
            }
        })
        .collect()
}

/// The tracking programme: 1″ and 3 mm + 1.5 ppm, the arm's error 0.2 mm of each sample's own
/// and 0.5 mm shared by the samples of each line, a prism's cyclic error of 1 mm and a base's
/// compliance of 0.5 mrad/m modelled (the full model the host runs), 0.2 ms of timing.
pub fn config() -> KinematicConfig {
    KinematicConfig {
        noise: NoiseModel::new(InstrumentModel::from_datasheet(1.0, 3.0, 1.5), 0.0002),
        shared_sigma: 0.0005,
        prism_cyclic_sigma: 0.001,
        compliance_sigma: 0.0005,
        timing_sigma: 0.0002,
        ..KinematicConfig::default()
    }
}

/// The station's samples, with noise from a fixed-seed generator.
pub fn samples() -> heapless::Vec<TrackedObservation, SAMPLES> {
    let (rotation, translation) = truth();
    let mut noise = Normal(0x5eed_7a11);
    let angle = tsloc_solver::ARCSEC;
    (0..SAMPLES)
        .filter_map(|k| {
            let at = 1.0 + k as f64 / 6.0;
            let (p, _) = path(at);
            let exact = PolarObservation::from_cartesian(&(rotation * p + translation))?;
            let sd_sigma = 0.003 + 1.5e-6 * exact.sd;
            Some(TrackedObservation {
                t: at - OFFSET_S + noise.sample(0.0002),
                polar: PolarObservation::new(
                    exact.hz + noise.sample(angle),
                    exact.v + noise.sample(angle),
                    exact.sd + noise.sample(sd_sigma),
                ),
                group: (k / LINE) as u32,
            })
        })
        .collect()
}

/// What the kinematic registration gave: δ, its 1σ and the translation's error.
pub struct Kinematic {
    /// δ, ms.
    pub offset_ms: f64,
    /// δ's 1σ, ms.
    pub offset_sigma_ms: f64,
    /// The translation against the truth, mm.
    pub error_mm: f64,
}

/// The kinematic registration of the sweep.
pub fn register(
    track: &[TrackSample],
    samples: &[TrackedObservation],
    config: &KinematicConfig,
) -> Result<Kinematic, KinematicError> {
    let fit = register_kinematic_with_capacity::<SAMPLES>(track, samples, config)?;
    let (_, translation) = truth();
    Ok(Kinematic {
        offset_ms: fit.time_offset * 1e3,
        offset_sigma_ms: fit.time_offset_sigma * 1e3,
        error_mm: (fit.pose.pose.translation() - translation).norm() * 1e3,
    })
}

/// Maps a device clock 3 600 s ahead and 50 ppm fast, over 20 ms each way with up to 10 ms of
/// jitter each way, from 200 exchanges at 10 Hz; returns the mapped error of the last stamp, ms.
pub fn map_clock() -> Result<f64, ClockError> {
    let mut map = ClockMap::<32>::new(ClockMapConfig::default())?;
    let mut jitter = Normal(0xc10c_4a11);
    let device = |host_ms: f64| 3_600_000.0 + host_ms * (1.0 + 50e-6);
    let us = |ms: f64| Instant::from_micros(round(ms * 1e3) as u64);
    let mut error = f64::NAN;
    for k in 0..EXCHANGES {
        let sent = 1_000.0 + k as f64 * 100.0;
        let at = sent + 20.0 + 10.0 * jitter.uniform();
        let received = at + 20.0 + 10.0 * jitter.uniform();
        let stamp = floor(device(at));
        map.add(Exchange {
            sent: us(sent),
            received: us(received),
            device_ms: stamp,
        })?;
        if k == EXCHANGES - 1 {
            // The instant the device clock read the stamp exactly.
            let truth = at - (device(at) - stamp) / (1.0 + 50e-6);
            error = map.to_host(stamp)?.host_ms - truth;
        }
    }
    Ok(error)
}
