//! The RTDE frames in fixtures/real/ur/ (Universal Robots client library test data):
//! replies decode to the values PROVENANCE.md states, and our requests are byte-identical to the
//! library's serialised ones.

use std::path::PathBuf;

use tsloc_robot::rtde::{
    FrameError, Reply, RtdeValue, decode_reply, get_urcontrol_version, input_data, pause,
    read_values, request_protocol_version, setup_inputs, setup_outputs, split_frame, start,
};

fn real(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/real/ur")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn reply(name: &str) -> Reply<'static> {
    let bytes: &'static [u8] = Box::leak(real(name).into_boxed_slice());
    let (r, rest) = decode_reply(bytes).unwrap();
    assert!(rest.is_empty(), "{name}: {} bytes left", rest.len());
    r
}

#[test]
fn controller_replies_decode_to_the_stated_values() {
    assert_eq!(
        reply("rtde-reply-request-protocol-version-accepted.bin"),
        Reply::ProtocolVersion { accepted: true }
    );
    assert_eq!(
        reply("rtde-reply-get-urcontrol-version-5.8.0-0.bin"),
        Reply::UrControlVersion {
            major: 5,
            minor: 8,
            bugfix: 0,
            build: 0
        }
    );
    assert_eq!(
        reply("rtde-reply-control-package-pause-accepted.bin"),
        Reply::Control {
            start: false,
            accepted: true
        }
    );
    assert_eq!(
        reply("rtde-reply-control-package-start-accepted.bin"),
        Reply::Control {
            start: true,
            accepted: true
        }
    );
    assert_eq!(
        reply("rtde-reply-setup-inputs-uint32-double.bin"),
        Reply::Setup {
            outputs: false,
            recipe_id: 1,
            types: "UINT32,DOUBLE"
        }
    );
    let Reply::Data { recipe_id, values } =
        reply("rtde-data-package-timestamp-target-speed-fraction.bin")
    else {
        panic!("not a data package")
    };
    assert_eq!(recipe_id, 1);
    let mut got = Vec::new();
    read_values("DOUBLE,DOUBLE", values, |i, v| got.push((i, v))).unwrap();
    let RtdeValue::Double(timestamp) = got[0].1 else {
        panic!()
    };
    assert!((timestamp - 16412.206).abs() < 1e-9, "{timestamp}");
    assert_eq!(got[1], (1, RtdeValue::Double(1.0)));
}

/// The bytes an encoder writes.
fn encoded(encode: impl FnOnce(&mut [u8]) -> Result<usize, FrameError>) -> Vec<u8> {
    let mut buf = [0u8; 128];
    let n = encode(&mut buf).unwrap();
    buf[..n].to_vec()
}

#[test]
fn requests_are_byte_identical_to_the_reference_serialiser() {
    let cases: [(&str, Vec<u8>); 9] = [
        (
            "rtde-request-protocol-version-v2.bin",
            encoded(|b| request_protocol_version(2, b)),
        ),
        (
            "rtde-request-protocol-version-v1.bin",
            encoded(|b| request_protocol_version(1, b)),
        ),
        (
            "rtde-request-get-urcontrol-version.bin",
            encoded(get_urcontrol_version),
        ),
        ("rtde-request-control-package-start.bin", encoded(start)),
        ("rtde-request-control-package-pause.bin", encoded(pause)),
        (
            "rtde-request-setup-inputs-speed-slider.bin",
            encoded(|b| setup_inputs("speed_slider_mask,speed_slider_fraction", b)),
        ),
        (
            "rtde-request-setup-outputs-v2-500hz-actual-q-qd.bin",
            encoded(|b| setup_outputs(Some(500.0), "actual_q,actual_qd", b)),
        ),
        (
            "rtde-request-setup-outputs-v1-actual-q-qd.bin",
            encoded(|b| setup_outputs(None, "actual_q,actual_qd", b)),
        ),
        (
            "rtde-data-package-input-speed-slider-mask.bin",
            encoded(|b| input_data(1, &1u32.to_be_bytes(), b)),
        ),
    ];
    for (name, bytes) in cases {
        assert_eq!(bytes, real(name), "{name}");
    }
}

#[test]
fn frames_split_at_every_boundary_and_bad_frames_are_typed() {
    // All replies back to back, fed in every prefix length: incomplete until whole.
    let mut stream = Vec::new();
    for name in [
        "rtde-reply-request-protocol-version-accepted.bin",
        "rtde-reply-get-urcontrol-version-5.8.0-0.bin",
        "rtde-reply-setup-inputs-uint32-double.bin",
        "rtde-reply-control-package-start-accepted.bin",
        "rtde-data-package-timestamp-target-speed-fraction.bin",
    ] {
        stream.extend(real(name));
    }
    let mut rest: &[u8] = &stream;
    let mut count = 0;
    while !rest.is_empty() {
        let (_, payload, next) = split_frame(rest).unwrap();
        let size = rest.len() - next.len();
        for cut in 0..size {
            assert!(
                matches!(
                    split_frame(&rest[..cut]),
                    Err(FrameError::Incomplete { .. })
                ),
                "cut {cut}"
            );
        }
        assert_eq!(payload.len(), size - 3);
        rest = next;
        count += 1;
    }
    assert_eq!(count, 5);
    assert_eq!(
        split_frame(&[0, 2, b'V']),
        Err(FrameError::BadSize { size: 2 })
    );
    assert_eq!(
        split_frame(&[0, 3, b'Z']),
        Err(FrameError::UnknownType { code: b'Z' })
    );
    assert_eq!(
        decode_reply(&[0, 5, b'V', 1, 1]).map(|r| r.0),
        Err(FrameError::BadPayload { offset: 4 })
    );
    assert_eq!(
        decode_reply(&[0, 4, b'v', 0]).map(|r| r.0),
        Err(FrameError::BadPayload { offset: 4 })
    );
    let mut sink = |_, _| {};
    assert_eq!(
        read_values("DOUBLE", &[0; 7], &mut sink),
        Err(FrameError::BadPayload { offset: 0 })
    );
    assert_eq!(
        read_values("NOT_FOUND", &[0; 8], &mut sink),
        Err(FrameError::BadPayload { offset: 0 })
    );
    assert_eq!(
        read_values("UINT8", &[0; 2], &mut sink),
        Err(FrameError::BadPayload { offset: 1 })
    );
    let long = "a".repeat(2049);
    assert_eq!(
        setup_inputs(&long, &mut [0u8; 4096]),
        Err(FrameError::BadNames)
    );
}
