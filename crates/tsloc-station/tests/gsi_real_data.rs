//! The real GSI files in fixtures/real/gsi/ decode completely, values checked by hand
//! against the files, at every chunk size through the streaming reader; plus the documented
//! edge cases.

use std::path::PathBuf;

use tsloc_station::gsi::{
    Block, BlockReader, GsiErrorKind, UnitCode, Value, WordError, blocks, parse_word,
};

fn real(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/gsi")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn gon(g: f64) -> f64 {
    g * std::f64::consts::PI / 200.0
}

/// Every word of every block decodes to a value.
fn assert_complete(data: &[u8]) -> Vec<Block<'_>> {
    let all: Vec<Block<'_>> = blocks(data).collect::<Result<_, _>>().expect("no errors");
    for b in &all {
        for w in b.words() {
            assert!(
                w.value().is_some(),
                "line {}: word {:?} left unparsed",
                b.line,
                String::from_utf8_lossy(w.raw)
            );
        }
    }
    all
}

#[test]
fn network_file_decodes_completely() {
    let data = real("geoeasy-network.gsi");
    let all = assert_complete(&data);
    assert_eq!(all.len(), 1422);
    assert!(all.iter().all(|b| b.wide));
    let stations = all
        .iter()
        .filter(|b| b.words().next().is_some_and(|w| w.wi == 41))
        .count();
    assert_eq!(stations, 22);
    // First lines, by hand from the file:
    // *410004+0000000000000021 42....+000000000000BP04 43....+0000000000001538
    let w: Vec<_> = all[0].words().collect();
    assert_eq!((w[0].wi, w[0].block), (41, Some(4)));
    assert_eq!(w[1].value(), Some(Value::Text("BP04")));
    assert_eq!(w[2].value(), Some(Value::Text("1538")));
    // *110015+000000000000BP03 21.322+0000000016901313 22.322+0000000009955914 31..00+0000000000029462
    //  51..1.+00000008+0000000 87..10+0000000000001565 71....+00000000000-----
    let w: Vec<_> = all[1].words().collect();
    assert_eq!(
        (w[0].wi, w[0].block, w[0].value()),
        (11, Some(15), Some(Value::Text("BP03")))
    );
    assert_eq!(w[1].unit(), Some(UnitCode::Gon));
    let Some(Value::Angle(hz)) = w[1].value() else {
        panic!("{:?}", w[1])
    };
    assert!((hz - gon(169.01313)).abs() < 1e-12);
    let Some(Value::Angle(v)) = w[2].value() else {
        panic!()
    };
    assert!((v - gon(99.55914)).abs() < 1e-12);
    assert_eq!(w[3].value(), Some(Value::Length(29.462)));
    assert_eq!(
        w[4].value(),
        Some(Value::PpmPrism {
            ppm: 8,
            prism_mm: 0
        })
    );
    assert_eq!(w[5].value(), Some(Value::Length(1.565)));
    assert_eq!(w[6].value(), Some(Value::Missing));
    // Face II: 700 of the 1 400 observation lines have V > 200 gon.
    let face_two = all
        .iter()
        .flat_map(|b| b.words())
        .filter(|w| {
            w.wi == 22 && matches!(w.value(), Some(Value::Angle(v)) if v > std::f64::consts::PI)
        })
        .count();
    assert_eq!(face_two, 700);
    // Slope distances 12.840–156.217 m.
    let sd: Vec<f64> = all
        .iter()
        .flat_map(|b| b.words())
        .filter_map(|w| match (w.wi, w.value()) {
            (31, Some(Value::Length(d))) => Some(d),
            _ => None,
        })
        .collect();
    assert_eq!(sd.len(), 1400);
    let (min, max) = sd
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), d| (a.min(*d), b.max(*d)));
    assert_eq!((min, max), (12.84, 156.217));
}

#[test]
fn coordinate_file_decodes_completely() {
    let data = real("geoeasy-coords.gsi");
    let all = assert_complete(&data);
    assert_eq!(all.len(), 48);
    // *110001+0000000000009001 81..10+0000000698460332 82..10+0000000173419641 83..10-0000000000000092
    let w: Vec<_> = all[0].words().collect();
    assert_eq!(w[0].value(), Some(Value::Text("9001")));
    assert_eq!(w[1].value(), Some(Value::Length(698460.332)));
    assert_eq!(w[2].value(), Some(Value::Length(173419.641)));
    assert_eq!(w[3].value(), Some(Value::Length(-0.092)));
    let missing = all
        .iter()
        .flat_map(|b| b.words())
        .filter(|w| w.wi == 83 && w.value() == Some(Value::Missing))
        .count();
    assert_eq!(missing, 3);
}

