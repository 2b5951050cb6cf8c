//! Light deltas through a real `relit serve` (docs/rig.md, "Deltas"): switching a shadow off,
//! clearing a field, and a hostile delta of 100 000 unknown fields, each compared with what a
//! batch `relit render` of the edited rig gives.
mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::client::Client;
use common::{bake_demo, relit_cmd as relit, TempDir};
use relit_proto::pb::{self, envelope::Body, ErrorCode, ShadowState};

/// A server on its own root holding a 64x27 demo cache (`demo.exr`, baked from the demo scene,
/// so sessions have shadow geometry).
struct Server {
    addr: String,
    root: PathBuf,
    // Dropped in this order: the server first, then its root.
    _serve: common::Server,
    _dir: TempDir,
}

fn start(tag: &str) -> Server {
    let dir = TempDir::new(&format!("deltas-{tag}"));
    bake_demo(&dir.join("demo.exr"), "64x27");
    let serve = common::Server::start(&dir.0, &[]);
    Server { addr: serve.addr.clone(), root: dir.0.clone(), _serve: serve, _dir: dir }
}

/// A session on demo.exr with its shadows.
async fn open(c: &mut Client) -> u64 {
    match c.open_session(pb::OpenSession { cache: "demo.exr".into(), ..Default::default() }).await {
        Body::SessionOpened(s) => s.session,
        other => panic!("{other:?}"),
    }
}

/// Frames until one is settled with every shadow exact (or off), within 60 s: the frame a
/// batch render gives.
async fn settled(c: &mut Client, session: u64) -> pb::Frame {
    let deadline = Instant::now() + Duration::from_secs(60);
    let done = |s: &pb::LightShadow| s.state == ShadowState::ShadowOff as i32 || s.state == ShadowState::ShadowExact as i32;
    loop {
        let f = c.frame(session).await;
        if f.settled && f.shadows.iter().all(done) {
            return f;
        }
        assert!(Instant::now() < deadline, "no settled frame within 60 s: {:?}", f.shadows);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A delta, acknowledged (request id != 0): the Ack, or the Error's code and message.
async fn delta(c: &mut Client, session: u64, light: &str, fields: HashMap<String, pb::Value>, edit_id: u64) -> Result<(), (i32, String)> {
    match c.call(Body::LightDelta(pb::LightDelta { session, light: light.into(), fields, edit_id })).await {
        Body::Ack(_) => Ok(()),
        Body::Error(e) => Err((e.code, e.message)),
        other => panic!("{other:?}"),
    }
}

fn fields(items: &[(&str, pb::value::Kind)]) -> HashMap<String, pb::Value> {
    items.iter().map(|(k, v)| (k.to_string(), pb::Value { kind: Some(v.clone()) })).collect()
}

fn clear() -> pb::value::Kind {
    pb::value::Kind::Clear(pb::Clear {})
}

/// A key with a hard ray-traced shadow over the demo set, and an unshadowed fill.
const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": [2, 3, 3], "aim": [0, 0.8, -1], "intensity": 20, "width": 0.5, "height": 0.5, "falloff": 2, "shadow": true},
  {"name": "fill", "type": "omni", "position": [-2, 2, 2], "intensity": 4, "falloff": 2}
]}"#;

