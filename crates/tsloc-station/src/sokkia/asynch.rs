//! The async Sokkia SET driver (feature `async`): [`super::measure`] over the async
//! [`LineLink`].

use embedded_hal_async::delay::DelayNs;
use embedded_io_async::{Read, Write};

use super::{self as sokkia, RequestFraming};
use crate::link::ProtocolError;
use crate::link::asynch::{LineLink, no_motion_async};
use crate::station::{AsyncTotalStation, InstrumentInfo, Observation};

/// A Sokkia SET instrument on an async transport.
#[derive(Debug)]
pub struct SokkiaSet<T, D> {
    link: LineLink<T, D>,
    measure_timeout_ms: u32,
    framing: RequestFraming,
}

impl<T: Read + Write, D: DelayNs> SokkiaSet<T, D> {
    /// A driver on `io`, timed by `delay`, the request framed as `framing`.
    pub fn new(io: T, delay: D, measure_timeout_ms: u32, framing: RequestFraming) -> Self {
        Self {
            link: LineLink::new(io, delay),
            measure_timeout_ms,
            framing,
        }
    }

    /// The link (transport, timer, clock).
    pub fn link_mut(&mut self) -> &mut LineLink<T, D> {
        &mut self.link
    }
}

impl<T: Read + Write, D: DelayNs> AsyncTotalStation for SokkiaSet<T, D> {
    type Error = ProtocolError<T::Error>;

    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        Ok(sokkia::unidentified())
    }

    no_motion_async!();

    async fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.link
            .run(sokkia::measure(self.framing, self.measure_timeout_ms))
            .await
    }

    async fn abort(&mut self) -> Result<(), Self::Error> {
        Err(ProtocolError::Unsupported { operation: "abort" })
    }
}
