//! The ASCII instruments the virtual station can be, over a byte stream: Sokkia SET
//! ([`SokkiaDevice`]) and Topcon GTS ([`TopconDevice`]), each written from the public sources
//! (reference §6.1, §6.2: edm-arch's drivers and checksum test, shootpoints-web-api's GTS-300
//! module, a survey app's recorded GTS-602 replies), not from tsloc's drivers; and the line
//! dialects (GeoCOM, GSI Online) as a byte device ([`LineDevice`]).

use tsloc_solver::PolarObservation;

use crate::station::VirtualStation;

/// A device that reads bytes and answers bytes.
pub trait ByteDevice: Send {
    /// Takes `input`; what the device sends goes to `send` the moment it is sent (an
    /// acknowledgement before the measurement it starts, the record after it).
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8]));

    /// Whether the device has closed its end of the line (the server stops and the client's
    /// reads fail).
    fn closes(&self) -> bool {
        false
    }

    /// Everything the device sends after `input`, collected (for tests).
    fn answer_to(&mut self, input: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        self.feed(input, &mut |bytes| out.extend_from_slice(bytes));
        out
    }
}

impl ByteDevice for Box<dyn ByteDevice> {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        (**self).feed(input, send);
    }

    fn closes(&self) -> bool {
        (**self).closes()
    }
}

/// Longest request line a line device keeps while waiting for its line end, bytes.
pub const MAX_REQUEST_LINE: usize = 4096;

/// A line protocol as a byte device: every line (LF-terminated) answered by `answer`.
pub struct LineDevice<F> {
    answer: F,
    line: Vec<u8>,
}

impl<F: FnMut(&[u8]) -> Option<Vec<u8>> + Send> LineDevice<F> {
    /// Answers every line with `answer` (nothing for `None`).
    pub fn new(answer: F) -> Self {
        Self {
            answer,
            line: Vec::new(),
        }
    }
}

impl<F: FnMut(&[u8]) -> Option<Vec<u8>> + Send> ByteDevice for LineDevice<F> {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        for &byte in input {
            self.line.push(byte);
            if byte == b'\n' {
                if let Some(reply) = (self.answer)(&self.line) {
                    send(&reply);
                }
                self.line.clear();
            } else if self.line.len() > MAX_REQUEST_LINE {
                // A request longer than any instrument takes is dropped, not kept growing.
                self.line.clear();
            }
        }
    }
}

/// An angle as `dddmmss`, rounded to the second.
fn dms(radians: f64) -> String {
    let seconds = (radians.to_degrees().rem_euclid(360.0) * 3600.0).round() as u64 % (360 * 3600);
    format!(
        "{:03}{:02}{:02}",
        seconds / 3600,
        (seconds / 60) % 60,
        seconds % 60
    )
}

/// A Sokkia SET: every DC1 (0x11) is a measurement of the prism nearest where the telescope
/// points, answered `<SD mm> <V dddmmss> <Hz dddmmss>[ <ck>]` CR LF, the checksum (the byte
/// sum of everything before it, blank included, mod 256, two hex digits) when its checksum
/// output is on; with no prism there, `E` in the angle fields. Every other byte is ignored.
pub struct SokkiaDevice {
    station: VirtualStation,
    checksum: bool,
}

impl SokkiaDevice {
    /// A SET with its checksum output on (`checksum`) or off.
    pub fn new(station: VirtualStation, checksum: bool) -> Self {
        Self { station, checksum }
    }

    fn reply(&mut self) -> Vec<u8> {
        self.station.answered += 1;
        let mut text = match self.station.measure_where_pointed() {
            Some(o) => format!(
                "{:07} {} {} ",
                (o.sd * 1000.0).round() as u64,
                dms(o.v),
                dms(o.hz)
            ),
            None => "0000000 E E ".to_string(),
        };
        if self.checksum {
            let sum = text.bytes().fold(0u8, |a, b| a.wrapping_add(b));
            text.push_str(&format!("{sum:02X}"));
        } else {
            text.pop();
        }
        text.push_str("\r\n");
        text.into_bytes()
    }
}

impl ByteDevice for SokkiaDevice {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        for _ in input.iter().filter(|b| **b == 0x11) {
            send(&self.reply());
        }
    }
}

