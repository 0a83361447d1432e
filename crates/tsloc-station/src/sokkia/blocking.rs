//! The blocking Sokkia SET driver: the generic described driver with the Sokkia SET
//! description.

use embedded_io::{Read, Write};

use super::RequestFraming;
use crate::described::{Described, sokkia_set};
use crate::link::{ProtocolError, SetTimeout};
use crate::station::{HostClock, InstrumentInfo, Observation, TotalStation};

/// A Sokkia SET instrument on a transport.
#[derive(Debug)]
pub struct SokkiaSet<T> {
    inner: Described<T>,
}

impl<T, E> SokkiaSet<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io`.
    pub fn new(io: T, measure_timeout_ms: u32) -> Self {
        let mut inner = Described::from_valid(io, sokkia_set(RequestFraming::default()));
        inner.set_measure_timeout_ms(measure_timeout_ms);
        Self { inner }
    }

    /// Frames the measurement request as `framing` (a bare DC1 by default).
    pub fn set_request_framing(&mut self, framing: RequestFraming) {
        let request_end = sokkia_set(framing).framing.request_end;
        self.inner.description_mut().framing.request_end = request_end;
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.inner.into_inner()
    }

    /// Time-stamps every measurement with `clock` when its reply arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.inner.set_clock(clock);
    }
}

impl<T, E> TotalStation for SokkiaSet<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = ProtocolError<E>;

    /// The SET request set has no identification command: the name says so.
    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.inner.identify()
    }

    crate::link::no_motion!();

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.inner.measure()
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        self.inner.abort()
    }
}
