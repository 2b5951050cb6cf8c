//! Framing: round trips, partial input, and every kind of bad frame gets a typed error; a
//! bounded fuzz loop feeds random and mutated bytes to the decoder (it must never panic).
use relit_proto::pb::{envelope::Body, Envelope, Hello, LightDelta, Value};
use relit_proto::{decode, encode, read_frame, read_frame_timed, FrameError, DEFAULT_MAX_FRAME};

fn hello() -> Envelope {
    Envelope { request_id: 7, body: Some(Body::Hello(Hello { protocol_version: 1, client: "test".into(), token: String::new() })) }
}

fn delta() -> Envelope {
    let mut fields = std::collections::HashMap::new();
    fields.insert("intensity".to_string(), Value { kind: Some(relit_proto::pb::value::Kind::Number(12.5)) });
    Envelope { request_id: 8, body: Some(Body::LightDelta(LightDelta { session: 1, light: "key".into(), fields, edit_id: 3 })) }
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
        Err(FrameError::UnknownMessage { request_id: 0 }) => {}
        other => panic!("unexpected {other:?}"),
    }
    // The request id of an unknown message survives, so a server can answer it.
    let mut with_id = vec![0, 0, 0, 5];
    with_id.extend([0x08, 0x2a, 0xf8, 0x07, 0x01]); // request_id 42, field 127
    assert!(matches!(decode(&with_id, DEFAULT_MAX_FRAME), Err(FrameError::UnknownMessage { request_id: 42 })));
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

#[tokio::test(start_paused = true)]
async fn timed_reads_tell_an_idle_peer_from_one_that_stalls_mid_frame() {
    use std::time::Duration;
    use tokio::io::AsyncWriteExt;
    let (idle, read) = (Duration::from_secs(30), Duration::from_secs(5));
    // Nothing arrives: idle.
    let (mut a, _b) = tokio::io::duplex(1024);
    assert!(matches!(read_frame_timed(&mut a, DEFAULT_MAX_FRAME, idle, read).await, Err(FrameError::Idle(d)) if d == idle));
    // Half a frame arrives, then nothing: stalled.
    let (mut a, mut b) = tokio::io::duplex(1024);
    let frame = encode(&delta());
    b.write_all(&frame[..frame.len() / 2]).await.unwrap();
    assert!(matches!(read_frame_timed(&mut a, DEFAULT_MAX_FRAME, idle, read).await, Err(FrameError::Stalled(d)) if d == read));
    // A whole frame, then a clean close.
    let (mut a, mut b) = tokio::io::duplex(1024);
    b.write_all(&frame).await.unwrap();
    drop(b);
    let env = read_frame_timed(&mut a, DEFAULT_MAX_FRAME, idle, read).await.unwrap().unwrap();
    assert_eq!(env, delta());
    assert!(read_frame_timed(&mut a, DEFAULT_MAX_FRAME, idle, read).await.unwrap().is_none());
}
