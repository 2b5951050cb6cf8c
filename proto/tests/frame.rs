//! Framing: round trips, partial input, and every kind of bad frame gets a typed error; a
//! bounded fuzz loop feeds random and mutated bytes to the decoder (it must never panic).
use relit_proto::pb::{envelope::Body, Envelope, Hello, LightDelta, Value};
use relit_proto::{decode, encode, read_frame, FrameError, DEFAULT_MAX_FRAME};

fn hello() -> Envelope {
    Envelope {
        request_id: 7,
        body: Some(Body::Hello(Hello { protocol_version: 1, client: "test".into(), token: String::new() })),
    }
}

fn delta() -> Envelope {
    let mut fields = std::collections::HashMap::new();
    fields.insert("intensity".to_string(), Value { kind: Some(relit_proto::pb::value::Kind::Number(12.5)) });
    Envelope {
        request_id: 8,
        body: Some(Body::LightDelta(LightDelta { session: 1, light: "key".into(), fields, edit_id: 3 })),
    }
}

#[test]
fn frames_round_trip_and_decode_incrementally() {
    let mut stream = encode(&hello());
    stream.extend(encode(&delta()));
    // Any split point: a prefix is "not yet", the whole frame decodes, the rest is the next frame.
    let first_len = encode(&hello()).len();
    for cut in 0..first_len {
        assert!(decode(&stream[..cut], DEFAULT_MAX_FRAME).unwrap().is_none(), "cut {cut}");
    }
    let (a, used) = decode(&stream, DEFAULT_MAX_FRAME).unwrap().unwrap();
    assert_eq!(a, hello());
    let (b, used2) = decode(&stream[used..], DEFAULT_MAX_FRAME).unwrap().unwrap();
    assert_eq!(b, delta());
    assert_eq!(used + used2, stream.len());
}

#[test]
fn bad_frames_get_typed_errors() {
    // Oversize: refused from the prefix alone, before any payload arrives.
    let big = (DEFAULT_MAX_FRAME as u32 + 1).to_be_bytes();
    assert!(matches!(decode(&big, DEFAULT_MAX_FRAME), Err(FrameError::TooLarge { .. })));
    // Empty payload.
    assert!(matches!(decode(&[0, 0, 0, 0], DEFAULT_MAX_FRAME), Err(FrameError::Empty)));
    // Garbage payload.
    let mut junk = vec![0, 0, 0, 6];
    junk.extend([0xff, 0xff, 0xff, 0xff, 0xff, 0xff]);
    assert!(matches!(decode(&junk, DEFAULT_MAX_FRAME), Err(FrameError::Decode(_))));
    // A valid protobuf with no known message (an unknown message type from a newer peer).
    let mut unknown = vec![0, 0, 0, 3];
    unknown.extend([0xf8, 0x07, 0x01]); // field 127, varint 1
    match decode(&unknown, DEFAULT_MAX_FRAME) {
        Err(FrameError::Decode(m)) => assert!(m.contains("no message"), "{m}"),
        other => panic!("unexpected {other:?}"),
    }
}

#[tokio::test]
async fn reading_a_truncated_stream_says_so() {
    let frame = encode(&delta());
    let mut cut = &frame[..frame.len() - 3];
    match read_frame(&mut cut, DEFAULT_MAX_FRAME).await {
        Err(FrameError::Truncated { want, got }) => assert_eq!((want, got), (frame.len() - 4, frame.len() - 7)),
        other => panic!("unexpected {other:?}"),
    }
    let mut half_prefix: &[u8] = &frame[..2];
    assert!(matches!(read_frame(&mut half_prefix, DEFAULT_MAX_FRAME).await, Err(FrameError::Truncated { want: 4, got: 2 })));
    let mut empty: &[u8] = &[];
    assert!(read_frame(&mut empty, DEFAULT_MAX_FRAME).await.unwrap().is_none());
    let mut whole: &[u8] = &frame;
    assert_eq!(read_frame(&mut whole, DEFAULT_MAX_FRAME).await.unwrap().unwrap(), delta());
}

/// Bounded fuzzing (CI runs it every time): 20,000 inputs, random and mutated valid frames.
/// The decoder may refuse any of them but must not panic, and must never claim more bytes
/// than it was given.
#[test]
fn fuzz_the_decoder_for_a_bounded_time() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let seeds = [encode(&hello()), encode(&delta())];
    let start = std::time::Instant::now();
    for i in 0..20_000 {
        let mut buf = if i % 2 == 0 {
            let len = (next() % 64) as usize;
            (0..len).map(|_| next() as u8).collect::<Vec<u8>>()
        } else {
            seeds[(i / 2) % 2].clone()
        };
        for _ in 0..(next() % 4) {
            if !buf.is_empty() {
                let at = (next() as usize) % buf.len();
                buf[at] = next() as u8;
            }
        }
        if let Ok(Some((_, used))) = decode(&buf, 1 << 16) {
            assert!(used <= buf.len());
        }
        if start.elapsed().as_secs() > 20 {
            break; // bounded in time too, on a slow machine
        }
    }
}
