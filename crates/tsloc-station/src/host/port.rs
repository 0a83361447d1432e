//! Host transports: a serial port (serialport crate, no libudev) or a TCP socket (Bluetooth and
//! Wi-Fi bridges), adapted to `embedded_io` with `embedded-io-adapters`, with per-command
//! deadlines: [`SetTimeout::set_read_timeout`] starts the command's deadline, and every read
//! after it waits only for what is left of it, so a device that trickles bytes, sends endless
//! lines or noise cannot hold a command past its timeout.

extern crate std;

use std::boxed::Box;
use std::io;
use std::net::TcpStream;
use std::string::String;
use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;

use crate::link::SetTimeout;

pub use crate::serial::{BAUD_RATES, Parity, SerialSettings};

impl SerialSettings {
    /// Checks the settings a serial port can be opened with: a standard baud rate, 5 to 8
    /// data bits, 1 or 2 stop bits; the error says which is wrong.
    pub fn check(&self) -> Result<(), std::string::String> {
        if !BAUD_RATES.contains(&self.baud) {
            return Err(std::format!(
                "baud rate {} is not a standard one ({})",
                self.baud,
                BAUD_RATES.map(|b| std::format!("{b}")).join(", ")
            ));
        }
        if !(5..=8).contains(&self.data_bits) {
            return Err(std::format!(
                "data bits must be 5 to 8, not {}",
                self.data_bits
            ));
        }
        if !(1..=2).contains(&self.stop_bits) {
            return Err(std::format!(
                "stop bits must be 1 or 2, not {}",
                self.stop_bits
            ));
        }
        Ok(())
    }
}

enum Inner {
    Serial(FromStd<Box<dyn serialport::SerialPort>>),
    Tcp(FromStd<TcpStream>),
}

/// An open host port.
pub struct HostPort {
    inner: Inner,
    name: String,
    deadline: Option<Instant>,
}

impl core::fmt::Debug for HostPort {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("HostPort")
            .field("name", &self.name)
            .finish()
    }
}

/// The start of `text` for a message (a long host or path is not echoed whole).
fn excerpt(text: &str) -> std::string::String {
    const SHOWN: usize = 96;
    match text.char_indices().nth(SHOWN) {
        Some((at, _)) => std::format!("{}… ({} bytes)", &text[..at], text.len()),
        None => text.into(),
    }
}

/// Connects to `HOST:PORT`, every address the name resolves to tried within `timeout` in all.
fn connect_tcp(addr: &str, timeout: Duration) -> io::Result<TcpStream> {
    use std::net::ToSocketAddrs;
    let deadline = Instant::now() + timeout;
    let mut last = io::Error::new(io::ErrorKind::NotFound, "the host name has no address");
    for a in addr.to_socket_addrs()? {
        let Some(left) = deadline
            .checked_duration_since(Instant::now())
            .filter(|d| !d.is_zero())
        else {
            return Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "connection timed out",
            ));
        };
        match TcpStream::connect_timeout(&a, left) {
            Ok(s) => return Ok(s),
            Err(e) => last = e,
        }
    }
    Err(last)
}

fn invalid(msg: std::string::String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

impl HostPort {
    /// Opens `spec`: a serial device path, or `tcp:HOST:PORT` (connected within `timeout`).
    /// Errors name the port.
    pub fn open(spec: &str, settings: &SerialSettings, timeout: Duration) -> io::Result<Self> {
        let named = |e: io::Error| io::Error::new(e.kind(), std::format!("{}: {e}", excerpt(spec)));
        if spec.trim().is_empty() {
            return Err(invalid(
                "no port given: a serial device (/dev/ttyUSB0) or tcp:HOST:PORT".into(),
            ));
        }
        if let Some(addr) = spec.strip_prefix("tcp:") {
            let stream = connect_tcp(addr, timeout).map_err(named)?;
            stream.set_read_timeout(Some(timeout)).map_err(named)?;
            stream.set_nodelay(true).map_err(named)?;
            return Ok(Self {
                inner: Inner::Tcp(FromStd::new(stream)),
                name: spec.into(),
                deadline: None,
            });
        }
        settings.check().map_err(invalid)?;
        let data_bits = match settings.data_bits {
            5 => serialport::DataBits::Five,
            6 => serialport::DataBits::Six,
            7 => serialport::DataBits::Seven,
            _ => serialport::DataBits::Eight,
        };
        let stop_bits = match settings.stop_bits {
            2 => serialport::StopBits::Two,
            _ => serialport::StopBits::One,
        };
        let parity = match settings.parity {
            Parity::None => serialport::Parity::None,
            Parity::Even => serialport::Parity::Even,
            Parity::Odd => serialport::Parity::Odd,
        };
        let port = serialport::new(spec, settings.baud)
            .data_bits(data_bits)
            .stop_bits(stop_bits)
            .parity(parity)
            .timeout(timeout)
            .open()
            .map_err(|e| named(io::Error::from(e)))?;
        Ok(Self::from_serial(port, spec))
    }

    /// Wraps an already open serial port (for example one end of a pseudo-terminal pair).
    pub fn from_serial(port: Box<dyn serialport::SerialPort>, name: &str) -> Self {
        Self {
            inner: Inner::Serial(FromStd::new(port)),
            name: name.into(),
            deadline: None,
        }
    }

    /// The port's name as opened.
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl SetTimeout for HostPort {
    /// Starts the deadline of a command: reads fail with `TimedOut` once `timeout` has passed.
    fn set_read_timeout(&mut self, timeout: tsloc_time::Duration) {
        // A deadline past what the OS clock can hold is no deadline (no overflow, no panic).
        self.deadline = Instant::now().checked_add(timeout.to_core().max(Duration::from_millis(1)));
    }
}

impl HostPort {
    /// Gives the transport what is left of the deadline as its read timeout; `TimedOut` once
    /// nothing is left.
    fn arm_read_timeout(&mut self) -> io::Result<()> {
        let Some(deadline) = self.deadline else {
            return Ok(());
        };
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "the command's deadline has passed",
            ));
        }
        // A zero timeout means "wait forever" to sockets: never hand one down.
        let left = left.max(Duration::from_millis(1));
        match &mut self.inner {
            Inner::Serial(p) => p.inner_mut().set_timeout(left).map_err(io::Error::from),
            Inner::Tcp(s) => s.inner_mut().set_read_timeout(Some(left)),
        }
    }
}

impl embedded_io::ErrorType for HostPort {
    type Error = io::Error;
}

/// A socket read timeout surfaces as `WouldBlock` on Unix: it is a timeout.
fn timeout_kind(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::WouldBlock {
        io::Error::new(io::ErrorKind::TimedOut, e)
    } else {
        e
    }
}

impl embedded_io::Read for HostPort {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, io::Error> {
        self.arm_read_timeout()?;
        match &mut self.inner {
            Inner::Serial(p) => p.read(buf),
            Inner::Tcp(s) => s.read(buf),
        }
        .map_err(timeout_kind)
    }
}

impl embedded_io::Write for HostPort {
    fn write(&mut self, buf: &[u8]) -> Result<usize, io::Error> {
        match &mut self.inner {
            Inner::Serial(p) => p.write(buf),
            Inner::Tcp(s) => s.write(buf),
        }
    }

    fn flush(&mut self) -> Result<(), io::Error> {
        match &mut self.inner {
            Inner::Serial(p) => p.flush(),
            Inner::Tcp(s) => s.flush(),
        }
    }
}
