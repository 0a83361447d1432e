//! What a procedure records as it goes ([`Record`], with each [`Measured`] point) and where
//! it goes ([`Sink`]); a stop request checked between steps ([`check_stop`]).

use serde::Serialize;
use tsloc_robot::controller::MoveReport;
use tsloc_robot::stop::StopRequest;
use tsloc_solver::nalgebra::Vector3;
use tsloc_solver::{Base, PointPair, PolarObservation, PoseWithCovariance, Station};

use super::error::ProcedureError;

/// One point measured: where the arm was sent, where the controller says it settled (base
/// frame), and what the station saw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Measured {
    /// Commanded TCP, base frame, metres.
    pub commanded: [f64; 3],
    /// Reached TCP (mean of the settle samples), base frame, metres.
    pub reached: [f64; 3],
    /// Hz, V (rad), slope distance (m).
    pub observation: [f64; 3],
}

impl Measured {
    pub(super) fn pair(&self) -> PointPair {
        let [x, y, z] = self.reached;
        let [hz, v, sd] = self.observation;
        PointPair::polar(Vector3::new(x, y, z), PolarObservation::new(hz, v, sd))
    }
}

/// A report or record written before second rounds: its fit is of one sweep.
pub(crate) fn one_sweep() -> usize {
    1
}

/// What a procedure did, in order: the journal's records and the progress shown.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "record", rename_all = "snake_case", deny_unknown_fields)]
pub enum Record {
    /// The points a round is about to measure (base frame), in order.
    Planned {
        /// The planning round (1, 2, …).
        round: usize,
        /// Measuring again the points the blunder tests rejected.
        remeasure: bool,
        /// The points, base frame, metres.
        points: Vec<[f64; 3]>,
    },
    /// A move finished and settled.
    Moved {
        /// Commanded, base frame.
        commanded: [f64; 3],
        /// Reached, base frame.
        reached: [f64; 3],
        /// Spread of the settle samples, metres.
        spread_m: [f64; 3],
    },
    /// A point measured.
    Observed(Measured),
    /// A point the station could not measure (no target, wrong target), and why.
    Missed {
        /// Commanded, base frame.
        commanded: [f64; 3],
        /// Why.
        reason: String,
    },
    /// A control point measured.
    Control {
        /// Its index.
        index: usize,
        /// Hz, V, slope distance.
        observation: [f64; 3],
    },
    /// A tie point measured.
    Tie {
        /// The setup (0 is the datum).
        setup: usize,
        /// The tie's index in the site file.
        tie: usize,
        /// Hz, V, slope distance.
        observation: [f64; 3],
    },
    /// A tie point the station could not measure, and why.
    TieMissed {
        /// The setup.
        setup: usize,
        /// The tie's index.
        tie: usize,
        /// Why.
        reason: String,
    },
    /// A registration.
    Solved {
        /// Method.
        method: String,
        /// Points used.
        points: usize,
        /// Rejected as blunders (indices into the points).
        rejected: Vec<usize>,
        /// Global test passed.
        chi2_passed: bool,
    },
    /// The quality gate.
    Gate(Gate),
    /// A station sample while tracking.
    Tracked {
        /// Its number in the stream.
        number: u32,
        /// Hz, V (rad), slope distance (m).
        observation: [f64; 3],
        /// The instrument's time of it, ms on its clock.
        device_ms: i64,
    },
    /// Measurements the instrument's clock says were missed.
    TrackingGap {
        /// The sample before the gap.
        after: u32,
        /// Measurements missed at the stream's rate.
        missed: u32,
        /// Device time between the two samples, ms.
        gap_ms: i64,
    },
    /// The lock on the prism was lost.
    LockLost {
        /// The last sample before (none before the first).
        after: Option<u32>,
    },
    /// A lost lock looked for again with the arm at rest.
    Relocked {
        /// Where the prism was, base frame, metres.
        position: [f64; 3],
        /// Whether it was found and locked onto.
        found: bool,
    },
    /// The base moved by at least the monitor's shift.
    BaseShift(ShiftReport),
    /// The pose from a sweep's samples so far, after one of its straight lines (not the last):
    /// what a listener sees refined while the sweep goes on, before any gate.
    Refined {
        /// The lines swept so far.
        line: u32,
        /// The sweep's lines.
        lines: u32,
        /// The base in the station frame with its covariance (boxed: the largest record).
        pose: Box<PoseWithCovariance<Base, Station>>,
        /// Samples used.
        points: usize,
        /// The sweeps fitted: this one and the earlier ones of a failed gate's rounds fitted
        /// with it (1 in journals written before second rounds).
        #[serde(default = "one_sweep")]
        sweeps: usize,
        /// Its global χ² test passed.
        chi2_passed: bool,
        /// The time offset between the clocks the fit found, ms, and its 1σ.
        time_offset_ms: f64,
        /// Its 1σ, ms.
        time_offset_sigma_ms: f64,
    },
    /// A pose the controller streamed while the arm moved.
    Streamed {
        /// The controller's clock, seconds.
        controller_time: f64,
        /// The TCP, base frame, metres.
        position: [f64; 3],
        /// Its velocity, m/s.
        velocity: [f64; 3],
    },
}

