//! Hostile and broken inputs against the real tool and a real `relit serve`: forged EXR headers,
//! caches with NaN geometry, glTF URIs that lead out of the scene's folder or the server's
//! root, caches that name a scene outside the root, mapping files that are not mappings, and
//! direct manipulation that would produce an unusable light. Each is refused with a message
//! naming what was wrong, and none costs memory or reveals another file.
mod common;

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::client::Client;
use common::{bake_demo, bake_demo_flat, relit_cmd, TempDir};
use relit_proto::pb::{self, envelope::Body, ErrorCode};

/// What a finished child did: its exit code, stdout then stderr, and its peak resident set.
struct Run {
    code: Option<i32>,
    text: String,
    peak_rss_kb: i64,
}

/// Runs `cmd` to completion and reads its own peak RSS from wait4's rusage (per child, so
/// tests running beside this one do not mix in). Its address space is capped at 4 GiB, and it
/// is killed after 60 s: a reader that does allocate per pixel, or reads /dev/zero to the end,
/// fails this test instead of taking the machine.
fn run(mut cmd: Command) -> Run {
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let cap = libc::rlimit { rlim_cur: 4 << 30, rlim_max: 4 << 30 };
            libc::setrlimit(libc::RLIMIT_AS, &cap);
            Ok(())
        });
    }
    // Reaped by wait4 below, which also gives its peak memory.
    #[allow(clippy::zombie_processes)]
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn relit");
    let pid = child.id() as libc::pid_t;
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let watchdog = std::thread::spawn(move || {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(100));
            // SAFETY: signal 0 only probes; the pid is ours until wait4 below reaps it.
            if unsafe { libc::kill(pid, 0) } != 0 {
                return;
            }
        }
        // SAFETY: as above.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    let mut text = String::new();
    let _ = out.read_to_string(&mut text);
    text += &reader.join().unwrap();
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid out value; `pid` is our child, not yet reaped.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    watchdog.join().unwrap();
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Run { code, text, peak_rss_kb: usage.ru_maxrss }
}

fn relit(args: &[&str]) -> Run {
    let mut c = relit_cmd();
    c.args(args);
    run(c)
}

/// Sets the box2i attribute `name` of an EXR header to (0, 0) - (w - 1, h - 1) in place (the
/// attribute is "name\0box2i\0", a 4-byte size, then xMin, yMin, xMax, yMax as i32 LE).
fn patch_window(path: &Path, name: &str, w: i32, h: i32) {
    let mut bytes = std::fs::read(path).unwrap();
    let key = [name.as_bytes(), b"\0box2i\0"].concat();
    let at = bytes.windows(key.len()).position(|k| k == key).unwrap_or_else(|| panic!("{name} not in {}", path.display()));
    let box_at = at + key.len() + 4;
    for (k, v) in [0i32, 0, w - 1, h - 1].iter().enumerate() {
        bytes[box_at + 4 * k..box_at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).unwrap();
}

fn forge(from: &Path, to: &Path, w: i32, h: i32) {
    std::fs::copy(from, to).unwrap();
    patch_window(to, "dataWindow", w, h);
    patch_window(to, "displayWindow", w, h);
}

/// A 4x3 foreign cache (the `generic` mapping's AOVs: P, N, albedo, Z; every pixel covered)
/// with a NaN position at pixel (2, 1).
fn nan_cache(path: &Path) {
    let n = 12;
    let mut py = vec![0.5f32; n];
    py[4 + 2] = f32::NAN;
    let (zero, one, half) = (vec![0.0f32; n], vec![1.0f32; n], vec![0.5f32; n]);
    let channels: Vec<(&str, &[f32])> = vec![
        ("P.X", &half),
        ("P.Y", &py),
        ("P.Z", &zero),
        ("N.X", &zero),
        ("N.Y", &zero),
        ("N.Z", &one),
        ("albedo.R", &half),
        ("albedo.G", &half),
        ("albedo.B", &half),
        ("Z", &one),
    ];
    relit_engine::write_exr(path, 4, 3, &channels, false).unwrap();
}

/// A one-triangle glTF (no camera: relit frames it with 'auto') whose 36-byte buffer is `uri`.
fn triangle_gltf(path: &Path, uri: &str) {
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"uri":"{uri}","byteLength":36}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}]}}"#
    );
    std::fs::write(path, json).unwrap();
}

fn triangle_bin(path: &Path) {
    let tri: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, tri).unwrap();
}

