//! Kinematic registration: the base pose, and the time offset that is left between the station's
//! stamps and the robot's, from a station tracking the prism while the arm moves it.
//!
//! Each station sample (a host time and Hz, V, slope distance) pairs with where the robot's
//! pose stream puts the prism at that instant plus the unknown offset δ: interpolated between the
//! stream's samples with their velocities (cubic Hermite; never the nearest sample, never beyond
//! the stream's ends). Unknowns: the rotation and translation of the base in the station frame
//! and δ. Each residual's covariance is the instrument's polar noise (the tracking programme's
//! model, which the caller gives) plus the prism/arm error plus a timing term `σ_t² (R v)(R v)ᵀ`
//! along the velocity. Consecutive samples of one group (one straight line of a sweep) share
//! an error of `shared_sigma` per axis besides: the arm's error of one move and the prism's seen
//! from about one direction are the same for every sample of a line, and taking them as
//! independent would make a hundred samples look like a hundred points. The shared error is
//! marginalised in closed form (Woodbury, per group, no storage), so a line is worth what it
//! shows. A 360° prism's cyclic error (period 60° in the direction it is seen from, its six
//! corner cubes: `a sin 6Hz + b cos 6Hz` per axis) is the same function for every sample of a
//! sweep from one setup: its six coefficients are estimated with the pose under a prior of
//! `prism_cyclic_sigma` and left out of the reported covariance by marginalising them. So is
//! the base's compliance: a base on soft ground tilts under the arm's moment, about the axis
//! across the arm, by `c` per metre of horizontal reach (one `c` a setup, under a prior of
//! `compliance_sigma`) — stopping at a few points hides it in their errors, a sweep shows it
//! as a deformation of its path. The angle–distance lag `λ` (a tracking measurement's angles
//! taken `λ` after its distance, whose instant is the sample's stamp): the sample is the
//! direction of where the prism was at `t + δ + λ` at the distance of where it was at `t + δ`
//! (exactly; to first order a move `λ (I − u uᵀ) R v` across the line of sight `u`); under a
//! prior of `angle_lag_sigma` it is estimated where the motion shows it (a velocity along the
//! line of sight tells it from δ; a motion across it only leaves it at its prior) and left out
//! of the reported covariance by marginalising it. Gauss–Newton on SE(3) × ℝ in centred
//! coordinates; the covariance is the inverse of the Fisher information at the solution (a-priori, as the static
//! estimator's); a sample whose residual fails a χ² test at the configured level — against what
//! the rest of its group predicts — is left out, the worst first, and the fit repeated. A motion
//! that cannot show δ (too slow, or all along the line of sight) is refused with a typed error
//! instead of a guess.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use crate::error::SolveError;
use crate::frames::{Base, Station};
use crate::noise::NoiseModel;
use crate::polar::PolarObservation;
use crate::pose::{Pose, PoseWithCovariance, point_jacobian};
use crate::so3::{exp, skew};
use crate::stats::chi2_critical;

/// The number of samples [`register_kinematic`] takes at most (firmware chooses its own with
/// [`register_kinematic_with_capacity`]).
pub const MAX_KINEMATIC_SAMPLES: usize = 1024;

/// Rejections at most, worst first.
pub const MAX_REJECTED: usize = 16;

/// One sample of the robot's pose stream: where the prism was, and how fast it moved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackSample {
    /// Host time, seconds.
    pub t: f64,
    /// The prism in the robot base frame, metres.
    pub position: Vector3<f64>,
    /// Its velocity in the base frame, m/s.
    pub velocity: Vector3<f64>,
}

/// One station sample while tracking: its host time (the device's stamp mapped onto the host
/// clock), the polar observation, and the group whose error it shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedObservation {
    /// Host time, seconds.
    pub t: f64,
    /// Hz, V, slope distance.
    pub polar: PolarObservation,
    /// Its group: consecutive samples with the same number share an error of
    /// [`KinematicConfig::shared_sigma`] (a sweep numbers its straight lines).
    pub group: u32,
}

/// How the kinematic registration is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicConfig {
    /// The tracking programme's polar noise and the prism/arm error of each sample on its own.
    pub noise: NoiseModel,
    /// 1σ per axis of the error every sample of a group shares (the arm's error of one move,
    /// the prism's seen from about one direction), metres; 0 when the samples' errors are
    /// independent.
    pub shared_sigma: f64,
    /// RMS per axis of the 360° prism's cyclic error over the directions it is seen from
    /// (period 60° in Hz), metres; 0 when the prism has none to model.
    pub prism_cyclic_sigma: f64,
    /// 1σ of the base's compliance: its tilt per metre of the prism's horizontal reach, about
    /// the horizontal axis across the arm, rad/m; 0 for a rigid base.
    pub compliance_sigma: f64,
    /// 1σ of the prior on the angle–distance lag (a sample's angles taken that long after its
    /// stamped distance), seconds; 0 when it is not modelled (held at 0).
    pub angle_lag_sigma: f64,
    /// 1σ of each sample's own timing jitter after the clock mapping, seconds (independent
    /// from sample to sample; an error the mapping shares between all samples is part of δ).
    pub timing_sigma: f64,
    /// Whether δ is estimated; without it δ is 0 and only the pose is.
    pub estimate_time_offset: bool,
    /// Gauss–Newton iterations at most.
    pub max_iterations: u32,
    /// The level of each sample's χ² test (3 dof) for leaving it out.
    pub alpha: f64,
    /// δ's 1σ beyond which the motion is taken not to show it, seconds (refused as
    /// unobservable rather than reported).
    pub max_time_offset_sigma: f64,
}

