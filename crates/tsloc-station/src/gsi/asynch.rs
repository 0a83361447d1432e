//! The async GSI Online driver (feature `async`): the [`super::online`] operations over the
//! async [`LineLink`].

use embedded_hal_async::delay::DelayNs;
use embedded_io_async::{Read, Write};

use super::online::{OnlineTimeouts, operations as gsi};
use crate::link::ProtocolError;
use crate::link::asynch::{LineLink, no_motion_async};
use crate::station::{AsyncTotalStation, InstrumentInfo, Observation};

/// A GSI Online instrument on an async transport.
#[derive(Debug)]
pub struct GsiOnline<T, D> {
    link: LineLink<T, D>,
    timeouts: OnlineTimeouts,
}

impl<T: Read + Write, D: DelayNs> GsiOnline<T, D> {
    /// A driver on `io`, timed by `delay`.
    pub fn new(io: T, delay: D, timeouts: OnlineTimeouts) -> Self {
        Self {
            link: LineLink::new(io, delay),
            timeouts,
        }
    }

    /// The link (transport, timer, clock).
    pub fn link_mut(&mut self) -> &mut LineLink<T, D> {
        &mut self.link
    }
}

impl<T: Read + Write, D: DelayNs> AsyncTotalStation for GsiOnline<T, D> {
    type Error = ProtocolError<T::Error>;

    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.link.run(gsi::identify(&self.timeouts)).await
    }

    no_motion_async!();

    async fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.link.run(gsi::measure(&self.timeouts)).await
    }

    async fn abort(&mut self) -> Result<(), Self::Error> {
        self.link.run(gsi::abort(&self.timeouts)).await
    }
}