/// ETX, which ends every Topcon message.
const ETX: u8 = 0x03;
/// The Topcon acknowledgement, `ACK 006 ETX` (006 is the XOR of ACK).
const TOPCON_ACK: &[u8] = b"\x06006\x03";

/// What a Topcon GTS outputs on a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopconMode {
    /// Slope distance and angles (`Z34`): the `?` record.
    Slope,
    /// Coordinates (`Z64`): the `/` record.
    Coordinates,
    /// Angles only (`Z12`, `Z10`): the `<` record.
    Angles,
}

/// A Topcon GTS (GTS-300 series): messages end in ETX (CR LF after it is ignored); a command
/// carries its BCC (the XOR of its characters as three decimal digits) and is acknowledged with
/// `ACK 006 ETX` — one with a wrong BCC, or one this model does not know, gets no answer (no
/// refusal code is documented), and so does every command while a record waits for the host's
/// acknowledgement. `Z34`, `Z64`, `Z12` and `Z10` set the output mode, `C`
/// measures: the acknowledgement, then the record of the mode with its BCC, which the host
/// acknowledges. The slope record is `?+SSSSSSSSm VVVVVVV +HHHHHHH d +DDDDDDDD t60+00+00 BCC`
/// (two independent recorded examples agree on that layout, `t60+00+00` included); the
/// coordinate record `/` N E Z (sign and 10 digits of 0.1 mm each) `m` BCC after shootpoints;
/// the angle record (`<` V `+` Hz `d` BCC) is inferred from one example, its five unexplained
/// characters left out. It starts in slope mode.
pub struct TopconDevice {
    station: VirtualStation,
    frame: Vec<u8>,
    mode: TopconMode,
    /// Records sent that the host has not acknowledged yet.
    pub unacknowledged: u32,
}

impl TopconDevice {
    /// A GTS in slope mode.
    pub fn new(station: VirtualStation) -> Self {
        Self {
            station,
            frame: Vec::new(),
            mode: TopconMode::Slope,
            unacknowledged: 0,
        }
    }

    /// The output mode.
    pub fn mode(&self) -> TopconMode {
        self.mode
    }

    fn record(&mut self, o: Option<PolarObservation>) -> Vec<u8> {
        let signed = |value: f64, digits: usize| {
            let sign = if value < 0.0 { '-' } else { '+' };
            format!("{sign}{:0digits$}", value.abs().round() as u64)
        };
        let mut text = match (self.mode, o) {
            (TopconMode::Slope, Some(o)) => format!(
                "?{}m{}+{}d{}t60+00+00",
                signed(o.sd * 1000.0, 8),
                dms(o.v),
                dms(o.hz),
                signed(o.sd * o.v.sin() * 1000.0, 8)
            ),
            (TopconMode::Coordinates, Some(o)) => {
                let hd = o.sd * o.v.sin();
                format!(
                    "/{}{}{}m",
                    signed(hd * o.hz.cos() * 1e4, 10),
                    signed(hd * o.hz.sin() * 1e4, 10),
                    signed(o.sd * o.v.cos() * 1e4, 10)
                )
            }
            (TopconMode::Angles, Some(o)) => format!("<{}+{}d", dms(o.v), dms(o.hz)),
            // No prism where the telescope points: no distance. The sources show no error
            // record, so the instrument answers nothing after its acknowledgement.
            (_, None) => return Vec::new(),
        };
        let bcc = text.bytes().fold(0u8, |a, b| a ^ b);
        text.push_str(&format!("{bcc:03}"));
        self.unacknowledged += 1;
        let mut bytes = text.into_bytes();
        bytes.push(ETX);
        bytes
    }

