//! Light shaders (compute/src/shader.rs, docs/light-shaders.md): declarations read and refused
//! by file and line, parameter values checked by name, and a shader compiled at run time with
//! glslang rendering what a CPU evaluation of the same function gives.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use std::collections::BTreeMap;

use light_scenes as ls;
use relit_compute::light::gpu::{self, GpuCache};
use relit_compute::light::params::light_color;
use relit_compute::light::reference::ggx_specular;
use relit_compute::light::vec3::Vec3;
use relit_compute::shader::{ParamType, ParamValue, ShaderDecl, ShaderKernel};
use relit_compute::Buffer;

/// A point light with a tint, a distance exponent and a switch for its highlight.
const TINTED: &str = r#"// A test light: colour * tint * d^-power * (Kd Lambert + Ks GGX).
#pragma relit param colour tint = (1, 0.5, 0.25) group("Colour")
#pragma relit param float power = 2 range(0, 4)  // falloff exponent
#pragma relit param bool highlight = true
#pragma relit param int unused = 3 range(0, 10)

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    float dist = sqrt(dot(d, d));
    vec3 L = d / dist;
    vec3 c = s.Kd * lambert(s, L);
    if (params.highlight) {
        c += s.Ks * specular(s, L);
    }
    return f.color * params.tint * pow(dist, -params.power) * c * shadow(s);
}
"#;

fn compile(decl: ShaderDecl) -> Result<ShaderKernel, String> {
    ShaderKernel::compile(decl, |name, source, lib, loops| {
        relit_engine::compile_glsl_bounded(name, source, lib, Some(loops)).map_err(|e| e.to_string())
    })
}

/// TINTED evaluated on the CPU for every pixel of `cache`, every slot of it.
fn cpu_tinted(
    cache: &relit_compute::light::CacheData,
    light: &relit_compute::light::Light,
    tint: [f32; 3],
    power: f32,
    highlight: bool,
    mask: &[f32],
) -> Vec<f32> {
    cpu_render(cache, light, |s, f| {
        let d = f.position - s.p;
        let dist = d.dot(d).sqrt();
        let l = d / dist;
        let spec = if highlight { ggx_specular(s.n, l, s.v, s.rough) } else { 0.0 };
        let term = s.kd * s.n.dot(l).max(0.0) + s.ks * spec;
        Some(f.color * Vec3::from_array(tint) * dist.powf(-power) * term * mask[s.slot])
    })
}

#[test]
fn a_shader_renders_what_its_function_computes() {
    let ctx = common::context();
    let decl = ShaderDecl::parse("lights/tinted.glsl", TINTED).unwrap();
    assert_eq!(
        decl.params.iter().map(|p| (p.name.as_str(), p.kind)).collect::<Vec<_>>(),
        [("tint", ParamType::Colour), ("power", ParamType::Float), ("highlight", ParamType::Bool), ("unused", ParamType::Int)]
    );
    assert_eq!(decl.params[0].group.as_deref(), Some("Colour"));
    assert_eq!(decl.params[1].range, Some((0.0, 4.0)));
    let kernel = compile(decl.clone()).unwrap();
    let mut light = ls::omni();
    light.intensity = 3.0;
    // Over a cache of one surface a pixel, and over one with fragments (pixels of two and three
    // surfaces: the kernel variant that shades every slot, light_main.glsl FRAGMENTS).
    let flat = ls::test_cache();
    let layered = common::with_fragments(&flat);
    let cases = [([1.0, 0.5, 0.25], 2.0, true, false), ([0.2, 0.9, 0.4], 1.3, false, true)];
    for (cache, (tint, power, highlight, with_mask)) in [&flat, &layered].into_iter().flat_map(|c| cases.map(|case| (c, case))) {
        let gcache = GpuCache::upload(&ctx, cache).unwrap();
        let mut mask = ls::shadow_mask(cache.width, cache.height);
        // A value per slot: the further fragments' too.
        mask.extend((mask.len()..cache.slots()).map(|s| (s as f32 * 0.37).sin() * 0.5 + 0.5));
        let mask_buffer = Buffer::from_slice(&ctx, &mask).unwrap();
        let ones = vec![1.0f32; cache.slots()];
        let out = gpu::output_buffer(&ctx, &gcache).unwrap();
        let mut given = BTreeMap::new();
        given.insert("tint".to_string(), ParamValue::Vec3(tint));
        given.insert("power".to_string(), ParamValue::Float(power));
        given.insert("highlight".to_string(), ParamValue::Bool(highlight));
        let block = decl.values(&given).unwrap();
        kernel.render(&ctx, &gcache, &light, &block, with_mask.then_some(&mask_buffer), &out).unwrap();
        let gpu = out.read::<f32>().unwrap();
        let cpu = cpu_tinted(cache, &light, tint, power, highlight, if with_mask { &mask } else { &ones });
        let peak = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(peak > 0.0);
        for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
            // 1e-4 relative + 1e-6 of the peak: lavapipe's pow() against Rust's powf (a few
            // ULP of exp2/log2), GGX in another evaluation order (compute/tests/lights.rs); a
            // sum over fragments adds positive terms, so its relative error is its worst term's.
            let what = if cache.has_fragments() { "over fragments" } else { "one surface a pixel" };
            assert!((g - c).abs() <= 1e-4 * c.abs() + 1e-6 * peak, "{what}, value {k}: shader {g}, CPU {c} (power {power})");
        }
    }
}

