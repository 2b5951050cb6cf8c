//! Shader lights in rigs (docs/light-shaders.md, "In a rig"): `"type": "shader"` read, refused
//! and written back; their parameters set by deltas with the declaration's checks; rendered by
//! the scheduler on every path a built-in light takes (the batch render, the settled frame, the
//! fused edit path, the partial-sum tree) with the bits of the shader's own kernel; and a shader
//! whose loops ran to the limit failing the frame until it is replaced.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use common::bits_equal;
use light_scenes as ls;
use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu::{self, GpuCache};
use relit_compute::light::model::Image;
use relit_compute::light::rig::{apply_delta, parse_rig, rig_to_json, Assets, DeltaValue};
use relit_compute::light::{LightType, Rig};
use relit_compute::scheduler::{render_batch, Scheduler};
use relit_compute::shader::{ParamValue, ShaderDecl, ShaderKernel};
use relit_compute::Error;

/// A point light: colour * tint * d^-power * (Kd Lambert + Ks GGX) * the shadow mask.
const TINTED: &str = r#"#pragma relit param colour tint = (1, 0.5, 0.25)
#pragma relit param float power = 2 range(0, 4)
#pragma relit param bool highlight = true
#pragma relit param int bands = 0 range(0, 8)

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    float dist = sqrt(dot(d, d));
    vec3 L = d / dist;
    vec3 c = s.Kd * lambert(s, L);
    if (params.highlight) {
        c += s.Ks * specular(s, L);
    }
    float k = params.bands > 0 ? floor(lambert(s, L) * float(params.bands)) / float(params.bands) : 1.0;
    return f.color * params.tint * pow(dist, -params.power) * c * k * shadow(s);
}
"#;

/// Loops until the pixel's x is negative: never.
const LOOPING: &str = r#"vec3 light(Surface s, LightFrame f) {
    float x = 1.0;
    while (x >= 0.0) {
        x += 1.0;
    }
    return vec3(x);
}
"#;

/// Light shader files from memory, compiled as the service compiles them (glslang, loops
/// bounded); images refused.
struct Files(HashMap<&'static str, &'static str>);

impl Files {
    fn new(files: &[(&'static str, &'static str)]) -> Files {
        Files(files.iter().copied().collect())
    }
}

impl Assets for Files {
    /// `textures/*.png`: a 4 x 2 image whose values follow from the name's length (two names,
    /// two images).
    fn image(&self, path: &Path) -> Result<Image, String> {
        let name = path.to_string_lossy();
        if !name.starts_with("textures/") {
            return Err(format!("{name}: no such image"));
        }
        let k = name.len() as f32;
        let rgb = (0..8).flat_map(|i| [i as f32 / 8.0, k / 40.0, 1.0 - i as f32 / 8.0]).collect();
        Ok(Image { source: name.to_string(), width: 4, height: 2, rgb })
    }

    fn shader(&self, path: &Path) -> Result<Arc<ShaderKernel>, String> {
        let name = path.to_string_lossy();
        let text = self.0.get(name.as_ref()).ok_or_else(|| format!("{name}: no such file"))?;
        compile(&name, text).map(Arc::new)
    }
}

fn compile(name: &str, text: &str) -> Result<ShaderKernel, String> {
    let decl = ShaderDecl::parse(name, text).map_err(|e| e.to_string())?;
    ShaderKernel::compile(decl, |file, source, lib, loops| {
        relit_engine::compile_glsl_bounded(file, source, lib, Some(loops)).map_err(|e| e.to_string())
    })
}

/// A slide projected along the light's aim, tinted by a second texture.
const SLIDE: &str = r#"#pragma relit param texture slide = white
#pragma relit param texture gel = (1, 0.8, 0.6)
#pragma relit param float scale = 0.5 range(0.01, 10)

vec3 light(Surface s, LightFrame f) {
    vec3 q = to_light(f, s.P);
    vec2 uv = 0.5 + params.scale * q.xy / max(q.z, 0.01);
    vec3 L = unit(f.position - s.P);
    return f.color * texture_rgb(params.slide, uv) * texture_rgb(params.gel, uv) * s.Kd * lambert(s, L);
}
"#;

fn files() -> Files {
    Files::new(&[("lights/tinted.glsl", TINTED), ("lights/looping.glsl", LOOPING), ("lights/slide.glsl", SLIDE)])
}

