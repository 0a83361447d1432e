//! Watching a localised base: a sequential test of whether it moved since the monitoring began.
//!
//! Each sample is the residual of one station measurement of the prism against where the
//! localised pose puts it (station frame, metres), with the covariance of the measurement's
//! noise and the Jacobian of the prediction with respect to the pose's rotation error
//! (`−[R p]×`, `p` the prism in the base frame), so that the rotation's uncertainty counts where
//! the prism stood at different places. The first samples set the reference; after them, for
//! every change time `k` among the last [`SHIFT_WINDOW`] samples the shift since `k` is
//! estimated (the weighted mean of the residuals since `k` minus the reference's) with its
//! covariance (both means' noise and the rotation's share in their difference), and the
//! generalised likelihood ratio of "the base moved by at least `shift`" against "it moved by at
//! most `shift / 2`" is formed; an event is raised when the largest exceeds the threshold. A
//! change of at most half the shift belongs to the null: a well-measured sub-millimetre settling
//! or a slow creep of the station is not an event.
//!
//! The threshold comes from the false-alarm rate by a union bound: whatever shift of at most
//! `shift / 2` is true, each change time's statistic is at most ½χ²(3), so the chance that any of
//! the window's exceeds `h` at one sample is at most `SHIFT_WINDOW · P(χ²(3) > 2h)`, and at
//! `rate_hz` samples a second the false alarms an hour at most `3600 · rate_hz` times that. The
//! bound is conservative (the windows overlap); a seeded study states the rate it gives.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::stats::chi2_critical;

/// Change times the test looks back over: a shift that needs more samples than this to show
/// is not reported.
pub const SHIFT_WINDOW: usize = 128;

/// How the base is watched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftConfig {
    /// The smallest displacement of the base that is an event, metres.
    pub shift: f64,
    /// False alarms an hour the threshold allows at most (by the union bound).
    pub false_alarms_per_hour: f64,
    /// Samples a second (the bound's per-sample rate).
    pub rate_hz: f64,
    /// Samples that set the reference before anything is tested.
    pub reference: usize,
}

impl Default for ShiftConfig {
    fn default() -> Self {
        Self {
            shift: 0.002,
            false_alarms_per_hour: 0.01,
            rate_hz: 10.0,
            reference: 100,
        }
    }
}

/// One station sample against its prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftSample {
    /// Measured minus predicted prism position, station frame, metres.
    pub residual: Vector3<f64>,
    /// The measurement noise's covariance, m² (independent from sample to sample).
    pub covariance: Matrix3<f64>,
    /// How the prediction moves with the pose's rotation error (δθ, station frame):
    /// `−[R p]×` for the prism at `p` in the base frame (zero leaves the rotation out).
    pub rotation_jacobian: Matrix3<f64>,
}

/// What one sample told.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShiftVerdict {
    /// The reference is being set: this many samples still to come.
    Reference {
        /// Samples still needed.
        remaining: usize,
    },
    /// No event: the strongest evidence of any change and the shift it belongs to.
    Watching {
        /// The largest likelihood-ratio statistic of any change (not restricted to at least
        /// the shift) over the change times.
        statistic: f64,
        /// The shift estimated at that change time, station frame, metres.
        estimate: Vector3<f64>,
    },
    /// The base moved.
    Shifted(ShiftEvent),
}

/// A base that moved by at least the configured shift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftEvent {
    /// The shift since the change, station frame, metres.
    pub shift: Vector3<f64>,
    /// Its covariance, m².
    pub covariance: Matrix3<f64>,
    /// Samples since the change began (the newest included).
    pub samples: usize,
    /// The likelihood-ratio statistic.
    pub statistic: f64,
}

/// What is wrong with a configuration or a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShiftError {
    /// A configuration number out of its range: its name.
    BadConfig(&'static str),
    /// A residual or covariance not finite.
    NotFinite,
    /// A covariance that is not positive definite.
    NotPositiveDefinite,
}

impl ShiftError {
    /// A stable kebab-case name of the kind of error (for logs and JSON).
    pub const fn kind(&self) -> &'static str {
        match self {
            ShiftError::BadConfig(_) => "bad-config",
            ShiftError::NotFinite => "not-finite",
            ShiftError::NotPositiveDefinite => "not-positive-definite",
        }
    }
}

