//! The async driver of a described instrument (feature `async`): [`Measurement`] over the
//! async [`LineLink`].

use embedded_hal_async::delay::DelayNs;
use embedded_io_async::{Read, Write};

use super::blocking::unidentified;
use super::{Description, Invalid, Measurement};
use crate::link::ProtocolError;
use crate::link::asynch::{LineLink, no_motion_async};
use crate::station::{AsyncTotalStation, InstrumentInfo, Observation};

/// A described instrument on an async transport.
#[derive(Debug)]
pub struct Described<T, D> {
    link: LineLink<T, D>,
    description: Description,
    /// The last measurement failed: a record it was sent may wait for the host's
    /// acknowledgement.
    failed: bool,
}

impl<T: Read + Write, D: DelayNs> Described<T, D> {
    /// A driver on `io`, timed by `delay`, for the instrument `description` describes, once it
    /// is valid (an invalid one is refused with the transport and the timer given back).
    pub fn new(io: T, delay: D, description: Description) -> Result<Self, (Invalid, T, D)> {
        match description.validate() {
            Ok(()) => Ok(Self::from_valid(io, delay, description)),
            Err(invalid) => Err((invalid, io, delay)),
        }
    }

    /// A driver for a description known to be valid (a built-in one, held valid by a test).
    pub(crate) fn from_valid(io: T, delay: D, description: Description) -> Self {
        let mut link = LineLink::new(io, delay);
        link.set_terminator(description.framing.terminator);
        Self {
            link,
            description,
            failed: false,
        }
    }

    /// The link (transport, timer, clock).
    pub fn link_mut(&mut self) -> &mut LineLink<T, D> {
        &mut self.link
    }
}

impl<T: Read + Write, D: DelayNs> AsyncTotalStation for Described<T, D> {
    type Error = ProtocolError<T::Error>;

    async fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        Ok(unidentified(&self.description))
    }

    no_motion_async!();

    async fn measure(&mut self) -> Result<Observation, Self::Error> {
        let measurement = Measurement::following(&self.description, self.failed);
        let result = self.link.run(measurement).await;
        self.failed = result.is_err();
        result
    }

    async fn abort(&mut self) -> Result<(), Self::Error> {
        Err(ProtocolError::Unsupported { operation: "abort" })
    }
}