/// Three lights, the shader light between two built-in ones.
const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": [2, 3, 4], "aim": [0, 0, 0], "width": 0.6, "height": 0.6},
  {"name": "tinted", "type": "shader", "shader": "lights/tinted.glsl", "position": [-1.5, 2, 3],
   "intensity": 4, "params": {"tint": [0.2, 1, 0.5], "power": 1.5, "bands": 3}},
  {"name": "fill", "type": "omni", "position": [0, 4, 1], "intensity": 0.5}
]}"#;

fn rig_with(text: &str) -> Result<Rig, String> {
    parse_rig(text, "rig.json", &files()).map_err(|e| e.to_string())
}

#[test]
fn a_rig_reads_a_shader_light_and_writes_it_back() {
    let rig = rig_with(RIG).unwrap();
    let l = &rig.lights[1];
    assert_eq!(l.kind, LightType::Shader);
    let s = l.shader.as_ref().expect("the shader");
    assert_eq!(s.source, "lights/tinted.glsl");
    assert_eq!(s.decl().file, "lights/tinted.glsl");
    // Whole numbers given for a float are floats; for an int, ints.
    let values: Vec<(&str, ParamValue)> = s.values.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(values, [("bands", ParamValue::Int(3)), ("power", ParamValue::Float(1.5)), ("tint", ParamValue::Vec3([0.2, 1.0, 0.5]))]);
    let block = s.block().unwrap();
    assert_eq!(block[0], [0.2, 1.0, 0.5, 0.0], "tint");
    assert_eq!(block[2][0].to_bits(), 1, "highlight at its default, true");
    let text = rig_to_json(&rig);
    assert!(text.contains(r#""shader": "lights/tinted.glsl""#), "{text}");
    assert_eq!(rig_with(&text).unwrap(), rig, "{text}");
}

#[test]
fn shader_lights_are_refused_by_light_field_and_parameter() {
    let light =
        |fields: &str| format!(r#"{{"relit_rig": 1, "lights": [{{"name": "t", "type": "shader", "position": [0, 1, 2]{fields}}}]}}"#);
    let cases: &[(&str, &[&str])] = &[
        ("", &["light \"t\"", "field \"shader\"", "missing", "names its light shader file"]),
        (r#", "shader": "lights/none.glsl""#, &["field \"shader\"", "cannot load light shader \"lights/none.glsl\"", "no such file"]),
        (
            r#", "shader": "lights/tinted.glsl", "params": {"powr": 1}"#,
            &["field \"params.powr\"", "no parameter \"powr\"", "tint, power, highlight, bands"],
        ),
        (
            r#", "shader": "lights/tinted.glsl", "params": {"power": true}"#,
            &["field \"params.power\"", "parameter power is a float, not true"],
        ),
        (r#", "shader": "lights/tinted.glsl", "params": {"power": 5}"#, &["field \"params.power\"", "must lie in [0, 4], got 5"]),
        (r#", "shader": "lights/tinted.glsl", "params": {"power": NaN}"#, &["field \"params.power\"", "must be finite, got NaN"]),
        (r#", "shader": "lights/tinted.glsl", "params": {"bands": 1.5}"#, &["field \"params.bands\"", "is a int, not 1.5"]),
        (
            r#", "shader": "lights/tinted.glsl", "params": {"tint": [1, 2]}"#,
            &["field \"params.tint\"", "expected a number, true / false, [x, y, z] or an image file"],
        ),
        (r#", "shader": "lights/tinted.glsl", "params": [1]"#, &["field \"params\"", "expected an object of parameter values by name"]),
        (r#", "shader": "lights/tinted.glsl", "width": 0.5"#, &["field \"width\"", "shader light"]),
        (r#", "shader": "lights/tinted.glsl", "diffuse": 0.5"#, &["field \"diffuse\"", "not a shader light"]),
    ];
    for (fields, want) in cases {
        let e = rig_with(&light(fields)).expect_err(fields);
        assert!(e.lines().any(|line| want.iter().all(|w| line.contains(w))), "{fields}: want {want:?} in one line of\n{e}");
    }
    // A shader file that does not compile: its own file and line, inside the rig's message.
    let broken = Files::new(&[("lights/broken.glsl", "vec3 light(Surface s, LightFrame f) {\n    return s.nope;\n}\n")]);
    let e = parse_rig(&light(r#", "shader": "lights/broken.glsl""#), "rig.json", &broken).unwrap_err().to_string();
    assert!(e.contains("field \"shader\"") && e.contains("lights/broken.glsl:2:"), "{e}");
    // A built-in type does not take a shader.
    let e =
        rig_with(r#"{"relit_rig": 1, "lights": [{"name": "s", "type": "omni", "position": [0, 1, 2], "shader": "lights/tinted.glsl"}]}"#)
            .unwrap_err();
    assert!(e.contains("\"shader\" is for shader lights only, not an omni light"), "{e}");
}

fn delta_of(light: &relit_compute::light::Light, fields: &[(&str, DeltaValue)]) -> Result<relit_compute::light::Light, String> {
    let fields: Vec<(String, DeltaValue)> = fields.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    apply_delta(light, &fields, "delta", &files()).map_err(|e| e.to_string())
}

#[test]
fn deltas_set_shader_parameters_by_name_with_the_declarations_checks() {
    let rig = rig_with(RIG).unwrap();
    let l = &rig.lights[1];
    let values = |l: &relit_compute::light::Light| l.shader.as_ref().unwrap().values.clone();
    // One parameter: the others stay as the light had them.
    let d = delta_of(l, &[("params.power", DeltaValue::Number(3.0))]).unwrap();
    assert_eq!(values(&d).get("power"), Some(&ParamValue::Float(3.0)));
    assert_eq!(values(&d).get("bands"), Some(&ParamValue::Int(3)));
    assert_eq!(values(&d).get("tint"), Some(&ParamValue::Vec3([0.2, 1.0, 0.5])));
    // Cleared: back to the default (left out of the values).
    let d = delta_of(l, &[("params.tint", DeltaValue::Clear), ("params.highlight", DeltaValue::Flag(false))]).unwrap();
    assert_eq!(values(&d).get("tint"), None);
    assert_eq!(values(&d).get("highlight"), Some(&ParamValue::Bool(false)));
    // Base fields move the light as they move any other; its shader is the same kernel.
    let d = delta_of(l, &[("position", DeltaValue::Vector(vec![1.0, 1.0, 1.0]))]).unwrap();
    assert_eq!(d.position, [1.0, 1.0, 1.0]);
    assert!(Arc::ptr_eq(&d.shader.as_ref().unwrap().kernel, &l.shader.as_ref().unwrap().kernel), "not compiled again");
    assert_eq!(values(&d), values(l));
    // Refusals by name, as a rig file's.
    for (fields, want) in [
        (vec![("params.nope", DeltaValue::Number(1.0))], "no parameter \"nope\""),
        (vec![("params.power", DeltaValue::Number(f64::NAN))], "parameter power must be finite"),
        (vec![("params.power", DeltaValue::Number(-1.0))], "parameter power must lie in [0, 4], got -1"),
        (vec![("params.highlight", DeltaValue::Number(1.0))], "parameter highlight is a bool, not 1"),
        (vec![("params.power", DeltaValue::Number(1.0)), ("params.power", DeltaValue::Number(2.0))], "given twice"),
    ] {
        let e = delta_of(l, &fields).unwrap_err();
        assert!(e.contains(want), "{fields:?}: want {want:?} in\n{e}");
        assert!(e.contains("light \"tinted\""), "{e}");
    }
    // A new shader file: the light's values are checked against its declarations.
    let e = delta_of(l, &[("shader", DeltaValue::Text("lights/looping.glsl".into()))]).unwrap_err();
    assert!(e.contains("no parameter \"bands\" (it has: none)"), "{e}");
    let d = delta_of(l, &[("shader", DeltaValue::Text("lights/looping.glsl".into())), ("params", DeltaValue::Clear)]).unwrap();
    assert_eq!(d.shader.as_ref().unwrap().source, "lights/looping.glsl");
}

#[test]
fn the_scheduler_renders_a_shader_light_with_its_kernels_bits_on_every_path() {
    let ctx = common::context();
    let rig = rig_with(RIG).unwrap();
    let flat = ls::test_cache();
    // Over a cache with fragments too (its kernels that shade every slot, light_main.glsl FRAGMENTS).
    for cache in [common::with_fragments(&flat), flat.clone()] {
        // The shader light alone, through its kernel directly.
        let gcache = GpuCache::upload(&ctx, &cache).unwrap();
        let shader = rig.lights[1].shader.as_ref().unwrap();
        let out = gpu::output_buffer(&ctx, &gcache).unwrap();
        shader.kernel.render(&ctx, &gcache, &rig.lights[1], &shader.block().unwrap(), None, &out).unwrap();
        let alone = out.read::<f32>().unwrap();
        let peak = alone.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(peak > 1e-3, "the shader light lights the scene (peak {peak})");

        let mut s = Scheduler::new(&ctx, &cache, &rig).unwrap();
        s.settle(&ctx).unwrap();
        assert!(bits_equal(&s.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &rig).unwrap()), "settled = batch");
        assert!(bits_equal(&s.light_contribution(&ctx, 1).unwrap(), &alone[..3 * cache.width as usize * cache.height as usize]));

        // A drag of the shader light: the fused edit path (after the first edit built the cold sum)
        // gives the frame the separate path gives, and the settle the batch render's bits.
        let mut plain = Scheduler::new(&ctx, &cache, &rig).unwrap();
        let mut edited = rig.clone();
        let fmt = PixelFormat::SRGB8;
        for k in 0..3 {
            let mut l = rig.lights[1].clone();
            l.position[0] += 0.2 * k as f32;
            l.shader.as_mut().unwrap().values.insert("power".into(), ParamValue::Float(1.0 + 0.25 * k as f32));
            s.set_light(&ctx, 1, l.clone()).unwrap();
            plain.set_light(&ctx, 1, l.clone()).unwrap();
            let (px_fused, report) = s.render_pixels(&ctx, 0.0, fmt).unwrap();
            if k > 0 {
                assert_eq!((report.lights_dispatched, report.buffers_summed, report.cold_rebuilt), (1, 1, false), "one fused dispatch");
                assert_eq!(report.gpu_ns_reduce, None);
            }
            plain.render(&ctx).unwrap();
            let (px_plain, _) = plain.read_pixels(&ctx, 0.0, fmt).unwrap();
            assert!(bits_equal(&s.read_frame(&ctx).unwrap(), &plain.read_frame(&ctx).unwrap()), "edit {k}");
            assert_eq!(px_fused, px_plain, "edit {k}");
            edited.lights[1] = l;
        }
        let before = s.read_frame(&ctx).unwrap();
        s.settle(&ctx).unwrap();
        let batch = render_batch(&ctx, &cache, &edited).unwrap();
        assert!(bits_equal(&s.read_frame(&ctx).unwrap(), &batch), "settled after the drag = batch");
        assert!(!bits_equal(&before, &render_batch(&ctx, &cache, &rig).unwrap()), "the drag changed the frame");
    }
    let cache = flat;
    let fmt = PixelFormat::SRGB8;

    // A frame budget never previews a shader light at reduced resolution.
    let mut budget = Scheduler::new(&ctx, &cache, &rig).unwrap();
    budget.set_frame_budget(&ctx, Some(0.001)).unwrap();
    budget.force_preview_factor(Some(4)).unwrap();
    for k in 0..2 {
        let mut l = rig.lights[1].clone();
        l.position[1] += 0.1 * (k + 1) as f32;
        budget.set_light(&ctx, 1, l).unwrap();
        let (_, report) = budget.render_pixels(&ctx, 0.0, fmt).unwrap();
        assert!(report.reduced.is_none(), "edit {k}: {report:?}");
    }
}

#[test]
fn a_looping_shader_light_fails_the_frame_until_it_is_replaced() {
    let ctx = common::context();
    let cache = ls::test_cache();
    // The file edited in place: the same name, another module (the pipeline cache keys
    // pipelines by module, not by name).
    let looping = RIG.replace(r#", "params": {"tint": [0.2, 1, 0.5], "power": 1.5, "bands": 3}"#, "");
    let bad = parse_rig(&looping, "rig.json", &Files::new(&[("lights/tinted.glsl", LOOPING)])).unwrap();
    let good = rig_with(RIG).unwrap();
    let mut s = Scheduler::new(&ctx, &cache, &rig_with(RIG).unwrap()).unwrap();
    s.settle(&ctx).unwrap();
    s.set_light(&ctx, 1, bad.lights[1].clone()).unwrap();
    for _ in 0..2 {
        match s.settle(&ctx) {
            Err(Error::ShaderLoopLimit { shader, limit }) => {
                assert_eq!(shader, "lights/tinted.glsl");
                assert_eq!(limit, relit_compute::shader::LOOP_LIMIT);
            }
            other => panic!("expected the loop limit, got {other:?}"),
        }
    }
    // Replaced by a working shader (a reload): the frame is the batch render's again.
    s.set_light(&ctx, 1, good.lights[1].clone()).unwrap();
    s.settle(&ctx).unwrap();
    assert!(bits_equal(&s.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &good).unwrap()));
    // The batch render of the looping rig fails the same way, and so does a scheduler that
    // keeps no light buffers (the light rendered into a scratch buffer by its sum).
    assert!(matches!(render_batch(&ctx, &cache, &bad), Err(Error::ShaderLoopLimit { .. })));
    assert!(matches!(Scheduler::with_budget(&ctx, &cache, &bad, 0).map(|_| ()), Err(Error::ShaderLoopLimit { .. })));
}

#[test]
fn texture_parameters_load_from_the_rig_and_deltas_keep_or_replace_them() {
    let text = r#"{"relit_rig": 1, "lights": [
      {"name": "slide", "type": "shader", "shader": "lights/slide.glsl", "position": [0, 1, 4], "aim": [0, 0, 0],
       "intensity": 3, "params": {"slide": "textures/a.png", "scale": 0.4}}
    ]}"#;
    let rig = rig_with(text).unwrap();
    let s = rig.lights[0].shader.as_ref().unwrap();
    assert_eq!(s.textures.keys().collect::<Vec<_>>(), ["slide"]);
    assert_eq!(s.textures["slide"].source, "textures/a.png");
    assert_eq!((s.textures["slide"].width, s.textures["slide"].height), (4, 2));
    assert_eq!(s.texels().len(), 8 + 1, "the slide's 8 texels, then the gel's default");
    let written = rig_to_json(&rig);
    assert!(written.contains(r#""params": {"scale": 0.4, "slide": "textures/a.png"}"#), "{written}");
    assert_eq!(rig_with(&written).unwrap(), rig);

    // A delta of another parameter shares the loaded image; a new path loads the new image.
    let l = &rig.lights[0];
    let d = delta_of(l, &[("params.scale", DeltaValue::Number(0.8))]).unwrap();
    assert!(Arc::ptr_eq(&d.shader.as_ref().unwrap().textures["slide"], &s.textures["slide"]));
    let d = delta_of(l, &[("params.gel", DeltaValue::Text("textures/bb.png".into()))]).unwrap();
    let t = &d.shader.as_ref().unwrap().textures;
    assert_eq!((t["slide"].source.as_str(), t["gel"].source.as_str()), ("textures/a.png", "textures/bb.png"));
    assert_ne!(t["gel"].rgb, t["slide"].rgb);
    let d = delta_of(l, &[("params.slide", DeltaValue::Clear)]).unwrap();
    assert!(d.shader.as_ref().unwrap().textures.is_empty(), "back to its default colour");
    for (fields, want) in [
        (vec![("params.slide", DeltaValue::Number(1.0))], "parameter slide is a texture: give it an image file"),
        (
            vec![("params.scale", DeltaValue::Text("textures/a.png".into()))],
            "parameter scale is a float, not an image (\"textures/a.png\")",
        ),
        (
            vec![("params.slide", DeltaValue::Text("nope.png".into()))],
            "parameter slide: cannot load image \"nope.png\": nope.png: no such image",
        ),
    ] {
        let e = delta_of(l, &fields).unwrap_err();
        assert!(e.contains(want) && e.contains("field \"params."), "{fields:?}: want {want:?} in\n{e}");
    }

    // Rendered by the scheduler as its kernel renders it; another image is another frame.
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    s.kernel.render(&ctx, &gcache, l, &s.block().unwrap(), None, &out).unwrap();
    let n = 3 * cache.pixels();
    let alone = out.read::<f32>().unwrap()[..n].to_vec();
    assert!(alone.iter().any(|&v| v > 1e-3), "the slide lights the scene");
    let mut sched = Scheduler::new(&ctx, &cache, &rig).unwrap();
    sched.settle(&ctx).unwrap();
    assert!(bits_equal(&sched.light_contribution(&ctx, 0).unwrap(), &alone));
    let other = delta_of(l, &[("params.slide", DeltaValue::Text("textures/bb.png".into()))]).unwrap();
    sched.set_light(&ctx, 0, other.clone()).unwrap();
    sched.settle(&ctx).unwrap();
    let changed = sched.light_contribution(&ctx, 0).unwrap();
    assert!(!bits_equal(&changed, &alone), "the new image is in the frame");
    assert!(bits_equal(&sched.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &Rig::new(vec![other])).unwrap()));
}
