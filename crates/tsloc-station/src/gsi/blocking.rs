//! The blocking GSI Online driver: the [`super::online`] operations over the blocking
//! [`LineLink`].

use embedded_io::{Read, Write};

use super::online::{OnlineTimeouts, operations};
use crate::link::{LineLink, ProtocolError, SetTimeout};
use crate::station::{HostClock, InstrumentInfo, Observation, TotalStation};

/// A GSI Online instrument on a transport.
#[derive(Debug)]
pub struct GsiOnline<T> {
    link: LineLink<T>,
    timeouts: OnlineTimeouts,
}

impl<T, E> GsiOnline<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    /// A driver on `io`.
    pub fn new(io: T, timeouts: OnlineTimeouts) -> Self {
        Self {
            link: LineLink::new(io),
            timeouts,
        }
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

impl<T, E> TotalStation for GsiOnline<T>
where
    T: Read<Error = E> + Write<Error = E> + SetTimeout,
    E: embedded_io::Error,
{
    type Error = ProtocolError<E>;

    fn identify(&mut self) -> Result<InstrumentInfo, Self::Error> {
        self.link.run(operations::identify(&self.timeouts))
    }

    crate::link::no_motion!();

    fn measure(&mut self) -> Result<Observation, Self::Error> {
        self.link.run(operations::measure(&self.timeouts))
    }

    fn abort(&mut self) -> Result<(), Self::Error> {
        self.link.run(operations::abort(&self.timeouts))
    }
}