impl Default for KinematicConfig {
    fn default() -> Self {
        Self {
            noise: NoiseModel::new(crate::noise::InstrumentModel::TS16, 0.0002),
            timing_sigma: 0.0002,
            shared_sigma: 0.0,
            prism_cyclic_sigma: 0.0,
            compliance_sigma: 0.0,
            angle_lag_sigma: 0.0,
            estimate_time_offset: true,
            max_iterations: 50,
            alpha: 0.001,
            max_time_offset_sigma: 0.05,
        }
    }
}

/// Why a kinematic registration was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum KinematicError {
    /// A sample, the stream or the configuration was bad, or the system singular.
    Solve(SolveError),
    /// The pose stream's times do not increase at this sample.
    TrackOutOfOrder {
        /// The stream's sample.
        index: usize,
    },
    /// A station sample's instant (with δ) lies outside the pose stream: it is not
    /// extrapolated.
    OutsideTrack {
        /// The station sample.
        sample: usize,
    },
    /// More station samples than the capacity ([`MAX_KINEMATIC_SAMPLES`] by default).
    TooManySamples {
        /// How many were given.
        count: usize,
    },
    /// The motion cannot show the time offset (the prism too slow, or moving along the line
    /// of sight only): estimate the pose alone, or move across the line of sight.
    TimeOffsetUnobservable,
}

impl core::fmt::Display for KinematicError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KinematicError::Solve(e) => write!(f, "{e}"),
            KinematicError::TrackOutOfOrder { index } => {
                write!(
                    f,
                    "the pose stream's times do not increase at its sample {index}"
                )
            }
            KinematicError::OutsideTrack { sample } => write!(
                f,
                "station sample {sample} lies outside the pose stream (it is not extrapolated)"
            ),
            KinematicError::TooManySamples { count } => write!(
                f,
                "{count} station samples, more than this registration's capacity"
            ),
            KinematicError::TimeOffsetUnobservable => f.write_str(
                "the motion cannot show the time offset: move the prism across the line of sight",
            ),
        }
    }
}

impl core::error::Error for KinematicError {}

impl KinematicError {
    /// A stable kebab-case name for machine consumers and firmware logs: the solver error's
    /// [`SolveError::kind`], or the kinematic refusal's own.
    pub const fn kind(&self) -> &'static str {
        match self {
            KinematicError::Solve(e) => e.kind(),
            KinematicError::TrackOutOfOrder { .. } => "track-out-of-order",
            KinematicError::OutsideTrack { .. } => "outside-track",
            KinematicError::TooManySamples { .. } => "capacity",
            KinematicError::TimeOffsetUnobservable => "time-offset-unobservable",
        }
    }
}

impl From<SolveError> for KinematicError {
    fn from(e: SolveError) -> Self {
        KinematicError::Solve(e)
    }
}

/// The kinematic registration.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicFit {
    /// The base in the station frame, with its 6×6 covariance (δθ, δt).
    pub pose: PoseWithCovariance<Base, Station>,
    /// δ: the station's stamps plus δ are the robot's instants, seconds.
    pub time_offset: f64,
    /// δ's 1σ, seconds (0 when it was not estimated).
    pub time_offset_sigma: f64,
    /// The angle–distance lag, seconds (0 when it is not modelled).
    pub angle_lag: f64,
    /// Its 1σ after the fit, seconds: near its prior's where the motion did not show it (0 when
    /// it is not modelled).
    pub angle_lag_sigma: f64,
    /// The joint 7×7 covariance (δθ, δt, δ); δ's row and column zero when not estimated.
    pub covariance: SMatrix<f64, 7, 7>,
    /// The fit's χ²: Σ rᵀ Σ⁻¹ r over the samples used, with the errors their groups share
    /// marginalised, plus the priors' terms (the prism's cyclic coefficients, the compliance,
    /// the lag).
    pub chi2: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// The samples used.
    pub used: usize,
    /// The samples left out by the χ² test, in the order they were.
    pub rejected: heapless::Vec<usize, MAX_REJECTED>,
    /// The samples left out because the offset (or the lag) put their instant past an end of the pose
    /// stream (never extrapolated).
    pub outside: heapless::Vec<usize, MAX_REJECTED>,
    /// Gauss–Newton iterations of the last fit.
    pub iterations: u32,
}

