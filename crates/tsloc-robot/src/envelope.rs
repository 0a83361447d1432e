//! The safety envelope: every target is checked before any command leaves the client.
//!
//! The envelope's own limits are checked too, against the ranges below, so that no value given
//! on a command line or in a site file (NaN, ±∞, negative, huge) can open it: an envelope that
//! is not valid refuses every move. Nothing is clamped.

use core::fmt;

/// Largest reach radius an envelope may have, metres (the largest arms on construction sites
/// reach about 3–4 m).
pub const MAX_REACH: f64 = 5.0;
/// Largest distance of the reach centre from the base-frame origin, per axis, metres.
pub const MAX_CENTRE_OFFSET: f64 = 10.0;
/// Largest |min_z|, metres.
pub const MAX_FLOOR_OFFSET: f64 = 10.0;
/// Largest speed limit an envelope may have, m/s.
pub const MAX_SPEED: f64 = 2.0;
/// Largest acceleration limit an envelope may have, m/s².
pub const MAX_ACCELERATION: f64 = 15.0;

/// `x` rounded to `1 / per_unit` (the decimals a command is written with), NaN and ±∞ kept:
/// what is checked against the envelope is what is sent.
fn quantise(x: f64, per_unit: f64) -> f64 {
    libm::round(x * per_unit) / per_unit
}

/// One limit of the envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Limit {
    /// A coordinate of [`SafetyEnvelope::reach_centre`].
    ReachCentre,
    /// [`SafetyEnvelope::reach_radius`].
    ReachRadius,
    /// [`SafetyEnvelope::min_z`].
    MinZ,
    /// [`SafetyEnvelope::max_speed`].
    MaxSpeed,
    /// [`SafetyEnvelope::max_acceleration`].
    MaxAcceleration,
}

impl Limit {
    /// The limit's name as people and files call it.
    pub const fn name(self) -> &'static str {
        match self {
            Limit::ReachCentre => "reach centre",
            Limit::ReachRadius => "reach",
            Limit::MinZ => "lowest TCP height",
            Limit::MaxSpeed => "speed limit",
            Limit::MaxAcceleration => "acceleration limit",
        }
    }

    /// The range the limit must lie in: (low, high], or [low, high] where `low_inclusive`.
    pub const fn range(self) -> (f64, f64, bool) {
        match self {
            Limit::ReachCentre => (-MAX_CENTRE_OFFSET, MAX_CENTRE_OFFSET, true),
            Limit::ReachRadius => (0.0, MAX_REACH, false),
            Limit::MinZ => (-MAX_FLOOR_OFFSET, MAX_FLOOR_OFFSET, true),
            Limit::MaxSpeed => (0.0, MAX_SPEED, false),
            Limit::MaxAcceleration => (0.0, MAX_ACCELERATION, false),
        }
    }

    fn admits(self, value: f64) -> bool {
        let (low, high, low_inclusive) = self.range();
        value <= high && (value > low || (low_inclusive && value >= low))
    }
}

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
    /// A limit of the envelope itself is NaN, infinite or outside its documented range.
    InvalidLimit {
        /// Which.
        limit: Limit,
        /// Its value.
        value: f64,
    },
    /// The floor is above the top of the reach sphere: no target could pass.
    Empty {
        /// The lowest height, metres.
        min_z: f64,
        /// The top of the reach sphere, metres.
        top: f64,
    },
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
            EnvelopeError::InvalidLimit { limit, value } => {
                let (low, high, inclusive) = limit.range();
                let open = if inclusive { '[' } else { '(' };
                write!(
                    f,
                    "the envelope's {} {value} is not in {open}{low}, {high}]",
                    limit.name()
                )
            }
            EnvelopeError::Empty { min_z, top } => write!(
                f,
                "the envelope is empty: the lowest height {min_z:.3} m is above the top of the reach, {top:.3} m"
            ),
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
    /// Checks the envelope's own limits against their documented ranges ([`Limit::range`]).
    pub fn validate(&self) -> Result<(), EnvelopeError> {
        let limits = [
            (Limit::ReachCentre, self.reach_centre[0]),
            (Limit::ReachCentre, self.reach_centre[1]),
            (Limit::ReachCentre, self.reach_centre[2]),
            (Limit::ReachRadius, self.reach_radius),
            (Limit::MinZ, self.min_z),
            (Limit::MaxSpeed, self.max_speed),
            (Limit::MaxAcceleration, self.max_acceleration),
        ];
        for (limit, value) in limits {
            if !limit.admits(value) {
                return Err(EnvelopeError::InvalidLimit { limit, value });
            }
        }
        let top = self.reach_centre[2] + self.reach_radius;
        if self.min_z > top {
            return Err(EnvelopeError::Empty {
                min_z: self.min_z,
                top,
            });
        }
        Ok(())
    }

    /// Checks a move as it will be written: the position rounded to µm and the speed and
    /// acceleration to 1e-4, then [`check`](Self::check)ed; returns the rounded values, the
    /// ones to send.
    pub fn check_as_sent(
        &self,
        target: [f64; 3],
        speed: f64,
        acceleration: f64,
    ) -> Result<([f64; 3], f64, f64), EnvelopeError> {
        let target = target.map(|x| quantise(x, 1e6));
        let (speed, acceleration) = (quantise(speed, 1e4), quantise(acceleration, 1e4));
        self.check(target, speed, acceleration)?;
        Ok((target, speed, acceleration))
    }

    /// Checks a linear move to `target` (m) at `speed` and `acceleration`; an envelope that is
    /// not [valid](Self::validate) refuses every move.
    pub fn check(
        &self,
        target: [f64; 3],
        speed: f64,
        acceleration: f64,
    ) -> Result<(), EnvelopeError> {
        self.validate()?;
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
        self.motion_within(speed, acceleration)
    }

    /// Checks a speed and an acceleration alone (as a site file gives them, before any target):
    /// the envelope must be [valid](Self::validate), both positive and within its limits.
    pub fn check_motion(&self, speed: f64, acceleration: f64) -> Result<(), EnvelopeError> {
        self.validate()?;
        self.motion_within(speed, acceleration)
    }

    /// Speed and acceleration in (0, limit]; NaN is refused by the comparisons.
    fn motion_within(&self, speed: f64, acceleration: f64) -> Result<(), EnvelopeError> {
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