    /// Answers one message (without its ETX).
    fn answer(&mut self, message: &[u8], send: &mut dyn FnMut(&[u8])) {
        if message == &TOPCON_ACK[..4] {
            self.unacknowledged = self.unacknowledged.saturating_sub(1);
            return;
        }
        let Some(split) = message.len().checked_sub(3) else {
            return;
        };
        let (command, bcc) = message.split_at(split);
        let computed = command.iter().fold(0u8, |a, b| a ^ b);
        if bcc != format!("{computed:03}").as_bytes() {
            return;
        }
        if self.unacknowledged > 0 {
            // The host must acknowledge every record (reference §6.1): until it has, this
            // model takes no new command (what a real GTS does then is not documented).
            return;
        }
        self.station.answered += 1;
        let mode = match command {
            b"Z34" => TopconMode::Slope,
            b"Z64" => TopconMode::Coordinates,
            b"Z12" | b"Z10" => TopconMode::Angles,
            b"C" => {
                // The acknowledgement first, the record once measured.
                send(TOPCON_ACK);
                let o = self.station.measure_where_pointed();
                let record = self.record(o);
                if !record.is_empty() {
                    send(&record);
                }
                return;
            }
            _ => return,
        };
        self.mode = mode;
        send(TOPCON_ACK);
    }
}

impl ByteDevice for TopconDevice {
    fn feed(&mut self, input: &[u8], send: &mut dyn FnMut(&[u8])) {
        for &byte in input {
            match byte {
                ETX => {
                    let message = std::mem::take(&mut self.frame);
                    self.answer(&message, send);
                }
                b'\r' | b'\n' if self.frame.is_empty() => {}
                _ if self.frame.len() >= MAX_REQUEST_LINE => self.frame.clear(),
                _ => self.frame.push(byte),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::one_prism_station;

    #[test]
    fn a_sokkia_measurement_as_the_sources_show_it() {
        let mut set = SokkiaDevice::new(one_prism_station(), true);
        let reply = String::from_utf8(set.answer_to(b"\x11")).unwrap();
        // The prism is 10 m along +y: Hz 0, V 90°, about 10 000 mm (with the instrument's noise).
        let fields: Vec<&str> = reply.trim_end().split(' ').collect();
        assert_eq!(fields.len(), 4, "{reply:?}");
        let sd: u64 = fields[0].parse().unwrap();
        assert!((9_990..=10_010).contains(&sd), "{reply:?}");
        let text = &reply[..reply.rfind(' ').unwrap() + 1];
        let sum = text.bytes().fold(0u8, |a, b| a.wrapping_add(b));
        assert_eq!(fields[3], format!("{sum:02X}"));
        let mut off = SokkiaDevice::new(one_prism_station(), false);
        let reply = String::from_utf8(off.answer_to(b"\x11\r\n")).unwrap();
        assert_eq!(reply.trim_end().split(' ').count(), 3, "{reply:?}");
        assert!(off.answer_to(b"abc\r\n").is_empty());
    }

    #[test]
    fn a_topcon_measurement_as_the_sources_show_it() {
        let mut gts = TopconDevice::new(one_prism_station());
        assert_eq!(gts.answer_to(b"Z34093\x03\r\n"), TOPCON_ACK);
        let reply = gts.answer_to(b"C067\x03");
        assert!(reply.starts_with(TOPCON_ACK));
        let record = &reply[TOPCON_ACK.len()..reply.len() - 1];
        let text = std::str::from_utf8(record).unwrap();
        assert_eq!(&text[..2], "?+");
        assert_eq!(&text[10..11], "m");
        assert_eq!(&text[26..27], "d");
        assert_eq!(&text[36..45], "t60+00+00");
        let bcc = record[..record.len() - 3].iter().fold(0u8, |a, b| a ^ b);
        assert_eq!(&text[text.len() - 3..], format!("{bcc:03}"));
        assert_eq!(gts.unacknowledged, 1);
        // Until the host acknowledges the record, no command is taken.
        assert!(gts.answer_to(b"Z34093\x03").is_empty());
        assert!(gts.answer_to(b"\x06006\x03").is_empty());
        assert_eq!(gts.unacknowledged, 0);
        // A wrong BCC and an unknown command get no answer.
        assert!(gts.answer_to(b"C068\x03").is_empty());
        assert!(gts.answer_to(b"Q081\x03").is_empty());
        // Coordinate mode.
        assert_eq!(gts.answer_to(b"Z64088\x03"), TOPCON_ACK);
        let reply = gts.answer_to(b"C067\x03");
        assert_eq!(reply[TOPCON_ACK.len()], b'/');
        assert_eq!(gts.mode(), TopconMode::Coordinates);
    }
}
