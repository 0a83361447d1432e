//! Time stamps of replies: [`ReplyTime`] keeps when the last reply arrived, on a real clock
//! only; [`stamp_observation`] puts it on a measurement.

use tsloc_time::Instant;

use crate::station::Observation;

/// When the last reply arrived, kept only when the times passed in are a real clock's (a shell
/// without a clock passes [`Instant::ZERO`] and leaves it off).
#[derive(Debug, Clone, Copy, Default)]
pub struct ReplyTime {
    at: Option<Instant>,
    clocked: bool,
}

impl ReplyTime {
    /// No reply yet, no clock.
    pub const fn new() -> Self {
        Self {
            at: None,
            clocked: false,
        }
    }

    /// Whether the times are a clock's.
    pub fn set_clocked(&mut self, on: bool) {
        self.clocked = on;
    }

    /// A reply arrived at `now`.
    pub fn record(&mut self, now: Instant) {
        self.at = Some(now);
    }

    /// When the last reply arrived, with a clock.
    pub const fn get(&self) -> Option<Instant> {
        if self.clocked { self.at } else { None }
    }
}

/// A measurement stamped with the time its reply arrived (in the clock's milliseconds, as
/// [`Observation::host_time_ms`] records it).
pub fn stamp_observation(observation: Observation, reply_time: Option<Instant>) -> Observation {
    Observation {
        host_time_ms: reply_time.map(Instant::as_millis),
        ..observation
    }
}
