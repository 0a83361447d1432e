//! A tracking reading as a procedure journals it (every new measurement, every gap and every
//! lost lock, once, as it comes), and a lost prism locked onto again: the same for the sweep and
//! the monitor.

use tsloc_solver::{Base, Pose, Station};
use tsloc_station::tracking::{TrackingEvent, TrackingSample, TrackingStation};

use super::error::{ProcedureError, station_failure};
use super::measure::{acquire, polar, vector};
use super::record::{Record, Sink};

/// What a tracking reading told, once journalled.
pub(super) enum Reading {
    /// A new measurement; `gap` (the sample before, measurements missed) when the instrument's
    /// clock shows some were missed before it.
    Sample {
        /// The measurement.
        sample: TrackingSample,
        /// The gap before it.
        gap: Option<(u32, u32)>,
    },
    /// The lock was lost at this reading.
    LockLost,
    /// The lock is still lost.
    StillLost,
    /// No measurement yet since the programme started.
    NotYet,
    /// The same measurement as before.
    Repeat,
}

/// Journals `event`: a gap before a measurement, then the measurement; a lost lock.
pub(super) fn journal_reading(
    event: TrackingEvent,
    sink: &mut dyn Sink,
) -> Result<Reading, ProcedureError> {
    let (sample, gap) = match event {
        TrackingEvent::Sample(sample) => (sample, None),
        TrackingEvent::AfterGap {
            sample,
            after,
            missed,
            gap_ms,
        } => {
            sink.record(Record::TrackingGap {
                after,
                missed,
                gap_ms,
            })?;
            (sample, Some((after, missed)))
        }
        TrackingEvent::LockLost { after } => {
            sink.record(Record::LockLost { after })?;
            return Ok(Reading::LockLost);
        }
        TrackingEvent::StillLost => return Ok(Reading::StillLost),
        TrackingEvent::NotYet => return Ok(Reading::NotYet),
        TrackingEvent::Repeat => return Ok(Reading::Repeat),
    };
    let o = sample.observation;
    sink.record(Record::Tracked {
        number: sample.number,
        observation: [o.hz, o.v, o.sd.unwrap_or(f64::NAN)],
        device_ms: sample.device_ms,
    })?;
    Ok(Reading::Sample { sample, gap })
}

/// Aims where `aim` puts the prism at `prism` (base frame), acquires it with ATR inside
/// ± `window` and starts the tracking programme; journalled as `relocked`. Whether it was found.
pub(super) fn lock_on<S: TrackingStation>(
    station: &mut S,
    aim: &Pose<Base, Station>,
    prism: [f64; 3],
    window: f64,
    sink: &mut dyn Sink,
) -> Result<bool, ProcedureError> {
    let predicted = polar(&aim.transform_point(&vector(&prism)))?;
    sink.checkpoint()?;
    station
        .aim(predicted.hz, predicted.v)
        .map_err(station_failure)?;
    sink.checkpoint()?;
    let found = acquire(station, window)?.is_ok();
    if found {
        sink.checkpoint()?;
        station.start_tracking().map_err(station_failure)?;
    }
    sink.record(Record::Relocked {
        position: prism,
        found,
    })?;
    Ok(found)
}