#[test]
fn declarations_are_refused_by_file_and_line() {
    let body = "vec3 light(Surface s, LightFrame f) { return vec3(0.0); }\n";
    let cases = [
        ("#pragma relit param float2 x = 1\n", 1, "unknown parameter type \"float2\""),
        ("\n#pragma relit param float x = one\n", 2, "\"one\" is not a float default"),
        ("#pragma relit param float x = 5 range(0, 4)\n", 1, "outside range(0, 4)"),
        ("#pragma relit param float x = 1 range(3, 2)\n", 1, "minimum is above the maximum"),
        ("#pragma relit param float x = 1\n#pragma relit param int x = 1\n", 2, "declared twice (first on line 1)"),
        ("#pragma relit param vec3 v = (1, 2)\n", 1, "a vec3 default is (x, y, z)"),
        ("#pragma relit param bool b = yes\n", 1, "\"yes\" is not a bool default"),
        ("#pragma relit param bool b = true range(0, 1)\n", 1, "a bool has no range"),
        ("#pragma relit param float gl_x = 1\n", 1, "not a parameter name"),
        ("#pragma relit param float params = 1\n", 1, "a name the library uses"),
        ("#pragma relit param texture gobo = none\n", 1, "a texture's default is a colour: white, black or (r, g, b)"),
        ("#pragma relit knob float x = 1\n", 1, "unknown relit pragma"),
        ("#pragma relit param float x = 1 ranged(0, 1)\n", 1, "unexpected \"ranged(0, 1)\""),
        ("#version 450\n", 1, "no #version line"),
    ];
    for (head, line, says) in cases {
        let e = ShaderDecl::parse("lights/x.glsl", &format!("{head}{body}")).unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("lights/x.glsl", line), "{head:?}: {e}");
        assert!(e.message.contains(says), "{head:?}: {e}");
        assert!(e.to_string().starts_with(&format!("lights/x.glsl:{line}: ")), "{e}");
    }
    let e = ShaderDecl::parse("lights/x.glsl", "float f() { return 1.0; }\n").unwrap_err();
    assert!(e.message.contains("no `vec3 light(Surface s, LightFrame f)`"), "{e}");
    // Other pragmas are GLSL's business.
    ShaderDecl::parse("lights/x.glsl", &format!("#pragma optimize(off)\n{body}")).unwrap();
}

