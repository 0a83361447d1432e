//! A Leica GSI file's blocks as JSON: the records `tsloc gsi --json` prints and the Python
//! bindings return.

use serde_json::{Value as Json, json};
use tsloc_station::gsi::{Block, GsiError, Value, Word};

/// The JSON of one word: index, raw text, value in SI units (or text), unit.
pub fn word_json(w: &Word<'_>) -> Json {
    let raw = String::from_utf8_lossy(w.raw);
    let (value, unit) = match w.value() {
        Some(Value::Angle(a)) => (json!(a), "rad"),
        Some(Value::Length(l)) => (json!(l), "m"),
        Some(Value::Number(n)) => (json!(n), "none"),
        Some(Value::Text(t)) => (json!(t), "text"),
        Some(Value::Missing) => (Json::Null, "missing"),
        Some(Value::PpmPrism { ppm, prism_mm }) => {
            (json!({"ppm": ppm, "prism_mm": prism_mm}), "ppm+mm")
        }
        None => (Json::Null, "undecoded"),
    };
    json!({"wi": w.wi, "raw": raw, "value": value, "unit": unit})
}

/// The JSON line of one block or error.
pub fn block_json(result: &Result<Block<'_>, GsiError>) -> Json {
    match result {
        Ok(b) => json!({"line": b.line, "format": if b.wide { "gsi16" } else { "gsi8" },
                        "words": b.words().map(|w| word_json(&w)).collect::<Vec<_>>()}),
        Err(e) => json!({"line": e.line, "error": e.to_string()}),
    }
}
