//! The seeded study of the base-shift test ([`tsloc_solver::shift`]) behind `tsloc monitor`'s
//! figures: its false alarms an hour with the base at rest, and how long a shift takes to be
//! reported, by its direction to the line of sight.
//!
//! Each sample is a tracking measurement of a prism at rest `distance` metres away: Hz, V and
//! the slope distance with the tracking programme's noise, turned into a point as the station
//! gives it, minus the true point (the prism's own error is constant at rest and cancels in the
//! reference; the prism stays where the reference was taken, so the pose's rotation does not
//! enter). The test gets the noise model's covariance, as `tsloc monitor` gives it.

use tsloc_solver::nalgebra::{Matrix3, Vector3};
use tsloc_solver::shift::{ShiftConfig, ShiftDetector, ShiftError, ShiftSample, ShiftVerdict};
use tsloc_solver::{InstrumentModel, PolarObservation};

use crate::rng::SimRng;

/// What the study runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftStudy {
    /// The test, as `tsloc monitor` configures it.
    pub test: ShiftConfig,
    /// The tracking programme's noise.
    pub tracking: InstrumentModel,
    /// Horizontal distance station → prism, metres.
    pub distance: f64,
    /// Hours of samples at rest (at the test's rate) for the false alarms.
    pub hours: f64,
    /// Shifted runs per direction.
    pub trials: usize,
    /// Seconds a shifted run waits for the event at most.
    pub patience_s: f64,
    /// The seed.
    pub seed: u64,
}

/// How long a shift in one direction took to be reported.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionRow {
    /// The shift's direction to the line of sight, degrees (0 along it, 90 across it).
    pub direction_deg: f64,
    /// Its size, millimetres.
    pub shift_mm: f64,
    /// Runs.
    pub trials: usize,
    /// Runs whose shift was not reported within the patience.
    pub missed: usize,
    /// Median time to the event, seconds (samples over the rate).
    pub median_s: f64,
    /// 95th percentile, seconds.
    pub p95_s: f64,
    /// RMS error of the reported horizontal shift, millimetres (NaN when none was reported).
    pub size_error_rms_mm: f64,
}

/// The study's results.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftStudyResult {
    /// The test's threshold.
    pub threshold: f64,
    /// Hours at rest simulated.
    pub hours: f64,
    /// Events in them.
    pub false_alarms: usize,
    /// What the union bound allows an hour.
    pub bound_per_hour: f64,
    /// Detection, per direction and size.
    pub detection: Vec<DetectionRow>,
}

/// One sample of the prism at rest at `point` (station frame), shifted by `shift`.
fn sample(
    rng: &mut SimRng,
    tracking: &InstrumentModel,
    point: &Vector3<f64>,
    shift: &Vector3<f64>,
) -> Option<ShiftSample> {
    let exact = PolarObservation::from_cartesian(&(point + shift))?;
    let seen = PolarObservation::new(
        exact.hz + rng.normal() * tracking.angle_sigma,
        exact.v + rng.normal() * tracking.angle_sigma,
        exact.sd + rng.normal() * tracking.distance_sigma(exact.sd),
    );
    Some(ShiftSample {
        residual: seen.to_cartesian() - point,
        covariance: tracking.covariance(&seen),
        rotation_jacobian: Matrix3::zeros(),
    })
}