/// `rig` rendered by `relit render` (PNG -> RGBA8), with its shadows unless `shadows` is false.
fn rendered(root: &Path, rig: &str, shadows: bool) -> Vec<u8> {
    std::fs::write(root.join("cmp.json"), rig).unwrap();
    let out = root.join("cmp.png");
    let mut cmd = relit();
    cmd.arg("render");
    if !shadows {
        cmd.arg("--no-shadows");
    }
    let o = cmd.arg("--cache").arg(root.join("demo.exr")).arg("--rig").arg(root.join("cmp.json")).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut reader = png::Decoder::new(std::fs::File::open(&out).unwrap()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    reader.next_frame(&mut buf).unwrap();
    buf
}

#[tokio::test]
async fn shadow_false_switches_a_shadow_off_and_the_frame_shows_the_light_unshadowed() {
    let server = start("shadowoff");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let shadowed = settled(&mut c, s).await;
    assert_eq!(shadowed.shadows[0].state, ShadowState::ShadowExact as i32, "{:?}", shadowed.shadows);
    let unshadowed_rig = RIG.replace(", \"shadow\": true", "");
    let unshadowed = rendered(&server.root, &unshadowed_rig, false);
    // The shadow shows in this frame, or the comparison below would prove nothing.
    assert_ne!(shadowed.pixels, unshadowed, "the key's shadow is visible");

    delta(&mut c, s, "key", fields(&[("shadow", pb::value::Kind::Flag(false))]), 1).await.expect("\"shadow\": false is accepted");
    let f = settled(&mut c, s).await;
    assert_eq!(f.last_edit_id, 1);
    assert_eq!(f.shadows[0].state, ShadowState::ShadowOff as i32, "{:?}", f.shadows);
    assert_eq!(f.pixels, unshadowed, "the settled frame is the batch render of the rig without the key's shadow");
    // And on again: the shadow is back (a default shadow is the rig's `"shadow": true`).
    delta(&mut c, s, "key", fields(&[("shadow", pb::value::Kind::Flag(true))]), 2).await.unwrap();
    let back = settled(&mut c, s).await;
    assert_eq!(back.shadows[0].state, ShadowState::ShadowExact as i32);
    assert_eq!(back.pixels, shadowed.pixels);
}

#[tokio::test]
async fn a_cleared_field_takes_what_a_rig_file_without_it_gives() {
    let server = start("clear");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let before = settled(&mut c, s).await;
    // intensity back to its default (1), and the shape's width back to 0.414.
    delta(&mut c, s, "key", fields(&[("intensity", clear()), ("width", clear())]), 1).await.expect("clearing is accepted");
    let f = settled(&mut c, s).await;
    assert_ne!(f.pixels, before.pixels);
    let cleared_rig = RIG.replace(", \"intensity\": 20, \"width\": 0.5", "");
    assert_eq!(f.pixels, rendered(&server.root, &cleared_rig, true));
    // A required field cannot be cleared: refused naming it, and nothing changes.
    let (code, m) = delta(&mut c, s, "key", fields(&[("position", clear())]), 2).await.unwrap_err();
    assert_eq!(code, ErrorCode::BadRig as i32);
    assert!(m.contains("light \"key\": field \"position\": cannot be cleared"), "{m}");
    assert_eq!(settled(&mut c, s).await.pixels, f.pixels);
}

/// Not a benchmark: the server decodes 2.5 MB and refuses each field by linear work, about
/// 0.6 s here from the client's first byte to the reply; the JSON round trip this replaced took
/// 15 to 25 s and answered 5.8 MB. 5 s leaves a wide margin for a slow, shared 2-core machine
/// and fails anything quadratic.
const HOSTILE_BOUND: Duration = Duration::from_secs(5);

#[tokio::test]
async fn a_delta_of_100k_unknown_fields_is_refused_quickly_and_the_connection_goes_on() {
    let server = start("hostile");
    let mut c = Client::hello(&server.addr).await;
    let s = open(&mut c).await;
    c.rig(s, RIG).await;
    let before = settled(&mut c, s).await;
    let hostile: HashMap<String, pb::Value> =
        (0..100_000).map(|i| (format!("intensity{i}"), pb::Value { kind: Some(pb::value::Kind::Number(1.0)) })).collect();
    let t = Instant::now();
    let (code, m) = delta(&mut c, s, "key", hostile, 1).await.unwrap_err();
    let took = t.elapsed();
    assert!(took < HOSTILE_BOUND, "refused in {took:?}");
    assert_eq!(code, ErrorCode::BadRig as i32);
    // A short message that gives the count: the rig reader's first 20 problems and "... and
    // 99980 more problems (100000 in all)", or a service's cap on a delta's fields, refusing
    // before the reader ("the delta has 100000 fields").
    assert!(m.len() < 4096, "{} bytes:\n{m}", m.len());
    assert!(m.lines().count() <= 21, "{m}");
    assert!(m.contains("light \"key\"") && m.contains("100000"), "{m}");
    // The connection and the session go on: a good delta applies, the frame follows it.
    delta(&mut c, s, "key", fields(&[("intensity", pb::value::Kind::Number(10.0))]), 2).await.unwrap();
    let f = settled(&mut c, s).await;
    assert_eq!(f.last_edit_id, 2);
    assert_ne!(f.pixels, before.pixels);
    assert_eq!(f.pixels, rendered(&server.root, &RIG.replace("\"intensity\": 20,", "\"intensity\": 10,"), true));
}
