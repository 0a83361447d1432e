//! CRC-16/ARC as GeoCOM uses it: reflected polynomial 0xA001, initial value 0, no final XOR.

/// Continues a CRC-16/ARC over `data` from `crc`.
pub const fn crc16_arc_update(mut crc: u16, data: &[u8]) -> u16 {
    let mut i = 0;
    while i < data.len() {
        crc ^= data[i] as u16;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xA001
            } else {
                crc >> 1
            };
            bit += 1;
        }
        i += 1;
    }
    crc
}

/// CRC-16/ARC of `data`.
pub const fn crc16_arc(data: &[u8]) -> u16 {
    crc16_arc_update(0, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_answers_from_the_reference() {
        assert_eq!(crc16_arc(b"123456789"), 0xBB3D);
        assert_eq!(crc16_arc(b"%R1P,0,11:0"), 22896);
        assert_eq!(crc16_arc(b"%R1Q,0,11:"), 28925);
        assert_eq!(crc16_arc(b"%R1Q,5004,1:"), 25439);
        assert_eq!(crc16_arc(b"%R1Q,0,1:"), 47813);
        assert_eq!(crc16_arc_update(crc16_arc(b"%R1P,0,11"), b":0"), 22896);
    }
}