#[test]
fn parameter_values_are_checked_by_name() {
    let decl = ShaderDecl::parse("lights/tinted.glsl", TINTED).unwrap();
    let refused = |name: &str, v: ParamValue| {
        let mut given = BTreeMap::new();
        given.insert(name.to_string(), v);
        decl.values(&given).unwrap_err()
    };
    assert!(refused("tone", ParamValue::Float(1.0)).contains("no parameter \"tone\" (it has: tint, power, highlight, unused)"));
    assert!(refused("power", ParamValue::Bool(true)).contains("parameter power is a float, not true"));
    assert!(refused("tint", ParamValue::Float(1.0)).contains("parameter tint is a colour"));
    assert!(refused("power", ParamValue::Float(4.5)).contains("parameter power must lie in [0, 4], got 4.5"));
    assert!(refused("power", ParamValue::Float(f32::NAN)).contains("parameter power must be finite"));
    assert!(refused("tint", ParamValue::Vec3([1.0, f32::INFINITY, 0.0])).contains("parameter tint must be finite"));
    assert!(refused("unused", ParamValue::Int(11)).contains("parameter unused must lie in [0, 10]"));
    // An int where a float is declared is that float; defaults fill the rest.
    let mut given = BTreeMap::new();
    given.insert("power".to_string(), ParamValue::Int(3));
    let block = decl.values(&given).unwrap();
    assert_eq!(
        block,
        [[1.0, 0.5, 0.25, 0.0], [3.0, 0.0, 0.0, 0.0], [f32::from_bits(1), 0.0, 0.0, 0.0], [f32::from_bits(3), 0.0, 0.0, 0.0]]
    );
}

#[test]
fn a_compile_error_names_the_shader_file_and_its_line() {
    let bad = TINTED.replace("float dist = sqrt(dot(d, d));", "float dist = sqrt(dot(d, e));");
    let line = bad.lines().position(|l| l.contains("dot(d, e)")).unwrap() + 1;
    let e = compile(ShaderDecl::parse("lights/tinted.glsl", &bad).unwrap()).unwrap_err();
    assert!(e.contains(&format!("lights/tinted.glsl:{line}: ")), "{e}");
    assert!(e.contains("'e'"), "{e}");
    // A parameter read that was never declared is glslang's error, at its line.
    let bad = TINTED.replace("params.power", "params.strength");
    let e = compile(ShaderDecl::parse("lights/tinted.glsl", &bad).unwrap()).unwrap_err();
    assert!(e.contains("lights/tinted.glsl:15: ") && e.contains("strength"), "{e}");
}

// ---- the example shaders (examples/shaders), each against a CPU evaluation of its function ----

use relit_compute::light::params::LightFrame as Axes;
use relit_compute::light::reference::{soft_step, superellipse_clip};

/// What `light(Surface s, LightFrame f)` sees, on the CPU.
struct Surf {
    p: Vec3,
    n: Vec3,
    v: Vec3,
    kd: Vec3,
    ks: Vec3,
    rough: f32,
    slot: usize,
}

struct Frame {
    position: Vec3,
    x: Vec3,
    y: Vec3,
    z: Vec3,
    color: Vec3,
}

fn unit(v: Vec3) -> Vec3 {
    v / v.dot(v).sqrt()
}

fn v3(planes: &[Vec<f32>; 3], i: usize) -> Vec3 {
    Vec3::new(planes[0][i], planes[1][i], planes[2][i])
}

/// `shade` at every pixel's surface, weighted by its coverage (a cache without fragments); None
/// from `shade` marks a pixel not to compare (returned as NaN).
fn cpu_render(
    cache: &relit_compute::light::CacheData,
    light: &relit_compute::light::Light,
    shade: impl Fn(&Surf, &Frame) -> Option<Vec3>,
) -> Vec<f32> {
    let n = cache.pixels();
    let axes = Axes::of(light);
    let frame = Frame { position: Vec3::from_array(light.position), x: axes.x, y: axes.y, z: axes.z, color: light_color(light) };
    let cam = Vec3::from_array(cache.camera_position);
    let mut out = vec![0.0f32; 3 * n];
    for i in 0..n {
        // The pixel's slots front to back (one without fragments), weighted by their A.
        for slot in cache.slots_of(i) {
            let a = cache.a[slot];
            if a == 0.0 {
                continue;
            }
            let p = v3(&cache.p, slot);
            let (kd, ks, rough) = (v3(&cache.kd, slot), v3(&cache.ks, slot), cache.rough[slot]);
            let s = Surf { p, n: v3(&cache.n, slot), v: unit(cam - p), kd, ks, rough, slot };
            let c = shade(&s, &frame).map_or([f32::NAN; 3], |c| (c * a).to_array());
            for k in 0..3 {
                out[k * n + i] += c[k];
            }
        }
    }
    out
}

