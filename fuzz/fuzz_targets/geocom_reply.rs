//! GeoCOM reply parser and every parameter accessor on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_station::geocom::parse_reply;

fuzz_target!(|data: &[u8]| {
    if let Ok(reply) = parse_reply(data) {
        let mut buf = [0u8; 256];
        for token in reply.tokens().take(4096).flatten() {
            let _ = (token.long(), token.double(), token.bool(), token.byte(), token.string(&mut buf));
        }
    }
});