/// The prism's position and velocity at host time `t`, cubic Hermite between the stream's
/// samples; `None` outside the stream.
pub fn interpolate(track: &[TrackSample], t: f64) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (first, last) = (track.first()?, track.last()?);
    if !(t >= first.t && t <= last.t) {
        return None;
    }
    let k = track
        .partition_point(|s| s.t <= t)
        .clamp(1, track.len().max(2) - 1);
    let (a, b) = (track.get(k - 1)?, track.get(k)?);
    let h = b.t - a.t;
    if !(h > 0.0) {
        return Some((a.position, a.velocity));
    }
    let s = (t - a.t) / h;
    let (s2, s3) = (s * s, s * s * s);
    let position = a.position * (2.0 * s3 - 3.0 * s2 + 1.0)
        + a.velocity * (h * (s3 - 2.0 * s2 + s))
        + b.position * (-2.0 * s3 + 3.0 * s2)
        + b.velocity * (h * (s3 - s2));
    let velocity = a.position * ((6.0 * s2 - 6.0 * s) / h)
        + a.velocity * (3.0 * s2 - 4.0 * s + 1.0)
        + b.position * ((-6.0 * s2 + 6.0 * s) / h)
        + b.velocity * (3.0 * s2 - 2.0 * s);
    Some((position, velocity))
}

type Matrix7 = SMatrix<f64, 7, 7>;
/// The unknowns: δθ, δt, δ, the prism's cyclic coefficients `a`, `b`, the base's compliance,
/// the angle–distance lag.
const UNKNOWNS: usize = 15;
type MatrixP = SMatrix<f64, UNKNOWNS, UNKNOWNS>;
type VectorP = SVector<f64, UNKNOWNS>;
/// Where the prism's cyclic coefficients sit among the unknowns.
const CYCLIC: usize = 7;
/// Where the base's compliance sits among the unknowns.
const COMPLIANCE: usize = 13;
/// Where the angle–distance lag sits among the unknowns.
const LAG: usize = 14;

/// Where the fit stands.
struct State {
    rotation: Rotation3<f64>,
    t_centred: Vector3<f64>,
    delta: f64,
    /// The prism's cyclic error: `a` (sin 6Hz) then `b` (cos 6Hz), station frame, metres.
    cyclic: SVector<f64, 6>,
    /// The base's compliance, rad/m.
    compliance: f64,
    /// The angle–distance lag, seconds.
    lag: f64,
}

/// One sample's residual, its covariance and weight, and its Jacobian at `state`.
struct Linearised {
    residual: Vector3<f64>,
    covariance: Matrix3<f64>,
    weight: Matrix3<f64>,
    h: SMatrix<f64, 3, UNKNOWNS>,
}

impl Linearised {
    /// `rᵀ Σ⁻¹ r`: the sample's χ² (3 dof) on its own.
    fn statistic(&self) -> f64 {
        (self.residual.transpose() * self.weight * self.residual)[0]
    }
}

/// What a group's samples add up to, for marginalising the error they share (Woodbury):
/// `A = I/σ² + Σ W`, `B = Σ Hᵀ W`, `c = Σ W r`.
struct GroupSums {
    a: Matrix3<f64>,
    b: SMatrix<f64, UNKNOWNS, 3>,
    c: Vector3<f64>,
}

impl GroupSums {
    /// Nothing added yet; `None` when the samples share no error.
    fn new(shared_sigma: f64) -> Option<Self> {
        (shared_sigma > 0.0).then(|| Self {
            a: Matrix3::identity() / (shared_sigma * shared_sigma),
            b: SMatrix::zeros(),
            c: Vector3::zeros(),
        })
    }

    fn add(&mut self, l: &Linearised, ht_w: &SMatrix<f64, UNKNOWNS, 3>) {
        self.a += l.weight;
        self.b += ht_w;
        self.c += l.weight * l.residual;
    }

    /// `A⁻¹`: the shared error's covariance given the group's samples.
    fn a_inverse(&self) -> Result<Matrix3<f64>, KinematicError> {
        Ok(self
            .a
            .cholesky()
            .ok_or(SolveError::SingularSystem)?
            .inverse())
    }

    /// The χ² (3 dof) of sample `l` of this group against what the group's other samples
    /// predict: `r − b̂₋` with `b̂₋ = (A − W)⁻¹ (c − W r)` and covariance `Σ + (A − W)⁻¹`.
    fn predictive_statistic(&self, l: &Linearised) -> Result<f64, KinematicError> {
        let others = (self.a - l.weight)
            .cholesky()
            .ok_or(SolveError::SingularSystem)?
            .inverse();
        let d = l.residual - others * (self.c - l.weight * l.residual);
        let weight = (l.covariance + others)
            .cholesky()
            .ok_or(SolveError::SingularSystem)?
            .inverse();
        Ok((d.transpose() * weight * d)[0])
    }
}

