//! GeoCOM request parser (the simulator's side) on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_station::geocom::parse_request;

fuzz_target!(|data: &[u8]| {
    if let Ok(request) = parse_request(data) {
        for token in request.tokens().take(4096).flatten() {
            let _ = (token.long(), token.double());
        }
    }
});
