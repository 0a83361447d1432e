//! Serial line settings ([`SerialSettings`], [`Parity`]), no_std: what a described instrument
//! ships with, what a probe finds and what the host port is opened with.

/// Serial line settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SerialSettings {
    /// Baud rate (default 19200).
    pub baud: u32,
    /// Data bits, 5..=8 (default 8).
    pub data_bits: u8,
    /// Parity (default none).
    pub parity: Parity,
    /// Stop bits, 1 or 2 (default 1).
    pub stop_bits: u8,
}

/// Serial parity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Parity {
    /// None.
    None,
    /// Even.
    Even,
    /// Odd.
    Odd,
}

impl Parity {
    /// Its name in site files and on the command line (`none`, `even`, `odd`).
    pub const fn name(self) -> &'static str {
        match self {
            Parity::None => "none",
            Parity::Even => "even",
            Parity::Odd => "odd",
        }
    }

    /// Its letter in the `8N1` shorthand.
    pub const fn letter(self) -> char {
        match self {
            Parity::None => 'N',
            Parity::Even => 'E',
            Parity::Odd => 'O',
        }
    }
}

/// The baud rates a serial port is set to (the standard ones; total stations use 1200 to
/// 115200).
pub const BAUD_RATES: [u32; 14] = [
    300, 600, 1200, 2400, 4800, 9600, 14_400, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800,
    921_600,
];

impl SerialSettings {
    /// `baud` with 8 data bits, no parity, 1 stop bit.
    pub const fn eight_n_one(baud: u32) -> Self {
        Self {
            baud,
            data_bits: 8,
            parity: Parity::None,
            stop_bits: 1,
        }
    }
}

impl Default for SerialSettings {
    fn default() -> Self {
        Self::eight_n_one(19_200)
    }
}

impl core::fmt::Display for SerialSettings {
    /// `9600 8N1`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} {}{}{}",
            self.baud,
            self.data_bits,
            self.parity.letter(),
            self.stop_bits
        )
    }
}
