//! A server shared by many clients, tried as hostile or careless clients would: every shared
//! resource has a limit that says no with the figure, and one client's excess never reaches
//! another. Each test runs a real `relit serve` on its own root.
mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::client::{error_of, spots, Client};
use common::{bake_demo, bake_demo_flat, relit_cmd, text, Server, TempDir};
use relit_proto::pb::{self, envelope::Body, ErrorCode};

/// A root with a 64x27 demo cache (`demo.exr`) and a server on it.
fn serve(tag: &str, args: &[&str]) -> (TempDir, Server) {
    let dir = TempDir::new(&format!("limits-{tag}"));
    bake_demo(&dir.join("demo.exr"), "64x27");
    let server = Server::start(&dir.0, args);
    (dir, server)
}

#[tokio::test]
async fn sockets_that_never_say_hello_cannot_hold_the_server() {
    let (_dir, server) = serve("hello", &["--max-pending", "4", "--handshake-timeout", "2", "--max-connections", "8"]);
    let mut a = Client::hello(&server.addr).await;
    let s = a.open("demo.exr").await;
    a.rig(s, &spots(2)).await;
    // Twelve silent sockets: four take the handshake slots, the rest are refused at once.
    let mut silent = Vec::new();
    for _ in 0..12 {
        silent.push(Client::connect(&server.addr).await);
    }
    let mut busy = 0;
    for c in silent.iter_mut().skip(4) {
        let env = tokio::time::timeout(Duration::from_secs(5), c.read()).await.expect("refused at once").expect("a BUSY frame");
        let (code, m) = error_of(env.body.unwrap());
        assert_eq!(code, ErrorCode::Busy, "{m}");
        assert!(m.contains("--max-pending"), "{m}");
        busy += 1;
    }
    assert_eq!(busy, 8);
    // The authenticated client is served meanwhile.
    a.frame(s).await;
    // The four holding slots are closed at the deadline (2 s), with a reason.
    for c in silent.iter_mut().take(4) {
        let env = tokio::time::timeout(Duration::from_secs(10), c.read()).await.expect("closed at the deadline");
        let (code, m) = error_of(env.expect("a last frame saying why").body.unwrap());
        assert_eq!(code, ErrorCode::Unexpected);
        assert!(m.contains("handshake deadline"), "{m}");
        assert!(c.read().await.is_none(), "then the connection closes");
    }
    // And everyone else gets in again.
    let mut b = Client::hello(&server.addr).await;
    let s2 = b.open("demo.exr").await;
    b.rig(s2, &spots(1)).await;
    b.frame(s2).await;
    // Before Hello, a frame is at most 64 KiB: a client nobody knows cannot make the server
    // buffer megabytes.
    let mut big = Client::connect(&server.addr).await;
    let huge = Body::Hello(pb::Hello { protocol_version: 1, client: "x".repeat(100 << 10), token: String::new() });
    let (code, m) = error_of(big.call_unchecked(huge).await);
    assert_eq!(code, ErrorCode::TooLarge, "{m}");
}

#[test]
fn tokens_are_never_empty_and_come_from_the_environment_or_a_file() {
    let dir = TempDir::new("tokens");
    for args in [&["--token", ""][..], &["--token", "  "], &["--listen", "0.0.0.0:0", "--token", ""]] {
        let o = relit_cmd().args(["serve", "--root"]).arg(&dir.0).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains("token is empty"), "{args:?}: {}", text(&o));
    }
    let o = relit_cmd().args(["serve", "--root"]).arg(&dir.0).env("RELIT_TOKEN", "").output().unwrap();
    assert_eq!(o.status.code(), Some(2), "an empty RELIT_TOKEN is refused too: {}", text(&o));
    std::fs::write(dir.join("tokens"), "bad line with four words\n").unwrap();
    let o = relit_cmd().args(["serve", "--root"]).arg(&dir.0).args(["--token-file"]).arg(dir.join("tokens")).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("line 1") && !text(&o).contains("four words"), "never echoes a token line: {}", text(&o));
}

#[tokio::test]
async fn tokens_from_the_environment_and_a_file_admit_their_identities() {
    let dir = TempDir::new("token-ids");
    // From the environment (not on the command line, where `ps` shows it).
    let mut cmd = relit_cmd();
    cmd.env("RELIT_TOKEN", "env-s3cret");
    let server = Server::start_cmd(cmd, &dir.0, &[], None);
    let (_, reply) = Client::try_hello(&server.addr, "wrong").await;
    assert_eq!(error_of(reply).0, ErrorCode::Auth);
    let (_, reply) = Client::try_hello(&server.addr, "").await;
    assert_eq!(error_of(reply).0, ErrorCode::Auth);
    Client::hello_with(&server.addr, "env-s3cret").await;
    drop(server);
    // From a file: one identity a line.
    std::fs::write(dir.join("tokens"), "# who\nalice a-s3cret\nfarm f-s3cret admin\n").unwrap();
    let tokens = dir.path("tokens");
    let server = Server::start(&dir.0, &["--token-file", &tokens, "--listen", "0.0.0.0:0"]);
    let addr = server.addr.replace("0.0.0.0", "127.0.0.1");
    Client::hello_with(&addr, "a-s3cret").await;
    Client::hello_with(&addr, "f-s3cret").await;
    let (_, reply) = Client::try_hello(&addr, "a-s3cre").await;
    assert_eq!(error_of(reply).0, ErrorCode::Auth);
}

