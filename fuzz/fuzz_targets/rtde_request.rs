//! RTDE client requests (the simulated controller's decoder), on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_robot::rtde::decode_request;

fuzz_target!(|data: &[u8]| {
    for protocol in [1, 2] {
        let mut rest = data;
        while let Ok((_, tail)) = decode_request(rest, protocol) {
            rest = tail;
        }
    }
});
