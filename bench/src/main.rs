//! Lighting benchmarks (issue 3): on the chosen Vulkan device (lavapipe unless RELIT_DEVICE or a
//! GPU says otherwise), over the demo scene's cache baked at 720x301 and 1920x1080:
//! - kernel GPU time of a simple, an average and a heavy light (Lpics' Table 2 in spirit);
//! - the whole rig from scratch with 10, 100 and 1000 lights;
//! - one light edit to the RGBA8 frame in host memory: median and p95 over repeated edits;
//! - applying a light delta: the old JSON round trip against `apply_delta` (CPU, `deltas.rs`);
//! - fragment caches at 1, 4 and 16 spp: size, bake time and one edit with 100 lights
//!   (`fragments.rs`);
//! - grabbing another light and settling with 10 and 1000 lights (`grab.rs`);
//! - a drag under a frame budget, and components switched on mid-drag (`budget.rs`);
//! - light shaders: compile times cold and from the disk cache, and a drag next to the
//!   built-in light with the same work (`shaders.rs`).
//!
//! Figures only: nothing here passes or fails on time.
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu::{GpuCache, GpuLight};
use relit_compute::light::model::{BarnDoors, Blocker, Falloff, Image, Linking, Noise, Shadow, Shape, ZRange};
use relit_compute::light::{CacheData, Light, LightType, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::{Buffer, Context};
use relit_engine::{BakeOptions, Scene};

mod budget;
mod deltas;
mod fragments;
mod grab;
mod sequence;
mod service;
mod shaders;
mod shadows;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (percentile(&v, 0.5), percentile(&v, 0.95), v[0], v[v.len() - 1])
}

fn bake(scene: &Scene, w: u32, h: u32) -> CacheData {
    cache_data(&bake_cache(scene, w, h))
}

fn bake_cache(scene: &Scene, w: u32, h: u32) -> relit_engine::Cache {
    scene.bake(&BakeOptions { width: w, height: h, ao_samples: 4, ..Default::default() }, None).expect("bake").0
}

fn cache_data(cache: &relit_engine::Cache) -> CacheData {
    relit_server::cache_data(cache).expect("cache data")
}

/// Colour + falloff only.
fn simple(i: usize) -> Light {
    let a = i as f32 * 0.37;
    let mut l = Light::new(&format!("omni{i}"), LightType::Omni, [3.0 * a.cos(), 1.5 + (i % 5) as f32 * 0.3, 1.0 + 2.0 * a.sin()]);
    l.intensity = 2.0;
    l.falloff = Some(Falloff::default());
    l
}

/// Shape, z range, falloff, barn doors.
fn average(i: usize) -> Light {
    let a = i as f32 * 0.61;
    let mut l = Light::new(&format!("spot{i}"), LightType::Spot, [3.0 * a.cos(), 3.0, 2.0 + a.sin()]);
    l.aim = [0.0, 0.8, -1.2];
    l.intensity = 8.0;
    l.shape = Some(Shape::default());
    l.zrange = Some(ZRange { cuton: 0.5, cutoff: 20.0, nearedge: 0.2, faredge: 2.0 });
    l.falloff = Some(Falloff::default());
    l.barndoors = Some(BarnDoors { left: 0.3, right: 0.35, top: 0.3, bottom: 0.25, softness: 0.05 });
    l
}

/// Every component: 4 blockers, cookie, noise, shadow, linking.
fn heavy(i: usize) -> Light {
    let mut l = average(i);
    l.name = format!("heavy{i}");
    let mut rgb = Vec::new();
    for y in 0..64 {
        for x in 0..64 {
            let v = if (x / 8 + y / 8) % 2 == 0 { 1.0 } else { 0.3 };
            rgb.extend([v, v * 0.9, v * 0.8]);
        }
    }
    l.cookie = Some(Image { source: "checker".into(), width: 64, height: 64, rgb });
    l.noise = Some(Noise { noiseamp: 0.4, noisefreq: 6.0, noiseoffset: [0.3, 0.1] });
    l.blockers = (0..4)
        .map(|k| Blocker {
            name: format!("b{k}"),
            center: [-1.5 + k as f32, 2.0, 0.5],
            xaxis: [1.0, 0.0, 0.0],
            yaxis: [0.0, 0.0, 1.0],
            width: 0.2,
            height: 0.15,
            wedge: 0.05,
            hedge: 0.05,
            roundness: 1.0,
        })
        .collect();
    l.shadow = Some(Shadow { shadowcolor: [0.05, 0.05, 0.1], ..Default::default() });
    l.linking = Some(Linking::Exclude(vec![2, 3]));
    l
}

fn rig_of(n: usize) -> Rig {
    Rig { light_groups: Vec::new(), lights: (0..n).map(|i| if i % 3 == 0 { simple(i) } else { average(i) }).collect() }
}