fn example(name: &str) -> ShaderDecl {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/shaders").join(name);
    ShaderDecl::parse(&format!("examples/shaders/{name}"), &std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Renders example `name` with `given` parameters and compares with `cpu` at `rel` of each value
/// plus `of_peak` of the largest; returns how many pixels `cpu` left out, and the frame.
fn check_example(
    name: &str,
    light: &relit_compute::light::Light,
    given: &[(&str, ParamValue)],
    rel: f32,
    of_peak: f32,
    cpu: impl Fn(&Surf, &Frame) -> Option<Vec3>,
) -> (usize, Vec<f32>) {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let decl = example(name);
    let block = decl.values(&given.iter().map(|(k, v)| (k.to_string(), *v)).collect()).unwrap();
    let kernel = compile(decl).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    kernel.render(&ctx, &gcache, light, &block, None, &out).unwrap();
    let gpu = out.read::<f32>().unwrap();
    let cpu = cpu_render(&cache, light, cpu);
    let peak = cpu.iter().filter(|v| v.is_finite()).fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(peak > 0.0, "{name}: the example lights the test scene");
    let mut skipped = 0;
    for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        if c.is_nan() {
            skipped += 1;
            continue;
        }
        assert!((g - c).abs() <= rel * c.abs() + of_peak * peak, "{name} value {k}: shader {g}, CPU {c}");
    }
    (skipped / 3, gpu)
}

/// The surface on the light's projection plane (light-space x / z, y / z), None behind it.
fn projected(s: &Surf, f: &Frame) -> Option<(f32, f32)> {
    let d = s.p - f.position;
    let q = Vec3::new(d.dot(f.x), d.dot(f.y), d.dot(f.z));
    (q.z > 0.0).then(|| (q.x / q.z, q.y / q.z))
}

/// The unit direction from the surface to the light and the squared distance.
fn toward(s: &Surf, f: &Frame) -> (Vec3, f32) {
    let d = f.position - s.p;
    let d2 = d.dot(d);
    (d / d2.sqrt(), d2)
}

fn aimed(position: [f32; 3], aim: [f32; 3]) -> relit_compute::light::Light {
    ls::light(relit_compute::light::LightType::Spot, position, aim)
}

#[test]
fn the_ring_light_example_sums_its_emitters() {
    let light = aimed([0.3, 1.2, 4.5], [0.0, 0.2, 0.0]);
    for (radius, samples) in [(0.5f32, 16i32), (1.5, 5)] {
        let given = [("radius", ParamValue::Float(radius)), ("samples", ParamValue::Int(samples)), ("specular", ParamValue::Float(0.5))];
        // 1e-4 relative + 1e-5 of the peak: lavapipe's sin and cos (about 1e-6 absolute) place
        // the emitters, and GGX runs in another evaluation order.
        let _ = check_example("ring_light.glsl", &light, &given, 1e-4, 1e-5, |s, f| {
            let (mut ds, mut ss) = (0.0f32, 0.0f32);
            for k in 0..samples {
                let a = std::f32::consts::TAU * (k as f32 + 0.5) / samples as f32;
                let e = f.position + radius * (a.cos() * f.x + a.sin() * f.y);
                let d = e - s.p;
                let d2 = d.dot(d);
                let l = d / d2.sqrt();
                let cos_e = -l.dot(f.z);
                if cos_e > 0.0 {
                    ds += s.n.dot(l).max(0.0) * cos_e / d2;
                    ss += ggx_specular(s.n, l, s.v, s.rough) * cos_e / d2;
                }
            }
            Some(f.color * (1.0 / samples as f32) * (ds * s.kd + 0.5 * ss * s.ks))
        });
    }
}

#[test]
fn the_toon_ramp_example_cuts_lambert_into_bands() {
    let light = ls::omni();
    for bands in [3, 7] {
        let shade = [0.2f32, 0.1, 0.3];
        let given = [("bands", ParamValue::Int(bands)), ("shade", ParamValue::Vec3(shade))];
        let (edges, _) = check_example("toon_ramp.glsl", &light, &given, 1e-5, 1e-6, |s, f| {
            let l = unit(f.position - s.p);
            let k = s.n.dot(l).max(0.0);
            if k <= 0.0 {
                return Some(Vec3::new(0.0, 0.0, 0.0));
            }
            let x = k * bands as f32;
            // A pixel within 1e-4 of a band's edge may fall on either side on the GPU (its dot
            // product rounded differently): not compared.
            if (x - x.round()).abs() < 1e-4 {
                return None;
            }
            let q = x.ceil() / bands as f32;
            let sh = Vec3::from_array(shade);
            let tone = sh + (Vec3::new(1.0, 1.0, 1.0) - sh) * q;
            Some(f.color * s.kd * tone)
        });
        assert!(edges < 100, "{edges} pixels on band edges");
    }
}

#[test]
fn the_window_gobo_example_projects_panes_and_slides_with_its_offset() {
    let light = aimed([0.5, 1.0, 6.0], [0.3, 0.0, 0.0]);
    let mut frames = Vec::new();
    for offset in [0.0f32, 0.37] {
        let given = [("offset_x", ParamValue::Float(offset)), ("panes", ParamValue::Int(4)), ("size", ParamValue::Float(0.3))];
        // 1e-4 relative + 1e-6 of the peak: floor() and the soft steps are exact; divisions and
        // sqrt round once either side.
        let (_, frame) = check_example("window_gobo.glsl", &light, &given, 1e-4, 1e-6, |s, f| {
            let Some((px, py)) = projected(s, f) else { return Some(Vec3::new(0.0, 0.0, 0.0)) };
            let (a, softness, panes, mullion) = (0.3f32, 0.02f32, 4.0f32, 0.08f32);
            let fx = 1.0 - soft_step(a, a + softness, px.abs());
            let fy = 1.0 - soft_step(a, a + softness, py.abs());
            let ux = (px / (2.0 * a) + 0.5) * panes + offset;
            let uy = (py / (2.0 * a) + 0.5) * panes;
            let (ex, ey) = ((ux - (ux + 0.5).floor()).abs(), (uy - (uy + 0.5).floor()).abs());
            let (hb, soft) = (0.5 * mullion, softness * panes / (2.0 * a));
            let bars = soft_step(hb, hb + soft, ex) * soft_step(hb, hb + soft, ey);
            let (l, d2) = toward(s, f);
            Some(f.color * s.kd * (s.n.dot(l).max(0.0) * fx * fy * bars / d2))
        });
        frames.push(frame);
    }
    let moved = frames[0].iter().zip(&frames[1]).filter(|(a, b)| (*a - *b).abs() > 1e-3).count();
    assert!(moved > frames[0].len() / 100, "the offset slides the mullions' shadows ({moved} values changed)");
}

#[test]
fn the_softbox_example_is_a_superellipse_cut_by_barn_doors() {
    let light = aimed([0.5, 1.0, 6.0], [0.3, 0.0, 0.0]);
    let given = [("door_left", ParamValue::Float(0.15)), ("roundness", ParamValue::Float(0.7))];
    // 1e-4 relative + 1e-5 of the peak: the superellipse's pow() on lavapipe against Rust's
    // powf, GGX in another order.
    let _ = check_example("softbox_barndoors.glsl", &light, &given, 1e-4, 1e-5, |s, f| {
        let Some((px, py)) = projected(s, f) else { return Some(Vec3::new(0.0, 0.0, 0.0)) };
        let (w, h, e, r) = (0.6f32, 0.4f32, 0.2f32, 0.7f32);
        let bx = 1.0 - superellipse_clip(px.abs(), py.abs(), w, h, w + e, h + e, r);
        let ws = 0.05f32;
        let doors = (1.0 - soft_step(0.15, 0.15 + ws, -px))
            * (1.0 - soft_step(0.5, 0.5 + ws, px))
            * (1.0 - soft_step(0.4, 0.4 + ws, py))
            * (1.0 - soft_step(0.4, 0.4 + ws, -py));
        let (l, d2) = toward(s, f);
        Some(f.color * (bx * doors / d2) * (s.kd * s.n.dot(l).max(0.0) + s.ks * ggx_specular(s.n, l, s.v, s.rough)))
    });
}

// ---- safety: a shader cannot read outside its buffers, and its loops end ----

fn render_once(source: &str, light: &relit_compute::light::Light) -> (relit_compute::Result<Option<u64>>, Vec<f32>) {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let decl = ShaderDecl::parse("lights/hostile.glsl", source).unwrap();
    let block = decl.values(&BTreeMap::new()).unwrap();
    let kernel = compile(decl).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let r = kernel.render(&ctx, &gcache, light, &block, None, &out);
    (r, out.read::<f32>().unwrap())
}

#[test]
fn a_read_outside_the_buffers_gives_zero() {
    let ctx = common::context();
    assert_eq!(ctx.robust_buffer_access(), (true, true), "lavapipe has robustBufferAccess and robustness2");
    drop(ctx);
    // Reads far past the cache's planes and the parameter block, and a write far past the output.
    let hostile = "vec3 light(Surface s, LightFrame f) {\n\
                   uint far = s.slot + 100000000u;\n\
                   result[far] = 7.0;\n\
                   return vec3(cache_p[far], cache_kd[3u * far], relit_p[s.slot + 1000u].x) + vec3(1.0, 2.0, 3.0);\n}\n";
    let (r, out) = render_once(hostile, &ls::omni());
    r.unwrap();
    let cache = ls::test_cache();
    let n = cache.pixels();
    for i in 0..n {
        let a = cache.a[i];
        // A * (0 + 1, 0 + 2, 0 + 3): every far read was 0 (exact: one product each).
        assert_eq!([out[i], out[n + i], out[2 * n + i]], [a * 1.0, a * 2.0, a * 3.0], "pixel {i}");
    }
}

#[test]
fn a_loop_that_never_ends_is_stopped_and_reported() {
    let forever = "#pragma relit param float step = 0.5\n\
                   vec3 light(Surface s, LightFrame f) {\n\
                   float x = 0.0;\n\
                   while (x >= 0.0) { x += params.step; }\n\
                   return vec3(x);\n}\n";
    let t = std::time::Instant::now();
    let (r, _) = render_once(forever, &ls::omni());
    match r {
        Err(e @ relit_compute::Error::ShaderLoopLimit { .. }) => {
            let m = e.to_string();
            assert!(m.starts_with("lights/hostile.glsl: ") && m.contains("65536 iterations"), "{m}");
        }
        other => panic!("a loop without end: {other:?}"),
    }
    println!("stopped in {:.2} s", t.elapsed().as_secs_f64());
    // Nested loops share one count: each alone would be bounded, together they would not.
    let nested = "vec3 light(Surface s, LightFrame f) {\n\
                  float x = 0.0;\n\
                  for (int i = 0; i < 100000; ++i) { for (int j = 0; j < 100000; ++j) { x += 1.0; } }\n\
                  return vec3(x);\n}\n";
    assert!(matches!(render_once(nested, &ls::omni()).0, Err(relit_compute::Error::ShaderLoopLimit { .. })));
    // A bounded loop well under the limit is not disturbed (the ring light's is, above).
    let fine = "vec3 light(Surface s, LightFrame f) {\n\
                float x = 0.0;\n\
                for (int i = 0; i < 1000; ++i) { x += 1.0; }\n\
                return vec3(x);\n}\n";
    let (r, out) = render_once(fine, &ls::omni());
    r.unwrap();
    let cache = ls::test_cache();
    let i = cache.a.iter().position(|&a| a == 1.0).unwrap();
    assert_eq!(out[i], 1000.0);
}

/// Two texture parameters: one given an image, one left at its default colour.
const TEXTURED: &str = r#"#pragma relit param texture slide = white group("Slide")
#pragma relit param texture tint = (0.5, 0.25, 1)

vec3 light(Surface s, LightFrame f) {
    vec2 uv = vec2(0.5 + 0.25 * s.P.x, 0.5 - 0.25 * s.P.y);
    return f.color * s.Kd * texture_rgb(params.slide, uv) * texture_rgb(params.tint, vec2(0.3, 0.9));
}
"#;

/// `image` at uv as relit_shader.glsl's texture_rgb samples it: bilinear between texel
/// centres, clamped at the edges.
fn bilinear(image: &relit_compute::light::model::Image, u: f32, v: f32) -> Vec3 {
    let (w, h) = (image.width as i32, image.height as i32);
    let px = u.clamp(0.0, 1.0) * w as f32 - 0.5;
    let py = v.clamp(0.0, 1.0) * h as f32 - 0.5;
    let (ix, iy) = (px.floor(), py.floor());
    let (wx, wy) = (px - ix, py - iy);
    let t = |x: i32, y: i32| {
        let k = 3 * (y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize;
        Vec3::new(image.rgb[k], image.rgb[k + 1], image.rgb[k + 2])
    };
    let mix = |a: Vec3, b: Vec3, s: f32| a * (1.0 - s) + b * s;
    let (x, y) = (ix as i32, iy as i32);
    mix(mix(t(x, y), t(x + 1, y), wx), mix(t(x, y + 1), t(x + 1, y + 1), wx), wy)
}

#[test]
fn a_texture_parameter_is_sampled_bilinearly_and_defaults_to_its_colour() {
    use relit_compute::light::model::{Image, LightShader};
    use std::sync::Arc;
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let decl = ShaderDecl::parse("lights/textured.glsl", TEXTURED).unwrap();
    assert_eq!(decl.params[0].kind, ParamType::Texture);
    assert_eq!(decl.params[1].default, ParamValue::Vec3([0.5, 0.25, 1.0]));
    let kernel = Arc::new(compile(decl).unwrap());
    // 5 x 3 texels, each its own colour.
    let rgb: Vec<f32> = (0..15).flat_map(|k| [k as f32 / 15.0, 1.0 - k as f32 / 15.0, (k % 4) as f32 / 3.0]).collect();
    let slide = Arc::new(Image { source: "textures/slide.exr".into(), width: 5, height: 3, rgb });
    let mut light = ls::omni();
    light.intensity = 2.0;
    light.shader = Some(LightShader {
        source: "lights/textured.glsl".into(),
        kernel: kernel.clone(),
        values: BTreeMap::new(),
        textures: [("slide".to_string(), slide.clone())].into(),
    });
    let shader = light.shader.as_ref().unwrap();
    let block = shader.block().unwrap();
    assert_eq!(block[0].map(f32::to_bits)[..3], [0, 5, 3], "slide: texels 0.., 5 x 3");
    assert_eq!(block[1].map(f32::to_bits)[..3], [15, 1, 1], "tint: 1 x 1 after it");
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    kernel.render(&ctx, &gcache, &light, &block, None, &out).unwrap();
    let gpu = out.read::<f32>().unwrap();
    let tint = Vec3::new(0.5, 0.25, 1.0);
    let cpu = cpu_render(&cache, &light, |s, f| {
        let t = bilinear(&slide, 0.5 + 0.25 * s.p.x, 0.5 - 0.25 * s.p.y);
        Some(f.color * s.kd * t * tint)
    });
    let peak = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(peak > 0.0);
    // Bilinear weights in f32 on both sides, mixed in the same order: a few ulps of each value.
    for (k, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        assert!((g - c).abs() <= 1e-5 * c.abs() + 1e-6 * peak, "value {k}: shader {g}, CPU {c}");
    }
    // Refused: a number for a texture, an image for a float, an image that is not whole.
    assert!(shader.decl().check("slide", ParamValue::Float(1.0)).unwrap_err().contains("parameter slide is a texture"));
    let bad = Image { source: "x.png".into(), width: 2, height: 2, rgb: vec![0.0; 3] };
    assert!(shader.decl().check_texture("slide", &bad).unwrap_err().contains("is 2x2 with 3 values"));
}

// ---- the uberlight's components are the library's: a shader can build a built-in light ----

/// An omni light behind one blocker, written as a shader from the library's functions (the
/// blocker's axes come in unit length, as the host hands them to the built-in kernel).
const BLOCKED_OMNI: &str = r#"#pragma relit param vec3 centre = (0, 0, 3)
#pragma relit param vec3 xaxis = (1, 0, 0)
#pragma relit param vec3 yaxis = (0, 1, 0)
#pragma relit param float width = 0.5
#pragma relit param float height = 0.5
#pragma relit param float wedge = 0.1
#pragma relit param float hedge = 0.1
#pragma relit param float roundness = 1 range(0, 1)

vec3 light(Surface s, LightFrame f) {
    vec3 d = s.P - f.position;
    float dist = sqrt(dot(d, d));
    if (dist == 0.0) {
        return vec3(0.0);
    }
    vec3 L = -d / dist;
    float atten = blocker_clip(s.P, -d, false, params.centre, params.xaxis, params.yaxis, params.width,
                               params.height, params.wedge, params.hedge, params.roundness);
    return s.Kd * lambert(s, L) * (f.color * atten);
}
"#;

/// Each of the test scene's two blockers (a round flag facing the light, a square card on tilted
/// axes) in front of a diffuse omni light: the shader gives what the built-in light gives.
#[test]
fn a_shader_made_of_the_library_s_blocker_renders_the_built_in_blocker() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let decl = ShaderDecl::parse("lights/blocked_omni.glsl", BLOCKED_OMNI).unwrap();
    let kernel = compile(decl.clone()).unwrap();
    let mut omni = ls::omni();
    omni.position = [0.6, -0.1, 6.0]; // the blockers' shadows land in the middle of the scene
    omni.specular = 0.0;
    let open = ls::gpu_shade(&ctx, &gcache, &omni, None).concat();
    for b in ls::blockers(3.0) {
        let mut built_in = omni.clone();
        built_in.blockers = vec![b.clone()];
        let want = ls::gpu_shade(&ctx, &gcache, &built_in, None).concat();
        let frame = relit_compute::light::params::BlockerFrame::of(&b);
        let given: BTreeMap<String, ParamValue> = [
            ("centre", ParamValue::Vec3(b.center)),
            ("xaxis", ParamValue::Vec3(frame.xaxis.to_array())),
            ("yaxis", ParamValue::Vec3(frame.yaxis.to_array())),
            ("width", ParamValue::Float(b.width)),
            ("height", ParamValue::Float(b.height)),
            ("wedge", ParamValue::Float(b.wedge)),
            ("hedge", ParamValue::Float(b.hedge)),
            ("roundness", ParamValue::Float(b.roundness)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let out = gpu::output_buffer(&ctx, &gcache).unwrap();
        kernel.render(&ctx, &gcache, &omni, &decl.values(&given).unwrap(), None, &out).unwrap();
        let got = out.read::<f32>().unwrap();
        // The blocker shows: a good share of the lit pixels changes with it.
        let shaded = want.iter().zip(&open).filter(|(w, o)| (*w - *o).abs() > 1e-3 * o.abs().max(1e-3)).count();
        assert!(shaded > want.len() / 50, "blocker {}: only {shaded} of {} values shaded", b.name, want.len());
        // The same operations in the same order: only the driver's choice of where to fuse a
        // multiply-add may differ between the two programs (one rounding, 2^-24 relative, in a
        // few terms; compute/tests/general_kernel.rs states the same bound).
        let peak = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((g - w).abs() <= 1e-6 * w.abs() + 1e-7 * peak, "blocker {} value {k}: shader {g}, built-in {w}", b.name);
        }
    }
}