#[tokio::test]
async fn sessions_are_capped_per_connection_and_per_server() {
    let (_dir, server) = serve("sessions", &["--max-sessions-per-connection", "2", "--max-sessions", "3"]);
    let mut a = Client::hello(&server.addr).await;
    let a1 = a.open("demo.exr").await;
    a.open("demo.exr").await;
    let open = pb::OpenSession { cache: "demo.exr".into(), no_shadows: true, ..Default::default() };
    let (code, m) = error_of(a.open_session(open.clone()).await);
    assert_eq!(code, ErrorCode::Busy);
    assert!(m.contains("--max-sessions-per-connection 2") && m.contains("2 sessions open"), "{m}");
    let mut b = Client::hello(&server.addr).await;
    b.open("demo.exr").await;
    let (code, m) = error_of(b.open_session(open.clone()).await);
    assert_eq!(code, ErrorCode::Busy);
    assert!(m.contains("--max-sessions 3") && m.contains("3 sessions open"), "{m}");
    // A closed session gives its slot back at once.
    assert!(matches!(a.call(Body::CloseSession(pb::CloseSession { session: a1 })).await, Body::Ack(_)));
    b.open("demo.exr").await;
}

#[tokio::test]
async fn one_memory_budget_is_shared_by_every_session() {
    let dir = TempDir::new("limits-memory");
    // A flat cache, as the figures below are: a fragment cache's session holds its fragments too.
    bake_demo_flat(&dir.join("shot.exr"), "320x134");
    // 100 MiB: two sessions with a 30-light rig each fit (about 41 MiB each: 8 MiB of cache,
    // 33 MiB of buffers), a third's rig does not even find its fixed buffers (about 19 MiB).
    let server = Server::start(&dir.0, &["--memory-budget-mb", "100"]);
    let mut c = Client::hello(&server.addr).await;
    let rig = spots(30);
    let s1 = c.open("shot.exr").await;
    c.rig(s1, &rig).await;
    let s2 = c.open("shot.exr").await;
    c.rig(s2, &rig).await;
    let s3 = c.open("shot.exr").await;
    let (code, m) = error_of(c.set_rig(s3, &rig).await);
    assert_eq!(code, ErrorCode::Busy, "{m}");
    assert!(m.contains("a rig of 30 lights at 320x134 needs") && m.contains("are free") && m.contains("--memory-budget-mb"), "{m}");
    // The refused session keeps working without a rig; the others are untouched.
    c.frame(s1).await;
    // Memory comes back when a session closes: CloseSession answers once it has.
    assert!(matches!(c.call(Body::CloseSession(pb::CloseSession { session: s1 })).await, Body::Ack(_)));
    c.rig(s3, &rig).await;
    c.frame(s3).await;
}