#[test]
fn streaming_reader_gives_the_same_blocks_at_every_chunk_size() {
    for name in ["geoeasy-network.gsi", "geoeasy-coords.gsi"] {
        let data = real(name);
        let expected: Vec<(usize, Vec<u8>)> = blocks(&data)
            .map(|b| b.unwrap())
            .map(|b| (b.line, b.words().flat_map(|w| w.raw.to_vec()).collect()))
            .collect();
        for chunk in [1usize, 2, 3, 7, 16, 63, 64, 4096] {
            let mut reader = BlockReader::<256>::new();
            let mut got = Vec::new();
            let mut sink = |r: Result<Block<'_>, _>| {
                let b = r.unwrap();
                got.push((
                    b.line,
                    b.words().flat_map(|w| w.raw.to_vec()).collect::<Vec<u8>>(),
                ));
            };
            for c in data.chunks(chunk) {
                reader.consume(c, &mut sink);
            }
            reader.finish(&mut sink);
            assert_eq!(got, expected, "{name} at chunk size {chunk}");
        }
    }
}

#[test]
fn documented_edge_cases() {
    // CR-only line ends, GSI-8 and GSI-16 mixed, a block number of 1000 and more, no trailing blank,
    // a blank line, a sexagesimal angle and a zero distance.
    let input = b"110017+0000A017 21.322+21537250 22.322+09812060 31..00+00045231 87..10+00001800 \r\r\
*111000+00000000000000S1 21.024+0000000012030150 22.024+0000000008959400 31...0+0000000000000000 88...0+0000000000001550\r\
411234+00000021";
    let all: Vec<Block<'_>> = blocks(input).collect::<Result<_, _>>().unwrap();
    assert_eq!(all.len(), 3);
    assert_eq!(all.iter().map(|b| b.line).collect::<Vec<_>>(), [1, 3, 4]);
    let w: Vec<_> = all[0].words().collect();
    assert!(!all[0].wide);
    assert_eq!(
        (w[0].wi, w[0].block, w[0].value()),
        (11, Some(17), Some(Value::Text("A017")))
    );
    let Some(Value::Angle(hz)) = w[1].value() else {
        panic!()
    };
    assert!((hz - gon(215.37250)).abs() < 1e-12);
    assert_eq!(w[3].value(), Some(Value::Length(45.231)));
    assert_eq!(w[4].value(), Some(Value::Length(1.8)));
    let w: Vec<_> = all[1].words().collect();
    assert_eq!((w[0].wi, w[0].block), (11, Some(1000)));
    let Some(Value::Angle(hz)) = w[1].value() else {
        panic!()
    };
    let expected = (120.0 + 30.0 / 60.0 + 15.0 / 3600.0_f64).to_radians();
    assert!((hz - expected).abs() < 1e-12, "{hz} vs {expected}");
    assert_eq!(w[3].value(), Some(Value::Length(0.0)));
    assert_eq!(w[4].value(), Some(Value::Length(1.55)));
    assert_eq!(
        all[2].words().next().map(|w| (w.wi, w.block)),
        Some((41, Some(1234)))
    );
    // Three-digit word index.
    let w = parse_word(b"531..6+00009870", false).unwrap();
    assert_eq!(w.wi, 531);
}

#[test]
fn malformed_input_says_where() {
    let err = blocks(b"*110001+0000000000009001 81..10+069846\r\n")
        .next()
        .unwrap()
        .unwrap_err();
    assert_eq!(
        (err.kind, err.line, err.column),
        (GsiErrorKind::Word(WordError::Length), 1, 25)
    );
    let err = blocks(b"\n\nx1..10+00000001")
        .find_map(Result::err)
        .unwrap();
    assert_eq!(
        (err.kind, err.line, err.column),
        (GsiErrorKind::Word(WordError::WordIndex), 3, 0)
    );
    let err = blocks(b"81..10*00000001").find_map(Result::err).unwrap();
    assert_eq!(err.kind, GsiErrorKind::Word(WordError::Sign));
    assert!(blocks(b"\r\n \r\n").next().is_none());
    let mut reader = BlockReader::<32>::new();
    let mut kinds = Vec::new();
    reader.consume(
        b"*110001+0000000000009001 81..10+0000000698460332\r\n110002+0000A017\r\n",
        |r| kinds.push(r.map(|b| b.line).map_err(|e| e.kind)),
    );
    assert_eq!(kinds, [Err(GsiErrorKind::LineTooLong), Ok(2)]);
}
