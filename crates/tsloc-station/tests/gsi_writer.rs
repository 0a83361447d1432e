//! The GSI writer: known answers against the real file's layout, and write-then-read round
//! trips for every unit code in GSI-8 and GSI-16.

use proptest::prelude::*;
use tsloc_station::gsi::{UnitCode, Value, WordSpec, WordValue, WriteError, blocks, write_block};

fn gon(g: f64) -> f64 {
    g * std::f64::consts::PI / 200.0
}

#[test]
fn writes_the_layout_of_the_real_file() {
    let words = [
        WordSpec {
            wi: 11,
            block: Some(15),
            flags: *b"..",
            value: WordValue::Text("BP03"),
        },
        WordSpec {
            wi: 21,
            block: None,
            flags: *b"32",
            value: WordValue::Angle {
                radians: gon(169.01313),
                unit: UnitCode::Gon,
            },
        },
        WordSpec {
            wi: 22,
            block: None,
            flags: *b"32",
            value: WordValue::Angle {
                radians: gon(99.55914),
                unit: UnitCode::Gon,
            },
        },
        WordSpec {
            wi: 31,
            block: None,
            flags: *b".0",
            value: WordValue::Length {
                metres: 29.462,
                unit: UnitCode::MetreMm,
            },
        },
        WordSpec {
            wi: 87,
            block: None,
            flags: *b".1",
            value: WordValue::Length {
                metres: 1.565,
                unit: UnitCode::MetreMm,
            },
        },
        WordSpec {
            wi: 71,
            block: None,
            flags: *b"..",
            value: WordValue::Missing,
        },
    ];
    let mut buf = [0u8; 256];
    let n = write_block(&words, true, &mut buf).unwrap();
    assert_eq!(
        std::str::from_utf8(&buf[..n]).unwrap(),
        "*110015+000000000000BP03 21.322+0000000016901313 22.322+0000000009955914 31..00+0000000000029462 87..10+0000000000001565 71....+00000000000----- \r\n"
    );
    // GSI-8, three-digit index, sexagesimal.
    let words = [
        WordSpec {
            wi: 41,
            block: Some(1234),
            flags: *b"..",
            value: WordValue::Text("21"),
        },
        WordSpec {
            wi: 21,
            block: None,
            flags: *b"02",
            value: WordValue::Angle {
                radians: (120.0 + 30.0 / 60.0 + 15.0 / 3600.0_f64).to_radians(),
                unit: UnitCode::Sexagesimal,
            },
        },
        WordSpec {
            wi: 531,
            block: None,
            flags: *b"..",
            value: WordValue::Length {
                metres: 0.987,
                unit: UnitCode::MetreTenthMm,
            },
        },
    ];
    let n = write_block(&words, false, &mut buf).unwrap();
    assert_eq!(
        std::str::from_utf8(&buf[..n]).unwrap(),
        "411234+00000021 21.024+12030150 531..6+00009870 \r\n"
    );
}

#[test]
fn values_that_do_not_fit_are_errors() {
    let mut buf = [0u8; 64];
    let too_long = [WordSpec {
        wi: 31,
        block: None,
        flags: *b"..",
        value: WordValue::Length {
            metres: 1e6,
            unit: UnitCode::MetreMm,
        },
    }];
    assert_eq!(
        write_block(&too_long, false, &mut buf),
        Err(WriteError::BadValue { word: 0 })
    );
    let nan = [WordSpec {
        wi: 21,
        block: None,
        flags: *b"..",
        value: WordValue::Angle {
            radians: f64::NAN,
            unit: UnitCode::Gon,
        },
    }];
    assert_eq!(
        write_block(&nan, true, &mut buf),
        Err(WriteError::BadValue { word: 0 })
    );
    let wrong_unit = [WordSpec {
        wi: 21,
        block: None,
        flags: *b"..",
        value: WordValue::Angle {
            radians: 1.0,
            unit: UnitCode::MetreMm,
        },
    }];
    assert_eq!(
        write_block(&wrong_unit, true, &mut buf),
        Err(WriteError::BadValue { word: 0 })
    );
    let long_text = [WordSpec {
        wi: 11,
        block: Some(1),
        flags: *b"..",
        value: WordValue::Text("TOOLONGID"),
    }];
    assert_eq!(
        write_block(&long_text, false, &mut buf),
        Err(WriteError::BadValue { word: 0 })
    );
    let bad_wi = [WordSpec {
        wi: 1000,
        block: None,
        flags: *b"..",
        value: WordValue::Missing,
    }];
    assert_eq!(
        write_block(&bad_wi, true, &mut buf),
        Err(WriteError::BadIndex { word: 0 })
    );
    let mut tiny = [0u8; 10];
    let ok = [WordSpec {
        wi: 87,
        block: None,
        flags: *b"..",
        value: WordValue::Length {
            metres: 1.0,
            unit: UnitCode::MetreMm,
        },
    }];
    assert_eq!(
        write_block(&ok, true, &mut tiny),
        Err(WriteError::BufferTooSmall)
    );
}

fn unit_and_resolution() -> impl Strategy<Value = (UnitCode, f64, bool)> {
    prop_oneof![
        Just((UnitCode::MetreMm, 1e-3, false)),
        Just((UnitCode::FootThousandth, 0.3048e-3, false)),
        Just((UnitCode::MetreTenthMm, 1e-4, false)),
        Just((UnitCode::FootTenThousandth, 0.3048e-4, false)),
        Just((UnitCode::MetreHundredthMm, 1e-5, false)),
        Just((UnitCode::Gon, gon(1e-5), true)),
        Just((UnitCode::DecimalDegree, 1e-5f64.to_radians(), true)),
        Just((UnitCode::Sexagesimal, (0.1f64 / 3600.0).to_radians(), true)),
        Just((UnitCode::Mil, 1e-4 * std::f64::consts::PI / 3200.0, true)),
    ]
}

proptest! {
    #[test]
    fn write_then_read_gives_the_value_back(wide in any::<bool>(), (unit, resolution, angle) in unit_and_resolution(),
                                            x in 0.0f64..1.0, negative in any::<bool>(), id in "[A-Z0-9]{1,8}", block in 0u16..=9999) {
        let magnitude = if angle { x * 6.2 } else { x * 900.0 };
        let si = if negative && !angle { -magnitude } else { magnitude };
        let value = if angle { WordValue::Angle { radians: si, unit } } else { WordValue::Length { metres: si, unit } };
        let wi = if angle { 21 } else { 31 };
        let words = [
            WordSpec { wi: 11, block: Some(block), flags: *b"..", value: WordValue::Text(&id) },
            WordSpec { wi, block: None, flags: *b"..", value },
        ];
        let mut buf = [0u8; 128];
        let n = write_block(&words, wide, &mut buf).unwrap();
        let parsed: Vec<_> = blocks(&buf[..n]).collect::<Result<_, _>>().unwrap();
        prop_assert_eq!(parsed.len(), 1);
        let w: Vec<_> = parsed[0].words().collect();
        prop_assert_eq!(w[0].block, Some(block));
        let expected_id = id.trim_start_matches('0');
        prop_assert_eq!(w[0].value(), Some(Value::Text(if expected_id.is_empty() { "0" } else { expected_id })));
        let back = match w[1].value() {
            Some(Value::Angle(a)) if angle => a,
            Some(Value::Length(l)) if !angle => l,
            other => return Err(TestCaseError::fail(format!("{other:?}"))),
        };
        prop_assert!((back - si).abs() <= resolution * 0.5 + 1e-12, "{} vs {}", back, si);
    }
}
