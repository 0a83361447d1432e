//! GSI whole-buffer and streaming readers, word decoding, on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tsloc_station::gsi::{BlockReader, blocks};

fuzz_target!(|data: &[u8]| {
    for block in blocks(data).flatten() {
        for word in block.words() {
            let _ = word.value();
        }
    }
    let mut reader = BlockReader::<512>::new();
    let split = data.first().map_or(1, |b| usize::from(*b % 64) + 1);
    for chunk in data.chunks(split) {
        reader.consume(chunk, |r| {
            if let Ok(b) = r {
                for w in b.words() {
                    let _ = w.value();
                }
            }
        });
    }
    reader.finish(|_| {});
});
