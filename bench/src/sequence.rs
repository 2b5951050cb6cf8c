//! Sequence benchmark (issue 6): a render-farm preview chunk at 720x301 with 50 animated lights
//! (keyed positions and intensities, linear and smooth), rendered by the code `relit render
//! --frames` and the service's jobs use (`sequence::chunk`): caches read ahead on a background
//! thread, the animated rig evaluated and parsed per frame, the scheduler settled, a half EXR
//! written atomically.
//!
//! To save baking time ONE cache is baked and copied to a per-frame name for every frame; each
//! copy is still read from disk and uploaded as its own cache. Two runs: per-frame caches (each
//! swapped into the scheduler, as a moving camera needs: every light renders again) and one
//! static cache (only changed lights re-render; here every light changes every frame, so that
//! scheduler keeps no light buffers either). The
//! per-frame run twice: every light alone (`RELIT_LIGHT_BATCH=1`, the single-light-dispatch
//! path) and with multi-light kernels (the default). RELIT_BENCH_SEQUENCE_FRAMES (default 100) shrinks the chunk;
//! RELIT_BENCH_SEQUENCE=0 skips it. Figures only.
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use relit_compute::Context;
use relit_engine::{BakeOptions, Scene};
use relit_server::output::{OutputKind, OutputOptions};
use relit_server::sequence::animate::AnimatedRig;
use relit_server::sequence::chunk::{Chunk, ChunkSpec};
use relit_server::sequence::padding::FramePath;

const LIGHTS: usize = 50;

/// 50 omni lights circling the demo set, each with keyed position and intensity.
fn animated_rig(frames: i64) -> String {
    let end = 1000 + frames;
    let lights: Vec<String> = (0..LIGHTS)
        .map(|i| {
            let a = i as f32 * 0.37;
            let (x0, z0, x1, z1) = (3.0 * a.cos(), 1.0 + 2.0 * a.sin(), 3.0 * (a + 1.0).cos(), 1.0 + 2.0 * (a + 1.0).sin());
            let interp = if i % 2 == 0 { "linear" } else { "smooth" };
            format!(
                r#"{{"name": "l{i}", "type": "omni", "falloff": 2,
                  "position": {{"keys": [[1001, [{x0}, 2, {z0}]], [{end}, [{x1}, 2.5, {z1}]]], "interp": "{interp}"}},
                  "intensity": {{"keys": [[1001, 1], [{end}, 3]], "interp": "{interp}"}}}}"#
            )
        })
        .collect();
    format!("{{\"relit_rig\": 1, \"lights\": [{}]}}", lights.join(",\n"))
}

#[derive(Default)]
struct Times {
    cache_wait: f64,
    cache_read: f64,
    lighting: f64,
    output: f64,
    schedulers: usize,
}

fn chunk(ctx: &Context, dir: &Path, cache: &FramePath, rig: &AnimatedRig, frames: &[i64]) -> (Times, f64) {
    let mut chunk = Chunk::new(ChunkSpec {
        cache: cache.clone(),
        mapping: None,
        rig_name: "bench rig".into(),
        rig: rig.clone(),
        images: Arc::new(|p: &Path| Err(format!("{}: no images in this bench", p.display()))),
        shadows: false,
        shadow_geometry: None,
        shadow_root: None,
        frames: frames.to_vec(),
        background: false,
        light_aovs: false,
    });
    let opts = OutputOptions { kind: OutputKind::Exr, exposure: 0.0, light_aovs: false, half: true };
    let mut t = Times::default();
    let start = Instant::now();
    for &f in frames {
        let split = chunk.render(ctx, f).expect("frame renders");
        t.cache_wait += split.cache;
        t.lighting += split.lighting;
        t.output += chunk.write(ctx, &dir.join(format!("out.{f:04}.exr")), &opts).expect("frame writes");
    }
    t.cache_read = chunk.cache_read;
    t.schedulers = chunk.schedulers;
    (t, start.elapsed().as_secs_f64())
}

pub fn run(ctx: &Context, scene: &Scene) {
    let frames: i64 = std::env::var("RELIT_BENCH_SEQUENCE_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(100);
    println!("\n== sequence: {frames} frames at 720x301, {LIGHTS} animated lights, on {} ==", ctx.device_name());
    let dir = std::env::temp_dir().join(format!("relit-bench-seq-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let t = Instant::now();
    let (cache, _) = scene.bake(&BakeOptions { width: 720, height: 301, ao_samples: 4, ..Default::default() }, None).expect("bake");
    let base = dir.join("base.exr");
    cache.write(&base).expect("write cache");
    let list: Vec<i64> = (1001..1001 + frames).collect();
    for &f in &list {
        std::fs::copy(&base, dir.join(format!("shot.{f:04}.exr"))).expect("copy cache");
    }
    println!("(one cache baked and copied to {frames} per-frame names in {:.1} s)", t.elapsed().as_secs_f64());
    let rig = AnimatedRig::parse(&animated_rig(frames)).expect("animated rig");
    let mut alone_fps = None;
    for (label, pattern, batch) in [
        ("per-frame caches, every light alone (RELIT_LIGHT_BATCH=1, the single-light-dispatch path)", dir.join("shot.####.exr"), "1"),
        ("per-frame caches, multi-light kernels", dir.join("shot.####.exr"), "8"),
        ("one static cache, multi-light kernels", base.clone(), "8"),
    ] {
        // The chunk's scheduler reads its batch size from the environment (nothing else runs
        // at this point of the bench).
        std::env::set_var("RELIT_LIGHT_BATCH", batch);
        let (t, secs) = chunk(ctx, &dir, &FramePath::new(&pattern), &rig, &list);
        std::env::remove_var("RELIT_LIGHT_BATCH");
        let per = |x: f64| 1000.0 * x / frames as f64;
        let fps = frames as f64 / secs;
        let vs = match alone_fps {
            None => {
                alone_fps = Some(fps);
                String::new()
            }
            Some(a) => format!(" ({:.2}x every light alone)", fps / a),
        };
        println!(
            "{label}: {fps:.2} frames/s{vs} ({secs:.2} s); per frame: cache wait {:.1} ms (read {:.1} ms on the prefetch thread), lighting {:.1} ms, output {:.1} ms; {} schedulers",
            per(t.cache_wait),
            per(t.cache_read),
            per(t.lighting),
            per(t.output),
            t.schedulers
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
