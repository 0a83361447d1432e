//! A station's tracking stream, whatever the protocol: [`TrackingStation`], what a station
//! that follows a moving prism offers, and [`TrackingStream`], the sans-IO bookkeeping of its
//! readings — each new measurement numbered, a reading that repeats the last measurement (the
//! instrument had none newer) passed over and counted, the measurements the instrument's
//! clock says were missed reported as a gap, the lock lost reported once and the first sample
//! after it marked, no measurement yet after the start told apart from a lost lock. A sample is
//! never invented: a gap stays a gap.

use crate::station::{Observation, Quality, TotalStation};

/// A station that follows a moving prism in LOCK and measures it continuously.
pub trait TrackingStation: TotalStation {
    /// LOCK onto the prism just acquired and start the tracking distance programme.
    fn start_tracking(&mut self) -> Result<(), Self::Error>;
    /// The latest measurement, with the instrument's time of it (angles only when the prism
    /// is not seen).
    fn tracking_reading(&mut self) -> Result<Observation, Self::Error>;
    /// Stop the programme and LOCK.
    fn stop_tracking(&mut self) -> Result<(), Self::Error>;
}

/// [`TrackingStation`] for async drivers (feature `async`).
#[cfg(feature = "async")]
#[allow(async_fn_in_trait)] // firmware executors are single-threaded; no `Send` bound wanted
pub trait AsyncTrackingStation: crate::station::AsyncTotalStation {
    /// LOCK onto the prism just acquired and start the tracking distance programme.
    async fn start_tracking(&mut self) -> Result<(), Self::Error>;
    /// The latest measurement, with the instrument's time of it.
    async fn tracking_reading(&mut self) -> Result<Observation, Self::Error>;
    /// Stop the programme and LOCK.
    async fn stop_tracking(&mut self) -> Result<(), Self::Error>;
}

/// One new measurement of the stream.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackingSample {
    /// Its number in the stream, from 0, without holes: a gap is reported, not numbered.
    pub number: u32,
    /// The measurement (its `instrument_time_ms` is the instrument's time of the distance).
    pub observation: Observation,
    /// The instrument's time of it, ms.
    pub device_ms: i64,
    /// The first sample after the lock was lost: the prism found again.
    pub after_loss: bool,
}

/// What a reading amounts to.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackingEvent {
    /// A new measurement.
    Sample(TrackingSample),
    /// The same measurement as the last one: nothing new yet.
    Repeat,
    /// New, after the instrument's clock shows measurements missed since the last one: `missed`
    /// of them (at the stream's rate) between sample `after` and this one, `gap_ms` of device
    /// time.
    AfterGap {
        /// The sample after the gap.
        sample: TrackingSample,
        /// The sample before it.
        after: u32,
        /// Measurements the rate would have given meanwhile.
        missed: u32,
        /// The device time between the two, ms.
        gap_ms: i64,
    },
    /// The prism is not seen (angles only): the lock is lost, from after sample `after`.
    LockLost {
        /// The last sample before (`None` before the first).
        after: Option<u32>,
    },
    /// Still not seen (reported once as [`TrackingEvent::LockLost`]).
    StillLost,
    /// No measurement yet since the programme started (the first distance takes a moment).
    NotYet,
}

/// Why a reading cannot belong to the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackingError {
    /// A measurement with a distance but no time of it: it cannot be placed in time.
    NoTime,
    /// The stream's rate is not a positive, finite period.
    BadPeriod,
    /// The instrument's time went back (it restarted, or the stamp is not its clock).
    TimeBackwards {
        /// The last sample's time, ms.
        previous_ms: i64,
        /// This one's.
        device_ms: i64,
    },
}

impl core::fmt::Display for TrackingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TrackingError::BadPeriod => f.write_str("a tracking period must be positive"),
            TrackingError::NoTime => {
                f.write_str("a tracking measurement came without the instrument's time of it")
            }
            TrackingError::TimeBackwards {
                previous_ms,
                device_ms,
            } => write!(
                f,
                "the instrument's time went back from {previous_ms} ms to {device_ms} ms"
            ),
        }
    }
}

/// The bookkeeping of one tracking stream at a nominal rate.
#[derive(Debug, Clone)]
pub struct TrackingStream {
    period_ms: f64,
    next: u32,
    last: Option<(u32, i64)>,
    lost: bool,
    repeats: u32,
}

