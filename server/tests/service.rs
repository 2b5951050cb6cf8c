//! End to end: a real `relit serve` on a real socket (port 0), driven by a protocol client.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::client::Client;
use common::{bake_demo, relit_cmd as relit, TempDir};
use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};
use relit_proto::{read_frame, write_frame, DEFAULT_MAX_FRAME};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

/// A server on its own root holding a 64x27 demo cache (`demo.exr`).
struct Server {
    addr: String,
    root: PathBuf,
    // Dropped in this order: the server first, then its root.
    _serve: common::Server,
    _dir: TempDir,
}

fn start(tag: &str) -> Server {
    start_with(tag, &[])
}

fn start_with(tag: &str, extra: &[&str]) -> Server {
    let dir = TempDir::new(&format!("serve-{tag}"));
    bake_demo(&dir.join("demo.exr"), "64x27");
    let serve = common::Server::start(&dir.0, extra);
    Server { addr: serve.addr.clone(), root: dir.0.clone(), _serve: serve, _dir: dir }
}

/// A session on demo.exr with its shadows, checking what SessionOpened says of it.
async fn open(c: &mut Client) -> u64 {
    match c.open_session(pb::OpenSession { cache: "demo.exr".into(), ..Default::default() }).await {
        Body::SessionOpened(s) => {
            assert_eq!((s.width, s.height), (64, 27));
            assert_eq!(s.camera, "main", "the demo's camera, as the cache records it");
            s.session
        }
        other => panic!("{other:?}"),
    }
}

fn error_of(b: Body) -> (i32, String) {
    match b {
        Body::Error(e) => (e.code, e.message),
        other => panic!("expected an error, got {other:?}"),
    }
}

fn num(x: f64) -> pb::Value {
    pb::Value { kind: Some(pb::value::Kind::Number(x)) }
}

const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": [2, 3, 3], "aim": [0, 0.8, -1], "intensity": 20, "width": 0.5, "height": 0.5, "falloff": 2},
  {"name": "fill", "type": "omni", "position": [-2, 2, 2], "intensity": 4, "falloff": 2}
]}"#;

