//! Finding an instrument's protocol and serial settings by itself, sans-IO: each
//! [`ProbeProtocol`] says which settings to try, what harmless query to send (one that changes
//! nothing on the instrument and moves nothing), how its answer is framed and whether an answer
//! is that protocol's ([`ProbeProtocol::recognise`]). The host loop is
//! `tsloc_station::host::probe` (feature `std`).
//!
//! The queries: GeoCOM `CSV_GetInstrumentName` (5004) after a line feed that clears the
//! instrument's input; GSI Online `GET/I/WI13` (the instrument's name); a described instrument
//! its measurement command (Topcon GTS `C067` after an ETX that ends whatever the instrument
//! holds; Sokkia SET a DC1): a measurement changes no setting and turns nothing, and the probe
//! takes its record and acknowledges it as the driver would.

use tsloc_time::Duration;

use crate::described::Description;
use crate::framer::Terminator;
use crate::geocom::parse_reply;
use crate::gsi::{OnlineReply, Value, parse_online_reply};
use crate::serial::SerialSettings;

/// Longest probe query, bytes.
pub const MAX_QUERY: usize = 32;

/// The baud rates tried for GeoCOM (8N1), most common first (reference §2.6).
pub const GEOCOM_BAUDS: [u32; 7] = [19_200, 9600, 115_200, 38_400, 57_600, 4800, 2400];
/// The baud rates tried for GSI Online (8N1).
pub const GSI_BAUDS: [u32; 6] = [19_200, 9600, 115_200, 38_400, 4800, 2400];
/// The baud rates tried for a described instrument beside its own setting, at its data bits
/// and parity.
pub const DESCRIBED_BAUDS: [u32; 6] = [9600, 1200, 2400, 4800, 19_200, 38_400];

/// How long a GeoCOM or GSI Online answer may take.
pub const QUICK_ANSWER: Duration = Duration::from_millis(400);
/// How long an acknowledgement may take.
pub const ACK_ANSWER: Duration = Duration::from_millis(600);
/// How long a measurement's record may take when it is the answer (no acknowledgement).
pub const RECORD_ANSWER: Duration = Duration::from_millis(3_500);

/// A protocol the probe looks for (a handful, built once: the description's size is no
/// concern).
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum ProbeProtocol {
    /// Leica GeoCOM.
    Geocom,
    /// Leica GSI Online.
    Gsi,
    /// A described instrument (Sokkia SET, Topcon GTS, a description file's).
    Described(Description),
}

/// What an answer to a probe's query was.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recognised {
    /// The protocol, with the instrument's name where the protocol tells it.
    Found(Option<heapless::String<48>>),
    /// Not this protocol's answer.
    Foreign,
}

impl ProbeProtocol {
    /// The protocol's name as `tsloc station --protocol` takes it (`geocom`, `gsi`), or the
    /// description's name.
    pub fn name(&self) -> &str {
        match self {
            ProbeProtocol::Geocom => "geocom",
            ProbeProtocol::Gsi => "gsi",
            ProbeProtocol::Described(d) => &d.name,
        }
    }

    /// Whether the protocol's answer to the query carries the instrument's name.
    pub fn tells_name(&self) -> bool {
        matches!(self, ProbeProtocol::Geocom | ProbeProtocol::Gsi)
    }

    /// The settings tried, in order.
    pub fn settings(&self) -> heapless::Vec<SerialSettings, 8> {
        let mut out = heapless::Vec::new();
        match self {
            ProbeProtocol::Geocom => {
                for baud in GEOCOM_BAUDS {
                    let _ = out.push(SerialSettings::eight_n_one(baud));
                }
            }
            ProbeProtocol::Gsi => {
                for baud in GSI_BAUDS {
                    let _ = out.push(SerialSettings::eight_n_one(baud));
                }
            }
            ProbeProtocol::Described(d) => {
                let _ = out.push(d.serial);
                for baud in DESCRIBED_BAUDS.into_iter().filter(|b| *b != d.serial.baud) {
                    let _ = out.push(SerialSettings { baud, ..d.serial });
                }
            }
        }
        out
    }

    /// What ends the answer.
    pub fn terminator(&self) -> Terminator {
        match self {
            ProbeProtocol::Geocom | ProbeProtocol::Gsi => Terminator::LineEnd,
            ProbeProtocol::Described(d) => d.framing.terminator,
        }
    }