/// The index ranges of consecutive samples of one group, in order.
fn group_ranges(
    samples: &[TrackedObservation],
) -> impl Iterator<Item = core::ops::Range<usize>> + '_ {
    let mut start = 0;
    core::iter::from_fn(move || {
        let group = samples.get(start)?.group;
        let length = samples
            .get(start..)?
            .iter()
            .take_while(|s| s.group == group)
            .count();
        let range = start..start + length;
        start += length;
        Some(range)
    })
}

/// The compliance's tilt of a prism at `p` (base frame) per unit of compliance: `(ẑ × p_h) × p`.
fn sag_base(p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-p.y, p.x, 0.0).cross(p)
}

/// The priors' part of the normal equations at `s`: each prior's `value² / σ²`, and a unit
/// diagonal for an unknown not estimated (held at zero: the system stays regular, its step 0).
fn add_priors(
    config: &KinematicConfig,
    s: &State,
    f: &mut MatrixP,
    g: &mut VectorP,
    chi2: &mut f64,
) {
    let hold = |f: &mut MatrixP, g: &mut VectorP, at: usize| {
        f[(at, at)] = 1.0;
        g[at] = 0.0;
    };
    if !config.estimate_time_offset {
        hold(f, g, 6);
    }
    let priors = s
        .cyclic
        .iter()
        .enumerate()
        .map(|(k, value)| (CYCLIC + k, *value, config.prism_cyclic_sigma))
        .chain([
            (COMPLIANCE, s.compliance, config.compliance_sigma),
            (LAG, s.lag, config.angle_lag_sigma),
        ]);
    for (at, value, sigma) in priors {
        if sigma > 0.0 {
            let w = 1.0 / (sigma * sigma);
            f[(at, at)] += w;
            g[at] -= w * value;
            *chi2 += w * value * value;
        } else {
            hold(f, g, at);
        }
    }
}

/// The pose's and δ's joint covariance (uncentred: `t = m̄ + t_c − R p̄`, so
/// `δt = δt_c + [R p̄]× δθ`) and the lag's 1σ, from the information `f` of the centred unknowns
/// at `rotation`: the prism's coefficients, the compliance and the lag marginalised (their
/// block of the inverse).
fn marginal_covariance(
    f: &MatrixP,
    rotation: &Rotation3<f64>,
    p_bar: &Vector3<f64>,
    config: &KinematicConfig,
) -> Result<(Matrix7, f64), KinematicError> {
    let inverse = f.cholesky().ok_or(SolveError::SingularSystem)?.inverse();
    let c_centred: Matrix7 = inverse.fixed_view::<7, 7>(0, 0).into_owned();
    let angle_lag_sigma = if config.angle_lag_sigma > 0.0 {
        libm::sqrt(inverse[(LAG, LAG)])
    } else {
        0.0
    };
    let mut j = Matrix7::identity();
    j.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&skew(&(rotation * p_bar)));
    let mut covariance = j * c_centred * j.transpose();
    if !config.estimate_time_offset {
        covariance.fixed_view_mut::<7, 1>(0, 6).fill(0.0);
        covariance.fixed_view_mut::<1, 7>(6, 0).fill(0.0);
    }
    Ok((covariance, angle_lag_sigma))
}

struct Problem<'a, const N: usize> {
    track: &'a [TrackSample],
    samples: &'a [TrackedObservation],
    stations: heapless::Vec<Vector3<f64>, N>,
    config: &'a KinematicConfig,
    p_bar: Vector3<f64>,
    m_bar: Vector3<f64>,
}

