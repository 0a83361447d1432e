//! The safety envelope: every target is checked before any command leaves the client.

use core::fmt;

/// Limits a move must respect, in the controller base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyEnvelope {
    /// Centre of the reach sphere (the arm base), metres.
    pub reach_centre: [f64; 3],
    /// Largest distance of the TCP from the centre, metres.
    pub reach_radius: f64,
    /// Lowest TCP height, metres.
    pub min_z: f64,
    /// Highest linear TCP speed, m/s.
    pub max_speed: f64,
    /// Highest linear TCP acceleration, m/s².
    pub max_acceleration: f64,
}

impl Default for SafetyEnvelope {
    /// A UR5e-sized reach (0.85 m about the base) above the mounting plane, 0.25 m/s, 1.2 m/s².
    fn default() -> Self {
        Self {
            reach_centre: [0.0, 0.0, 0.0],
            reach_radius: 0.85,
            min_z: 0.0,
            max_speed: 0.25,
            max_acceleration: 1.2,
        }
    }
}

/// Why a move was refused (nothing was sent).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum EnvelopeError {
    /// A coordinate, speed or acceleration is NaN or infinite.
    NotFinite,
    /// The target is farther from the reach centre than the radius.
    OutOfReach {
        /// Its distance, metres.
        distance: f64,
        /// The limit, metres.
        limit: f64,
    },
    /// The target is below the lowest allowed height.
    TooLow {
        /// Its height, metres.
        z: f64,
        /// The limit, metres.
        limit: f64,
    },
    /// The speed is not positive or above the limit.
    Speed {
        /// Requested, m/s.
        requested: f64,
        /// The limit, m/s.
        limit: f64,
    },
    /// The acceleration is not positive or above the limit.
    Acceleration {
        /// Requested, m/s².
        requested: f64,
        /// The limit, m/s².
        limit: f64,
    },
}

impl fmt::Display for EnvelopeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvelopeError::NotFinite => write!(f, "target or motion is NaN or infinite"),
            EnvelopeError::OutOfReach { distance, limit } => {
                write!(
                    f,
                    "target {distance:.3} m from the arm base is outside the {limit:.3} m reach"
                )
            }
            EnvelopeError::TooLow { z, limit } => {
                write!(f, "target height {z:.3} m is below the {limit:.3} m floor")
            }
            EnvelopeError::Speed { requested, limit } => {
                write!(f, "speed {requested} m/s is not in (0, {limit}] m/s")
            }
            EnvelopeError::Acceleration { requested, limit } => {
                write!(
                    f,
                    "acceleration {requested} m/s² is not in (0, {limit}] m/s²"
                )
            }
        }
    }
}

impl core::error::Error for EnvelopeError {}

impl SafetyEnvelope {
    /// Checks a linear move to `target` (m) at `speed` and `acceleration`.
    pub fn check(
        &self,
        target: [f64; 3],
        speed: f64,
        acceleration: f64,
    ) -> Result<(), EnvelopeError> {
        if !target
            .iter()
            .chain([speed, acceleration].iter())
            .all(|v| v.is_finite())
        {
            return Err(EnvelopeError::NotFinite);
        }
        let d = target
            .iter()
            .zip(self.reach_centre)
            .map(|(t, c)| (t - c) * (t - c))
            .sum::<f64>();
        let distance = libm::sqrt(d);
        if distance > self.reach_radius {
            return Err(EnvelopeError::OutOfReach {
                distance,
                limit: self.reach_radius,
            });
        }
        if target[2] < self.min_z {
            return Err(EnvelopeError::TooLow {
                z: target[2],
                limit: self.min_z,
            });
        }
        if !(speed > 0.0 && speed <= self.max_speed) {
            return Err(EnvelopeError::Speed {
                requested: speed,
                limit: self.max_speed,
            });
        }
        if !(acceleration > 0.0 && acceleration <= self.max_acceleration) {
            return Err(EnvelopeError::Acceleration {
                requested: acceleration,
                limit: self.max_acceleration,
            });
        }
        Ok(())
    }
}
