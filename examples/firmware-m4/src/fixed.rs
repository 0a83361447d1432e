//! Decimal output of `f64` with integer arithmetic only: core's float formatting (Grisu and
//! Dragon with their tables) would be about 12 KB of this example's flash.

use core::fmt;

/// `value` with `decimals` digits after the point (at most 9), rounded half away from zero.
pub struct Fixed {
    /// The value.
    pub value: f64,
    /// Digits after the decimal point.
    pub decimals: u32,
}

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let decimals = self.decimals.min(9);
        let scale = 10u64.pow(decimals);
        let magnitude = libm::fabs(self.value) * scale as f64;
        if !magnitude.is_finite() || magnitude >= 1.8e19 {
            return f.write_str(if self.value.is_nan() {
                "nan"
            } else {
                "out-of-range"
            });
        }
        let scaled = libm::round(magnitude) as u64;
        let sign = if self.value < 0.0 && scaled != 0 {
            "-"
        } else {
            ""
        };
        if decimals == 0 {
            return write!(f, "{sign}{scaled}");
        }
        let width = decimals as usize;
        write!(f, "{sign}{}.{:0width$}", scaled / scale, scaled % scale)
    }
}

/// Shorthand for a [`Fixed`].
pub fn fixed(value: f64, decimals: u32) -> Fixed {
    Fixed { value, decimals }
}