fn refusal(b: Body) -> (i32, String) {
    match b {
        Body::Error(e) => (e.code, e.message),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// The issue's figures: a file of tens of kilobytes claiming 8000 x 8000 pixels cost 5.9 GB
/// before it failed, 100000 x 100000 threw std::bad_alloc. `relit info` now refuses both from
/// the header, with exit code 3, naming the file, the claim and the limit, and peaks within
/// 32 MiB of what it takes to describe the real 64x27 cache they were forged from (the
/// refusal allocates nothing per pixel; 32 MiB is noise room, 1/180 of the old cost).
#[test]
fn info_refuses_forged_huge_headers_from_the_header_in_bounded_memory() {
    let dir = TempDir::new("hostile-info");
    let real = dir.join("demo.exr");
    // A flat cache: ZIP chunks of 16 lines, as renderers' caches are (a deep one's ZIPS chunks
    // are a line each, and its forgery is refused below by its offset table).
    bake_demo_flat(&real, "64x27");
    let baseline = relit(&["info", real.to_str().unwrap()]);
    assert_eq!(baseline.code, Some(0), "{}", baseline.text);

    let forged = dir.join("forged.exr");
    forge(&real, &forged, 8000, 8000);
    let bytes = std::fs::metadata(&forged).unwrap().len();
    let r = relit(&["info", forged.to_str().unwrap()]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    for piece in [forged.to_str().unwrap(), "claims 8000 x 8000 pixels", &format!("its {bytes} bytes"), "zip compression (at most 1032:1"] {
        assert!(r.text.contains(piece), "no {piece:?} in: {}", r.text);
    }
    assert!(
        r.peak_rss_kb < baseline.peak_rss_kb + 32 * 1024,
        "peak {} KiB vs {} KiB describing the real cache",
        r.peak_rss_kb,
        baseline.peak_rss_kb
    );

    let huge = dir.join("huge.exr");
    forge(&real, &huge, 100_000, 100_000);
    let r = relit(&["info", huge.to_str().unwrap()]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains("the data window claims 100000 x 100000 pixels; the limit is 65536 per side"), "{}", r.text);
    assert!(r.peak_rss_kb < baseline.peak_rss_kb + 32 * 1024, "peak {} KiB", r.peak_rss_kb);

    // A fragment cache (deep) forged the same way: refused from its header too.
    let deep = dir.join("deep.exr");
    bake_demo(&deep, "64x27");
    let forged_deep = dir.join("forged_deep.exr");
    forge(&deep, &forged_deep, 8000, 8000);
    let r = relit(&["info", forged_deep.to_str().unwrap()]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains("claims 8000 x 8000 pixels in 8000 chunks"), "{}", r.text);
    assert!(r.peak_rss_kb < baseline.peak_rss_kb + 32 * 1024, "peak {} KiB", r.peak_rss_kb);
}

/// A cache whose covered pixels hold NaN positions used to open; then every delta failed.
/// Now `relit info` and OpenSession refuse it, counting the pixels and naming the first.
#[tokio::test]
async fn nan_geometry_and_forged_headers_never_open_a_session() {
    let dir = TempDir::new("hostile-serve");
    nan_cache(&dir.join("nan.exr"));
    bake_demo_flat(&dir.join("demo.exr"), "64x27");
    forge(&dir.join("demo.exr"), &dir.join("forged.exr"), 8000, 8000);
    let expected = "P is not finite at 1 covered pixel (first at x=2, y=1, channel P.Y";
    let r = relit(&["info", "--mapping", "generic", dir.path("nan.exr").as_str()]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains(expected), "{}", r.text);

    let server = common::Server::start(&dir.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let (code, m) = refusal(
        c.open_session(pb::OpenSession { cache: "nan.exr".into(), mapping: "generic".into(), no_shadows: true, ..Default::default() })
            .await,
    );
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("nan.exr") && m.contains(expected), "{m}");
    let (code, m) = refusal(c.open_session(pb::OpenSession { cache: "forged.exr".into(), no_shadows: true, ..Default::default() }).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("claims 8000 x 8000 pixels"), "{m}");
    // The connection and the server go on: a good cache still opens.
    match c.open_session(pb::OpenSession { cache: "demo.exr".into(), no_shadows: true, ..Default::default() }).await {
        Body::SessionOpened(s) => assert_eq!((s.width, s.height), (64, 27)),
        other => panic!("{other:?}"),
    }
}

/// `../outside/secret.txt` used to be read (and a byteLength mismatch told its size). The CLI
/// reads only inside the scene's folder; the service only inside its root, both for a
/// `shadow_geometry` it is given and for the scene a cache header names (which a crafted cache
/// sets to anything).
#[tokio::test]
async fn scenes_read_nothing_outside_the_scene_folder_or_the_root() {
    let dir = TempDir::new("hostile-gltf");
    let (root, outside) = (dir.join("root"), dir.join("outside"));
    std::fs::create_dir_all(&root).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::write(outside.join("secret.txt"), "s".repeat(12345)).unwrap();
    triangle_gltf(&root.join("escape.gltf"), "../outside/secret.txt");

    // The CLI.
    let r = relit(&[
        "bake",
        "--quiet",
        "--scene",
        root.join("escape.gltf").to_str().unwrap(),
        "--res",
        "8x8",
        "--out",
        dir.path("x.exr").as_str(),
    ]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains("URI '../outside/secret.txt' is outside the allowed folder"), "{}", r.text);
    assert!(!r.text.contains("12345"), "the target's size shows: {}", r.text);

    // A real scene outside the root, baked into a cache that then sits inside the root.
    triangle_bin(&outside.join("tri.bin"));
    triangle_gltf(&outside.join("real.gltf"), "tri.bin");
    let baked = relit(&[
        "bake",
        "--quiet",
        "--scene",
        outside.join("real.gltf").to_str().unwrap(),
        "--res",
        "8x8",
        "--ao-samples",
        "0",
        "--out",
        root.join("crafted.exr").to_str().unwrap(),
    ]);
    assert_eq!(baked.code, Some(0), "{}", baked.text);
    // And one inside, as a stand-in that must still load.
    triangle_bin(&root.join("tri.bin"));
    triangle_gltf(&root.join("inside.gltf"), "tri.bin");

    let server = common::Server::start(&root, &[]);
    let mut c = Client::hello(&server.addr).await;
    let (code, m) = refusal(
        c.open_session(pb::OpenSession { cache: "crafted.exr".into(), shadow_geometry: "escape.gltf".into(), ..Default::default() }).await,
    );
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("URI '../outside/secret.txt' is outside the allowed folder"), "{m}");
    assert!(!m.contains("12345"), "the target's size shows: {m}");
    let (code, m) = refusal(c.open_session(pb::OpenSession { cache: "crafted.exr".into(), ..Default::default() }).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("real.gltf") && m.contains("the scene file is outside the allowed folder"), "{m}");
    match c.open_session(pb::OpenSession { cache: "crafted.exr".into(), shadow_geometry: "inside.gltf".into(), ..Default::default() }).await
    {
        Body::SessionOpened(s) => assert_eq!((s.width, s.height), (8, 8)),
        other => panic!("{other:?}"),
    }
}

/// A mapping of /dev/zero grew memory without bound; a mapping of any file quoted its first
/// line back. Now only small regular files are read, and messages name the line, not its text.
#[test]
fn mapping_files_are_small_regular_files_and_never_quoted() {
    let dir = TempDir::new("hostile-map");
    let cache = dir.join("demo.exr");
    bake_demo(&cache, "16x7");
    let cache = cache.to_str().unwrap();
    let r = relit(&["info", cache, "--mapping", "/dev/zero"]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains("/dev/zero is not a regular file"), "{}", r.text);

    std::fs::write(dir.join("secret.map"), "TOPSECRET hunter2\nmore secrets\n").unwrap();
    let r = relit(&["info", cache, "--mapping", dir.path("secret.map").as_str()]);
    assert_eq!(r.code, Some(3), "{}", r.text);
    assert!(r.text.contains("secret.map: line 1: unknown relit channel name"), "{}", r.text);
    assert!(!r.text.contains("TOPSECRET") && !r.text.contains("hunter2"), "the file's content shows: {}", r.text);
    // Presets by name still work.
    let r = relit(&["info", cache, "--mapping", "generic"]);
    assert_eq!(r.code, Some(0), "{}", r.text);
}

/// Direct manipulation through the service: a placement that would give a non-finite light
/// (here a bulb so far away that its distance overflows f32) is refused naming the pixel,
/// and the session goes on; it used to be queued, and every frame after it was NaN.
#[tokio::test]
async fn a_placement_that_would_give_a_non_finite_light_is_refused_by_the_service() {
    let dir = TempDir::new("hostile-manip");
    bake_demo(&dir.join("demo.exr"), "64x27");
    let server = common::Server::start(&dir.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let s = match c.open_session(pb::OpenSession { cache: "demo.exr".into(), no_shadows: true, ..Default::default() }).await {
        Body::SessionOpened(s) => s.session,
        other => panic!("{other:?}"),
    };
    let rig = r#"{"relit_rig": 1, "lights": [
      {"name": "far", "type": "omni", "position": [1e38, 1e38, 1e38], "aim": [1e38, 1e38, 0], "intensity": 20}
    ]}"#;
    match c.call(Body::SetRig(pb::SetRig { session: s, rig_json: rig.into() })).await {
        Body::Ack(_) => {}
        other => panic!("{other:?}"),
    }
    // Pixel (13, 12) of the 64x27 demo frame is on the painted sphere.
    let (code, m) =
        refusal(c.call(Body::PlaceHighlight(pb::PlaceHighlight { session: s, light: "far".into(), x: 13, y: 12, edit_id: 1 })).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("pixel (13, 12)") && m.contains("not finite"), "{m}");
    match c.call(Body::FrameRequest(pb::FrameRequest { session: s, ..Default::default() })).await {
        Body::Frame(f) => assert_eq!(f.last_edit_id, 0, "the refused edit was not applied"),
        other => panic!("{other:?}"),
    }
}
