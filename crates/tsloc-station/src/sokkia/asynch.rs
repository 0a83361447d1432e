//! The async Sokkia SET driver (feature `async`): the generic async described driver with the
//! Sokkia SET description.

use embedded_hal_async::delay::DelayNs;
use embedded_io_async::{Read, Write};

use super::RequestFraming;
use crate::described::asynch::Described;
use crate::described::sokkia_set;
use crate::link::ProtocolError;
use crate::link::asynch::{LineLink, no_motion_async};
use crate::station::{AsyncTotalStation, InstrumentInfo, Observation};

/// A Sokkia SET instrument on an async transport.
#[derive(Debug)]
pub struct SokkiaSet<T, D> {
    inner: Described<T, D>,
}

impl<T: Read + Write, D: DelayNs> SokkiaSet<T, D> {
    /// A driver on `io`, timed by `delay`, the request framed as `framing`.
    pub fn new(io: T, delay: D, measure_timeout_ms: u32, framing: RequestFraming) -> Self {
        let mut description = sokkia_set(framing);
        description.measure.timeout_ms = measure_timeout_ms.max(1);
        Self {
            inner: Described::from_valid(io, delay, description),
        }
    }

    /// The link (transport, timer, clock).
    pub fn link_mut(&mut self) -> &mut LineLink<T, D> {
        self.inner.link_mut()
    }
}

impl<T: Read + Write, D: DelayNs> AsyncTotalStation for SokkiaSet<T, D> {
    type Error = ProtocolError<T::Error>;

    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.inner.identify().await
    }

    no_motion_async!();

    async fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.inner.measure().await
    }

    async fn abort(&mut self) -> Result<(), Self::Error> {
        self.inner.abort().await
    }
}