impl<const N: usize> Problem<'_, N> {
    fn linearise(&self, i: usize, s: &State) -> Result<Linearised, KinematicError> {
        let sample = self.samples.get(i).ok_or(SolveError::SingularSystem)?;
        let (p, v) = interpolate(self.track, sample.t + s.delta)
            .ok_or(KinematicError::OutsideTrack { sample: i })?;
        let m = self.stations.get(i).ok_or(SolveError::SingularSystem)?;
        // Tilted by c·r about the axis across the arm: p + c (ẑ × p_h) × p, then rotated (so the
        // rotation's Jacobian sees the tilted point; the tilt's own change with δ, c·r against
        // the velocity, is left out of δ's column: a few parts in a thousand).
        // Where the prism at `p` (base frame) is, tilted and rotated, centred.
        let centred = |p: &Vector3<f64>, sag: &Vector3<f64>| {
            s.rotation * (p - self.p_bar + sag * s.compliance)
        };
        let sag = sag_base(&p);
        let q = centred(&p, &sag);
        let sag = s.rotation * sag;
        let rv = s.rotation * v;
        let (sin, cos) = (
            libm::sin(6.0 * sample.polar.hz),
            libm::cos(6.0 * sample.polar.hz),
        );
        let cyclic = s.cyclic.fixed_rows::<3>(0) * sin + s.cyclic.fixed_rows::<3>(3) * cos;
        let mut residual = (m - self.m_bar) - q - s.t_centred - cyclic;
        // The angles taken λ after the distance: the direction of where the prism was then, at
        // the distance of where it was at the stamp (exactly: the first-order move across the
        // line of sight, `λ (I − u uᵀ) R v`, leaves its curvature in the pose, a bias of about
        // 1σ of the translation at 15 ms); that move is λ's column.
        let mut lag_column = None;
        if self.config.angle_lag_sigma > 0.0 {
            let (later, _) = interpolate(self.track, sample.t + s.delta + s.lag)
                .ok_or(KinematicError::OutsideTrack { sample: i })?;
            let at_distance = m - residual;
            let at_angles = self.m_bar + centred(&later, &sag_base(&later)) + s.t_centred + cyclic;
            let direction = at_angles
                .try_normalize(1e-9)
                .ok_or(SolveError::SingularSystem)?;
            residual = m - direction * at_distance.norm();
            let line = m.try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
            lag_column = Some(rv - line * line.dot(&rv));
        }
        let sigma_t = self.config.timing_sigma;
        let cov =
            self.config.noise.covariance(&sample.polar) + rv * rv.transpose() * (sigma_t * sigma_t);
        let weight = cov
            .cholesky()
            .map(|c| c.inverse())
            .ok_or(SolveError::InvalidCovariance { point: i })?;
        let mut h = SMatrix::<f64, 3, UNKNOWNS>::zeros();
        h.fixed_view_mut::<3, 6>(0, 0)
            .copy_from(&point_jacobian(&q));
        if self.config.estimate_time_offset {
            h.fixed_view_mut::<3, 1>(0, 6).copy_from(&rv);
        }
        if self.config.prism_cyclic_sigma > 0.0 {
            h.fixed_view_mut::<3, 3>(0, CYCLIC)
                .copy_from(&(Matrix3::identity() * sin));
            h.fixed_view_mut::<3, 3>(0, CYCLIC + 3)
                .copy_from(&(Matrix3::identity() * cos));
        }
        if self.config.compliance_sigma > 0.0 {
            h.fixed_view_mut::<3, 1>(0, COMPLIANCE).copy_from(&sag);
        }
        if let Some(across) = lag_column {
            h.fixed_view_mut::<3, 1>(0, LAG).copy_from(&across);
        }
        Ok(Linearised {
            residual,
            covariance: cov,
            weight,
            h,
        })
    }

    /// The active samples of `range`, linearised at `s`.
    fn active_in<'s>(
        &'s self,
        range: core::ops::Range<usize>,
        active: &'s [bool],
        s: &'s State,
    ) -> impl Iterator<Item = Result<(usize, Linearised), KinematicError>> + 's {
        range
            .filter(|i| active.get(*i) == Some(&true))
            .map(move |i| self.linearise(i, s).map(|l| (i, l)))
    }

    fn normal_equations(
        &self,
        active: &[bool],
        s: &State,
    ) -> Result<(MatrixP, VectorP, f64), KinematicError> {
        let (mut f, mut g, mut chi2) = self.samples_normal_equations(active, s)?;
        add_priors(self.config, s, &mut f, &mut g, &mut chi2);
        Ok((f, g, chi2))
    }

    /// The samples' part of the normal equations (the errors their groups share marginalised),
    /// without the priors.
    fn samples_normal_equations(
        &self,
        active: &[bool],
        s: &State,
    ) -> Result<(MatrixP, VectorP, f64), KinematicError> {
        let (mut f, mut g, mut chi2) = (MatrixP::zeros(), VectorP::zeros(), 0.0);
        for range in group_ranges(self.samples) {
            let mut sums = GroupSums::new(self.config.shared_sigma);
            for sample in self.active_in(range, active, s) {
                let (_, l) = sample?;
                let ht_w = l.h.transpose() * l.weight;
                f += ht_w * l.h;
                g += ht_w * l.residual;
                chi2 += l.statistic();
                if let Some(sums) = sums.as_mut() {
                    sums.add(&l, &ht_w);
                }
            }
            // The shared error marginalised: (D + U S Uᵀ)⁻¹ = W − W U A⁻¹ Uᵀ W.
            if let Some(sums) = sums {
                let a_inverse = sums.a_inverse()?;
                f -= sums.b * a_inverse * sums.b.transpose();
                g -= sums.b * a_inverse * sums.c;
                chi2 -= (sums.c.transpose() * a_inverse * sums.c)[0];
            }
        }
        Ok((f, g, chi2))
    }

    /// The active sample with the largest χ² (against the rest of its group where the group
    /// shares an error; ties go to the first), and that χ².
    fn worst_sample(
        &self,
        active: &[bool],
        s: &State,
    ) -> Result<Option<(usize, f64)>, KinematicError> {
        let mut worst: Option<(usize, f64)> = None;
        for range in group_ranges(self.samples) {
            let mut sums = GroupSums::new(self.config.shared_sigma);
            if let Some(sums) = sums.as_mut() {
                for sample in self.active_in(range.clone(), active, s) {
                    let (_, l) = sample?;
                    sums.add(&l, &(l.h.transpose() * l.weight));
                }
            }
            for sample in self.active_in(range, active, s) {
                let (i, l) = sample?;
                let statistic = match &sums {
                    Some(sums) => sums.predictive_statistic(&l)?,
                    None => l.statistic(),
                };
                if worst.is_none_or(|(_, w)| statistic > w) {
                    worst = Some((i, statistic));
                }
            }
        }
        Ok(worst)
    }

    /// Gauss–Newton from `s`; a sample that the offset moves past either end of the stream is
    /// left out (into `outside`) and the iteration goes on without it.
    fn refine(
        &self,
        active: &mut [bool],
        outside: &mut heapless::Vec<usize, MAX_REJECTED>,
        unknowns: usize,
        mut s: State,
    ) -> Result<(State, u32), KinematicError> {
        for iteration in 1..=self.config.max_iterations {
            let (f, g, _) = match self.normal_equations(active, &s) {
                Err(KinematicError::OutsideTrack { sample })
                    if active.get(sample) == Some(&true) && !outside.is_full() =>
                {
                    active[sample] = false;
                    let _ = outside.push(sample);
                    if active.iter().filter(|a| **a).count() * 3 <= unknowns {
                        return Err(KinematicError::OutsideTrack { sample });
                    }
                    continue;
                }
                other => other?,
            };
            let step = f.cholesky().ok_or(SolveError::SingularSystem)?.solve(&g);
            if !step.iter().all(|x| x.is_finite()) {
                return Err(SolveError::SingularSystem.into());
            }
            let d_theta = Vector3::new(step[0], step[1], step[2]);
            let d_t = Vector3::new(step[3], step[4], step[5]);
            s.rotation = exp(&d_theta) * s.rotation;
            s.t_centred += d_t;
            s.delta += step[6];
            let d_cyclic = step.fixed_rows::<6>(CYCLIC);
            s.cyclic += d_cyclic;
            s.compliance += step[COMPLIANCE];
            s.lag += step[LAG];
            if d_theta.norm() < 1e-12
                && d_t.norm() < 1e-10
                && libm::fabs(step[6]) < 1e-10
                && d_cyclic.norm() < 1e-10
                && libm::fabs(step[COMPLIANCE]) < 1e-12
                && libm::fabs(step[LAG]) < 1e-10
            {
                s.rotation.renormalize();
                return Ok((s, iteration));
            }
        }
        Err(SolveError::NotConverged {
            iterations: self.config.max_iterations,
        }
        .into())
    }
}