/// A base that moved, as reported.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShiftReport {
    /// The shift since it began, station frame, millimetres.
    pub shift_mm: [f64; 3],
    /// Its horizontal size, millimetres.
    pub horizontal_mm: f64,
    /// Its horizontal 1σ (RMS of the horizontal error), millimetres.
    pub horizontal_sigma_mm: f64,
    /// Samples since it began.
    pub samples: usize,
    /// The likelihood-ratio statistic and the threshold it passed.
    pub statistic: f64,
    /// The threshold.
    pub threshold: f64,
    /// The sample that showed it: the instrument's time, ms on its clock.
    pub device_ms: i64,
    /// Host seconds since the monitor began.
    pub t: f64,
}

impl Record {
    /// A finished, settled move to `commanded` (base frame) as the controller reported it.
    pub fn moved(commanded: [f64; 3], report: &MoveReport) -> Self {
        Record::Moved {
            commanded,
            reached: report.reached.pose.translation,
            spread_m: [report.spread[0], report.spread[1], report.spread[2]],
        }
    }
}

/// Where a procedure's records go (the journal, the progress shown) and whether it may go on.
///
/// A record that cannot be kept stops the procedure before its next command to any device;
/// [`Sink::checkpoint`] is asked before every such command, so a stop request ends the
/// procedure there. Any `FnMut(Record)` closure is a sink that keeps everything and never stops.
pub trait Sink {
    /// Keeps one record; an error stops the procedure.
    fn record(&mut self, record: Record) -> Result<(), ProcedureError>;
    /// Asked before every command to a device; an error (a stop was requested) ends the
    /// procedure.
    fn checkpoint(&mut self) -> Result<(), ProcedureError> {
        Ok(())
    }
}

impl<F: FnMut(Record)> Sink for F {
    fn record(&mut self, record: Record) -> Result<(), ProcedureError> {
        self(record);
        Ok(())
    }
}

/// A sink that hands every record to `keep` and stops the procedure once `stop` is raised.
#[derive(Debug)]
pub struct StoppableSink<F> {
    /// Gets every record.
    pub keep: F,
    /// Checked before every device command.
    pub stop: Option<StopRequest>,
}

impl<F: FnMut(Record)> Sink for StoppableSink<F> {
    fn record(&mut self, record: Record) -> Result<(), ProcedureError> {
        (self.keep)(record);
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<(), ProcedureError> {
        check_stop(self.stop.as_ref())
    }
}

/// `Err(Interrupted)` when `stop` is raised.
pub fn check_stop(stop: Option<&StopRequest>) -> Result<(), ProcedureError> {
    match stop {
        Some(s) if s.is_raised() => Err(ProcedureError::Interrupted),
        _ => Ok(()),
    }
}

/// The quality gate's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Gate {
    /// The global χ² test passed.
    pub chi2_passed: bool,
    /// The worst predicted horizontal 1σ at the targets, metres.
    pub worst_sigma_m: f64,
    /// The tolerance, metres.
    pub tolerance_m: f64,
    /// Both hold.
    pub passed: bool,
}

impl Gate {
    /// The verdict on a fit whose χ² test passed or not, with `target_sigmas` (the predicted
    /// horizontal 1σ at each target, metres) against `tolerance_m`.
    /// A sigma that is not a number is the worst, and fails the gate.
    pub fn of(chi2_passed: bool, target_sigmas: &[f64], tolerance_m: f64) -> Self {
        let worst_sigma_m = if target_sigmas.iter().all(|s| s.is_finite()) {
            target_sigmas.iter().copied().fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        Self {
            chi2_passed,
            worst_sigma_m,
            tolerance_m,
            passed: chi2_passed && worst_sigma_m <= tolerance_m,
        }
    }
}