impl core::fmt::Display for ShiftError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ShiftError::BadConfig(name) => {
                write!(f, "the base-shift test's {name} is out of range")
            }
            ShiftError::NotFinite => f.write_str("a monitoring sample is not finite"),
            ShiftError::NotPositiveDefinite => {
                f.write_str("a monitoring sample's covariance is not positive definite")
            }
        }
    }
}

/// Samples summed as a weighted mean takes them: the information, the information-weighted
/// residual, the information-weighted rotation Jacobian.
#[derive(Debug, Clone, Copy)]
struct Weighted {
    information: Matrix3<f64>,
    weighted: Vector3<f64>,
    rotation: Matrix3<f64>,
}

impl Weighted {
    fn zero() -> Self {
        Self {
            information: Matrix3::zeros(),
            weighted: Vector3::zeros(),
            rotation: Matrix3::zeros(),
        }
    }

    fn add(&mut self, other: &Weighted) {
        self.information += other.information;
        self.weighted += other.weighted;
        self.rotation += other.rotation;
    }

    /// The weighted mean, its noise covariance, and how it moves with the rotation error.
    fn mean(&self) -> Result<Mean, ShiftError> {
        let covariance = inverse(&self.information)?;
        Ok(Mean {
            value: covariance * self.weighted,
            covariance,
            rotation: covariance * self.rotation,
        })
    }
}

/// A weighted mean of residuals: its value, its noise covariance, and its Jacobian with
/// respect to the rotation error.
struct Mean {
    value: Vector3<f64>,
    covariance: Matrix3<f64>,
    rotation: Matrix3<f64>,
}

/// The sequential test of a base shift (see the module's documentation).
#[derive(Debug, Clone)]
pub struct ShiftDetector {
    config: ShiftConfig,
    threshold: f64,
    rotation_covariance: Matrix3<f64>,
    reference: Weighted,
    reference_samples: usize,
    window: heapless::Deque<Weighted, SHIFT_WINDOW>,
}

/// The statistic's threshold for `config`'s false-alarm rate (see the module's documentation).
pub fn shift_threshold(config: &ShiftConfig) -> Result<f64, ShiftError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(config.shift) {
        return Err(ShiftError::BadConfig("shift"));
    }
    if !positive(config.rate_hz) {
        return Err(ShiftError::BadConfig("rate_hz"));
    }
    if !positive(config.false_alarms_per_hour) {
        return Err(ShiftError::BadConfig("false_alarms_per_hour"));
    }
    if config.reference == 0 {
        return Err(ShiftError::BadConfig("reference"));
    }
    let per_sample = config.false_alarms_per_hour / (3600.0 * config.rate_hz);
    let alpha = per_sample / SHIFT_WINDOW as f64;
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(ShiftError::BadConfig("false_alarms_per_hour"));
    }
    Ok(0.5 * chi2_critical(alpha, 3))
}

fn inverse(m: &Matrix3<f64>) -> Result<Matrix3<f64>, ShiftError> {
    let sym = (m + m.transpose()) * 0.5;
    sym.cholesky()
        .map(|c| c.inverse())
        .ok_or(ShiftError::NotPositiveDefinite)
}

impl ShiftDetector {
    /// A detector with no reference yet, for a pose whose rotation error (δθ, station frame)
    /// has `rotation_covariance` (rad²); a configuration out of range, or a covariance that is
    /// not finite or not positive semi-definite, is refused.
    pub fn new(config: ShiftConfig, rotation_covariance: Matrix3<f64>) -> Result<Self, ShiftError> {
        let threshold = shift_threshold(&config)?;
        if !rotation_covariance.iter().all(|v| v.is_finite()) {
            return Err(ShiftError::NotFinite);
        }
        let rotation_covariance = (rotation_covariance + rotation_covariance.transpose()) * 0.5;
        let smallest = SymmetricEigen::new(rotation_covariance).eigenvalues.min();
        if smallest < -1e-12 * rotation_covariance.norm() {
            return Err(ShiftError::NotPositiveDefinite);
        }
        Ok(Self {
            config,
            threshold,
            rotation_covariance,
            reference: Weighted::zero(),
            reference_samples: 0,
            window: heapless::Deque::new(),
        })
    }

    /// The statistic's threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// The configuration.
    pub fn config(&self) -> &ShiftConfig {
        &self.config
    }

