//! Small SO(3) helpers: skew matrices, the exponential and logarithm maps, nearest rotation.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `Exp([ω]×)`: the rotation by `|ω|` radians about `ω`.
pub fn exp(omega: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*omega)
}

/// `Log(R)`: the rotation vector ω with `Exp([ω]×) = R`, |ω| ≤ π.
pub fn log(rotation: &Rotation3<f64>) -> Vector3<f64> {
    // Through the unit quaternion (Shepperd's method), which stays accurate near 0 and π where
    // acos of the trace loses precision or returns NaN after rounding.
    let q = UnitQuaternion::from_rotation_matrix(rotation);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let sin_half = v.norm();
    if sin_half < 1e-10 {
        // θ ≈ 2·sin(θ/2)/cos(θ/2) with relative error below 1e-20.
        return v * (2.0 / w);
    }
    v * (2.0 * libm::atan2(sin_half, w) / sin_half)
}

/// The rotation nearest to `m` in the Frobenius norm (SVD with the reflection fix), or `None`
/// when the decomposition fails or `m` is rank-deficient by two or more.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    let svd = m.try_svd(true, true, f64::EPSILON, 200)?;
    let (u, v_t) = (svd.u?, svd.v_t?);
    let s = svd.singular_values;
    let smallest = if s.x <= s.y && s.x <= s.z {
        0
    } else if s.y <= s.z {
        1
    } else {
        2
    };
    let largest = s.x.max(s.y).max(s.z);
    let middle = s.x + s.y + s.z - largest - s[smallest];
    if !(largest > 0.0) || middle <= largest * 1e-12 {
        return None;
    }
    let mut d = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        d[(smallest, smallest)] = -1.0;
    }
    Some(Rotation3::from_matrix_unchecked(u * d * v_t))
}
