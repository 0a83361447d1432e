//! Tracking on a GeoCOM instrument (TPS1200 on): LOCK on and AUT_LockIn, the rapid-tracking
//! distance programme (TMC_DoMeasure RTRK_DIST, automatic inclination), each reading
//! TMC_GetFullMeas with the instrument's time of its distance, and at the end TMC_DoMeasure
//! CLEAR and LOCK off. The reference's sequence (§2.15) sets a tracking EDM mode and starts
//! TRK_DIST (2); TRK_DIST went with TPS1200 (GeoComPy 1.0 `geo/gcdata.py` marks it removed in
//! TPS1200 and lists RTRK_DIST, 8, without a tag; the reference's §2.14 lists both), so these
//! drivers use RTRK_DIST, which chooses its own EDM mode — a choice of this project, to check on
//! a real instrument.
//! Instruments before TPS1200 have no TMC_GetFullMeas and so no time of their distance: the
//! driver refuses tracking on them with `DriverError::Unsupported` before sending anything.

use crate::geocom::error::{DriverError, ExchangeError};
use crate::geocom::exchange::{Call, Exchange, Sequence, Wait};
use crate::geocom::operations::{self, rpc};
use crate::geocom::reply::{Reply, ReplyError};
use crate::geocom::request::Param;
use crate::geocom::rpc::{Generation, supports};

/// TMC_MEASURE_PRG RTRK_DIST: rapid tracking, the distance programme of a moving prism.
pub const RAPID_TRACKING: i64 = 8;
/// TMC_MEASURE_PRG CLEAR: stops the programme and clears its distance.
pub const CLEAR: i64 = 3;

/// Whether `generation` can track: refused (`DriverError::Unsupported` for TMC_GetFullMeas) on
/// an instrument known to lack TMC_GetFullMeas, before anything is sent.
pub fn check_generation(generation: Generation) -> Result<(), ExchangeError> {
    if supports(generation, rpc::GET_FULL_MEAS) == Some(false) {
        return Err(DriverError::Unsupported {
            rpc: rpc::GET_FULL_MEAS,
            generation,
        });
    }
    Ok(())
}

/// LOCK on (and AUT_LockIn), then TMC_DoMeasure(RTRK_DIST, AUTO_INC).
#[derive(Debug, Clone)]
pub struct StartTracking {
    lock: operations::SetLock,
    locked: bool,
    sent: bool,
}

/// See [`StartTracking`].
pub fn start_tracking() -> StartTracking {
    StartTracking {
        lock: operations::set_lock(true),
        locked: false,
        sent: false,
    }
}

impl Sequence for StartTracking {
    type Output = ();

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        const PROGRAMME: [Param<'static>; 2] = [Param::Long(RAPID_TRACKING), Param::Long(1)];
        if !self.locked {
            if let Some(call) = self.lock.next_call(exchange) {
                return Some(call);
            }
            self.locked = true;
        }
        (!self.sent).then(|| Call::new(rpc::DO_MEASURE, &PROGRAMME, Wait::Measure))
    }

    fn accept(&mut self, rc: u16, reply: &Reply<'_>) -> Result<(), ReplyError> {
        if self.locked {
            self.sent = true;
            Ok(())
        } else {
            self.lock.accept(rc, reply)
        }
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}

/// One tracking reading: TMC_GetFullMeas(wait, AUTO_INC) alone — Hz, V and, with a distance,
/// the slope distance and the instrument's time of it; angles only (the prism not seen, the
/// lock lost) come without a distance or a time. `wait_ms` is how long the instrument may wait
/// for a distance.
pub fn reading(wait_ms: u32) -> operations::Measure {
    operations::latest_full_measurement(wait_ms)
}

/// TMC_DoMeasure(CLEAR, AUTO_INC), then LOCK off.
#[derive(Debug, Clone)]
pub struct StopTracking {
    cleared: bool,
    unlock: operations::SetLock,
}

/// See [`StopTracking`].
pub fn stop_tracking() -> StopTracking {
    StopTracking {
        cleared: false,
        unlock: operations::set_lock(false),
    }
}

impl Sequence for StopTracking {
    type Output = ();

    fn next_call(&mut self, exchange: &Exchange) -> Option<Call<'_>> {
        const PROGRAMME: [Param<'static>; 2] = [Param::Long(CLEAR), Param::Long(1)];
        if !self.cleared {
            return Some(Call::new(rpc::DO_MEASURE, &PROGRAMME, Wait::Default));
        }
        self.unlock.next_call(exchange)
    }

    fn accept(&mut self, rc: u16, reply: &Reply<'_>) -> Result<(), ReplyError> {
        if self.cleared {
            self.unlock.accept(rc, reply)
        } else {
            self.cleared = true;
            Ok(())
        }
    }

    fn finish(self, _exchange: &mut Exchange) -> Result<(), ReplyError> {
        Ok(())
    }
}