    /// Starts again: the next samples set a new reference (after an event, the base's new
    /// place is the one watched).
    pub fn restart(&mut self) {
        self.reference = Weighted::zero();
        self.reference_samples = 0;
        self.window.clear();
    }

    /// Takes one sample: it adds to the reference until that is set, then is tested.
    pub fn push(&mut self, sample: &ShiftSample) -> Result<ShiftVerdict, ShiftError> {
        let finite = sample.residual.iter().all(|v| v.is_finite())
            && sample.covariance.iter().all(|v| v.is_finite())
            && sample.rotation_jacobian.iter().all(|v| v.is_finite());
        if !finite {
            return Err(ShiftError::NotFinite);
        }
        let information = inverse(&sample.covariance)?;
        let this = Weighted {
            information,
            weighted: information * sample.residual,
            rotation: information * sample.rotation_jacobian,
        };
        if self.reference_samples < self.config.reference {
            self.reference.add(&this);
            self.reference_samples += 1;
            return Ok(ShiftVerdict::Reference {
                remaining: self.config.reference - self.reference_samples,
            });
        }
        if self.window.is_full() {
            self.window.pop_back();
        }
        // Not full now: the push cannot fail.
        let _ = self.window.push_front(this);
        let reference = self.reference.mean()?;
        let mut since = Weighted::zero();
        let mut best: Option<(f64, Vector3<f64>, Matrix3<f64>, usize)> = None;
        let mut largest = (0.0, Vector3::zeros());
        for (k, w) in self.window.iter().enumerate() {
            since.add(w);
            let mean = since.mean()?;
            let estimate = mean.value - reference.value;
            // The rotation error moves both means; what is left of it in their difference.
            let lever = mean.rotation - reference.rotation;
            let covariance = mean.covariance
                + reference.covariance
                + lever * self.rotation_covariance * lever.transpose();
            let total = inverse(&covariance)?;
            let unrestricted = 0.5 * estimate.dot(&(total * estimate));
            if unrestricted > largest.0 {
                largest = (unrestricted, estimate);
            }
            // The restricted statistic is never larger: only a change time whose evidence of
            // any change passes the threshold can be one of at least the shift.
            if unrestricted <= self.threshold {
                continue;
            }
            let statistic = restricted(&estimate, &total, self.config.shift);
            if statistic > self.threshold && best.is_none_or(|(s, ..)| statistic > s) {
                best = Some((statistic, estimate, covariance, k + 1));
            }
        }
        Ok(match best {
            Some((statistic, shift, covariance, samples)) => ShiftVerdict::Shifted(ShiftEvent {
                shift,
                covariance,
                samples,
                statistic,
            }),
            None => ShiftVerdict::Watching {
                statistic: largest.0,
                estimate: largest.1,
            },
        })
    }
}

/// The log-likelihood ratio of "shifted by at least `shift`" against "shifted by at most
/// `shift / 2`" for an estimate with this covariance:
/// `½ min_{|s| ≤ shift/2} q(s) − ½ min_{|s| ≥ shift} q(s)`, `q(s) = (s − ŝ)ᵀA (s − ŝ)`, `A` the
/// inverse covariance (each minimum is zero when the estimate lies in its set). Never more than
/// `½ ŝᵀA ŝ`.
pub fn restricted_statistic(
    estimate: &Vector3<f64>,
    covariance: &Matrix3<f64>,
    shift: f64,
) -> Result<f64, ShiftError> {
    Ok(restricted(estimate, &inverse(covariance)?, shift))
}

/// [`restricted_statistic`] with the estimate's information (inverse covariance) at hand.
fn restricted(estimate: &Vector3<f64>, information: &Matrix3<f64>, shift: f64) -> f64 {
    let norm = estimate.norm();
    let null = if norm <= 0.5 * shift {
        0.0
    } else {
        distance_to_ball(estimate, information, 0.5 * shift)
    };
    let shifted = if norm >= shift {
        0.0
    } else {
        distance_to_sphere(estimate, information, shift)
    };
    0.5 * (null - shifted)
}

/// `(s − c)ᵀA (s − c)` over the steps `s(λ) = (A + λI)⁻¹ A c`, in `A`'s eigenbasis: the
/// trust-region machinery both distances share.
struct TrustRegion {
    values: Vector3<f64>,
    c: Vector3<f64>,
}

