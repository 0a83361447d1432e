//! RTDE controller replies and data packages (the client's decoder), on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_robot::rtde::{Reply, decode_reply, read_values};
use tsloc_robot::ur::recipe::{OUTPUT_TYPES, UrSample};

fuzz_target!(|data: &[u8]| {
    let mut rest = data;
    while let Ok((reply, tail)) = decode_reply(rest) {
        if let Reply::Data { values, .. } = reply {
            let _ = UrSample::decode(OUTPUT_TYPES, values);
            let _ = read_values("DOUBLE,VECTOR6D,UINT8,BOOL,VECTOR6INT32", values, |_, _| {});
        }
        rest = tail;
    }
});
