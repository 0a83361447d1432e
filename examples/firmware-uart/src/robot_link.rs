//! The firmware's side of the robot helper's line protocol (`hil-tests/src/bin/firmware-robot.rs`
//! documents it): one request line, then its reply lines, each exchange within one deadline.

use core::fmt::Write as _;

use embassy_time::{Duration, Instant, with_deadline};
use embedded_io_async::{Read, Write};
use heapless::{String, Vec};
use tsloc_station::decimal;

/// The longest line either side sends.
pub const MAX_LINE: usize = 160;
/// The most points a plan may hold.
pub const MAX_POINTS: usize = 16;

/// What went wrong on the robot's link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum LinkError {
    /// No (whole) reply within the exchange's deadline.
    Timeout,
    /// The UART failed.
    Uart,
    /// A line longer than [`MAX_LINE`].
    TooLong,
    /// A reply that is not what the request expects, or the helper's `ERR`.
    Refused,
    /// A number that does not parse, or is not finite.
    BadNumber,
    /// More points than [`MAX_POINTS`].
    TooManyPoints,
}

/// The plan the helper sends: the aiming guess, the settings, the points.
pub struct Plan {
    /// Station ← base: translation (m) and unit quaternion (w, x, y, z).
    pub guess: [f64; 7],
    /// ATR half-windows (initial, refined; rad), distance gates (initial, refined; m), the
    /// instrument's angle σ (rad), distance σ (m + ppm), the point σ (m).
    pub settings: [f64; 8],
    /// The points, base frame, m.
    pub points: Vec<[f64; 3], MAX_POINTS>,
}

/// The robot's link: a UART and a receive buffer.
pub struct RobotLink<U> {
    uart: U,
    rx: Vec<u8, 256>,
}

/// A request line being built: its command word, then its fields, then the line feed. Numbers
/// are written by `tsloc_station::decimal` (exactly as `{:.*}` would, without core's float
/// formatting tables); a line that would pass [`MAX_LINE`] is refused, never cut short.
pub struct Request(String<MAX_LINE>);

impl Request {
    /// A line starting with `word`.
    pub fn new(word: &str) -> Result<Self, LinkError> {
        let mut line = String::new();
        line.push_str(word).map_err(|_| LinkError::TooLong)?;
        Ok(Self(line))
    }

    /// Adds `value` with `decimals` digits after the point.
    pub fn number(mut self, value: f64, decimals: u8) -> Result<Self, LinkError> {
        self.0.push(' ').map_err(|_| LinkError::TooLong)?;
        decimal::write_fixed(&mut self.0, value, decimals).map_err(|_| LinkError::TooLong)?;
        Ok(self)
    }

    /// Adds a whole number.
    pub fn integer(mut self, value: u32) -> Result<Self, LinkError> {
        write!(self.0, " {value}").map_err(|_| LinkError::TooLong)?;
        Ok(self)
    }

    /// Adds a word.
    pub fn word(mut self, text: &str) -> Result<Self, LinkError> {
        self.0.push(' ').map_err(|_| LinkError::TooLong)?;
        self.0.push_str(text).map_err(|_| LinkError::TooLong)?;
        Ok(self)
    }

    /// The line with its line feed.
    fn finish(mut self) -> Result<String<MAX_LINE>, LinkError> {
        self.0.push('\n').map_err(|_| LinkError::TooLong)?;
        Ok(self.0)
    }
}

/// `N` finite numbers from `words`.
fn numbers<'a, const N: usize>(
    mut words: impl Iterator<Item = &'a str>,
) -> Result<[f64; N], LinkError> {
    let mut out = [0.0; N];
    for slot in &mut out {
        let word = words.next().ok_or(LinkError::Refused)?;
        *slot = decimal::parse_decimal(word)
            .filter(|v| v.is_finite())
            .ok_or(LinkError::BadNumber)?;
    }
    if words.next().is_some() {
        return Err(LinkError::Refused);
    }
    Ok(out)
}

impl<U: Read + Write> RobotLink<U> {
    /// A link over `uart`.
    pub fn new(uart: U) -> Self {
        Self {
            uart,
            rx: Vec::new(),
        }
    }

    /// Sends one line.
    async fn send(&mut self, line: &str) -> Result<(), LinkError> {
        self.uart
            .write_all(line.as_bytes())
            .await
            .map_err(|_| LinkError::Uart)?;
        self.uart.flush().await.map_err(|_| LinkError::Uart)
    }