impl TrustRegion {
    fn new(c: &Vector3<f64>, a: &Matrix3<f64>) -> Self {
        let eigen = SymmetricEigen::new((a + a.transpose()) * 0.5);
        Self {
            values: eigen.eigenvalues,
            c: eigen.eigenvectors.transpose() * c,
        }
    }

    fn step(&self, lambda: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.values[i] * self.c[i] / (self.values[i] + lambda))
    }

    fn cost(&self, s: &Vector3<f64>) -> f64 {
        (0..3)
            .map(|i| self.values[i] * (s[i] - self.c[i]) * (s[i] - self.c[i]))
            .sum()
    }

    /// The cost where `|s(λ)| = r`, `|s|` falling with `λ` from above `r` at `lo` to at most
    /// `r` at `hi`, by bisection.
    fn cost_at_radius(&self, r: f64, mut lo: f64, mut hi: f64) -> f64 {
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.step(mid).norm() > r {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.cost(&self.step(hi))
    }
}

/// `min_{|s| ≤ r} (s − c)ᵀA (s − c)` for `|c| > r`, `A` positive definite: the trust-region
/// step with `λ ≥ 0` where `|s| = r`.
fn distance_to_ball(c: &Vector3<f64>, a: &Matrix3<f64>, r: f64) -> f64 {
    let t = TrustRegion::new(c, a);
    // |s(λ)| falls from |c| > r towards 0 as λ grows: a λ with |s| ≤ r bounds the root.
    let mut hi = t.values.max().max(f64::MIN_POSITIVE);
    for _ in 0..2000 {
        if t.step(hi).norm() <= r {
            break;
        }
        hi *= 2.0;
    }
    t.cost_at_radius(r, 0.0, hi)
}

