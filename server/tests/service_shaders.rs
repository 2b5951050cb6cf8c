//! Light shaders through a real `relit serve` (docs/light-shaders.md): a rig's shader light
//! rendered as `relit render` renders it, its parameters edited by deltas with refusals by name,
//! and the file loaded again into the live session with LoadShader: a fixed shader replaces the
//! light and changes the frame; a shader that does not compile, or whose loops run forever, is
//! refused and the session keeps its last working shader, while another session on the same
//! server goes on being served.
mod common;

use std::collections::HashMap;
use std::path::Path;

use common::client::{error_of, Client};
use common::{bake_demo, TempDir};
use relit_proto::pb::{self, envelope::Body, ErrorCode};

/// A tinted point light with a falloff exponent.
const TINTED: &str = "#pragma relit param colour tint = (1, 0.6, 0.3) group(\"Colour\")
#pragma relit param float power = 2 range(0, 4)

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    float dist = sqrt(dot(d, d));
    vec3 L = d / dist;
    return f.color * params.tint * pow(dist, -params.power) * (s.Kd * lambert(s, L) + s.Ks * specular(s, L));
}
";

/// The same light, its colour fixed to green: what a TD saves after fixing the file.
const GREEN: &str = "#pragma relit param colour tint = (0.2, 1, 0.2)
#pragma relit param float power = 2 range(0, 4)

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    float dist = sqrt(dot(d, d));
    return f.color * params.tint * pow(dist, -params.power) * s.Kd * lambert(s, d / dist);
}
";

/// Never leaves its loop (x grows without end).
const LOOPING: &str = "#pragma relit param colour tint = (1, 1, 1)
#pragma relit param float power = 2 range(0, 4)

vec3 light(Surface s, LightFrame f) {
    float x = 1.0;
    while (x > 0.0) {
        x += 1.0;
    }
    return params.tint * x;
}
";

/// A typo on line 3.
const BROKEN: &str = "#pragma relit param colour tint = (1, 1, 1)
vec3 light(Surface s, LightFrame f) {
    return s.Kd * params.tnit;
}
";

const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": [2, 3, 3], "aim": [0, 0.8, -1], "intensity": 20, "width": 0.5, "height": 0.5, "falloff": 2},
  {"name": "tinted", "type": "shader", "shader": "lights/tinted.glsl", "position": [-2, 2, 2], "intensity": 6, "params": {"power": 1.5}}
]}"#;

/// The frame of `rig` rendered by `relit render` from `root` (PNG -> RGBA8).
fn rendered(root: &Path, rig: &str) -> Vec<u8> {
    common::rendered_demo(root, rig)
}

/// `relit render` of RIG with `shader` as its light's file, in a folder of its own.
fn render_with_shader(tag: &str, shader: &str) -> (std::process::Output, TempDir) {
    let dir = TempDir::new(tag);
    bake_demo(&dir.join("demo.exr"), "32x14");
    std::fs::create_dir_all(dir.join("lights")).unwrap();
    std::fs::write(dir.join("lights/tinted.glsl"), shader).unwrap();
    let o = common::render_demo(&dir.0, RIG, &dir.join("out.png"));
    (o, dir)
}

fn delta(session: u64, fields: &[(&str, pb::value::Kind)], edit_id: u64) -> Body {
    let fields: HashMap<String, pb::Value> = fields.iter().map(|(k, v)| (k.to_string(), pb::Value { kind: Some(v.clone()) })).collect();
    Body::LightDelta(pb::LightDelta { session, light: "tinted".into(), fields, edit_id })
}

fn load(session: u64, shader: &str, edit_id: u64) -> Body {
    Body::LoadShader(pb::LoadShader { session, shader: shader.into(), edit_id })
}

/// Frames until one is settled (a settled frame is `relit render`'s).
async fn settled(c: &mut Client, s: u64) -> pb::Frame {
    for _ in 0..10 {
        let f = c.frame(s).await;
        if f.settled {
            return f;
        }
    }
    panic!("no settled frame");
}

