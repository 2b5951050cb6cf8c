//! Fragment caches (docs/cache.md "Version 2"): the demo at 720x301 baked at 1, 4 and 16 samples
//! per pixel, and for each: fragments per covered pixel, the file on disk, the cache on the
//! device, the bake time, one light kernel's GPU time and one edit's latency with 100 lights,
//! each next to the 1-spp figure measured in the same run (the baseline: one surface a pixel,
//! the old code path's cost). Figures only.
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu::GpuCache;
use relit_compute::scheduler::Scheduler;
use relit_compute::Context;
use relit_engine::{BakeOptions, Scene};

use crate::{kernel_ms, rig_of, simple, stats};

struct Figures {
    spp: u32,
    fragments_per_pixel: f64,
    most: u32,
    file_mb: f64,
    device_mb: f64,
    bake_s: f64,
    kernel_ms: Option<f64>,
    edit_ms: f64,
    edit_p95: f64,
}

fn measure(ctx: &Context, scene: &Scene, spp: u32, edits: usize) -> Figures {
    let (w, h) = (720u32, 301u32);
    let t = Instant::now();
    let options = BakeOptions { width: w, height: h, spp, ao_samples: 4, ..Default::default() };
    let (cache, stats_) = scene.bake(&options, None).expect("bake");
    let bake_s = t.elapsed().as_secs_f64();
    let path = std::env::temp_dir().join(format!("relit-bench-fragments-{}-{spp}.exr", std::process::id()));
    cache.write(&path).expect("write the cache");
    let file_mb = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
    let _ = std::fs::remove_file(&path);
    let data = relit_server::cache_data(&cache).expect("cache data");
    let covered = (0..data.pixels()).filter(|&i| data.a[i] > 0.0).count().max(1);
    let device_mb = GpuCache::device_bytes(data.pixels() as u64, data.slots() as u64) as f64 / 1e6;
    let gpu = GpuCache::upload(ctx, &data).expect("upload");
    let kernel = kernel_ms(ctx, &gpu, &simple(0), data.camera_position, None).map(|(med, _)| med);
    drop(gpu);
    let mut s = Scheduler::new(ctx, &data, &rig_of(100)).expect("scheduler");
    let mut lat = Vec::new();
    for k in 0..edits {
        let mut l = s.lights().next().unwrap().clone();
        l.position[0] += if k % 2 == 0 { 0.05 } else { -0.05 };
        let t = Instant::now();
        s.set_light(ctx, 0, l).expect("edit");
        s.render_pixels(ctx, 0.0, PixelFormat::SRGB8).expect("render");
        if k >= 5 {
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let (edit_ms, edit_p95, _, _) = stats(lat);
    Figures {
        spp,
        fragments_per_pixel: stats_.fragments as f64 / covered as f64,
        most: stats_.most_fragments,
        file_mb,
        device_mb,
        bake_s,
        kernel_ms: kernel,
        edit_ms,
        edit_p95,
    }
}

pub fn run(ctx: &Context, scene: &Scene, edits: usize) {
    println!("\n== fragment caches: the demo at 720x301, 100 lights (ratios against 1 spp, same run) ==");
    let all: Vec<Figures> = [1, 4, 16].into_iter().map(|spp| measure(ctx, scene, spp, edits)).collect();
    let base = &all[0];
    for f in &all {
        let kernel = match (f.kernel_ms, base.kernel_ms) {
            (Some(k), Some(b)) => format!("simple light kernel {k:.2} ms ({:.2}x)", k / b),
            _ => "no GPU timestamps".to_string(),
        };
        println!(
            "{:2} spp: {:.3} fragments per covered pixel (most {}); file {:.1} MB ({:.2}x); device {:.1} MB ({:.2}x); \
             bake {:.2} s ({:.2}x); {kernel}; one edit with 100 lights: median {:.2} ms ({:.2}x), p95 {:.2} ms",
            f.spp,
            f.fragments_per_pixel,
            f.most,
            f.file_mb,
            f.file_mb / base.file_mb,
            f.device_mb,
            f.device_mb / base.device_mb,
            f.bake_s,
            f.bake_s / base.bake_s,
            f.edit_ms,
            f.edit_ms / base.edit_ms,
            f.edit_p95
        );
    }
}