impl TrackingStream {
    /// A stream whose instrument measures every `period_ms` (its tracking rate); a step of
    /// more than 1.5 periods between two measurements is a gap.
    pub fn new(period_ms: f64) -> Result<Self, TrackingError> {
        if !(period_ms.is_finite() && period_ms > 0.0) {
            return Err(TrackingError::BadPeriod);
        }
        Ok(Self {
            period_ms,
            next: 0,
            last: None,
            lost: false,
            repeats: 0,
        })
    }

    /// Samples numbered so far.
    pub fn samples(&self) -> u32 {
        self.next
    }

    /// Readings that repeated a measurement so far.
    pub fn repeats(&self) -> u32 {
        self.repeats
    }

    /// Takes one reading.
    pub fn accept(&mut self, observation: Observation) -> Result<TrackingEvent, TrackingError> {
        if observation.quality == Quality::AnglesOnly || observation.sd.is_none() {
            if self.last.is_none() && !self.lost {
                return Ok(TrackingEvent::NotYet);
            }
            let was = core::mem::replace(&mut self.lost, true);
            return Ok(if was {
                TrackingEvent::StillLost
            } else {
                TrackingEvent::LockLost {
                    after: self.last.map(|(n, _)| n),
                }
            });
        }
        let device_ms = observation
            .instrument_time_ms
            .ok_or(TrackingError::NoTime)?;
        if let Some((_, previous_ms)) = self.last {
            if device_ms == previous_ms {
                self.repeats = self.repeats.saturating_add(1);
                return Ok(TrackingEvent::Repeat);
            }
            if device_ms < previous_ms {
                return Err(TrackingError::TimeBackwards {
                    previous_ms,
                    device_ms,
                });
            }
        }
        let sample = TrackingSample {
            number: self.next,
            observation,
            device_ms,
            after_loss: core::mem::replace(&mut self.lost, false),
        };
        self.next = self.next.saturating_add(1);
        let previous = self.last.replace((sample.number, device_ms));
        if let Some((after, previous_ms)) = previous {
            let gap_ms = device_ms - previous_ms;
            let periods = gap_ms as f64 / self.period_ms;
            if periods > 1.5 {
                return Ok(TrackingEvent::AfterGap {
                    sample,
                    after,
                    missed: libm::round(periods - 1.0) as u32,
                    gap_ms,
                });
            }
        }
        Ok(TrackingEvent::Sample(sample))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(device_ms: Option<i64>) -> Observation {
        Observation {
            hz: 1.0,
            v: 1.5,
            sd: device_ms.map(|_| 10.0),
            quality: if device_ms.is_some() {
                Quality::Full
            } else {
                Quality::AnglesOnly
            },
            instrument_time_ms: device_ms,
            host_time_ms: None,
        }
    }

    #[test]
    fn new_measurements_are_numbered_repeats_passed_over_and_gaps_reported_not_filled() {
        assert_eq!(
            TrackingStream::new(0.0).unwrap_err(),
            TrackingError::BadPeriod
        );
        let mut s = TrackingStream::new(100.0).unwrap();
        // No distance yet right after the start: not a lost lock.
        assert_eq!(s.accept(reading(None)), Ok(TrackingEvent::NotYet));
        let number = |e: TrackingEvent| match e {
            TrackingEvent::Sample(x) | TrackingEvent::AfterGap { sample: x, .. } => Some(x.number),
            _ => None,
        };
        assert_eq!(number(s.accept(reading(Some(1_000))).unwrap()), Some(0));
        assert_eq!(s.accept(reading(Some(1_000))), Ok(TrackingEvent::Repeat));
        assert_eq!(number(s.accept(reading(Some(1_100))).unwrap()), Some(1));
        // The prism hidden for a while: lost once, then still lost.
        assert_eq!(
            s.accept(reading(None)),
            Ok(TrackingEvent::LockLost { after: Some(1) })
        );
        assert_eq!(s.accept(reading(None)), Ok(TrackingEvent::StillLost));
        // Back after 0.6 s: five measurements missed, none invented, numbering goes on.
        match s.accept(reading(Some(1_700))).unwrap() {
            TrackingEvent::AfterGap {
                sample,
                after,
                missed,
                gap_ms,
            } => {
                assert_eq!((sample.number, after, missed, gap_ms), (2, 1, 5, 600));
                assert!(sample.after_loss);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!((s.samples(), s.repeats()), (3, 1));
        assert_eq!(
            s.accept(reading(Some(1_650))),
            Err(TrackingError::TimeBackwards {
                previous_ms: 1_700,
                device_ms: 1_650
            })
        );
        let mut no_time = reading(Some(5));
        no_time.instrument_time_ms = None;
        assert_eq!(s.accept(no_time), Err(TrackingError::NoTime));
    }
}
