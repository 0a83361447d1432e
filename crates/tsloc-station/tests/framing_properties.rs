//! The framer and the GSI and Sokkia parsers never panic and always make progress on arbitrary
//! bytes, whatever the chunking.

use proptest::prelude::*;
use tsloc_station::framer::{Framed, LineFramer};
use tsloc_station::gsi::{Block, BlockReader, GsiError, GsiErrorKind, blocks};
use tsloc_station::sokkia::parse_set_reply;

/// What a reader reported for one line: the raw words, or the error.
type Seen = (usize, Result<Vec<Vec<u8>>, GsiErrorKind>);

fn seen(r: Result<Block<'_>, GsiError>) -> Seen {
    match r {
        Ok(b) => (
            b.line,
            Ok(b.words()
                .map(|w| {
                    let _ = w.value();
                    w.raw.to_vec()
                })
                .collect()),
        ),
        Err(e) => (e.line, Err(e.kind)),
    }
}

proptest! {
    #[test]
    fn framer_emits_every_line_and_never_grows_past_its_buffer(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut framer = LineFramer::<32>::new();
        let (mut lines, mut overflows) = (0usize, 0usize);
        for &b in &bytes {
            match framer.push(b) {
                Framed::Line(l) => { prop_assert!(l.len() <= 32); lines += 1; }
                Framed::Overflow => overflows += 1,
                Framed::Pending => {}
            }
            prop_assert!(framer.pending().len() <= 32);
        }
        // Every terminator ends a line, except the LF of a CR LF.
        let crlf = bytes.windows(2).filter(|w| w == b"\r\n").count();
        let ends = bytes.iter().filter(|b| **b == b'\r' || **b == b'\n').count() - crlf;
        prop_assert_eq!(lines + overflows, ends);
    }

    #[test]
    fn gsi_readers_agree_and_never_panic(bytes in prop::collection::vec(prop_oneof![any::<u8>(), Just(b' '), Just(b'\r'), Just(b'\n'), Just(b'*'), Just(b'0'), Just(b'+')], 0..400),
                                          chunk in 1usize..40) {
        let whole: Vec<Seen> = blocks(&bytes).map(seen).filter(|(_, r)| *r != Err(GsiErrorKind::NoBlocks)).collect();
        let mut reader = BlockReader::<512>::new();
        let mut streamed = Vec::new();
        let mut sink = |r: Result<Block<'_>, GsiError>| streamed.push(seen(r));
        for c in bytes.chunks(chunk) { reader.consume(c, &mut sink); }
        reader.finish(&mut sink);
        prop_assert_eq!(streamed, whole);
        let _ = parse_set_reply(&bytes);
    }
}
