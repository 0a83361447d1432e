//! What a UART reads when the two ends of a serial line run at different baud rates: the
//! sender's 8N1 frames (start bit, eight data bits LSB first, stop bit; the line idles high)
//! sampled as a receiver at its own rate samples them: a falling edge starts a frame, each bit
//! is read in the middle of its time, a low stop bit is a framing error, which Linux hands on as
//! a NUL byte (no `IGNPAR`, no `PARMRK`). A pseudo-terminal carries the baud rate both ends set
//! but forces 8 data bits and no parity, so only the baud rate is modelled.

/// The bytes a receiver at `read_baud` makes of `bytes` sent back to back at `sent_baud`.
pub fn resample(bytes: &[u8], sent_baud: u32, read_baud: u32) -> Vec<u8> {
    if sent_baud == read_baud || sent_baud == 0 || read_baud == 0 {
        return bytes.to_vec();
    }
    let bits: Vec<bool> = bytes
        .iter()
        .flat_map(|&b| {
            std::iter::once(false)
                .chain((0..8).map(move |i| (b >> i) & 1 == 1))
                .chain(std::iter::once(true))
        })
        .collect();
    let sent_bit = 1.0 / f64::from(sent_baud);
    let read_bit = 1.0 / f64::from(read_baud);
    let level = |t: f64| -> bool {
        let k = (t / sent_bit).floor();
        if k < 0.0 {
            return true;
        }
        bits.get(k as usize).copied().unwrap_or(true)
    };
    let mut out = Vec::new();
    let mut ready = 0.0f64;
    loop {
        let from = (ready / sent_bit - 1e-9).ceil().max(0.0) as usize;
        let edge = (from..bits.len()).find(|&k| !bits[k] && (k == 0 || bits[k - 1]));
        let Some(k) = edge else {
            break;
        };
        let start = k as f64 * sent_bit;
        if level(start + 0.5 * read_bit) {
            // A glitch shorter than half a bit: no start bit.
            ready = start + 0.5 * read_bit;
            continue;
        }
        let mut byte = 0u8;
        for i in 0..8 {
            if level(start + (1.5 + f64::from(i)) * read_bit) {
                byte |= 1 << i;
            }
        }
        let stop = level(start + 9.5 * read_bit);
        out.push(if stop { byte } else { 0 });
        ready = start + 9.5 * read_bit;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_rate_reads_the_bytes_and_another_reads_garbage() {
        let text = b"%R1Q,5004:\r\n";
        assert_eq!(resample(text, 9600, 9600), text);
        for (sent, read) in [
            (9600, 19_200),
            (19_200, 9600),
            (9600, 1200),
            (1200, 9600),
            (9600, 115_200),
        ] {
            let garbled = resample(text, sent, read);
            assert_ne!(garbled, text, "{sent} -> {read}");
            assert!(
                !garbled.windows(4).any(|w| w == b"5004"),
                "{sent} -> {read}: {garbled:?}"
            );
        }
        // A receiver eight times faster sees more bytes than were sent; one eight times slower
        // fewer.
        assert!(resample(text, 1200, 9600).len() > text.len());
        assert!(resample(text, 9600, 1200).len() < text.len());
    }
}