/// `min_{|s| = r} (s − c)ᵀA (s − c)` for `|c| < r`, `A` positive definite: the trust-region
/// step with `λ` in `(−a_min, 0]` where `|s| = r`.
fn distance_to_sphere(c: &Vector3<f64>, a: &Matrix3<f64>, r: f64) -> f64 {
    let t = TrustRegion::new(c, a);
    let (min_index, a_min) =
        t.values
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |best, (i, v)| if v < best.1 { (i, v) } else { best },
            );
    // Near the pole λ = −a_min the step grows without bound unless c has no part along the
    // smallest eigenvector (the "hard case"): then that part makes up the length.
    let near_pole = -a_min + a_min.abs() * 1e-12;
    if t.step(near_pole).norm() < r {
        let mut s = t.step(near_pole);
        s[min_index] = 0.0;
        s[min_index] = libm::sqrt((r * r - s.norm_squared()).max(0.0));
        return t.cost(&s);
    }
    t.cost_at_radius(r, -a_min, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(residual: Vector3<f64>, sigma: [f64; 3]) -> ShiftSample {
        ShiftSample {
            residual,
            covariance: Matrix3::from_diagonal(&Vector3::from(sigma.map(|s| s * s))),
            rotation_jacobian: Matrix3::zeros(),
        }
    }

    /// A seeded normal draw (Box–Muller over a xorshift).
    struct Draws(u64);
    impl Draws {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let u = self.uniform().max(1e-300);
            let v = self.uniform();
            libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
        }
    }

    #[test]
    fn the_threshold_follows_the_union_bound() {
        let config = ShiftConfig::default();
        let h = shift_threshold(&config).unwrap();
        let per_sample = 0.01 / 36_000.0 / SHIFT_WINDOW as f64;
        let tail = crate::stats::chi2_sf(2.0 * h, 3);
        assert!(
            (tail / per_sample - 1.0).abs() < 1e-6,
            "{tail} vs {per_sample}"
        );
        assert!(h > 15.0 && h < 30.0, "{h}");
    }

    #[test]
    fn bad_configurations_and_samples_are_refused() {
        for (config, name) in [
            (
                ShiftConfig {
                    shift: 0.0,
                    ..ShiftConfig::default()
                },
                "shift",
            ),
            (
                ShiftConfig {
                    rate_hz: f64::NAN,
                    ..ShiftConfig::default()
                },
                "rate_hz",
            ),
            (
                ShiftConfig {
                    false_alarms_per_hour: -1.0,
                    ..ShiftConfig::default()
                },
                "false_alarms_per_hour",
            ),
            (
                ShiftConfig {
                    reference: 0,
                    ..ShiftConfig::default()
                },
                "reference",
            ),
        ] {
            assert_eq!(
                ShiftDetector::new(config, Matrix3::zeros()).unwrap_err(),
                ShiftError::BadConfig(name)
            );
        }
        let mut d = ShiftDetector::new(ShiftConfig::default(), Matrix3::zeros()).unwrap();
        let nan = sample(Vector3::new(f64::NAN, 0.0, 0.0), [1e-3; 3]);
        assert_eq!(d.push(&nan).unwrap_err(), ShiftError::NotFinite);
        let flat = sample(Vector3::zeros(), [1e-3, 0.0, 1e-3]);
        assert_eq!(d.push(&flat).unwrap_err(), ShiftError::NotPositiveDefinite);
    }

    #[test]
    fn the_statistic_weighs_at_least_the_shift_against_at_most_half_of_it() {
        let cov = Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-6, 9e-6));
        let a = cov.try_inverse().unwrap();
        // 3 mm along x: the nearest point of the 1 mm ball is (1, 0, 0) mm, and the estimate
        // lies among the shifts of at least 2 mm.
        let far = Vector3::new(0.003, 0.0, 0.0);
        let to_ball = 0.5 * 0.002f64.powi(2) / 1e-6;
        assert!((restricted_statistic(&far, &cov, 0.002).unwrap() - to_ball).abs() < 1e-6);
        assert!(restricted_statistic(&far, &cov, 0.002).unwrap() <= 0.5 * far.dot(&(a * far)));
        // At zero the nearest point of the 2 mm sphere is along the least informed axis.
        let zero = restricted_statistic(&Vector3::zeros(), &cov, 0.002).unwrap();
        assert!(
            (zero + 0.5 * 0.002f64.powi(2) / 9e-6).abs() < 1e-6,
            "{zero}"
        );
        // Half-way between the ball and the sphere, with the same noise on every axis, the two
        // are equally likely; within the ball the null wins.
        let round = Matrix3::identity() * 1e-6;
        let between = Vector3::new(0.0015, 0.0, 0.0);
        let s = restricted_statistic(&between, &round, 0.002).unwrap();
        assert!(s.abs() <= 1e-6, "{s}");
        let small = Vector3::new(0.0, 0.0008, 0.0);
        assert!(restricted_statistic(&small, &round, 0.002).unwrap() < 0.0);
    }

    #[test]
    fn a_well_measured_change_of_less_than_half_the_shift_is_not_an_event() {
        // 0.3 mm across the line of sight, seen to 0.05 mm: significant, but not a base shift.
        let sigma = [0.003, 5e-5, 5e-5];
        let mut draws = Draws(11);
        let mut d = ShiftDetector::new(ShiftConfig::default(), Matrix3::zeros()).unwrap();
        let creep = Vector3::new(0.0, 0.0003, 0.0);
        for n in 0..2_000 {
            let r = Vector3::new(draws.normal(), draws.normal(), draws.normal())
                .component_mul(&Vector3::from(sigma))
                + if n >= 200 { creep } else { Vector3::zeros() };
            let verdict = d.push(&sample(r, sigma)).unwrap();
            assert!(
                !matches!(verdict, ShiftVerdict::Shifted(_)),
                "{n}: {verdict:?}"
            );
        }
    }

    #[test]
    fn the_rotation_counts_where_the_prism_stood_elsewhere() {
        // The reference at one place, then the prism 2 m away: a rotation error of 1 mrad
        // (1σ) moves the prediction there by 2 mm, which alone is no base shift.
        let sigma = [1e-4; 3];
        let rotation = Matrix3::identity() * 1e-6;
        let mut d = ShiftDetector::new(ShiftConfig::default(), rotation).unwrap();
        let mut draws = Draws(5);
        for _ in 0..100 {
            let r = Vector3::new(draws.normal(), draws.normal(), draws.normal()) * 1e-4;
            d.push(&sample(r, sigma)).unwrap();
        }
        let elsewhere = ShiftSample {
            rotation_jacobian: -crate::so3::skew(&Vector3::new(2.0, 0.0, 0.0)),
            ..sample(Vector3::new(0.0, 0.002, 0.0), sigma)
        };
        let verdict = d.push(&elsewhere).unwrap();
        assert!(!matches!(verdict, ShiftVerdict::Shifted(_)), "{verdict:?}");
        // Without the rotation's uncertainty the same residual is an event.
        let mut blind = ShiftDetector::new(ShiftConfig::default(), Matrix3::zeros()).unwrap();
        for _ in 0..100 {
            blind.push(&sample(Vector3::zeros(), sigma)).unwrap();
        }
        assert!(matches!(
            blind.push(&elsewhere).unwrap(),
            ShiftVerdict::Shifted(_)
        ));
        assert_eq!(
            ShiftDetector::new(ShiftConfig::default(), Matrix3::identity() * -1.0).unwrap_err(),
            ShiftError::NotPositiveDefinite
        );
    }

    #[test]
    fn a_shift_is_reported_with_its_size_and_none_without_one() {
        // Across the line of sight the station sees 0.05 mm, along it 3 mm.
        let sigma = [0.003, 5e-5, 5e-5];
        let mut draws = Draws(0x5eed);
        let mut d = ShiftDetector::new(ShiftConfig::default(), Matrix3::zeros()).unwrap();
        let noise = |d: &mut Draws| Vector3::new(d.normal(), d.normal(), d.normal());
        // Ten minutes of samples at 10 Hz without a shift: no event (the bound allows 0.0017).
        for _ in 0..6_000 {
            let r = noise(&mut draws).component_mul(&Vector3::from(sigma));
            let verdict = d.push(&sample(r, sigma)).unwrap();
            assert!(!matches!(verdict, ShiftVerdict::Shifted(_)), "{verdict:?}");
        }
        // 2 mm across the line of sight: the next sample shows it.
        let shift = Vector3::new(0.0, 0.002, 0.0);
        let r = noise(&mut draws).component_mul(&Vector3::from(sigma)) + shift;
        match d.push(&sample(r, sigma)).unwrap() {
            ShiftVerdict::Shifted(e) => {
                assert_eq!(e.samples, 1);
                // Across the line of sight it is known to 0.05 mm; along it to one sample's
                // 3 mm.
                assert!((e.shift.y - 0.002).abs() < 3e-4, "{:?}", e.shift);
                assert!(e.covariance[(0, 0)] > 1e-6, "{:?}", e.covariance);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_shift_along_the_line_of_sight_takes_the_samples_its_noise_needs() {
        let sigma = [0.003, 5e-5, 5e-5];
        let mut draws = Draws(7);
        let mut d = ShiftDetector::new(ShiftConfig::default(), Matrix3::zeros()).unwrap();
        for _ in 0..200 {
            let r = Vector3::new(draws.normal(), draws.normal(), draws.normal())
                .component_mul(&Vector3::from(sigma));
            d.push(&sample(r, sigma)).unwrap();
        }
        let shift = Vector3::new(0.004, 0.0, 0.0);
        let mut after = None;
        for n in 1..=SHIFT_WINDOW {
            let r = Vector3::new(draws.normal(), draws.normal(), draws.normal())
                .component_mul(&Vector3::from(sigma))
                + shift;
            if let ShiftVerdict::Shifted(e) = d.push(&sample(r, sigma)).unwrap() {
                after = Some((n, e));
                break;
            }
        }
        let (n, e) = after.expect("a 4 mm shift along the line of sight is found in the window");
        // ½ n (4/3)² ≈ h needs about 24 samples; noise moves it.
        assert!((5..=80).contains(&n), "{n}");
        assert!((e.shift.x - 0.004).abs() < 0.003, "{:?}", e.shift);
    }

    #[test]
    fn a_restart_takes_a_new_reference() {
        let sigma = [1e-4; 3];
        let mut d = ShiftDetector::new(
            ShiftConfig {
                reference: 3,
                ..ShiftConfig::default()
            },
            Matrix3::zeros(),
        )
        .unwrap();
        for _ in 0..3 {
            d.push(&sample(Vector3::zeros(), sigma)).unwrap();
        }
        let moved = Vector3::new(0.005, 0.0, 0.0);
        assert!(matches!(
            d.push(&sample(moved, sigma)).unwrap(),
            ShiftVerdict::Shifted(_)
        ));
        d.restart();
        for remaining in [2, 1, 0] {
            assert_eq!(
                d.push(&sample(moved, sigma)).unwrap(),
                ShiftVerdict::Reference { remaining }
            );
        }
        assert!(matches!(
            d.push(&sample(moved, sigma)).unwrap(),
            ShiftVerdict::Watching { .. }
        ));
    }
}