#[tokio::test]
async fn rigs_have_a_light_limit_and_requests_size_limits() {
    let (_dir, server) = serve("lights", &["--max-lights", "20"]);
    let mut c = Client::hello(&server.addr).await;
    let s = c.open("demo.exr").await;
    let (code, m) = error_of(c.set_rig(s, &spots(21)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("21 lights") && m.contains("--max-lights"), "{m}");
    c.rig(s, &spots(20)).await;
    let add = Body::AddLight(pb::AddLight {
        session: s,
        light_json: r#"{"name": "x", "type": "omni", "position": [0, 2, 0]}"#.into(),
        edit_id: 1,
    });
    let (code, m) = error_of(c.call(add).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("20 lights") && m.contains("--max-lights 20"), "{m}");
    // 100k fields in a delta: refused at once with the count, and a short message.
    let fields = (0..100_000).map(|i| (format!("nosuchfield{i}"), pb::Value { kind: Some(pb::value::Kind::Number(1.0)) })).collect();
    let t = Instant::now();
    let (code, m) = error_of(c.call(Body::LightDelta(pb::LightDelta { session: s, light: "l0".into(), fields, edit_id: 2 })).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("100000 fields") && m.len() < 300, "{m}");
    // Generous: decoding the 2.5 MB message is all the work there is (tens of ms); a second
    // is far from the 15 s the unbounded check took.
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    c.frame(s).await;
    // An exposure out of range reads as a number, not 309 digits.
    let req = Body::FrameRequest(pb::FrameRequest { session: s, exposure: 1e308, ..Default::default() });
    let (code, m) = error_of(c.call(req).await);
    assert_eq!(code, ErrorCode::BadInput);
    assert!(m.contains("1e308") && m.len() < 120, "{m}");
}

#[tokio::test]
async fn a_rig_of_a_hundred_thousand_lights_is_refused_with_the_count() {
    let (_dir, server) = serve("100k", &[]);
    let mut c = Client::hello(&server.addr).await;
    let s = c.open("demo.exr").await;
    let lights: Vec<String> = (0..100_000).map(|i| format!(r#"{{"name":"l{i}","type":"omni","position":[0,2,0]}}"#)).collect();
    let rig = format!(r#"{{"relit_rig": 1, "lights": [{}]}}"#, lights.join(","));
    let mut other = Client::hello(&server.addr).await;
    let so = other.open("demo.exr").await;
    other.rig(so, &spots(3)).await;
    let (code, m) = error_of(c.set_rig(s, &rig).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("100000 lights") && m.contains("--max-lights"), "{m}");
    // Everybody is served afterwards, the sender too.
    other.frame(so).await;
    c.rig(s, &spots(2)).await;
    c.frame(s).await;
}

trait Unchecked {
    async fn call_unchecked(&mut self, body: Body) -> Body;
}

impl Unchecked for Client {
    /// A call whose reply may carry request id 0 (a refusal before the request was read).
    async fn call_unchecked(&mut self, body: Body) -> Body {
        self.send(body).await;
        self.read().await.expect("a reply").body.unwrap()
    }
}

#[tokio::test]
async fn a_client_that_leaves_while_its_rig_loads_stops_costing_the_server() {
    let dir = TempDir::new("limits-leave");
    bake_demo(&dir.join("shot.exr"), "720x301");
    let log = dir.join("serve.log");
    let server = Server::start_logged(&dir.0, &[], &log);
    let mut b = Client::hello(&server.addr).await;
    let sb = b.open("shot.exr").await;
    b.rig(sb, &spots(2)).await;
    // 400 lights at 720x301 take tens of seconds to load on lavapipe here (about 0.1 s a
    // light to set up): the client leaves one second in.
    let mut a = Client::hello(&server.addr).await;
    let sa = a.open("shot.exr").await;
    a.send(Body::SetRig(pb::SetRig { session: sa, rig_json: spots(400) })).await;
    tokio::time::sleep(Duration::from_secs(1)).await;
    drop(a);
    let left = Instant::now();
    // Its session's render thread stops the load and ends; "promptly" is 10 s here, a fraction
    // of the load it was spared (on a busy machine a light's setup alone can take 0.2 s).
    let done = format!("session={sa}");
    loop {
        let text = std::fs::read_to_string(&log).unwrap();
        if text.lines().any(|l| l.contains("render thread done") && l.contains(&done)) {
            break;
        }
        assert!(left.elapsed() < Duration::from_secs(10), "session {sa} still loading 10 s after its client left:\n{text}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // The other client was served throughout, and is still.
    b.frame(sb).await;
}

#[tokio::test]
async fn memory_is_returned_when_sessions_close() {
    let dir = TempDir::new("limits-rss");
    bake_demo(&dir.join("shot.exr"), "320x134");
    let server = Server::start(&dir.0, &[]);
    // Warm-up: the first session compiles the kernels and grows the server's pools, which stay.
    let mut w = Client::hello(&server.addr).await;
    let s = w.open("shot.exr").await;
    w.rig(s, &spots(4)).await;
    w.frame(s).await;
    drop(w);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let base = server.rss();
    // Eight sessions of 30 lights, two with shadows (the demo set's geometry, shared).
    let mut clients = Vec::new();
    for k in 0..8 {
        let mut c = Client::hello(&server.addr).await;
        let o = pb::OpenSession { cache: "shot.exr".into(), no_shadows: k >= 2, ..Default::default() };
        let Body::SessionOpened(opened) = c.open_session(o).await else { panic!("open") };
        c.rig(opened.session, &spots(30)).await;
        c.frame(opened.session).await;
        clients.push(c);
    }
    let peak = server.rss();
    assert!(peak > base + (200 << 20), "the sessions should hold hundreds of MB: base {base}, peak {peak}");
    drop(clients);
    // Back within 10% of the start (the issue's bound) once their threads have ended.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let now = server.rss();
        if now <= base + base / 10 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "RSS {} MiB after the sessions closed, {} MiB before (peak {} MiB)",
            now >> 20,
            base >> 20,
            peak >> 20
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test]
async fn a_session_mapping_resolves_under_the_root_and_is_never_quoted() {
    let (dir, server) = serve("mapping", &[]);
    let outside = TempDir::new("limits-mapping-outside");
    std::fs::write(outside.join("secret.map"), "Kd top-secret-first-line\n").unwrap();
    std::fs::write(dir.join("bad.map"), "this-line-is-secret and more words\n").unwrap();
    let mut c = Client::hello(&server.addr).await;
    let open =
        |mapping: &str| pb::OpenSession { cache: "demo.exr".into(), mapping: mapping.into(), no_shadows: true, ..Default::default() };
    let secret = outside.path("secret.map");
    for m in ["/etc/passwd", "/dev/zero", secret.as_str(), "../secret.map"] {
        let (code, msg) = error_of(c.open_session(open(m)).await);
        assert_eq!(code, ErrorCode::Path, "{m}: {msg}");
        assert!(msg.contains("outside the server's root") && !msg.contains("root:x") && !msg.contains("top-secret"), "{m}: {msg}");
    }
    // A mapping file under the root is read, and its bad line is named, not quoted.
    let (code, msg) = error_of(c.open_session(open("bad.map")).await);
    assert_eq!(code, ErrorCode::BadInput, "{msg}");
    assert!(msg.contains("line 1") && !msg.contains("this-line-is-secret"), "{msg}");
    // The connection is still good.
    let s = c.open("demo.exr").await;
    c.rig(s, &spots(1)).await;
}

/// A spot with every component a rig on the farm has (shape, barn doors, noise, two flags):
/// a light kernel that costs milliseconds even at a small size on lavapipe.
fn heavy_spots(n: usize) -> String {
    let lights: Vec<String> = (0..n)
        .map(|i| {
            let x = (i % 13) as f64 * 0.3 - 1.8;
            format!(
                r#"{{"name": "h{i}", "type": "spot", "position": [{x}, 3, 3], "aim": [0, 0.5, 0], "intensity": 1,
                    "width": 0.6, "height": 0.5, "wedge": 0.1, "barnleft": 0.5, "barnright": 0.6, "noiseamp": 0.3, "falloff": 2,
                    "blockers": [{{"center": [0.3, 1.5, 1], "width": 0.2, "height": 0.2}}, {{"center": [-0.4, 1.2, 1]}}]}}"#
            )
        })
        .collect();
    format!(r#"{{"relit_rig": 1, "lights": [{}]}}"#, lights.join(",\n"))
}

#[tokio::test]
async fn a_big_rig_loads_in_slices_that_let_other_sessions_through() {
    let dir = TempDir::new("limits-slices");
    bake_demo(&dir.join("shot.exr"), "320x134");
    bake_demo(&dir.join("small.exr"), "64x27");
    let log = dir.join("serve.log");
    // The scheduler says when a rig's first (whole-rig) frame starts; the connection says when
    // it has served a request: the log's order is the order things happened in.
    let mut cmd = relit_cmd();
    cmd.env("RELIT_LOG", "info,relit_compute::scheduler=debug,relit_server::service::connection=debug");
    let server = Server::start_cmd(cmd, &dir.0, &[], Some(&log));
    let mut b = Client::hello(&server.addr).await;
    let sb = b.open("small.exr").await;
    b.rig(sb, &spots(1)).await;
    // B asks for frames for as long as A's rig loads.
    let loading = Arc::new(AtomicBool::new(true));
    let streamer = {
        let loading = loading.clone();
        tokio::spawn(async move {
            let mut frames = 0;
            while loading.load(Ordering::Relaxed) {
                b.frame(sb).await;
                frames += 1;
            }
            frames
        })
    };
    let mut a = Client::hello(&server.addr).await;
    let sa = a.open("shot.exr").await;
    a.rig(sa, &heavy_spots(150)).await;
    loading.store(false, Ordering::Relaxed);
    let frames = streamer.await.unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let a_session = format!("session={sa}");
    let first = lines
        .iter()
        .position(|l| l.contains("first frame next") && l.contains(&a_session))
        .unwrap_or_else(|| panic!("no first-frame line:\n{text}"));
    let set =
        lines.iter().position(|l| l.contains("rig set") && l.contains(&a_session)).unwrap_or_else(|| panic!("no rig-set line:\n{text}"));
    // B's connection is the first one (conn=1); A's requests are on conn=2.
    let served = lines[first..set].iter().filter(|l| l.contains("message=served") && l.contains("conn=1")).count();
    eprintln!("B was served {served} times while A's rig's first frame rendered");
    // One submission for the whole first frame (150 heavy kernels, about a second here) let
    // none of B's frames through; in slices of 4 dispatches, B is served between them.
    assert!(served >= 3, "B was served {served} times while A's rig's first frame rendered (B asked for {frames} frames in all)");
}