fn kernel_ms(ctx: &Context, cache: &GpuCache, light: &Light, camera: [f32; 3], mask: Option<&[f32]>) -> Option<(f64, f64)> {
    let mut gpu = GpuLight::new(ctx, light, camera).expect("light");
    if mask.is_some() {
        gpu.set_shadow_mask(ctx, mask).expect("mask");
    }
    let out = Buffer::zeroed::<f32>(ctx, 3 * cache.pixels()).expect("buffer");
    let mut times = Vec::new();
    for k in 0..25 {
        let t = relit_compute::light::gpu::render_light(ctx, cache, &gpu, &out).expect("render")?;
        if k >= 5 {
            times.push(t as f64 / 1e6);
        }
    }
    let (med, p95, _, _) = stats(times);
    Some((med, p95))
}

/// The bench's simple light (an omni with the default falloff: inverse square from 1 unit,
/// clamped at 1 inside it; Lambert and GGX) written as a light shader, compiled at run time.
const SIMPLE_SHADER: &str = "vec3 light(Surface s, LightFrame f) {
    vec3 d = s.P - f.position;
    float dist = sqrt(dot(d, d));
    vec3 L = -d / dist;
    vec3 C = f.color * distance_falloff(dist, 2.0, 1.0, 1.0, 0.0, 0.0);
    return s.Kd * lambert(s, L) * C + s.Ks * specular(s, L) * C;
}
";

/// The kernel time of SIMPLE_SHADER next to the built-in simple light's (printed just before,
/// same run): a light shader costs what the built-in kernel with the same work costs.
fn shader_kernel_ms(ctx: &Context, cache: &GpuCache) {
    use relit_compute::shader::{ShaderDecl, ShaderKernel};
    let decl = ShaderDecl::parse("bench/simple.glsl", SIMPLE_SHADER).expect("the bench shader parses");
    let block = decl.values(&Default::default()).expect("defaults");
    let kernel = ShaderKernel::compile(decl, |name, source, lib, loops| {
        relit_engine::compile_glsl_bounded(name, source, lib, Some(loops)).map_err(|e| e.to_string())
    })
    .expect("the bench shader compiles");
    let out = Buffer::zeroed::<f32>(ctx, 3 * cache.pixels()).expect("buffer");
    let light = simple(0);
    let mut times = Vec::new();
    for k in 0..25 {
        if let Some(t) = kernel.render(ctx, cache, &light, &block, None, &out).expect("render") {
            if k >= 5 {
                times.push(t as f64 / 1e6);
            }
        }
    }
    if times.is_empty() {
        return println!("kernel simple as a light shader: the device has no timestamps");
    }
    let (med, p95, _, _) = stats(times);
    println!("kernel simple as a light shader (compiled at run time): median {med:.2} ms, p95 {p95:.2} ms (GPU timestamps)");
}

