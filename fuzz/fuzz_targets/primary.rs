//! The UR primary interface: packet splitting, ROBOT_STATE and ROBOT_MESSAGE, on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_robot::primary::{decode_robot_message, decode_robot_state, split_packet};

fuzz_target!(|data: &[u8]| {
    let _ = decode_robot_state(data);
    let _ = decode_robot_message(data);
    let mut rest = data;
    while let Ok(Some((packet, tail))) = split_packet(rest) {
        let _ = decode_robot_state(packet);
        let _ = decode_robot_message(packet);
        rest = tail;
    }
});
