//! End to end: a real `relit serve` on a real socket (port 0), driven by a protocol client.
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};
use relit_proto::{read_frame, write_frame, DEFAULT_MAX_FRAME};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

struct Server {
    child: Child,
    addr: String,
    root: PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

fn relit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_relit"))
}

fn start(tag: &str) -> Server {
    start_with(tag, &[])
}

fn start_with(tag: &str, extra: &[&str]) -> Server {
    let root = std::env::temp_dir().join(format!("relit-serve-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let o = relit()
        .args(["bake", "--quiet", "--scene", "demo", "--res", "64x27", "--ao-samples", "0", "--out"])
        .arg(root.join("demo.exr"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut child = relit()
        .args(["serve", "--listen", "127.0.0.1:0", "--root"])
        .arg(&root)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let addr = line.split_whitespace().nth(3).expect("listening line").to_string();
    Server { child, addr, root }
}

struct Client {
    stream: TcpStream,
    next: u64,
}

impl Client {
    async fn connect(addr: &str) -> Client {
        let stream = TcpStream::connect(addr).await.unwrap();
        stream.set_nodelay(true).unwrap();
        Client { stream, next: 1 }
    }
    async fn send(&mut self, body: Body) -> u64 {
        let rid = self.next;
        self.next += 1;
        write_frame(&mut self.stream, &Envelope { request_id: rid, body: Some(body) }).await.unwrap();
        rid
    }
    async fn call(&mut self, body: Body) -> Body {
        let rid = self.send(body).await;
        let env = read_frame(&mut self.stream, DEFAULT_MAX_FRAME).await.unwrap().expect("a reply");
        assert_eq!(env.request_id, rid);
        env.body.unwrap()
    }
    async fn hello(addr: &str) -> Client {
        let mut c = Client::connect(addr).await;
        match c.call(Body::Hello(pb::Hello { protocol_version: 1, client: "test".into(), token: String::new() })).await {
            Body::HelloReply(r) => assert_eq!(r.protocol_version, 1),
            other => panic!("{other:?}"),
        }
        c
    }
    async fn open(&mut self) -> u64 {
        match self.call(Body::OpenSession(pb::OpenSession { cache: "demo.exr".into(), ..Default::default() })).await {
            Body::SessionOpened(s) => {
                assert_eq!((s.width, s.height), (64, 27));
                s.session
            }
            other => panic!("{other:?}"),
        }
    }
    async fn rig(&mut self, session: u64, json: &str) {
        match self.call(Body::SetRig(pb::SetRig { session, rig_json: json.into() })).await {
            Body::Ack(_) => {}
            other => panic!("{other:?}"),
        }
    }
    async fn frame(&mut self, session: u64) -> pb::Frame {
        match self.call(Body::FrameRequest(pb::FrameRequest { session, ..Default::default() })).await {
            Body::Frame(f) => f,
            other => panic!("{other:?}"),
        }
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

/// The frame of `rig` rendered by `relit render` (PNG -> RGBA8), for comparisons.
fn rendered(root: &Path, rig: &str) -> Vec<u8> {
    std::fs::write(root.join("cmp.json"), rig).unwrap();
    let out = root.join("cmp.png");
    let o = relit()
        .args(["render", "--no-shadows", "--cache"])
        .arg(root.join("demo.exr"))
        .arg("--rig")
        .arg(root.join("cmp.json"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut reader = png::Decoder::new(std::fs::File::open(&out).unwrap()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    reader.next_frame(&mut buf).unwrap();
    buf
}

#[tokio::test]
async fn deltas_coalesce_and_the_settled_frame_equals_a_batch_render() {
    let server = start("delta");
    let mut c = Client::hello(&server.addr).await;
    let s = c.open().await;
    c.rig(s, RIG).await;
    let before = c.frame(s).await;
    // A burst of 1000 deltas to one light, no acknowledgements (request id 0 streams).
    for k in 0..1000u64 {
        let mut fields = std::collections::HashMap::new();
        fields.insert("intensity".to_string(), num(20.0 + k as f64 * 0.01));
        let env = Envelope { request_id: 0, body: Some(Body::LightDelta(pb::LightDelta { session: s, light: "key".into(), fields, edit_id: k + 1 })) };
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
    let sa = a.open().await;
    a.rig(sa, RIG).await;
    let fa = a.frame(sa).await;

    // Another client: its session, its edits, its errors.
    let mut b = Client::hello(&server.addr).await;
    let sb = b.open().await;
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
    let s = c.open().await;
    c.rig(s, RIG).await;
    let before = c.frame(s).await;
    // Pixel (13, 12) of the 64x27 demo frame is on the painted sphere.
    match c.call(Body::PlaceHighlight(pb::PlaceHighlight { session: s, light: "key".into(), x: 13, y: 12, edit_id: 5 })).await {
        Body::Ack(_) => {}
        other => panic!("{other:?}"),
    }
    let after = c.frame(s).await;
    assert_eq!(after.last_edit_id, 5);
    assert_eq!(after.lights_dispatched, 1);
    assert_ne!(after.pixels, before.pixels);
    // A pixel with no surface (the top-left corner is wall, so ask outside the frame) is refused.
    let (code, m) = error_of(c.call(Body::PlaceHighlight(pb::PlaceHighlight { session: s, light: "key".into(), x: 999, y: 0, edit_id: 6 })).await);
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
