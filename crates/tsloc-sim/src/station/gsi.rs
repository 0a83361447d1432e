//! The virtual station's GSI Online dialect: the instrument's name and serial, a measurement of
//! the prism nearest where the telescope points, `@E` for anything else.

use crate::station::instrument::VirtualStation;

impl VirtualStation {
    /// The GSI Online reply (with CR LF) to one command line: `GET/I/WI13` (name), `GET/I/WI12`
    /// (serial), `GET/M/WI21/WI22/WI31` (measure the prism nearest the telescope's direction,
    /// within 1°), `c` (clear); `@E` codes for anything else (a line of garbage, bytes that are
    /// not text among them, is an unknown command too).
    pub fn answer_gsi(&mut self, line: &[u8]) -> Option<String> {
        use tsloc_station::gsi::{UnitCode, WordSpec, WordValue, write_block};
        let lossy = String::from_utf8_lossy(line);
        let text = lossy.trim();
        if text.is_empty() {
            return None;
        }
        self.answered += 1;
        let mut buf = [0u8; 256];
        let one = |wi: u16, value: WordValue<'_>, buf: &mut [u8]| {
            let words = [WordSpec {
                wi,
                block: None,
                flags: *b"..",
                value,
            }];
            write_block(&words, true, buf).ok()
        };
        let n = match text {
            "c" => return Some("?\r\n".into()),
            "GET/I/WI13" => one(13, WordValue::Text("VIRTUAL"), &mut buf),
            "GET/I/WI12" => one(12, WordValue::Text("4711"), &mut buf),
            "GET/M/WI21/WI22/WI31" => {
                let Some(o) = self.measure_where_pointed() else {
                    return Some("@W127\r\n".into());
                };
                let words = [
                    WordSpec {
                        wi: 21,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Angle {
                            radians: o.hz,
                            unit: UnitCode::Gon,
                        },
                    },
                    WordSpec {
                        wi: 22,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Angle {
                            radians: o.v,
                            unit: UnitCode::Gon,
                        },
                    },
                    WordSpec {
                        wi: 31,
                        block: None,
                        flags: *b"..",
                        value: WordValue::Length {
                            metres: o.sd,
                            unit: UnitCode::MetreMm,
                        },
                    },
                ];
                write_block(&words, true, &mut buf).ok()
            }
            _ => return Some("@E127\r\n".into()),
        }?;
        String::from_utf8(buf.get(..n)?.to_vec()).ok()
    }
}
