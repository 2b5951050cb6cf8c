//! Light shaders (issue 16, docs/light-shaders.md): what compiling one costs, cold and with the
//! pipeline cache on disk, and what dragging one costs next to the built-in light that does the
//! same work, measured in the same run, edit for edit (`RELIT_BENCH_SHADERS=0` skips).
use std::sync::Arc;
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu;
use relit_compute::light::model::LightShader;
use relit_compute::light::{CacheData, Light, LightType, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::shader::{ShaderDecl, ShaderKernel};
use relit_compute::{Context, DeviceSelector};

use crate::{simple, stats, SIMPLE_SHADER};

/// The shaders whose compile times are printed: the bench's simple light and the examples.
const SHADERS: &[(&str, &str)] = &[
    ("bench/simple.glsl", SIMPLE_SHADER),
    ("examples/shaders/ring_light.glsl", include_str!("../../examples/shaders/ring_light.glsl")),
    ("examples/shaders/softbox_barndoors.glsl", include_str!("../../examples/shaders/softbox_barndoors.glsl")),
    ("examples/shaders/window_gobo.glsl", include_str!("../../examples/shaders/window_gobo.glsl")),
    ("examples/shaders/toon_ramp.glsl", include_str!("../../examples/shaders/toon_ramp.glsl")),
];

fn compile(name: &str, text: &str) -> ShaderKernel {
    let decl = ShaderDecl::parse(name, text).expect("the bench's shaders parse");
    ShaderKernel::compile(decl, |file, source, lib, loops| {
        relit_engine::compile_glsl_bounded(file, source, lib, Some(loops)).map_err(|e| e.to_string())
    })
    .expect("the bench's shaders compile")
}

/// A shader light at the simple light's place, with the simple light's colour.
fn shader_light(i: usize, kernel: &Arc<ShaderKernel>) -> Light {
    let base = simple(i);
    let mut l = Light::new(&format!("shader{i}"), LightType::Shader, base.position);
    l.intensity = base.intensity;
    l.shader = Some(LightShader { source: kernel.decl.file.clone(), kernel: kernel.clone(), values: Default::default() });
    l
}

pub fn run(ctx: &Context, cache: &CacheData) {
    println!("\n== light shaders (compiled at run time: glslang + SPIRV-Tools, loops bounded) ==");
    compile_times();
    drag(ctx, cache);
}

/// Per shader: glslang's compile (the first in the process pays glslang's set-up), then its two
/// pipelines (plain and fused) created and run once (lavapipe compiles at the first dispatch),
/// with an empty on-disk pipeline cache and then from the cache the first context saved.
fn compile_times() {
    let dir = std::env::temp_dir().join(format!("relit-bench-pipelines-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let open = || Context::with_pipeline_cache(DeviceSelector::from_env(), Some(dir.clone())).expect("Vulkan device");
    let kernels: Vec<(Arc<ShaderKernel>, f64)> = SHADERS
        .iter()
        .map(|(name, text)| {
            let t = Instant::now();
            let k = Arc::new(compile(name, text));
            (k, t.elapsed().as_secs_f64() * 1e3)
        })
        .collect();
    let pipelines = |ctx: &Context| -> Vec<f64> {
        kernels
            .iter()
            .map(|(k, _)| {
                let t = Instant::now();
                gpu::warm(ctx, &[&shader_light(0, k)]).expect("the shader's pipelines");
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect()
    };
    let cold_ctx = open();
    let cold = pipelines(&cold_ctx);
    let saved = cold_ctx.save_pipeline_cache().expect("the pipeline cache is written");
    drop(cold_ctx);
    let warm = pipelines(&open());
    println!("(pipeline cache file: {})", saved.map_or("none".into(), |p| p.display().to_string()));
    for (((name, _), (_, glsl)), (c, w)) in SHADERS.iter().zip(&kernels).zip(cold.iter().zip(&warm)) {
        println!("{name}: glslang {glsl:.1} ms; pipelines + first dispatch {c:.1} ms cold, {w:.1} ms from the disk cache");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A drag of one light in a rig of 10: the built-in simple light and the same light written as
/// a shader, in two schedulers, their edits alternating (so both see the machine's same moments).
fn drag(ctx: &Context, cache: &CacheData) {
    let kernel = Arc::new(compile("bench/simple.glsl", SIMPLE_SHADER));
    let others: Vec<Light> = (1..10).map(simple).collect();
    let rig = |dragged: Light| Rig::new(std::iter::once(dragged).chain(others.iter().cloned()).collect());
    let mut built_in = Scheduler::new(ctx, cache, &rig(simple(0))).expect("scheduler");
    let mut shader = Scheduler::new(ctx, cache, &rig(shader_light(0, &kernel))).expect("scheduler");
    let edits = 40;
    let (mut a, mut b, mut a_gpu, mut b_gpu) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 0..edits + 2 {
        let dx = 0.01 * k as f32;
        for (s, light, wall, gpu_ms) in
            [(&mut built_in, simple(0), &mut a, &mut a_gpu), (&mut shader, shader_light(0, &kernel), &mut b, &mut b_gpu)]
        {
            let mut l = light;
            l.position[0] += dx;
            let t = Instant::now();
            s.set_light(ctx, 0, l).expect("edit");
            let (_, report) = s.render_pixels(ctx, 0.0, PixelFormat::SRGB8).expect("frame");
            // The first two edits build the cold sum and the fused pipeline's first dispatch.
            if k >= 2 {
                wall.push(t.elapsed().as_secs_f64() * 1e3);
                if let Some(ns) = report.gpu_ns_lights {
                    gpu_ms.push(ns as f64 / 1e6);
                }
            }
        }
    }
    let (am, ap, _, _) = stats(a);
    let (bm, bp, _, _) = stats(b);
    println!("drag, 10 lights at {}x{} ({edits} edits each, alternating; frame to host RGBA8):", cache.width, cache.height);
    println!("  built-in simple light: median {am:.2} ms, p95 {ap:.2} ms");
    println!("  the same light as a shader: median {bm:.2} ms, p95 {bp:.2} ms ({:.2}x the built-in)", bm / am);
    if !a_gpu.is_empty() && !b_gpu.is_empty() {
        let (ag, _, _, _) = stats(a_gpu);
        let (bg, _, _, _) = stats(b_gpu);
        println!("  GPU time of the fused edit kernel: built-in {ag:.2} ms, shader {bg:.2} ms ({:.2}x)", bg / ag);
    }
}