/// Checks a configuration's noise model, sigmas and test level.
fn validate(config: &KinematicConfig) -> Result<(), KinematicError> {
    config.noise.validate()?;
    let invalid = |parameter| Err(SolveError::InvalidParameter { parameter }.into());
    use crate::error::Parameter;
    for (sigma, parameter) in [
        (config.timing_sigma, Parameter::TimingSigma),
        (config.shared_sigma, Parameter::SharedSigma),
        (config.prism_cyclic_sigma, Parameter::PrismCyclicSigma),
        (config.compliance_sigma, Parameter::ComplianceSigma),
        (config.angle_lag_sigma, Parameter::AngleLagSigma),
    ] {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return invalid(parameter);
        }
    }
    if !(config.alpha > 0.0 && config.alpha < 1.0) {
        return invalid(Parameter::Alpha);
    }
    Ok(())
}

/// Checks that a pose stream's samples are finite and their times increase.
fn validate_track(track: &[TrackSample]) -> Result<(), KinematicError> {
    for (index, pair) in track.windows(2).enumerate() {
        let finite = |s: &TrackSample| {
            s.t.is_finite()
                && s.position.iter().all(|x| x.is_finite())
                && s.velocity.iter().all(|x| x.is_finite())
        };
        for (at, sample) in [(index, &pair[0]), (index + 1, &pair[1])] {
            if !finite(sample) {
                return Err(SolveError::NotFinite {
                    point: at,
                    quantity: crate::error::Quantity::RobotPoint,
                }
                .into());
            }
        }
        if !(pair[1].t > pair[0].t) {
            return Err(KinematicError::TrackOutOfOrder { index: index + 1 });
        }
    }
    Ok(())
}

/// What a sweep is predicted to give before it is made: the Fisher information its samples
/// would carry at an assumed pose (with δ, the prism's cyclic error, the compliance and the lag
/// all 0), added group by group, so that a path of any length is predicted in bounded memory.
/// The same linearisation as [`register_kinematic`]'s, so the prediction is the covariance the
/// fit reports for noise-free samples of that path.
#[derive(Debug, Clone)]
pub struct KinematicPrediction {
    config: KinematicConfig,
    pose: Pose<Base, Station>,
    centre: Vector3<f64>,
    information: MatrixP,
    samples: usize,
}

