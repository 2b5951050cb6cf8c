//! `relit render --frames` as a farm runs it: per-frame caches, an animated rig, frames that
//! equal single-frame renders bit for bit, resuming with --skip-existing, the exit codes and
//! messages of bad ranges and missing caches, and no partial file under a final name.
mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{relit, text, TempDir};

/// Two lights: the key's intensity and position are keyed (linear) over frames 1..3, the fill's
/// colour eases (smooth) between frames 1 and 3.
const ANIMATED: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": {"keys": [[1, [1, 3, 2]], [3, [3, 3, 4]]]},
   "intensity": {"keys": [[1, 10], [3, 20]], "interp": "linear"}},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4,
   "color": {"keys": [[1, [1, 0.5, 0.25]], [3, [0.25, 0.5, 1]]], "interp": "smooth"}}
]}"#;

/// ANIMATED at frame 2, written by hand: linear midpoints, and smoothstep's midpoint is the
/// mean of the keys too.
const AT_FRAME_2: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": [2, 3, 3], "intensity": 15},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4, "color": [0.625, 0.5, 0.625]}
]}"#;

/// ANIMATED at frame 3: the last keys.
const AT_FRAME_3: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": [3, 3, 4], "intensity": 20},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4, "color": [0.25, 0.5, 1]}
]}"#;

/// Bakes one small demo cache and copies it to shot.0001..3.exr (bake has no per-frame camera).
fn caches(dir: &TempDir, frames: &[u32]) {
    let first = dir.path("base.exr");
    // 4 spp: a fragment cache with edge pixels of two and three fragments, as the demo bakes.
    let o = relit(&["bake", "--scene", "demo", "--res", "64x27", "--spp", "4", "--ao-samples", "0", "--out", &first, "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    for f in frames {
        std::fs::copy(&first, dir.path(&format!("shot.{f:04}.exr"))).unwrap();
    }
}

fn png_pixels(path: &str) -> Vec<u8> {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap_or_else(|e| panic!("{path}: {e}")));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{path} does not decode: {e}"));
    buf.truncate(info.buffer_size());
    buf
}

