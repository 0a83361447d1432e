//! The blocking Sokkia SET driver: [`super::measure`] over the blocking [`LineLink`].

use embedded_io::{Read, Write};

use super::{RequestFraming, measure, unidentified};
use crate::link::{LineLink, ProtocolError, SetTimeout};
use crate::station::{HostClock, InstrumentInfo, Observation, TotalStation};

/// A Sokkia SET instrument on a transport.
#[derive(Debug)]
pub struct SokkiaSet<T> {
    link: LineLink<T>,
    measure_timeout_ms: u32,
    framing: RequestFraming,
}

impl<T, E> SokkiaSet<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io`.
    pub fn new(io: T, measure_timeout_ms: u32) -> Self {
        Self {
            link: LineLink::new(io),
            measure_timeout_ms,
            framing: RequestFraming::default(),
        }
    }

    /// Frames the measurement request as `framing` (a bare DC1 by default).
    pub fn set_request_framing(&mut self, framing: RequestFraming) {
        self.framing = framing;
    }

    /// Gives the transport back.
    pub fn into_inner(self) -> T {
        self.link.into_inner()
    }

    /// Time-stamps every measurement with `clock` when its reply arrives.
    pub fn set_clock(&mut self, clock: HostClock) {
        self.link.set_clock(clock);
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
        Ok(unidentified())
    }

    crate::link::no_motion!();

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.link
            .run(measure(self.framing, self.measure_timeout_ms))
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        Err(ProtocolError::Unsupported { operation: "abort" })
    }
}
