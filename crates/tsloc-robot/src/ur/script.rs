//! URScript for moves, and the UR rotation-vector ↔ quaternion conversion at the adapter
//! boundary (tsloc uses unit quaternions (w, x, y, z); UR uses axis-angle rotation vectors).

use core::fmt::Write as _;

/// A rotation vector (axis × angle, radians) from a unit quaternion (w, x, y, z); the shorter
/// rotation (|angle| ≤ π) is returned. `None` for a zero or non-finite quaternion.
pub fn quaternion_to_rotation_vector(q: [f64; 4]) -> Option<[f64; 3]> {
    let n = libm::sqrt(q.iter().map(|c| c * c).sum::<f64>());
    if !(n > 0.0) || !n.is_finite() {
        return None;
    }
    let (mut w, mut x, mut y, mut z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    if w < 0.0 {
        (w, x, y, z) = (-w, -x, -y, -z);
    }
    let s = libm::sqrt(x * x + y * y + z * z);
    if s < 1e-12 {
        return Some([2.0 * x, 2.0 * y, 2.0 * z]);
    }
    let k = 2.0 * libm::atan2(s, w) / s;
    Some([x * k, y * k, z * k])
}

/// A unit quaternion (w, x, y, z) from a rotation vector.
pub fn rotation_vector_to_quaternion(r: [f64; 3]) -> [f64; 4] {
    let angle = libm::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if angle < 1e-12 {
        return [1.0, r[0] / 2.0, r[1] / 2.0, r[2] / 2.0];
    }
    let k = libm::sin(angle / 2.0) / angle;
    [libm::cos(angle / 2.0), r[0] * k, r[1] * k, r[2] * k]
}

/// Why a program could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ScriptError {
    /// A coordinate, speed or acceleration is not finite or not positive where it must be.
    BadValue,
    /// The output buffer is too small.
    BufferTooSmall,
}

struct Cursor<'b> {
    buf: &'b mut [u8],
    len: usize,
}

impl core::fmt::Write for Cursor<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        self.buf
            .get_mut(self.len..end)
            .ok_or(core::fmt::Error)?
            .copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// The program `tsloc_move_<seq>` that moves linearly to `translation` (m) with orientation
/// `quaternion` (w, x, y, z) in the controller base, at `speed` m/s and `acceleration` m/s².
pub fn move_program(
    seq: u32,
    translation: [f64; 3],
    quaternion: [f64; 4],
    speed: f64,
    acceleration: f64,
    out: &mut [u8],
) -> Result<usize, ScriptError> {
    let r = quaternion_to_rotation_vector(quaternion).ok_or(ScriptError::BadValue)?;
    let finite = translation.iter().chain(r.iter()).all(|v| v.is_finite());
    let positive = |v: f64| v > 0.0 && v.is_finite();
    if !(finite && positive(speed) && positive(acceleration)) {
        return Err(ScriptError::BadValue);
    }
    let mut c = Cursor { buf: out, len: 0 };
    let [x, y, z] = translation;
    write!(
        c,
        "def tsloc_move_{seq}():\n  movel(p[{x:.6},{y:.6},{z:.6},{:.7},{:.7},{:.7}], a={acceleration:.4}, v={speed:.4})\nend\n",
        r[0], r[1], r[2]
    )
    .map_err(|_| ScriptError::BufferTooSmall)?;
    Ok(c.len)
}

/// The program name `move_program` uses for `seq`, as the controller reports it in
/// PROGRAM_XXX_STARTED / _STOPPED messages.
pub fn program_name(seq: u32, out: &mut heapless::String<32>) -> &str {
    out.clear();
    let _ = write!(out, "tsloc_move_{seq}");
    out.as_str()
}