/// A prediction's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedFit {
    /// The assumed pose with the predicted 6×6 covariance (δθ, δt).
    pub pose: PoseWithCovariance<Base, Station>,
    /// δ's predicted 1σ, seconds (0 when it is not estimated).
    pub time_offset_sigma: f64,
    /// The lag's predicted 1σ, seconds (0 when it is not modelled).
    pub angle_lag_sigma: f64,
    /// The joint 7×7 covariance (δθ, δt, δ), as [`KinematicFit::covariance`].
    pub covariance: SMatrix<f64, 7, 7>,
    /// The samples added.
    pub samples: usize,
}

impl KinematicPrediction {
    /// Nothing added yet: the base at `pose` in the station frame, the unknowns centred on
    /// `centre` (base frame, m; the middle of the path keeps the sums well conditioned).
    pub fn new(
        pose: Pose<Base, Station>,
        centre: Vector3<f64>,
        config: &KinematicConfig,
    ) -> Result<Self, KinematicError> {
        validate(config)?;
        if !centre.iter().all(|x| x.is_finite()) {
            return Err(SolveError::NotFinite {
                point: 0,
                quantity: crate::error::Quantity::RobotPoint,
            }
            .into());
        }
        Ok(Self {
            config: *config,
            pose,
            centre,
            information: MatrixP::zeros(),
            samples: 0,
        })
    }

    /// Adds one group (one straight line: its samples share [`KinematicConfig::shared_sigma`]):
    /// the prism moving along `track`, the station sampling it at host `times` (inside the
    /// track), at most `N` of them.
    pub fn add_group<const N: usize>(
        &mut self,
        track: &[TrackSample],
        times: &[f64],
    ) -> Result<(), KinematicError> {
        if times.len() > N {
            return Err(KinematicError::TooManySamples { count: times.len() });
        }
        validate_track(track)?;
        let mut samples: heapless::Vec<TrackedObservation, N> = heapless::Vec::new();
        let mut stations: heapless::Vec<Vector3<f64>, N> = heapless::Vec::new();
        for (i, t) in times.iter().enumerate() {
            let (p, _) =
                interpolate(track, *t).ok_or(KinematicError::OutsideTrack { sample: i })?;
            let m = self.pose.transform_point(&p);
            let polar = PolarObservation::from_cartesian(&m)
                .ok_or(SolveError::NonPositiveDistance { point: i })?;
            let full = KinematicError::TooManySamples { count: times.len() };
            samples
                .push(TrackedObservation {
                    t: *t,
                    polar,
                    group: 0,
                })
                .map_err(|_| full)?;
            stations.push(m).map_err(|_| full)?;
        }
        let problem = Problem::<N> {
            track,
            samples: &samples,
            stations,
            config: &self.config,
            p_bar: self.centre,
            m_bar: self.pose.transform_point(&self.centre),
        };
        let active = [true; N];
        let (f, _, _) =
            problem.samples_normal_equations(&active[..times.len()], &self.at_pose())?;
        self.information += f;
        self.samples += times.len();
        Ok(())
    }

    /// The state at the assumed pose: centred, so its translation is zero.
    fn at_pose(&self) -> State {
        State {
            rotation: *self.pose.rotation(),
            t_centred: Vector3::zeros(),
            delta: 0.0,
            cyclic: SVector::zeros(),
            compliance: 0.0,
            lag: 0.0,
        }
    }

    /// The covariance the groups added so far predict (with the priors); a path too slow or
    /// too straight to show δ gives [`KinematicError::TimeOffsetUnobservable`] as the fit
    /// would, one that does not move at all a singular system.
    pub fn finish(&self) -> Result<PredictedFit, KinematicError> {
        let unknowns = if self.config.estimate_time_offset {
            7
        } else {
            6
        };
        if self.samples * 3 <= unknowns {
            return Err(SolveError::TooFewPoints {
                count: self.samples,
                required: 3,
            }
            .into());
        }
        let mut f = self.information;
        let (mut g, mut chi2) = (VectorP::zeros(), 0.0);
        add_priors(&self.config, &self.at_pose(), &mut f, &mut g, &mut chi2);
        let (covariance, angle_lag_sigma) =
            marginal_covariance(&f, self.pose.rotation(), &self.centre, &self.config)?;
        let time_offset_sigma = libm::sqrt(covariance[(6, 6)]);
        if self.config.estimate_time_offset
            && !(time_offset_sigma <= self.config.max_time_offset_sigma)
        {
            return Err(KinematicError::TimeOffsetUnobservable);
        }
        Ok(PredictedFit {
            pose: PoseWithCovariance::new(
                self.pose,
                covariance.fixed_view::<6, 6>(0, 0).into_owned(),
            ),
            time_offset_sigma,
            angle_lag_sigma,
            covariance,
            samples: self.samples,
        })
    }
}

