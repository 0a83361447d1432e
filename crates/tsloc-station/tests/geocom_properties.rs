//! Property tests of the GeoCOM codec: encode then parse gives back the request, and the
//! parsers never panic and always terminate on arbitrary bytes.

use proptest::prelude::*;
use tsloc_station::geocom::{
    Framing, Param, Request, TransactionId, encode_request, parse_reply, parse_request,
};

#[derive(Debug, Clone)]
enum P {
    Long(i64),
    Double(f64),
    Bool(bool),
    Str(String),
    Byte(u8),
}

fn any_param() -> impl Strategy<Value = P> {
    prop_oneof![
        any::<i64>().prop_map(P::Long),
        (-1e6f64..1e6).prop_map(P::Double),
        any::<bool>().prop_map(P::Bool),
        "[ -~]{0,12}".prop_map(P::Str),
        any::<u8>().prop_map(P::Byte),
    ]
}

proptest! {
    #[test]
    fn encode_then_parse_gives_back_the_request(rpc in any::<u16>(), id in proptest::option::of(0u16..=32767),
                                                 params in prop::collection::vec(any_param(), 0..6),
                                                 crc in any::<bool>(), lf in any::<bool>()) {
        let borrowed: Vec<Param<'_>> = params.iter().map(|p| match p {
            P::Long(v) => Param::Long(*v),
            P::Double(v) => Param::Double(*v),
            P::Bool(v) => Param::Bool(*v),
            P::Str(s) => Param::Str(s),
            P::Byte(b) => Param::Byte(*b),
        }).collect();
        let request = Request { rpc, transaction: id.and_then(TransactionId::new), params: &borrowed };
        let framing = Framing { leading_lf: lf, crc, double_digits: 15 };
        let mut buf = [0u8; 1024];
        let n = encode_request(&request, &framing, &mut buf).unwrap();
        let parsed = parse_request(&buf[..n]).unwrap();
        prop_assert_eq!(parsed.rpc, rpc);
        prop_assert_eq!(parsed.transaction, if crc { Some(id.unwrap_or(0)) } else { id });
        prop_assert_eq!(parsed.crc.is_some(), crc);
        let tokens: Vec<_> = parsed.tokens().collect::<Result<_, _>>().unwrap();
        prop_assert_eq!(tokens.len(), params.len());
        let mut text = [0u8; 64];
        for (t, p) in tokens.iter().zip(&params) {
            match p {
                P::Long(v) => prop_assert_eq!(t.long().unwrap(), *v),
                P::Double(v) => prop_assert!((t.double().unwrap() - v).abs() <= 1e-9 * v.abs().max(1.0)),
                P::Bool(v) => prop_assert_eq!(t.bool().unwrap(), *v),
                P::Str(s) => prop_assert_eq!(t.string(&mut text).unwrap(), s.as_str()),
                P::Byte(b) => prop_assert_eq!(t.byte().unwrap(), *b),
            }
        }
    }

    #[test]
    fn parsers_never_panic_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200),
                                              prefix in prop_oneof![Just(&b""[..]), Just(&b"%R1P,"[..]), Just(&b"%R1P,0,0:"[..]), Just(&b"%R1Q,"[..])]) {
        let mut line = prefix.to_vec();
        line.extend_from_slice(&bytes);
        if let Ok(r) = parse_reply(&line) {
            let mut buf = [0u8; 256];
            for t in r.tokens().take(1000).flatten() {
                let _ = (t.long(), t.double(), t.bool(), t.byte(), t.string(&mut buf));
            }
            prop_assert!(r.tokens().count() <= line.len() + 1);
        }
        if let Ok(q) = parse_request(&line) {
            prop_assert!(q.tokens().count() <= line.len() + 1);
        }
    }
}