/// Runs the study; a test configuration out of range is refused.
pub fn shift_study(
    study: &ShiftStudy,
    progress: &mut dyn FnMut(&str),
) -> Result<ShiftStudyResult, ShiftError> {
    let point = Vector3::new(study.distance, 0.0, 0.3);
    let mut rng = SimRng::new(study.seed);
    let mut detector = ShiftDetector::new(study.test, Matrix3::zeros())?;
    let threshold = detector.threshold();
    let rest = (study.hours * 3600.0 * study.test.rate_hz).round() as u64;
    progress(&format!("{:.1} h at rest ({rest} samples)", study.hours));
    let mut false_alarms = 0;
    for _ in 0..rest {
        let Some(s) = sample(&mut rng, &study.tracking, &point, &Vector3::zeros()) else {
            continue;
        };
        if let ShiftVerdict::Shifted(_) = detector.push(&s)? {
            false_alarms += 1;
            detector.restart();
        }
    }
    let patience = (study.patience_s * study.test.rate_hz).ceil() as usize;
    let mut detection = Vec::new();
    for size in [study.test.shift, 2.0 * study.test.shift] {
        for direction_deg in [90.0f64, 45.0, 0.0] {
            progress(&format!(
                "{:.1} mm at {direction_deg}° to the line of sight",
                size * 1e3
            ));
            let a = direction_deg.to_radians();
            let shift = Vector3::new(a.cos(), a.sin(), 0.0) * size;
            let mut times = Vec::new();
            let mut size_errors = Vec::new();
            for _ in 0..study.trials {
                detector.restart();
                for _ in 0..study.test.reference + 50 {
                    if let Some(s) = sample(&mut rng, &study.tracking, &point, &Vector3::zeros()) {
                        detector.push(&s)?;
                    }
                }
                for n in 1..=patience {
                    let Some(s) = sample(&mut rng, &study.tracking, &point, &shift) else {
                        continue;
                    };
                    if let ShiftVerdict::Shifted(e) = detector.push(&s)? {
                        times.push(n as f64 / study.test.rate_hz);
                        size_errors.push(e.shift.xy().norm() - size);
                        break;
                    }
                }
            }
            let missed = study.trials - times.len();
            times.sort_by(f64::total_cmp);
            let quantile = |q: f64| {
                times
                    .get(((times.len() as f64 - 1.0) * q).round() as usize)
                    .copied()
                    .unwrap_or(f64::NAN)
            };
            // NaN when nothing was reported.
            let rms =
                (size_errors.iter().map(|e| e * e).sum::<f64>() / size_errors.len() as f64).sqrt();
            detection.push(DetectionRow {
                direction_deg,
                shift_mm: size * 1e3,
                trials: study.trials,
                missed,
                median_s: quantile(0.5),
                p95_s: quantile(0.95),
                size_error_rms_mm: rms * 1e3,
            });
        }
    }
    Ok(ShiftStudyResult {
        threshold,
        hours: study.hours,
        false_alarms,
        bound_per_hour: study.test.false_alarms_per_hour,
        detection,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_study_reports_across_the_line_of_sight_at_once_and_along_it_later() {
        let study = ShiftStudy {
            test: ShiftConfig::default(),
            tracking: InstrumentModel {
                distance_sigma_constant: 0.003,
                distance_sigma_ppm: 1.5,
                ..InstrumentModel::TS16
            },
            distance: 10.0,
            hours: 0.05,
            trials: 20,
            patience_s: 30.0,
            seed: 3,
        };
        let r = shift_study(&study, &mut |_| {}).unwrap();
        assert_eq!(r.false_alarms, 0);
        assert_eq!(r.detection.len(), 6);
        let across = &r.detection[0];
        assert_eq!((across.direction_deg, across.missed), (90.0, 0));
        assert!(across.median_s <= 0.1 + 1e-9, "{across:?}");
        // Along the line of sight 2 mm is within the distance's noise: not in 30 s; 4 mm is,
        // later than across it.
        let along = &r.detection[2];
        assert_eq!((along.direction_deg, along.missed), (0.0, 20), "{along:?}");
        assert!(along.median_s.is_nan() && along.size_error_rms_mm.is_nan());
        let along_4 = &r.detection[5];
        assert_eq!((along_4.direction_deg, along_4.shift_mm), (0.0, 4.0));
        assert!(along_4.missed < 5, "{along_4:?}");
        assert!(along_4.median_s > across.median_s, "{along_4:?}");
    }
}