    /// The next line (without its LF), read before `deadline`.
    async fn line(&mut self, deadline: Instant) -> Result<String<MAX_LINE>, LinkError> {
        loop {
            if let Some(end) = self.rx.iter().position(|&b| b == b'\n') {
                let text = core::str::from_utf8(self.rx.get(..end).unwrap_or(&[]))
                    .map_err(|_| LinkError::Refused)?;
                let mut line = String::new();
                line.push_str(text.trim_end())
                    .map_err(|_| LinkError::TooLong)?;
                let rest: Vec<u8, 256> =
                    Vec::from_slice(self.rx.get(end + 1..).unwrap_or(&[])).unwrap_or_default();
                self.rx = rest;
                return Ok(line);
            }
            if self.rx.len() > MAX_LINE {
                return Err(LinkError::TooLong);
            }
            let mut buf = [0u8; 64];
            let room = (self.rx.capacity() - self.rx.len()).min(buf.len());
            let n = with_deadline(deadline, self.uart.read(&mut buf[..room]))
                .await
                .map_err(|_| LinkError::Timeout)?
                .map_err(|_| LinkError::Uart)?;
            self.rx
                .extend_from_slice(buf.get(..n).unwrap_or(&[]))
                .map_err(|_| LinkError::TooLong)?;
        }
    }

    /// Sends `request` and reads one reply line starting with `expect`, within `timeout`.
    async fn exchange(
        &mut self,
        request: &str,
        expect: &str,
        timeout: Duration,
    ) -> Result<String<MAX_LINE>, LinkError> {
        let deadline = Instant::now() + timeout;
        with_deadline(deadline, self.send(request))
            .await
            .map_err(|_| LinkError::Timeout)??;
        let line = self.line(deadline).await?;
        match line.split_ascii_whitespace().next() {
            Some(word) if word == expect => Ok(line),
            _ => Err(LinkError::Refused),
        }
    }

    /// Asks for the plan.
    pub async fn plan(&mut self) -> Result<Plan, LinkError> {
        let deadline = Instant::now() + Duration::from_secs(10);
        with_deadline(deadline, self.send("PLAN\n"))
            .await
            .map_err(|_| LinkError::Timeout)??;
        let guess_line = self.line(deadline).await?;
        let mut words = guess_line.split_ascii_whitespace();
        if words.next() != Some("GUESS") {
            return Err(LinkError::Refused);
        }
        let guess = numbers::<7>(words)?;
        let settings_line = self.line(deadline).await?;
        let mut words = settings_line.split_ascii_whitespace();
        if words.next() != Some("SETTINGS") {
            return Err(LinkError::Refused);
        }
        let settings = numbers::<8>(words)?;
        let mut points = Vec::new();
        loop {
            let line = self.line(deadline).await?;
            let mut words = line.split_ascii_whitespace();
            match words.next() {
                Some("POINT") => points
                    .push(numbers::<3>(words)?)
                    .map_err(|_| LinkError::TooManyPoints)?,
                Some("END") => {
                    let [n] = numbers::<1>(words)?;
                    if n != points.len() as f64 {
                        return Err(LinkError::Refused);
                    }
                    return Ok(Plan {
                        guess,
                        settings,
                        points,
                    });
                }
                _ => return Err(LinkError::Refused),
            }
        }
    }

    /// Moves the prism to `p` (base frame); the reached position.
    pub async fn move_to(&mut self, p: &[f64; 3]) -> Result<[f64; 3], LinkError> {
        let request = Request::new("MOVE")?
            .number(p[0], 6)?
            .number(p[1], 6)?
            .number(p[2], 6)?
            .finish()?;
        // A move across the arm's reach at the site's speed, and its settling.
        let reply = self
            .exchange(&request, "AT", Duration::from_secs(60))
            .await?;
        numbers::<3>(reply.split_ascii_whitespace().skip(1))
    }

    /// Sends `request` and waits for `OK`.
    pub async fn report(&mut self, request: Request) -> Result<(), LinkError> {
        let request = request.finish()?;
        self.exchange(&request, "OK", Duration::from_secs(5))
            .await
            .map(drop)
    }

    /// Says the setup is done.
    pub async fn done(&mut self) -> Result<(), LinkError> {
        self.exchange("DONE\n", "BYE", Duration::from_secs(5))
            .await
            .map(drop)
    }

    /// Asks the helper to stop the arm (best effort: the helper stops it too when the link
    /// goes quiet or closes).
    pub async fn stop(&mut self, why: &str) {
        let request = Request::new("STOP")
            .and_then(|r| r.word(why))
            .and_then(Request::finish)
            .unwrap_or_else(|_| {
                let mut bare = String::new();
                let _ = bare.push_str("STOP\n");
                bare
            });
        let _ = with_deadline(Instant::now() + Duration::from_secs(1), self.send(&request)).await;
    }
}