/// `relit render` of demo.exr with `rig` (no shadows) into `out` (its format by extension).
fn render_to(root: &Path, rig: &str, out: &Path) {
    let o = common::render_demo(root, rig, out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The frame of `rig` rendered by `relit render` (PNG -> RGBA8), for comparisons.
fn rendered(root: &Path, rig: &str) -> Vec<u8> {
    common::rendered_demo(root, rig)
}

#[tokio::test]
async fn deltas_coalesce_and_the_settled_frame_equals_a_batch_render() {
    let server = start("delta");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let before = c.frame(s).await;
    // A burst of 1000 deltas to one light, no acknowledgements (request id 0 streams).
    for k in 0..1000u64 {
        let mut fields = std::collections::HashMap::new();
        fields.insert("intensity".to_string(), num(20.0 + k as f64 * 0.01));
        let env = Envelope {
            request_id: 0,
            body: Some(Body::LightDelta(pb::LightDelta { session: s, light: "key".into(), fields, edit_id: k + 1 })),
        };
        c.stream.write_all(&relit_proto::encode(&env)).await.unwrap();
    }
    let after = c.frame(s).await;
    assert_eq!(after.last_edit_id, 1000, "the frame includes the last edit");
    assert_eq!(after.lights_dispatched, 1, "1000 deltas to one light: one light kernel, one render");
    assert_ne!(after.pixels, before.pixels);
    // Nothing pending now: the next frame is settled and equals `relit render` of the final rig.
    let settled = c.frame(s).await;
    assert!(settled.settled);
    let final_rig = RIG.replace("\"intensity\": 20,", "\"intensity\": 29.99,");
    assert_eq!(settled.pixels, rendered(&server.root, &final_rig));
}

#[tokio::test]
async fn two_sessions_do_not_disturb_each_other_and_bad_input_gets_typed_errors() {
    let server = start("bad");
    let mut a = Client::hello(&server.addr).await;
    let sa = open(&mut a).await;
    a.rig(sa, RIG).await;
    let fa = a.frame(sa).await;

    // Another client: its session, its edits, its errors.
    let mut b = Client::hello(&server.addr).await;
    let sb = open(&mut b).await;
    b.rig(sb, RIG).await;
    let mut nan = std::collections::HashMap::new();
    nan.insert("intensity".to_string(), num(f64::NAN));
    let (code, m) = error_of(b.call(Body::LightDelta(pb::LightDelta { session: sb, light: "key".into(), fields: nan, edit_id: 1 })).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(m.contains("\"key\"") && m.contains("intensity") && m.contains("not a finite"), "{m}");
    let mut bad = std::collections::HashMap::new();
    bad.insert("roundness".to_string(), num(-1.0));
    let (code, m) = error_of(b.call(Body::LightDelta(pb::LightDelta { session: sb, light: "key".into(), fields: bad, edit_id: 2 })).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(m.contains("roundness") && m.contains("out of range"), "{m}");
    let (code, _) = error_of(b.call(Body::OpenSession(pb::OpenSession { cache: "../../etc/passwd".into(), ..Default::default() })).await);
    assert_eq!(code, ErrorCode::Path as i32);
    let (code, _) = error_of(b.call(Body::FrameRequest(pb::FrameRequest { session: sa + 100, ..Default::default() })).await);
    assert_eq!(code, ErrorCode::NoSession as i32);
    let mut edit = std::collections::HashMap::new();
    edit.insert("intensity".to_string(), num(1.0));
    b.call(Body::LightDelta(pb::LightDelta { session: sb, light: "key".into(), fields: edit, edit_id: 3 })).await;
    let fb = b.frame(sb).await;
    assert_ne!(fb.pixels, fa.pixels);

    // Wrong version and garbage bytes: refused, connection closed.
    let mut v = Client::connect(&server.addr).await;
    let (code, _) = error_of(v.call(Body::Hello(pb::Hello { protocol_version: 99, ..Default::default() })).await);
    assert_eq!(code, ErrorCode::Version as i32);
    let mut g = TcpStream::connect(&server.addr).await.unwrap();
    g.write_all(&[0, 0, 0, 5, 0xff, 0xff, 0xff, 0xff, 0xff]).await.unwrap();
    let reply = read_frame(&mut g, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
    assert_eq!(error_of(reply.body.unwrap()).0, ErrorCode::BadFrame as i32);
    assert!(read_frame(&mut g, DEFAULT_MAX_FRAME).await.unwrap().is_none(), "closed after a bad frame");
    // Oversize: refused from the prefix.
    let mut o = TcpStream::connect(&server.addr).await.unwrap();
    o.write_all(&u32::MAX.to_be_bytes()).await.unwrap();
    let reply = read_frame(&mut o, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
    assert_eq!(error_of(reply.body.unwrap()).0, ErrorCode::TooLarge as i32);
    // A message before Hello.
    let mut u = Client::connect(&server.addr).await;
    let (code, _) = error_of(u.call(Body::FrameRequest(pb::FrameRequest::default())).await);
    assert_eq!(code, ErrorCode::Unexpected as i32);

    // Through all of that, session A is untouched and still serves the same frame.
    let again = a.frame(sa).await;
    assert_eq!(again.pixels, fa.pixels);
}

#[tokio::test]
async fn direct_manipulation_moves_the_light_through_the_service() {
    let server = start("manip");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let before = c.frame(s).await;
    // Pixel (13, 12) of the 64x27 demo frame is on the painted sphere.
    let placed = match c.call(Body::PlaceHighlight(pb::PlaceHighlight { session: s, light: "key".into(), x: 13, y: 12, edit_id: 5 })).await
    {
        Body::LightPlaced(p) => p,
        other => panic!("{other:?}"),
    };
    let after = c.frame(s).await;
    assert_eq!(after.last_edit_id, 5);
    assert_eq!(after.lights_dispatched, 1);
    assert_ne!(after.pixels, before.pixels);
    // The reply says where the light went; GetRig has it there too (the rig a client saves).
    let position = placed.position.unwrap().v;
    assert_eq!(placed.light, "key");
    assert_ne!(position, [2.0, 3.0, 3.0], "the key moved");
    let rig = match c.call(Body::GetRig(pb::GetRig { session: s })).await {
        Body::Rig(r) => r,
        other => panic!("{other:?}"),
    };
    let doc: serde_json::Value = serde_json::from_str(&rig.rig_json).unwrap();
    let key = doc["lights"].as_array().unwrap().iter().find(|l| l["name"] == "key").unwrap();
    let saved: Vec<f64> = key["position"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    for (a, b) in saved.iter().zip(&position) {
        // The rig file writes the f32 in its shortest form, the reply widens it to f64.
        assert_eq!(*a as f32, *b as f32, "GetRig {saved:?} vs LightPlaced {position:?}");
    }
    assert_eq!(placed.aim.unwrap().v.len(), 3);
    // GetRig of an unknown session, or one without a rig, is refused.
    let (code, _) = error_of(c.call(Body::GetRig(pb::GetRig { session: 999 })).await);
    assert_eq!(code, ErrorCode::NoSession as i32);
    // A pixel with no surface (the top-left corner is wall, so ask outside the frame) is refused.
    let (code, m) =
        error_of(c.call(Body::PlaceHighlight(pb::PlaceHighlight { session: s, light: "key".into(), x: 999, y: 0, edit_id: 6 })).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("outside"), "{m}");
    let (code, _) = error_of(c.call(Body::PlaceShadow(pb::PlaceShadow { session: s, light: "nope".into(), ..Default::default() })).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
}

#[tokio::test]
async fn a_token_is_required_when_the_server_has_one() {
    let server = start_with("token", &["--token", "s3cret"]);
    let mut c = Client::connect(&server.addr).await;
    let (code, _) = error_of(c.call(Body::Hello(pb::Hello { protocol_version: 1, client: "t".into(), token: "wrong".into() })).await);
    assert_eq!(code, ErrorCode::Auth as i32);
    assert!(read_frame(&mut c.stream, DEFAULT_MAX_FRAME).await.unwrap().is_none(), "closed after a bad token");
    let mut ok = Client::connect(&server.addr).await;
    match ok.call(Body::Hello(pb::Hello { protocol_version: 1, client: "t".into(), token: "s3cret".into() })).await {
        Body::HelloReply(_) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_non_loopback_address_needs_a_token() {
    // Refused before anything is bound: no traffic leaves the machine.
    let o = relit().args(["serve", "--listen", "0.0.0.0:0", "--root", "."]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs --token"));
}

async fn next_pushed(c: &mut Client) -> pb::Frame {
    let env = tokio::time::timeout(std::time::Duration::from_secs(30), read_frame(&mut c.stream, DEFAULT_MAX_FRAME))
        .await
        .expect("a pushed frame within 30 s")
        .unwrap()
        .expect("a frame, not a close");
    assert_eq!(env.request_id, 0, "pushed frames carry request id 0");
    match env.body.unwrap() {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    }
}

#[tokio::test]
async fn subscribed_frames_follow_edits_without_a_backlog() {
    let server = start("subscribe");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let sub = pb::Subscribe { session: s, request: Some(pb::FrameRequest::default()), enabled: true, max_fps: 20 };
    assert!(matches!(c.call(Body::Subscribe(sub)).await, Body::Ack(_)));
    // The current frame comes at once.
    let first = next_pushed(&mut c).await;
    assert_eq!(first.last_edit_id, 0);
    // 1000 streamed deltas, nothing read meanwhile: the server pushes at most 20 frames a second
    // (and each only once the last was written), so far fewer than 1000 frames come, the last
    // one with the last edit.
    let t0 = std::time::Instant::now();
    for k in 0..1000u64 {
        let mut fields = std::collections::HashMap::new();
        fields.insert("intensity".to_string(), num(20.0 + k as f64 * 0.01));
        let env = Envelope {
            request_id: 0,
            body: Some(Body::LightDelta(pb::LightDelta { session: s, light: "key".into(), fields, edit_id: k + 1 })),
        };
        c.stream.write_all(&relit_proto::encode(&env)).await.unwrap();
    }
    let mut pushed = 0;
    let last = loop {
        let f = next_pushed(&mut c).await;
        pushed += 1;
        if f.last_edit_id == 1000 && f.settled {
            break f;
        }
    };
    // 20 a second over the time it took, plus one: the first push after the burst can come at
    // once (the interval runs from the last push, before the burst).
    let bound = (t0.elapsed().as_secs_f64() * 20.0).ceil() as usize + 1;
    assert!(pushed <= bound, "{pushed} frames pushed; at 20 fps at most {bound}");
    let final_rig = RIG.replace("\"intensity\": 20,", "\"intensity\": 29.99,");
    assert_eq!(last.pixels, rendered(&server.root, &final_rig), "the settled pushed frame is the final state");
    // Unsubscribed: a request's reply is the next thing on the wire, and nothing follows it.
    let unsub = pb::Subscribe { session: s, request: None, enabled: false, max_fps: 0 };
    assert!(matches!(c.call(Body::Subscribe(unsub)).await, Body::Ack(_)));
    let quiet = tokio::time::timeout(std::time::Duration::from_millis(300), read_frame(&mut c.stream, DEFAULT_MAX_FRAME)).await;
    assert!(quiet.is_err(), "no frame after unsubscribing: {quiet:?}");
}

#[tokio::test]
async fn lights_are_added_removed_and_picked_through_the_service() {
    let server = start("addremove");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    c.frame(s).await;
    let rim = r#"{"name": "rim", "type": "distant", "position": [0, 4, -3], "aim": [0, 0, 0], "intensity": 2}"#;
    assert!(matches!(c.call(Body::AddLight(pb::AddLight { session: s, light_json: rim.into(), edit_id: 7 })).await, Body::Ack(_)));
    let (code, m) = error_of(c.call(Body::AddLight(pb::AddLight { session: s, light_json: rim.into(), edit_id: 8 })).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(m.contains("\"rim\"") && m.contains("already"), "{m}");
    let (code, m) = error_of(c.call(Body::AddLight(pb::AddLight { session: s, light_json: "[1]".into(), edit_id: 8 })).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(m.contains("light object"), "{m}");
    assert!(matches!(c.call(Body::RemoveLight(pb::RemoveLight { session: s, light: "fill".into(), edit_id: 9 })).await, Body::Ack(_)));
    let f = c.frame(s).await;
    assert_eq!(f.last_edit_id, 9);
    let names: Vec<&str> = f.shadows.iter().map(|l| l.light.as_str()).collect();
    assert_eq!(names, ["key", "rim"]);
    let settled = c.frame(s).await;
    assert!(settled.settled);
    let doc: serde_json::Value = serde_json::from_str(RIG).unwrap();
    let final_rig =
        serde_json::json!({"relit_rig": 1, "lights": [doc["lights"][0], serde_json::from_str::<serde_json::Value>(rim).unwrap()]});
    assert_eq!(settled.pixels, rendered(&server.root, &final_rig.to_string()));
    // Pick on the painted sphere (13, 12): object 4, lit by the rig's lights only.
    match c.call(Body::Pick(pb::Pick { session: s, x: 13, y: 12 })).await {
        Body::PickResult(p) => {
            assert_eq!(p.object_id, 4);
            assert!(!p.lights.is_empty() && p.lights.iter().all(|l| l == "key" || l == "rim"), "{p:?}");
            assert_eq!(p.brightest_light, p.lights[0]);
        }
        other => panic!("{other:?}"),
    }
    let (code, _) = error_of(c.call(Body::Pick(pb::Pick { session: s, x: 64, y: 0 })).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
}

#[tokio::test]
async fn frames_come_as_half_floats_exr_regions_and_scales() {
    let server = start("formats");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    c.frame(s).await;
    let ask = |format: pb::PixelFormat, region: Option<pb::Region>, scale: u32| {
        Body::FrameRequest(pb::FrameRequest { session: s, format: format as i32, region, scale, exposure: 0.0, light_aovs: false })
    };
    let full = match c.call(ask(pb::PixelFormat::Rgba8, None, 0)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    let half = match c.call(ask(pb::PixelFormat::Rgba16f, None, 0)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    assert_eq!((half.width, half.height, half.pixels.len()), (64, 27, 64 * 27 * 8));
    let exr = match c.call(ask(pb::PixelFormat::ExrHalf, None, 0)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    assert_eq!(&exr.pixels[..4], &[0x76, 0x2f, 0x31, 0x01], "OpenEXR magic");
    // It says where it was seen from and in which colour space (attribute names are plain text).
    let has = |s: &[u8]| exr.pixels.windows(s.len()).any(|w| w == s);
    assert!(has(b"worldToCamera\0m44f") && has(b"worldToNDC\0m44f") && has(b"chromaticities\0"), "EXR frame attributes");
    let path = server.root.join("frame.exr");
    std::fs::write(&path, &exr.pixels).unwrap();
    let (w, h, rgb) = relit_engine::read_exr_rgb(&path).unwrap();
    assert_eq!((w, h), (64, 27));
    // The EXR holds the same halves as the raw frame, exactly.
    for i in 0..(w * h) as usize {
        for c in 0..3 {
            let raw = half::f16::from_le_bytes([half.pixels[8 * i + 2 * c], half.pixels[8 * i + 2 * c + 1]]).to_f32();
            assert_eq!(rgb[3 * i + c], raw, "pixel {i} channel {c}");
        }
    }
    // A region is the full frame's pixels; a scale halves the size (rounded up).
    let region = pb::Region { x: 3, y: 2, width: 10, height: 5 };
    let crop = match c.call(ask(pb::PixelFormat::Rgba8, Some(region), 1)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    assert_eq!((crop.width, crop.height), (10, 5));
    for y in 0..5usize {
        let row = ((y + 2) * 64 + 3) * 4;
        assert_eq!(&crop.pixels[y * 40..(y + 1) * 40], &full.pixels[row..row + 40], "row {y}");
    }
    let small = match c.call(ask(pb::PixelFormat::Png, None, 2)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    assert_eq!((small.width, small.height), (32, 14));
    let info = png::Decoder::new(std::io::Cursor::new(&small.pixels)).read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (32, 14));
    let bad = pb::Region { x: 60, y: 0, width: 10, height: 5 };
    let (code, m) = error_of(c.call(ask(pb::PixelFormat::Rgba8, Some(bad), 1)).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("outside the 64x27 frame"), "{m}");
}

#[tokio::test]
async fn unknown_message_types_are_answered_and_the_connection_goes_on() {
    let server = start("unknown");
    let mut c = Client::hello(&server.addr).await;
    // request_id 9, then field 127 (a message type from a newer protocol).
    c.stream.write_all(&[0, 0, 0, 5, 0x08, 0x09, 0xf8, 0x07, 0x01]).await.unwrap();
    let env = read_frame(&mut c.stream, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
    assert_eq!(env.request_id, 9);
    let (code, m) = error_of(env.body.unwrap());
    assert_eq!(code, ErrorCode::Unexpected as i32);
    assert!(m.contains("unknown message type"), "{m}");
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    assert_eq!(c.frame(s).await.width, 64);
}

#[test]
fn a_unix_socket_serves_and_sigterm_stops_the_server_cleanly() {
    let dir = TempDir::new("serve-unix");
    let root = dir.0.clone();
    bake_demo(&root.join("demo.exr"), "64x27");
    let sock = root.join("relit.sock");
    // A regular file where the socket should go is not replaced.
    std::fs::write(&sock, "precious").unwrap();
    let o = relit().args(["serve", "--root"]).arg(&root).arg("--unix").arg(&sock).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a socket"));
    assert_eq!(std::fs::read_to_string(&sock).unwrap(), "precious");
    std::fs::remove_file(&sock).unwrap();

    let mut server = common::Server::start(&root, &["--unix", sock.to_str().unwrap()]);
    assert_eq!(server.addr, format!("unix:{}", sock.display()));
    let child = &mut server.child;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let mut s = tokio::net::UnixStream::connect(&sock).await.unwrap();
        let call = |rid: u64, body: Body| {
            let env = Envelope { request_id: rid, body: Some(body) };
            async move { env }
        };
        let hello = call(1, Body::Hello(pb::Hello { protocol_version: 1, client: "unix".into(), token: String::new() })).await;
        write_frame(&mut s, &hello).await.unwrap();
        assert!(matches!(read_frame(&mut s, DEFAULT_MAX_FRAME).await.unwrap().unwrap().body, Some(Body::HelloReply(_))));
        let open = call(2, Body::OpenSession(pb::OpenSession { cache: "demo.exr".into(), no_shadows: true, ..Default::default() })).await;
        write_frame(&mut s, &open).await.unwrap();
        assert!(matches!(read_frame(&mut s, DEFAULT_MAX_FRAME).await.unwrap().unwrap().body, Some(Body::SessionOpened(_))));
        // SIGTERM with the connection open: the server tells it so, closes it and exits 0.
        let pid = child.id().to_string();
        assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
        let bye = read_frame(&mut s, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
        let (code, m) = error_of(bye.body.unwrap());
        assert_eq!(code, ErrorCode::Busy as i32);
        assert!(m.contains("shutting down"), "{m}");
        assert!(read_frame(&mut s, DEFAULT_MAX_FRAME).await.unwrap().is_none());
    });
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert!(!sock.exists(), "the socket file is removed on shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_stops_reading_stalls_only_itself() {
    let dir = TempDir::new("serve-slow");
    // 240x100 RGBA16F frames are 192 kB: 100 unread ones (19 MB) overflow any socket buffer.
    bake_demo(&dir.join("demo.exr"), "240x100");
    let serve = common::Server::start(&dir.0, &[]);
    let mut slow = Client::hello(&serve.addr).await;
    let sa = slow.open("demo.exr").await;
    slow.rig(sa, RIG).await;
    let mut quick = Client::hello(&serve.addr).await;
    let sb = quick.open("demo.exr").await;
    quick.rig(sb, RIG).await;
    // The slow client asks for 100 big frames and reads none of them.
    for k in 0..100u64 {
        let req = pb::FrameRequest { session: sa, format: pb::PixelFormat::Rgba16f as i32, ..Default::default() };
        let env = Envelope { request_id: 1000 + k, body: Some(Body::FrameRequest(req)) };
        slow.stream.write_all(&relit_proto::encode(&env)).await.unwrap();
    }
    // Meanwhile the other client's round trips go on. 5 s each is far above a 240x100 frame's
    // ~20 ms: the bound only catches a stall (a server blocked on the slow reader).
    for k in 0..20 {
        let t = std::time::Instant::now();
        let f = tokio::time::timeout(std::time::Duration::from_secs(5), quick.frame(sb)).await.expect("the quick client stalled");
        assert_eq!((f.width, f.height), (240, 100), "round trip {k}");
        assert!(t.elapsed() < std::time::Duration::from_secs(5));
    }
    // The slow client, reading at last, gets every reply, in order: nothing was dropped.
    for k in 0..100u64 {
        let env = read_frame(&mut slow.stream, DEFAULT_MAX_FRAME).await.unwrap().expect("a reply");
        assert_eq!(env.request_id, 1000 + k);
        assert!(matches!(env.body, Some(Body::Frame(ref f)) if f.pixels.len() == 240 * 100 * 8));
    }
}

/// EXR_HALF frames with `light_aovs`: each light's layer, the rig's light groups (summed) and
/// the emission, as `relit render --light-aovs` writes them; other formats and partial views
/// are refused by name.
#[tokio::test]
async fn exr_frames_carry_light_aovs_and_light_groups() {
    let server = start("aovs");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    let rig = RIG.replacen("]}", r#"], "light_groups": {"both": ["key", "fill"]}}"#, 1);
    c.rig(s, &rig).await;
    c.frame(s).await;
    let ask = |format: pb::PixelFormat, scale: u32| {
        Body::FrameRequest(pb::FrameRequest { session: s, format: format as i32, region: None, scale, exposure: 0.0, light_aovs: true })
    };
    let exr = match c.call(ask(pb::PixelFormat::ExrHalf, 1)).await {
        Body::Frame(f) => f,
        other => panic!("{other:?}"),
    };
    let path = server.root.join("aovs.exr");
    std::fs::write(&path, &exr.pixels).unwrap();
    let img = relit_server::diff::load(&path).unwrap();
    let names: Vec<&str> = img.channels.iter().map(String::as_str).collect();
    for want in ["R", "G", "B", "A", "both.R", "both.G", "both.B", "emission.R", "fill.R", "key.R", "key.B"] {
        assert!(names.contains(&want), "no {want} in {names:?}");
    }
    let nc = img.channels.len();
    let at = |name: &str, p: usize| img.values[p * nc + img.channels.iter().position(|n| n == name).unwrap()];
    let mut lit = 0;
    for p in 0..(img.width * img.height) as usize {
        for chan in ["R", "G", "B"] {
            let (group, key, fill) = (at(&format!("both.{chan}"), p), at(&format!("key.{chan}"), p), at(&format!("fill.{chan}"), p));
            // Each layer is rounded to half on its own: the group (summed in float, then
            // rounded) is within two half steps (2^-10 relative each) of the rounded parts' sum.
            assert!(
                (group - (key + fill)).abs() <= 2.0 * 2f32.powi(-10) * group.abs().max(1e-4),
                "pixel {p} {chan}: {group} vs {key} + {fill}"
            );
            lit += (group > 0.0) as usize;
        }
    }
    assert!(lit > 100, "the group layer is lit ({lit} values)");
    for (format, scale, why) in [(pb::PixelFormat::Png, 1, "PNG"), (pb::PixelFormat::ExrHalf, 2, "a scaled frame")] {
        let (code, m) = error_of(c.call(ask(format, scale)).await);
        assert_eq!(code, ErrorCode::BadInput as i32, "{why}");
        assert!(m.contains("light_aovs") && m.contains("EXR_HALF"), "{why}: {m}");
    }
}

#[tokio::test]
async fn list_caches_shows_folders_and_caches_under_the_root_and_nothing_outside() {
    let server = start("browse");
    let root = &server.root;
    std::fs::create_dir_all(root.join("shots/sq010")).unwrap();
    bake_demo(&root.join("shots/sq010/b.exr"), "32x16");
    std::fs::write(root.join("shots/broken.exr"), b"not an EXR at all").unwrap();
    std::fs::write(root.join("shots/notes.txt"), b"not listed").unwrap();
    // A rendered frame: an EXR, but no cache.
    render_to(root, RIG, &root.join("shots/frame.exr"));
    std::fs::write(root.join("shots/.hidden.exr"), b"hidden").unwrap();
    // A link that leads out of the root is not listed (and cannot be listed into).
    let outside = TempDir::new("browse-outside");
    bake_demo(&outside.join("secret.exr"), "8x8");
    std::os::unix::fs::symlink(&outside.0, root.join("shots/escape")).unwrap();
    std::os::unix::fs::symlink(outside.join("secret.exr"), root.join("shots/secret.exr")).unwrap();
    let mut c = Client::hello(&server.addr).await;
    let list = |b: Body| match b {
        Body::CacheList(l) => l,
        other => panic!("{other:?}"),
    };
    let top = list(c.call(Body::ListCaches(pb::ListCaches { dir: String::new() })).await);
    let paths: Vec<&str> = top.entries.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["shots", "demo.exr"], "folders first, then caches");
    let demo = &top.entries[1];
    assert_eq!((demo.folder, demo.width, demo.height, demo.error.as_str()), (false, 64, 27, ""));
    assert!(demo.bytes > 1000);
    let shots = list(c.call(Body::ListCaches(pb::ListCaches { dir: "shots/".into() })).await);
    let paths: Vec<&str> = shots.entries.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(paths, ["shots/sq010", "shots/broken.exr", "shots/frame.exr"], "no link out of the root, no hidden or non-EXR file");
    let broken = &shots.entries[1];
    assert_eq!((broken.width, broken.height), (0, 0));
    assert!(broken.error.contains("broken.exr"), "{}", broken.error);
    let frame = &shots.entries[2];
    assert!(frame.error.contains("not a relit cache"), "a rendered frame: {}", frame.error);
    let sq = list(c.call(Body::ListCaches(pb::ListCaches { dir: "shots/sq010".into() })).await);
    assert_eq!((sq.entries.len(), sq.entries[0].width, sq.entries[0].height), (1, 32, 16));
    // What it lists opens.
    let opened = c.open_session(pb::OpenSession { cache: sq.entries[0].path.clone(), ..Default::default() }).await;
    assert!(matches!(opened, Body::SessionOpened(ref s) if (s.width, s.height) == (32, 16)), "{opened:?}");
    // Outside the root, through a link, a file, or nothing: PATH errors, the connection goes on.
    for dir in ["..", "/etc", "shots/escape", "demo.exr", "nowhere"] {
        let (code, message) = error_of(c.call(Body::ListCaches(pb::ListCaches { dir: dir.into() })).await);
        assert_eq!(code, ErrorCode::Path as i32, "{dir}: {message}");
        assert!(!message.contains(outside.0.to_str().unwrap()), "{dir}: the message names the outside: {message}");
    }
    assert_eq!(list(c.call(Body::ListCaches(pb::ListCaches { dir: ".".into() })).await).entries.len(), 2);
}

#[tokio::test]
async fn blockers_are_set_by_a_json_delta_and_bad_json_is_refused_by_name() {
    let server = start("blockers");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let before = c.frame(s).await;
    // The session's device memory: at least the two lights' contributions and the frame.
    assert!(before.device_bytes >= 3 * 64 * 27 * 12, "device_bytes {}", before.device_bytes);
    let json = |t: &str| pb::Value { kind: Some(pb::value::Kind::Json(t.into())) };
    let delta = |v: pb::Value, edit_id: u64| {
        Body::LightDelta(pb::LightDelta { session: s, light: "key".into(), fields: [("blockers".to_string(), v)].into(), edit_id })
    };
    let blocker = r#"[{"name": "flag", "center": [1, 2, 1], "xaxis": [1, 0, 0], "yaxis": [0, 0, 1], "width": 0.6, "height": 0.6}]"#;
    assert!(matches!(c.call(delta(json(blocker), 3)).await, Body::Ack(_)));
    let blocked = c.frame(s).await;
    assert_eq!(blocked.last_edit_id, 3);
    assert_ne!(blocked.pixels, before.pixels, "the blocker darkens the key's beam");
    let rig = match c.call(Body::GetRig(pb::GetRig { session: s })).await {
        Body::Rig(r) => r,
        other => panic!("{other:?}"),
    };
    let doc: serde_json::Value = serde_json::from_str(&rig.rig_json).unwrap();
    assert_eq!(doc["lights"][0]["blockers"][0]["name"], "flag");
    let (code, message) = error_of(c.call(delta(json("[{\"center\": "), 4)).await);
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(message.contains("\"blockers\"") && message.contains("not JSON"), "{message}");
    let (_, message) = error_of(c.call(delta(json(r#"[{"center": [0, 1, 0], "width": "wide"}]"#), 5)).await);
    assert!(message.contains("blockers[0].width"), "{message}");
    // The refused deltas changed nothing.
    assert_eq!(c.frame(s).await.pixels, blocked.pixels);
}
