//! The line protocols' replies on arbitrary bytes: Sokkia SET, GSI Online, a Topcon GTS record
//! and the Topcon measurement exchange fed the bytes as its replies, and a description file.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_station::described::{Measurement, parse_record, topcon_gts};
use tsloc_station::gsi::parse_online_reply;
use tsloc_station::host::parse_description;
use tsloc_station::link::LineOperation;
use tsloc_station::sokkia::parse_set_reply;

fuzz_target!(|data: &[u8]| {
    let _ = parse_set_reply(data);
    let _ = parse_online_reply(data);
    let topcon = topcon_gts();
    let _ = parse_record(&topcon, data);
    // Every ETX-separated piece as the next reply of a measurement.
    let mut op = Measurement::new(&topcon);
    let mut out = [0u8; 128];
    let mut replies = data.split(|b| *b == 0x03);
    while let Ok(Some(_)) = op.next_request(&mut out) {
        if !op.awaits_reply() {
            continue;
        }
        match replies.next() {
            Some(reply) if op.accept(reply).is_ok() => {}
            Some(_) => break,
            None if op.timed_out() => {}
            None => break,
        }
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse_description(text);
    }
});
