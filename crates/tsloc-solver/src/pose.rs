//! Rigid transforms that name their frames, and their 6×6 covariance over (δθ, δt).
//!
//! Convention (rotation first, radians and metres, in the destination frame):
//! `R_est = Exp([δθ]×)·R_true`, `t_est = t_true + δt`.

use core::fmt;
use core::marker::PhantomData;

use nalgebra::{Matrix3, Matrix4, Matrix6, Rotation3, Vector3};

use crate::so3::skew;

/// Horizontal 1σ, √(Σxx + Σyy), of a point's 3 × 3 covariance in a levelled frame: the RMS
/// of its horizontal error.
pub fn horizontal_sigma(c: &Matrix3<f64>) -> f64 {
    libm::sqrt((c[(0, 0)] + c[(1, 1)]).max(0.0))
}

/// A rigid transform mapping points from frame `From` into frame `To`: `p_to = R·p_from + t`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = ""))]
pub struct Pose<From, To> {
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
    #[cfg_attr(feature = "serde", serde(skip))]
    frames: PhantomData<fn(From) -> To>,
}

impl<From, To> Clone for Pose<From, To> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<From, To> Copy for Pose<From, To> {}
impl<From, To> PartialEq for Pose<From, To> {
    fn eq(&self, other: &Self) -> bool {
        self.rotation == other.rotation && self.translation == other.translation
    }
}
impl<From, To> fmt::Debug for Pose<From, To> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Pose")
            .field("rotation", self.rotation.matrix())
            .field("translation", &self.translation)
            .finish()
    }
}

/// The rotation as a unit quaternion [w, x, y, z] and the translation in metres.
#[cfg(feature = "defmt")]
impl<From, To> defmt::Format for Pose<From, To> {
    fn format(&self, f: defmt::Formatter<'_>) {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&self.rotation);
        let t = &self.translation;
        defmt::write!(
            f,
            "Pose {{ rotation_wxyz: [{}, {}, {}, {}], translation: [{}, {}, {}] }}",
            q.w,
            q.i,
            q.j,
            q.k,
            t.x,
            t.y,
            t.z
        );
    }
}

impl<From, To> Pose<From, To> {
    /// A pose from its rotation and translation.
    pub fn new(rotation: Rotation3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
            frames: PhantomData,
        }
    }

    /// The identity transform.
    pub fn identity() -> Self {
        Self::new(Rotation3::identity(), Vector3::zeros())
    }

    /// The rotation R.
    pub fn rotation(&self) -> &Rotation3<f64> {
        &self.rotation
    }

    /// The translation t (the origin of `From` expressed in `To`).
    pub fn translation(&self) -> &Vector3<f64> {
        &self.translation
    }

    /// The 4×4 homogeneous matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(self.rotation.matrix());
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Maps a point from `From` into `To`.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// The inverse transform, mapping `To` back into `From` (the paper's Eq. 5).
    pub fn inverse(&self) -> Pose<To, From> {
        let r_t = self.rotation.inverse();
        Pose::new(r_t, -(r_t * self.translation))
    }

    /// `self ∘ inner`: first `inner` (A → From), then `self` (From → To).
    pub fn compose<A>(&self, inner: &Pose<A, From>) -> Pose<A, To> {
        Pose::new(
            self.rotation * inner.rotation,
            self.rotation * inner.translation + self.translation,
        )
    }

    /// Reinterprets the frames; for callers that bring their own frame markers.
    pub fn cast_frames<F2, T2>(&self) -> Pose<F2, T2> {
        Pose::new(self.rotation, self.translation)
    }
}

/// A pose with its 6×6 covariance over (δθ, δt), rotation first, in the `To` frame.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = ""))]
pub struct PoseWithCovariance<From, To> {
    /// The pose.
    pub pose: Pose<From, To>,
    /// Covariance of (δθ, δt): radians² and metres².
    pub covariance: Matrix6<f64>,
}

impl<From, To> Clone for PoseWithCovariance<From, To> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<From, To> Copy for PoseWithCovariance<From, To> {}
impl<From, To> PartialEq for PoseWithCovariance<From, To> {
    fn eq(&self, other: &Self) -> bool {
        self.pose == other.pose && self.covariance == other.covariance
    }
}
impl<From, To> fmt::Debug for PoseWithCovariance<From, To> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PoseWithCovariance")
            .field("pose", &self.pose)
            .field("covariance", &self.covariance)
            .finish()
    }
}

/// The 3×6 Jacobian of `R·q + t` with respect to (δθ, δt) at the mapped point `y = R·q + t`
/// relative to the translation: `[−[R q]×, I]`.
pub(crate) fn point_jacobian(rotated: &Vector3<f64>) -> nalgebra::SMatrix<f64, 3, 6> {
    let mut h = nalgebra::SMatrix::<f64, 3, 6>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(rotated)));
    h.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    h
}

impl<From, To> PoseWithCovariance<From, To> {
    /// A pose with a covariance.
    pub fn new(pose: Pose<From, To>, covariance: Matrix6<f64>) -> Self {
        Self { pose, covariance }
    }

    /// Maps a point known exactly in `From` into `To`, with its 3×3 covariance `H C Hᵀ`,
    /// `H = [−[R q]×, I]`.
    pub fn transform_point(&self, q: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let rotated = self.pose.rotation * q;
        let h = point_jacobian(&rotated);
        (
            rotated + self.pose.translation,
            h * self.covariance * h.transpose(),
        )
    }

    /// Maps an uncertain point (covariance `q_cov` in `From`) into `To`: pose and point errors
    /// are taken as independent.
    pub fn transform_uncertain_point(
        &self,
        q: &Vector3<f64>,
        q_cov: &Matrix3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let (y, cov) = self.transform_point(q);
        let r = self.pose.rotation.matrix();
        (y, cov + r * q_cov * r.transpose())
    }

    /// The inverse transform with its covariance: `J_inv = [−Rᵀ, 0; −Rᵀ[t]×, −Rᵀ]`.
    pub fn inverse(&self) -> PoseWithCovariance<To, From> {
        let r_t = self.pose.rotation.inverse().into_inner();
        let mut j = Matrix6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-r_t));
        j.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-r_t * skew(&self.pose.translation)));
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-r_t));
        PoseWithCovariance::new(self.pose.inverse(), j * self.covariance * j.transpose())
    }

    /// `self ∘ inner` with covariance, the two errors independent (different measurements):
    /// `J₁ = [I, 0; −[R₁t₂]×, I]`, `J₂ = diag(R₁, R₁)`.
    pub fn compose<A>(&self, inner: &PoseWithCovariance<A, From>) -> PoseWithCovariance<A, To> {
        let r1 = self.pose.rotation.into_inner();
        let mut j1 = Matrix6::identity();
        j1.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-skew(&(r1 * inner.pose.translation))));
        let mut j2 = Matrix6::zeros();
        j2.fixed_view_mut::<3, 3>(0, 0).copy_from(&r1);
        j2.fixed_view_mut::<3, 3>(3, 3).copy_from(&r1);
        PoseWithCovariance::new(
            self.pose.compose(&inner.pose),
            j1 * self.covariance * j1.transpose() + j2 * inner.covariance * j2.transpose(),
        )
    }

    /// Reinterprets the frames; for callers that bring their own frame markers.
    pub fn cast_frames<F2, T2>(&self) -> PoseWithCovariance<F2, T2> {
        PoseWithCovariance::new(self.pose.cast_frames(), self.covariance)
    }
}