/// The uberlight compiled from its GLSL source with glslang linked in (the path light shaders
/// take, issue 16): the first compile in the process (glslang's set-up included) and the median
/// of the next ones. The SPIR-V is the build's word for word (compute/tests/runtime_kernels.rs),
/// so its pipelines are the built-in ones (and so is what Mesa's shader cache holds for them).
fn kernel_from_source() {
    use relit_compute::kernels::source;
    let mut times = Vec::new();
    for _ in 0..6 {
        let t = Instant::now();
        relit_engine::compile_glsl("light.comp", source::LIGHT, source::LIBRARY).expect("light.comp compiles");
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let first = times.remove(0);
    println!(
        "\n== the uberlight from source (glslang + SPIRV-Tools validation, {} lines) ==\nfirst compile {first:.1} ms, then median {:.1} ms",
        source::LIGHT.lines().count() + source::LIBRARY.iter().map(|(_, t)| t.lines().count()).sum::<usize>(),
        stats(times).0
    );
}

fn main() {
    if std::env::var("RELIT_BENCH_CHILD").as_deref() == Ok("compile") {
        return shaders::compile_child();
    }
    let ctx = Context::from_env().expect("Vulkan device");
    println!("relit-bench: device {}", ctx.describe());
    println!("(figures only; the machine is shared, so medians and p95 are what to compare)");
    let scene = Scene::load("demo").expect("demo scene");
    let edits = std::env::var("RELIT_BENCH_EDITS").ok().and_then(|v| v.parse().ok()).unwrap_or(60usize);
    // RELIT_BENCH_SIZES="720x301" and RELIT_BENCH_LIGHTS="10,100" narrow a run.
    let sizes: Vec<(u32, u32)> = std::env::var("RELIT_BENCH_SIZES")
        .ok()
        .map(|v| v.split(',').filter_map(|s| s.split_once('x').and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)))).collect())
        .unwrap_or_else(|| vec![(720, 301), (1920, 1080)]);
    let counts: Vec<usize> = std::env::var("RELIT_BENCH_LIGHTS")
        .ok()
        .map(|v| v.split(',').filter_map(|s| s.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10, 100, 1000]);
    if std::env::var("RELIT_BENCH_DELTAS").map_or(true, |v| v != "0") {
        deltas::run();
    }
    if std::env::var("RELIT_BENCH_SOURCE").map_or(true, |v| v != "0") {
        kernel_from_source();
    }
    if std::env::var("RELIT_BENCH_SHADERS").map_or(true, |v| v != "0") {
        shaders::run(&ctx, &bake(&scene, 720, 301));
    }
    if std::env::var("RELIT_BENCH_SERVICE").map_or(true, |v| v != "0") {
        service::run_bench(std::sync::Arc::new(Context::from_env().expect("Vulkan device")), &scene);
    }
    if std::env::var("RELIT_BENCH_SEQUENCE").map_or(true, |v| v != "0") {
        sequence::run(&ctx, &scene);
    }
    if std::env::var("RELIT_BENCH_GRAB").map_or(true, |v| v != "0") {
        grab::run(&ctx, &bake(&scene, 720, 301));
    }
    if std::env::var("RELIT_BENCH_BUDGET").map_or(true, |v| v != "0") {
        for &(w, h) in &sizes {
            budget::run(&ctx, &bake(&scene, w, h));
        }
    }
    if std::env::var("RELIT_BENCH_FRAGMENTS").map_or(true, |v| v != "0") {
        fragments::run(&ctx, &scene, edits);
    }
    if std::env::var("RELIT_BENCH_SHADOWS").map_or(true, |v| v != "0") {
        let cache = bake_cache(&scene, 720, 301);
        let data = cache_data(&cache);
        shadows::run(&ctx, Scene::load("demo").expect("demo"), cache, &data);
    }
    for (w, h) in sizes {
        let cache = bake(&scene, w, h);
        println!("\n== {w}x{h} ({} pixels) ==", w * h);
        let gpu_cache = GpuCache::upload(&ctx, &cache).expect("upload");
        let mask = vec![0.7f32; cache.slots()];
        for (label, light, m) in [
            ("simple  (colour + falloff)", simple(0), None),
            ("average (shape, z range, falloff, barn doors)", average(1), None),
            ("heavy   (all: 4 blockers, cookie, noise, shadow, linking)", heavy(2), Some(mask.as_slice())),
        ] {
            match kernel_ms(&ctx, &gpu_cache, &light, cache.camera_position, m) {
                Some((med, p95)) => println!("kernel {label}: median {med:.2} ms, p95 {p95:.2} ms (GPU timestamps)"),
                None => println!("kernel {label}: the device has no timestamps"),
            }
        }
        shader_kernel_ms(&ctx, &gpu_cache);
        drop(gpu_cache);
        for &n in &counts {
            let rig = rig_of(n);
            let t = Instant::now();
            let mut s = Scheduler::new(&ctx, &cache, &rig).expect("scheduler");
            let setup = t.elapsed().as_secs_f64();
            let mut whole = Vec::new();
            // The whole rig is slow at 1080p with 1000 lights (minutes on lavapipe): once is enough.
            let reps = if n as u64 * (w * h) as u64 > 100_000_000 { 1 } else { 3 };
            for _ in 0..reps {
                s.invalidate();
                let t = Instant::now();
                s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).expect("settle");
                whole.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let (whole_med, _, whole_min, whole_max) = stats(whole);
            // Drag light 0 (a light kept hot): position changes every edit.
            let mut lat = Vec::new();
            let (mut gl, mut gr) = (Vec::new(), Vec::new());
            let mut dispatched = 0;
            for k in 0..edits {
                let mut l = s.lights().next().unwrap().clone();
                l.position[0] += if k % 2 == 0 { 0.05 } else { -0.05 };
                let t = Instant::now();
                s.set_light(&ctx, 0, l).expect("edit");
                let (_px, r) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).expect("render");
                let td = r.gpu_ns_display;
                let ms = t.elapsed().as_secs_f64() * 1e3;
                if k >= 5 {
                    lat.push(ms);
                    dispatched = r.lights_dispatched;
                    gl.push(r.gpu_ns_lights.unwrap_or(0) as f64 / 1e6);
                    gr.push(r.gpu_ns_reduce.unwrap_or(0) as f64 / 1e6);
                    debug_assert!(td.is_none(), "the display ran on its own");
                }
            }
            let (med, p95, lo, hi) = stats(lat);
            let folded = n - s.persistent_lights();
            println!(
                "{n:4} lights ({folded} folded over the 4 GiB buffer budget): setup {setup:.2} s; whole rig {whole_med:.1} ms ({whole_min:.1}-{whole_max:.1}); \
                 one edit -> RGBA8 in host memory: median {med:.2} ms, p95 {p95:.2} ms (min {lo:.2}, max {hi:.2}; {dispatched} kernel per edit; \
                 GPU medians: light kernel {:.2} ms (a single hot light also adds the cold sum and encodes the pixels), reduce {:.2} ms)",
                stats(gl).0,
                stats(gr).0
            );
        }
    }
}
