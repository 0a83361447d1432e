//! The controller's pose stream while the arm moves: [`PoseStream`] starts a linear move
//! without waiting for it and hands over every pose sample the controller streams meanwhile
//! (its own time stamp, the TCP pose and its velocity), until the move has finished and
//! settled. What continuous tracking pairs the station's samples with.

use crate::controller::{Motion, MoveReport, Pose, RobotController};

/// One sample of the controller's stream.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotionSample {
    /// The controller's clock when the sample was taken, seconds (UR's RTDE `timestamp`, ABB's
    /// EGM `tm` unwrapped across its 2³² ms).
    pub controller_time: f64,
    /// The TCP pose, controller base frame.
    pub pose: Pose,
    /// The TCP velocity: linear (m/s) then angular (rad/s), controller base frame.
    pub velocity: [f64; 6],
}

/// Where a streamed move stands.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MotionProgress {
    /// Still moving or settling.
    Moving,
    /// Finished and settled, as [`RobotController::move_linear`] reports it.
    Done(MoveReport),
}

/// A controller that streams its pose while it moves.
///
/// [`PoseStream::start_linear`] checks and sends the move as
/// [`RobotController::move_linear`] does (the envelope, the robot's state, nothing clamped)
/// and returns once it is sent; [`PoseStream::poll_motion`] never waits for the motion (a
/// controller watched over request/response, ABB's RWS, is polled within it at most once per
/// its poll interval, each request within its own bound). A failure or a stop
/// request stops the arm, as in a blocking move. One move at a time: starting another while
/// one runs is refused.
pub trait PoseStream: RobotController {
    /// Whether a streamed move could be followed, as far as can be known before anything
    /// moves (the stream configured, and fresh where it should be running): asked before a
    /// sweep's first motion, so that a controller without one is refused before the arm moves.
    fn stream_ready(&mut self) -> Result<(), Self::Error>;
    /// Starts a linear move to `target`; returns once it is sent.
    fn start_linear(&mut self, target: &Pose, motion: &Motion) -> Result<(), Self::Error>;
    /// Hands every sample received since the last call to `sample`, oldest first, and tells
    /// whether the move has finished; without a move under way it is refused.
    fn poll_motion(
        &mut self,
        sample: &mut dyn FnMut(MotionSample),
    ) -> Result<MotionProgress, Self::Error>;
}
