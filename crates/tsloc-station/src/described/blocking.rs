//! The blocking driver of a described instrument: [`Measurement`] over the blocking
//! [`LineLink`], framed as the description says.

use embedded_io::{Read, Write};

use super::{Description, Invalid, Measurement};
use crate::link::{LineLink, ProtocolError, SetTimeout};
use crate::station::{HostClock, InstrumentInfo, Observation, TotalStation};

/// A described instrument on a transport.
#[derive(Debug)]
pub struct Described<T> {
    link: LineLink<T>,
    description: Description,
    /// The last measurement failed: a record it was sent may wait for the host's
    /// acknowledgement.
    failed: bool,
}

impl<T, E> Described<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io` for the instrument `description` describes, once it is valid (an
    /// invalid one is refused with the transport given back).
    pub fn new(io: T, description: Description) -> Result<Self, (Invalid, T)> {
        match description.validate() {
            Ok(()) => Ok(Self::from_valid(io, description)),
            Err(invalid) => Err((invalid, io)),
        }
    }

    /// A Topcon GTS on `io` ([`super::topcon_gts`]).
    pub fn topcon_gts(io: T) -> Self {
        Self::from_valid(io, super::topcon_gts())
    }

    /// A driver for a description known to be valid (a built-in one, held valid by a test).
    pub(crate) fn from_valid(io: T, description: Description) -> Self {
        let mut link = LineLink::new(io);
        link.set_terminator(description.framing.terminator);
        Self {
            link,
            description,
            failed: false,
        }
    }

    /// The description, to change (its framing's request end, for one).
    pub(crate) fn description_mut(&mut self) -> &mut Description {
        &mut self.description
    }

    /// The description it drives by.
    pub fn description(&self) -> &Description {
        &self.description
    }

    /// How long the record may take after the last command.
    pub fn set_measure_timeout_ms(&mut self, timeout_ms: u32) {
        self.description.measure.timeout_ms = timeout_ms.max(1);
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.link.into_inner()
    }

    /// Time-stamps every measurement with `clock` when its record arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.link.set_clock(clock);
    }
}

/// What a described instrument reports as its identity: the described protocols have no
/// identification command, and the name says so.
pub(crate) fn unidentified(description: &Description) -> InstrumentInfo {
    let mut name = heapless::String::new();
    let _ = name.push_str(&description.name);
    let _ = name.push_str(" (not identified)");
    InstrumentInfo::named(name, 0)
}

impl<T, E> TotalStation for Described<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = ProtocolError<E>;

    /// No identification command: the description's name, marked as not identified.
    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        Ok(unidentified(&self.description))
    }

    crate::link::no_motion!();

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        let measurement = Measurement::following(&self.description, self.failed);
        let result = self.link.run(measurement);
        self.failed = result.is_err();
        result
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        Err(ProtocolError::Unsupported { operation: "abort" })
    }
}
