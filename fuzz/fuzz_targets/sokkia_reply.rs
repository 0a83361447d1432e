//! Sokkia SET reply parser and GSI Online reply parser on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_station::gsi::parse_online_reply;
use tsloc_station::sokkia::parse_set_reply;

fuzz_target!(|data: &[u8]| {
    let _ = parse_set_reply(data);
    let _ = parse_online_reply(data);
});
