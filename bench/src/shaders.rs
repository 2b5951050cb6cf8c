//! Light shaders (issue 16, docs/light-shaders.md): what compiling one (and the uberlight from
//! source) costs, cold and from the caches on disk, and what dragging one costs next to the built-in light that does the
//! same work, measured in the same run, edit for edit (`RELIT_BENCH_SHADERS=0` skips).
use std::sync::Arc;
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu;
use relit_compute::light::model::LightShader;
use relit_compute::light::{CacheData, Light, LightType, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::shader::{ShaderDecl, ShaderKernel};
use relit_compute::Context;

use crate::{average, heavy, simple, stats, SIMPLE_SHADER};
use relit_compute::kernels::source;
use relit_compute::{Kernel, Spirv};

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
    l.shader = Some(LightShader {
        source: kernel.decl.file.clone(),
        kernel: kernel.clone(),
        values: Default::default(),
        textures: Default::default(),
    });
    l
}

pub fn run(ctx: &Context, cache: &CacheData) {
    println!("\n== light shaders (compiled at run time: glslang + SPIRV-Tools, loops bounded) ==");
    compile_times();
    drag(ctx, cache);
}

/// Compile times, each measured in a process of its own (the bench run again with
/// `RELIT_BENCH_CHILD=compile`) so that what is cached is known: Mesa's shader cache
/// (`MESA_SHADER_CACHE_DIR`) and relit's pipeline cache file (`RELIT_PIPELINE_CACHE_DIR`) each
/// empty or left by the first process.
fn compile_times() {
    let base = std::env::temp_dir().join(format!("relit-bench-compile-{}", std::process::id()));
    let (mesa, relit, mesa_empty) = (base.join("mesa"), base.join("relit"), base.join("mesa-empty"));
    let run = |mesa: &std::path::Path, relit: &std::path::Path| -> Vec<(String, f64, f64)> {
        let exe = std::env::current_exe().expect("the bench's own path");
        let out = std::process::Command::new(exe)
            .env("RELIT_BENCH_CHILD", "compile")
            .env("MESA_SHADER_CACHE_DIR", mesa)
            .env("RELIT_PIPELINE_CACHE_DIR", relit)
            .output()
            .expect("the bench runs itself");
        assert!(out.status.success(), "compile bench: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                let mut f = l.split('\t');
                Some((f.next()?.to_string(), f.next()?.parse().ok()?, f.next()?.parse().ok()?))
            })
            .collect()
    };
    let _ = std::fs::remove_dir_all(&base);
    let cold = run(&mesa, &relit);
    let relit_only = run(&mesa_empty, &relit);
    let both = run(&mesa, &relit);
    let _ = std::fs::remove_dir_all(&base);
    println!("compile, each in a fresh process: glslang, then the pipelines (plain + fused) created and dispatched once");
    println!("  (lavapipe compiles at the first dispatch): no cache / relit's pipeline cache file only / it and Mesa's shader cache");
    for (((name, glsl, c), (_, _, r)), (_, _, b)) in cold.iter().zip(&relit_only).zip(&both) {
        println!("  {name}: glslang {glsl:.1} ms; pipelines {c:.1} / {r:.1} / {b:.1} ms");
    }
}

/// The child of [`compile_times`]: one line per shader, `NAME\tGLSLANG_MS\tPIPELINES_MS`.
pub fn compile_child() {
    let ctx = Context::from_env().expect("Vulkan device");
    let t = Instant::now();
    let words = relit_engine::compile_glsl("light.comp", source::LIGHT, source::LIBRARY).expect("light.comp compiles");
    let glsl = t.elapsed().as_secs_f64() * 1e3;
    let uber = Kernel { spirv: Spirv::runtime("light.comp (from source)", &words).expect("SPIR-V"), ..*gpu::light_kernel() };
    let lights = [simple(0), average(1), heavy(2)];
    let t = Instant::now();
    gpu::warm_with(&ctx, &uber, &lights.iter().collect::<Vec<_>>(), false).expect("the uberlight's pipelines");
    println!("uberlight (light.comp; the simple, average and heavy lights)\t{glsl}\t{}", t.elapsed().as_secs_f64() * 1e3);
    for (name, text) in SHADERS {
        let t = Instant::now();
        let k = Arc::new(compile(name, text));
        let glsl = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        gpu::warm(&ctx, &[&shader_light(0, &k)], false).expect("the shader's pipelines");
        println!("{name}\t{glsl}\t{}", t.elapsed().as_secs_f64() * 1e3);
    }
    ctx.save_pipeline_cache().expect("the pipeline cache is written");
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