    /// How long the answer may take.
    pub fn answer_time(&self) -> Duration {
        match self {
            ProbeProtocol::Geocom | ProbeProtocol::Gsi => QUICK_ANSWER,
            ProbeProtocol::Described(d) if d.framing.ack.is_some() => ACK_ANSWER,
            ProbeProtocol::Described(_) => RECORD_ANSWER,
        }
    }

    /// The query.
    pub fn query(&self) -> heapless::Vec<u8, MAX_QUERY> {
        let mut out: heapless::Vec<u8, MAX_QUERY> = heapless::Vec::new();
        match self {
            ProbeProtocol::Geocom => {
                let _ = out.extend_from_slice(b"\n%R1Q,5004:\r\n");
            }
            ProbeProtocol::Gsi => {
                let _ = out.extend_from_slice(b"GET/I/WI13\r\n");
            }
            ProbeProtocol::Described(d) => {
                if let Terminator::Byte(end) = d.framing.terminator {
                    let _ = out.push(end);
                }
                if let Some(command) = d.measure.commands.last() {
                    // At most 16 bytes, a 3-digit checksum and an 8-byte end: it fits.
                    let _ = d.encode_command(command, &mut out);
                }
            }
        }
        out
    }

    /// Whether `frame` (one answer without its terminator) is this protocol's.
    pub fn recognise(&self, frame: &[u8]) -> Recognised {
        match self {
            ProbeProtocol::Geocom => match parse_reply(frame) {
                Ok(reply) => {
                    let mut buf = [0u8; 96];
                    let name = reply
                        .param(0)
                        .ok()
                        .and_then(|p| p.string(&mut buf).ok().map(truncated));
                    Recognised::Found(name)
                }
                Err(_) => Recognised::Foreign,
            },
            ProbeProtocol::Gsi => match parse_online_reply(frame) {
                Ok(OnlineReply::Data(block)) => {
                    let name = block
                        .words()
                        .find(|w| w.wi == 13)
                        .and_then(|w| match w.value() {
                            Some(Value::Text(t)) => Some(truncated(t)),
                            _ => None,
                        });
                    Recognised::Found(name)
                }
                Ok(_) => Recognised::Found(None),
                Err(_) => Recognised::Foreign,
            },
            ProbeProtocol::Described(d) => {
                let answered = match &d.framing.ack {
                    Some(ack) => frame == ack.as_slice(),
                    None => matches!(
                        crate::described::parse_record(d, frame),
                        Ok(_) | Err(crate::described::RecordError::InstrumentError)
                    ),
                };
                if answered {
                    Recognised::Found(None)
                } else {
                    Recognised::Foreign
                }
            }
        }
    }
}

fn truncated(text: &str) -> heapless::String<48> {
    let mut name = heapless::String::new();
    for ch in text.chars() {
        if name.push(ch).is_err() {
            break;
        }
    }
    name
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::described::RequestFraming;
    use crate::described::{sokkia_set, topcon_gts};

    #[test]
    fn queries_and_answers() {
        let topcon = ProbeProtocol::Described(topcon_gts());
        assert_eq!(topcon.query().as_slice(), b"\x03C067\x03");
        assert_eq!(topcon.recognise(b"\x06006"), Recognised::Found(None));
        assert_eq!(topcon.recognise(b"\x06007"), Recognised::Foreign);
        assert_eq!(topcon.settings()[0].baud, 1200);
        let sokkia = ProbeProtocol::Described(sokkia_set(RequestFraming::BareDc1));
        assert_eq!(sokkia.query().as_slice(), b"\x11");
        assert_eq!(
            sokkia.recognise(b"0002624 0941455 0244103 88"),
            Recognised::Found(None)
        );
        assert_eq!(sokkia.recognise(b"0002624 E E"), Recognised::Found(None));
        assert_eq!(sokkia.recognise(b"%R1P,0,0:0"), Recognised::Foreign);
        let geocom = ProbeProtocol::Geocom;
        assert_eq!(
            geocom.recognise(b"%R1P,0,0:0,\"TS16 1\\\" R500\""),
            Recognised::Found(Some(truncated("TS16 1\" R500")))
        );
        assert_eq!(
            geocom.recognise(b"0002624 0941455 0244103 88"),
            Recognised::Foreign
        );
        assert_eq!(
            ProbeProtocol::Gsi.recognise(b"@E127"),
            Recognised::Found(None)
        );
        assert_eq!(
            ProbeProtocol::Gsi.recognise(b"%R1P,0,0:0"),
            Recognised::Foreign
        );
    }
}