#[test]
fn a_chunk_renders_resumes_and_matches_single_frames() {
    let dir = TempDir::new("chunk");
    caches(&dir, &[1, 2, 3]);
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    std::fs::create_dir_all(dir.path("out")).unwrap();
    let cache = dir.path("shot.####.exr");
    let out = dir.path("out/shot.####.png");
    let o = relit(&["render", "--frames", "1-3", "--cache", &cache, "--rig", &rig, "--out", &out]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    for want in [
        "relit: frame 1 (1/3) done in",
        "relit: frame 3 (3/3) done in",
        "TR_PROGRESS 033%",
        "TR_PROGRESS 100%",
        "3 of 3 frames rendered, 0 skipped, 0 failed",
        "frames/s",
        "lighting",
    ] {
        assert!(t.contains(want), "no '{want}' in:\n{t}");
    }
    for f in 1..=3 {
        assert!(!png_pixels(&dir.path(&format!("out/shot.{f:04}.png"))).is_empty());
    }
    // Frame 2 equals a single-frame render of the rig evaluated at frame 2, bit for bit (every
    // sequence frame is settled in the canonical order).
    let still_rig = dir.path("still.json");
    std::fs::write(&still_rig, AT_FRAME_2).unwrap();
    let still = dir.path("still.png");
    let o = relit(&["render", "--cache", &dir.path("shot.0002.exr"), "--rig", &still_rig, "--out", &still]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(png_pixels(&still) == png_pixels(&dir.path("out/shot.0002.png")), "frame 2 differs from the single-frame render");
    assert!(png_pixels(&still) != png_pixels(&dir.path("out/shot.0001.png")), "the animation changes frames");

    // Resume: frame 2 is gone (a killed chunk); 1 and 3 are skipped and reported as such.
    std::fs::remove_file(dir.path("out/shot.0002.png")).unwrap();
    let o = relit(&["render", "--frames", "1-3", "--skip-existing", "--cache", &cache, "--rig", &rig, "--out", &out]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("relit: frame 1 (1/3) skipped:"), "{t}");
    assert!(t.contains("relit: frame 3 (3/3) skipped:"), "{t}");
    assert!(t.contains("relit: frame 2 (2/3) done"), "{t}");
    assert!(t.contains("1 of 3 frames rendered, 2 skipped, 0 failed"), "{t}");
    assert!(png_pixels(&still) == png_pixels(&dir.path("out/shot.0002.png")));

    // A static cache (no padding) serves every frame, with one scheduler fed changed lights.
    let exr = dir.path("out/still.@@@.exr");
    let o = relit(&["render", "--frames", "1,3", "--cache", &dir.path("base.exr"), "--rig", &rig, "--out", &exr]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    // Frame 1 sets both lights; at frame 3 both have moved: two more updates.
    assert!(t.contains("1 schedulers, 4 light updates"), "{t}");
    // Every light moves, so the scheduler keeps no light buffers; its frames are still the
    // single-frame renders' bits.
    let png = dir.path("out/static.@@@.png");
    let o = relit(&["render", "--frames", "1,3", "--cache", &dir.path("base.exr"), "--rig", &rig, "--out", &png]);
    assert!(o.status.success(), "{}", text(&o));
    let last_rig = dir.path("last.json");
    std::fs::write(&last_rig, AT_FRAME_3).unwrap();
    let last = dir.path("last.png");
    let o = relit(&["render", "--cache", &dir.path("base.exr"), "--rig", &last_rig, "--out", &last]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(png_pixels(&last) == png_pixels(&dir.path("out/static.003.png")), "static cache, frame 3");
    // A rig without keyframes: nothing changes after the first frame, nothing re-renders.
    let o = relit(&[
        "render",
        "--frames",
        "1-3",
        "--cache",
        &dir.path("base.exr"),
        "--rig",
        &still_rig,
        "--out",
        &dir.path("out/same.####.png"),
    ]);
    let t = text(&o);
    assert!(o.status.success() && t.contains("1 schedulers, 2 light updates"), "{t}");
    assert!(Path::new(&dir.path("out/still.001.exr")).is_file() && Path::new(&dir.path("out/still.003.exr")).is_file());
}

#[test]
fn bad_arguments_exit_2_and_name_the_bad_part() {
    let dir = TempDir::new("usage");
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    let cache = dir.path("shot.####.exr");
    let out = dir.path("shot.####.png");
    for (frames, want) in [
        ("1-x5", "--frames 1-x5: \"x5\" is not a frame number"),
        ("10-1", "--frames 10-1: \"10-1\" is reversed"),
        ("1-10x0", "the step 0 must be at least 1"),
        ("1,2,2", "frame 2 is named twice"),
    ] {
        let o = relit(&["render", "--frames", frames, "--cache", &cache, "--rig", &rig, "--out", &out]);
        assert_eq!(o.status.code(), Some(2), "{frames}: {}", text(&o));
        assert!(text(&o).contains(want), "{frames}: no '{want}' in {}", text(&o));
    }
    let o = relit(&["render", "--frames", "1-3", "--cache", &cache, "--rig", &rig, "--out", &dir.path("flat.png")]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("need a frame number in the name"), "{}", text(&o));
}

#[test]
fn a_missing_cache_stops_the_chunk_with_exit_3() {
    let dir = TempDir::new("missing");
    caches(&dir, &[1, 2]);
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    let out = dir.path("shot.####.png");
    let o = relit(&["render", "--frames", "1-3", "--cache", &dir.path("shot.####.exr"), "--rig", &rig, "--out", &out]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("ERROR : frame 3 (3/3):"), "{t}");
    assert!(t.contains("shot.0003.exr"), "the message names the missing file:\n{t}");
    assert!(t.contains("2 of 3 frames rendered, 0 skipped, 1 failed"), "{t}");
    assert!(!png_pixels(&dir.path("shot.0002.png")).is_empty());
    assert!(!Path::new(&dir.path("shot.0003.png")).exists());

    // A rig that is invalid at one frame only: the error names the frame, light and field.
    std::fs::write(
        &rig,
        r#"{"relit_rig": 1, "lights": [{"name": "key", "type": "omni", "position": [1, 2, 3],
        "intensity": {"keys": [[1, 1], [2, -1]], "interp": "step"}}]}"#,
    )
    .unwrap();
    let o = relit(&["render", "--frames", "1-2", "--cache", &dir.path("shot.####.exr"), "--rig", &rig, "--out", &out]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("ERROR : frame 2") && t.contains("at frame 2") && t.contains("key") && t.contains("intensity"), "{t}");
}

#[test]
fn a_killed_chunk_leaves_only_whole_files_under_final_names() {
    let dir = TempDir::new("kill");
    caches(&dir, &[]);
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    let out = dir.path("shot.####.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_relit"))
        .args(["render", "--frames", "1-400", "--cache", &dir.path("base.exr"), "--rig", &rig, "--out", &out])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL: no cleanup runs) once a few frames are written, mid-write or not.
    let written =
        || std::fs::read_dir(&dir.0).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".png")).count();
    while written() < 5 {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("relit ended before it was killed: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    for entry in std::fs::read_dir(&dir.0).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.starts_with("shot.") && name.ends_with(".png") {
            assert!(!png_pixels(&dir.path(&name)).is_empty(), "{name}");
        }
    }
}

/// The key moves (hard shadow), the fill rests (hard shadow), the kicker shares the key's.
const SHADOWED: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": {"keys": [[1, [2, 3.5, 2.5]], [3, [1, 3.5, 2.5]]]}, "aim": [0, 0.6, -1],
   "intensity": 25, "width": 0.9, "height": 0.9, "shadow": true},
  {"name": "fill", "type": "omni", "position": [-2, 2.5, 2], "intensity": 6, "shadow": true},
  {"name": "kicker", "type": "spot", "position": [1, 3, 3], "aim": [0, 0.5, -1], "intensity": 8, "shadowfrom": "key"}
]}"#;

#[test]
fn a_light_at_rest_keeps_its_shadow_and_frames_still_match_single_renders() {
    let dir = TempDir::new("shadowed");
    caches(&dir, &[]);
    let rig = dir.path("anim.json");
    std::fs::write(&rig, SHADOWED).unwrap();
    let out = dir.path("f.####.png");
    // One cache for every frame: one scheduler, and only the moving key is traced again.
    let o = relit(&["render", "--frames", "1-3", "--cache", &dir.path("base.exr"), "--rig", &rig, "--out", &out]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    // Frame 1: key and fill (the kicker shares the key's). Frames 2 and 3: the key only.
    assert!(t.contains("4 shadow masks traced"), "{t}");
    // Frame 3 with every shadow traced afresh by a single-frame render: the same bits.
    let doc: serde_json::Value = serde_json::from_str(SHADOWED).unwrap();
    let mut at3 = doc.clone();
    at3["lights"][0]["position"] = serde_json::json!([1, 3.5, 2.5]);
    let still_rig = dir.path("at3.json");
    std::fs::write(&still_rig, at3.to_string()).unwrap();
    let still = dir.path("still.png");
    let o = relit(&["render", "--cache", &dir.path("base.exr"), "--rig", &still_rig, "--out", &still]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(png_pixels(&still) == png_pixels(&dir.path("f.0003.png")), "frame 3 differs from the single-frame render");
}