/// The base pose (and δ) from the station's samples against the robot's pose stream; see the
/// module's documentation. At most [`MAX_KINEMATIC_SAMPLES`] samples.
pub fn register_kinematic(
    track: &[TrackSample],
    samples: &[TrackedObservation],
    config: &KinematicConfig,
) -> Result<KinematicFit, KinematicError> {
    register_kinematic_with_capacity::<MAX_KINEMATIC_SAMPLES>(track, samples, config)
}

/// [`register_kinematic`] with room for `N` samples (on the stack: about 50 bytes a sample).
pub fn register_kinematic_with_capacity<const N: usize>(
    track: &[TrackSample],
    samples: &[TrackedObservation],
    config: &KinematicConfig,
) -> Result<KinematicFit, KinematicError> {
    validate(config)?;
    if samples.len() > N {
        return Err(KinematicError::TooManySamples {
            count: samples.len(),
        });
    }
    let unknowns = if config.estimate_time_offset { 7 } else { 6 };
    if samples.len() * 3 <= unknowns {
        return Err(SolveError::TooFewPoints {
            count: samples.len(),
            required: 3,
        }
        .into());
    }
    validate_track(track)?;
    let mut stations = heapless::Vec::new();
    let mut robots: heapless::Vec<Vector3<f64>, N> = heapless::Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let o = &s.polar;
        if !(s.t.is_finite() && o.hz.is_finite() && o.v.is_finite() && o.sd.is_finite()) {
            return Err(SolveError::NotFinite {
                point: i,
                quantity: crate::error::Quantity::StationPoint,
            }
            .into());
        }
        if !(o.sd > 0.0) {
            return Err(SolveError::NonPositiveDistance { point: i }.into());
        }
        let (p, _) = interpolate(track, s.t).ok_or(KinematicError::OutsideTrack { sample: i })?;
        stations
            .push(o.to_cartesian())
            .map_err(|_| KinematicError::TooManySamples {
                count: samples.len(),
            })?;
        robots.push(p).map_err(|_| KinematicError::TooManySamples {
            count: samples.len(),
        })?;
    }
    if config.estimate_time_offset {
        // A prism that stands still shows no time at all.
        let moving = samples
            .iter()
            .any(|s| interpolate(track, s.t).is_some_and(|(_, v)| v.norm() > 1e-6));
        if !moving {
            return Err(KinematicError::TimeOffsetUnobservable);
        }
    }
    // The start: the closed-form rigid fit of the samples at δ = 0.
    let (rotation, translation) = crate::kabsch::rigid_fit(&robots, &stations)?;
    let n = samples.len() as f64;
    let p_bar = robots.iter().sum::<Vector3<f64>>() / n;
    let m_bar = stations.iter().sum::<Vector3<f64>>() / n;
    let problem = Problem::<N> {
        track,
        samples,
        stations,
        config,
        p_bar,
        m_bar,
    };
    let mut active = [false; N];
    active[..samples.len()].fill(true);
    let active = &mut active[..samples.len()];
    let mut state = State {
        t_centred: rotation * p_bar + translation - m_bar,
        rotation,
        delta: 0.0,
        cyclic: SVector::zeros(),
        compliance: 0.0,
        lag: 0.0,
    };
    let mut rejected = heapless::Vec::new();
    let mut outside = heapless::Vec::new();
    let critical = chi2_critical(config.alpha, 3);
    loop {
        let (fitted, iterations) = problem.refine(active, &mut outside, unknowns, state)?;
        state = fitted;
        let worst = problem.worst_sample(active, &state)?;
        let used = active.iter().filter(|a| **a).count();
        match worst {
            Some((i, statistic))
                if statistic > critical && !rejected.is_full() && (used - 1) * 3 > unknowns =>
            {
                active[i] = false;
                let _ = rejected.push(i);
                continue;
            }
            _ => {}
        }
        let (f, _, chi2) = problem.normal_equations(active, &state)?;
        let (covariance, angle_lag_sigma) =
            marginal_covariance(&f, &state.rotation, &p_bar, config)?;
        let rp = state.rotation * p_bar;
        let time_offset_sigma = libm::sqrt(covariance[(6, 6)]);
        if config.estimate_time_offset && !(time_offset_sigma <= config.max_time_offset_sigma) {
            return Err(KinematicError::TimeOffsetUnobservable);
        }
        let pose = Pose::new(state.rotation, m_bar + state.t_centred - rp);
        return Ok(KinematicFit {
            pose: PoseWithCovariance::new(pose, covariance.fixed_view::<6, 6>(0, 0).into_owned()),
            time_offset: state.delta,
            time_offset_sigma,
            angle_lag: state.lag,
            angle_lag_sigma,
            covariance,
            chi2,
            dof: used * 3 - unknowns,
            used,
            rejected,
            outside,
            iterations,
        });
    }
}