#[tokio::test]
async fn a_shader_light_is_edited_and_reloaded_in_a_live_session() {
    let dir = TempDir::new("serve-shaders");
    bake_demo(&dir.join("demo.exr"), "64x27");
    std::fs::create_dir_all(dir.join("lights")).unwrap();
    let shader = dir.join("lights/tinted.glsl");
    std::fs::write(&shader, TINTED).unwrap();
    let server = common::Server::start(&dir.0, &[]);
    let root = dir.0.clone();

    let mut a = Client::hello(&server.addr).await;
    let sa = a.open("demo.exr").await;
    a.rig(sa, RIG).await;
    let first = settled(&mut a, sa).await;
    assert_eq!(first.pixels, rendered(&root, RIG), "the service renders the shader light as `relit render` does");

    // Another session on the same server, with a built-in rig.
    let mut b = Client::hello(&server.addr).await;
    let sb = b.open("demo.exr").await;
    b.rig(
        sb,
        &RIG.replace(r#""type": "shader", "shader": "lights/tinted.glsl","#, r#""type": "omni","#)
            .replace(r#", "params": {"power": 1.5}"#, ""),
    )
    .await;
    let fb = settled(&mut b, sb).await;

    // Parameters by name: set, and refused with the parameter named.
    let r = a.call(delta(sa, &[("params.tint", pb::value::Kind::Vector(pb::Vector { v: vec![0.3, 0.3, 1.0] }))], 1)).await;
    assert!(matches!(r, Body::Ack(_)), "{r:?}");
    let blue = settled(&mut a, sa).await;
    assert_ne!(blue.pixels, first.pixels);
    let blue_rig = RIG.replace(r#""params": {"power": 1.5}"#, r#""params": {"power": 1.5, "tint": [0.3, 0.3, 1]}"#);
    assert_eq!(blue.pixels, rendered(&root, &blue_rig));
    for (field, value, want) in [
        ("params.power", pb::value::Kind::Number(9.0), "parameter power must lie in [0, 4], got 9"),
        ("params.power", pb::value::Kind::Number(f64::NAN), "parameter power must be finite"),
        ("params.power", pb::value::Kind::Flag(true), "parameter power is a float, not true"),
        ("params.powr", pb::value::Kind::Number(1.0), "no parameter \"powr\" (it has: tint, power)"),
    ] {
        let (code, m) = error_of(a.call(delta(sa, &[(field, value)], 2)).await);
        assert_eq!(code, ErrorCode::BadRig);
        assert!(m.contains(want) && m.contains("\"tinted\""), "{field}: {m}");
    }

    // The file now loops forever: loading it is refused, the light keeps its working shader.
    std::fs::write(&shader, LOOPING).unwrap();
    let (code, m) = error_of(a.call(load(sa, "lights/tinted.glsl", 3)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("lights/tinted.glsl") && m.contains("65536 iterations") && m.contains("keep their last working shader"), "{m}");
    assert_eq!(settled(&mut a, sa).await.pixels, blue.pixels, "the last working shader");
    assert_eq!(settled(&mut b, sb).await.pixels, fb.pixels, "the other session is served as before");

    // A delta naming another shader file is kept only once it renders: a looping one is not.
    std::fs::write(dir.join("lights/loop.glsl"), LOOPING).unwrap();
    let (code, m) = error_of(a.call(delta(sa, &[("shader", pb::value::Kind::Text("lights/loop.glsl".into()))], 4)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("lights/loop.glsl") && m.contains("65536 iterations") && m.contains("last working shader"), "{m}");
    assert_eq!(settled(&mut a, sa).await.pixels, blue.pixels);

    // A compile error: the shader file and line, and nothing changes.
    std::fs::write(&shader, BROKEN).unwrap();
    let (code, m) = error_of(a.call(load(sa, "lights/tinted.glsl", 4)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("lights/tinted.glsl:3:") && m.contains("tnit"), "{m}");
    assert_eq!(settled(&mut a, sa).await.pixels, blue.pixels);

    // A file whose declarations refuse the light's values (power 1.5 past a new range): refused by
    // parameter, nothing changes.
    std::fs::write(&shader, GREEN.replace("power = 2 range(0, 4)", "power = 1 range(0, 1)")).unwrap();
    let (code, m) = error_of(a.call(load(sa, "lights/tinted.glsl", 5)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("field \"params.power\"") && m.contains("must lie in [0, 1], got 1.5") && m.contains("last working shader"), "{m}");
    assert_eq!(settled(&mut a, sa).await.pixels, blue.pixels);

    // Fixed: loaded, it replaces the light (its values kept) and the frame changes.
    std::fs::write(&shader, GREEN).unwrap();
    let loaded = match a.call(load(sa, "lights/tinted.glsl", 5)).await {
        Body::ShaderLoaded(l) => l,
        other => panic!("{other:?}"),
    };
    assert_eq!(loaded.lights, ["tinted"]);
    let params: Vec<(&str, &str, bool)> = loaded.params.iter().map(|p| (p.name.as_str(), p.r#type.as_str(), p.has_range)).collect();
    assert_eq!(params, [("tint", "colour", false), ("power", "float", true)]);
    assert_eq!((loaded.params[1].min, loaded.params[1].max, loaded.params[1].default_value.as_slice()), (0.0, 4.0, &[2.0][..]));
    let green = settled(&mut a, sa).await;
    assert_ne!(green.pixels, blue.pixels, "the reloaded shader changed the frame");
    assert_eq!(green.pixels, rendered(&root, &blue_rig), "the file's new shader with the session's values");
    let rig_json = match a.call(Body::GetRig(pb::GetRig { session: sa })).await {
        Body::Rig(r) => r.rig_json,
        other => panic!("{other:?}"),
    };
    assert!(rig_json.contains(r#""shader": "lights/tinted.glsl""#) && rig_json.contains(r#""tint": [0.3, 0.3, 1]"#), "{rig_json}");

    // What is not there, or outside the root.
    let (code, m) = error_of(a.call(load(sa, "lights/other.glsl", 6)).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("no light of the session uses \"lights/other.glsl\" (its lights use: lights/tinted.glsl)"), "{m}");
    let outside = RIG.replace("lights/tinted.glsl", "../outside.glsl");
    let (code, m) = error_of(a.set_rig(sa, &outside).await);
    assert_eq!(code, ErrorCode::BadRig);
    assert!(m.contains("field \"shader\"") && m.contains("cannot load light shader \"../outside.glsl\""), "{m}");
    assert_eq!(settled(&mut a, sa).await.pixels, green.pixels, "a refused rig leaves the session's");
}

#[test]
fn relit_render_reports_a_shader_that_does_not_compile_by_file_and_line() {
    let (o, _dir) = render_with_shader("render-broken", BROKEN);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "bad input: {err}");
    assert!(err.contains("light \"tinted\"") && err.contains("field \"shader\""), "{err}");
    assert!(err.contains("lights/tinted.glsl:3:") && err.contains("tnit"), "{err}");
}

#[test]
fn relit_render_reports_a_looping_shader_by_file() {
    let (o, dir) = render_with_shader("render-looping", LOOPING);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "bad input, as a rig that does not read: {err}");
    assert!(err.contains("lights/tinted.glsl") && err.contains("65536 iterations"), "{err}");
    assert!(!dir.join("out.png").exists(), "no frame written");
}

/// Loops as many times as its parameter says.
const COUNTED: &str = "#pragma relit param int steps = 1 range(0, 100000000)

vec3 light(Surface s, LightFrame f) {
    float x = 0.0;
    for (int i = 0; i < params.steps; i++) {
        x += 1.0;
    }
    return f.color * s.Kd * lambert(s, unit(f.position - s.P)) * min(x, 1.0);
}
";

#[tokio::test]
async fn a_parameter_that_makes_a_shader_loop_too_long_fails_the_frame_as_bad_rig() {
    let dir = TempDir::new("serve-counted");
    bake_demo(&dir.join("demo.exr"), "32x14");
    std::fs::create_dir_all(dir.join("lights")).unwrap();
    std::fs::write(dir.join("lights/tinted.glsl"), COUNTED).unwrap();
    let server = common::Server::start(&dir.0, &[]);
    let mut a = Client::hello(&server.addr).await;
    let s = a.open("demo.exr").await;
    a.rig(s, &RIG.replace(r#""params": {"power": 1.5}"#, r#""params": {"steps": 3}"#)).await;
    let first = settled(&mut a, s).await;
    // Within its range, but 10^6 iterations a pixel: the frame is stopped, and it is the rig's fault.
    assert!(matches!(a.call(delta(s, &[("params.steps", pb::value::Kind::Number(1e6))], 1)).await, Body::Ack(_)));
    let (code, m) = error_of(a.call(Body::FrameRequest(pb::FrameRequest { session: s, ..Default::default() })).await);
    assert_eq!(code, ErrorCode::BadRig, "{m}");
    assert!(m.contains("lights/tinted.glsl") && m.contains("65536 iterations"), "{m}");
    // Back within the limit: frames again.
    assert!(matches!(a.call(delta(s, &[("params.steps", pb::value::Kind::Number(3.0))], 2)).await, Body::Ack(_)));
    assert_eq!(settled(&mut a, s).await.pixels, first.pixels);
}
