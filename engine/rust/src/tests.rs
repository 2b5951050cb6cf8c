//! The safe wrapper over the real engine library: errors carry the engine's messages, handles
//! round-trip through files, progress arrives.
use super::*;

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("relit-engine-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn abi_version_matches() {
    assert_eq!(abi_version(), ABI_VERSION);
}

#[test]
fn missing_cache_is_an_io_error_naming_the_file() {
    let err = Cache::read(Path::new("/nonexistent/relit/x.exr"), None).err().unwrap();
    match err {
        Error::Io(m) => assert!(m.contains("/nonexistent/relit/x.exr") && m.contains("no such file"), "{m}"),
        e => panic!("wrong kind: {e:?}"),
    }
}

#[test]
fn unknown_scene_and_camera_are_invalid_arguments() {
    assert!(matches!(Scene::load("mystery.obj"), Err(Error::InvalidArgument(m)) if m.contains("mystery.obj")));
    let scene = Scene::load("demo").unwrap();
    let opts = BakeOptions { camera: Some("nope".into()), width: 8, height: 4, ..Default::default() };
    match scene.bake(&opts, None) {
        Err(Error::InvalidArgument(m)) => assert!(m.contains("no camera named 'nope'"), "{m}"),
        Err(e) => panic!("wrong kind: {e:?}"),
        Ok(_) => panic!("baked with a camera that does not exist"),
    }
}

#[test]
fn nul_bytes_are_refused_before_reaching_c() {
    assert!(matches!(Scene::load("de\0mo"), Err(Error::InvalidArgument(_))));
}

#[test]
fn demo_bakes_writes_and_reads_back_bit_exact() {
    let scene = Scene::load("demo").unwrap();
    let info = scene.info();
    assert!(info.triangles > 1_000_000, "demo has {} triangles", info.triangles);
    assert!(scene.camera_names().iter().any(|c| c == "main"));
    let opts = BakeOptions { width: 72, height: 30, ao_samples: 4, ..Default::default() };
    let mut calls = 0u32;
    let mut last = (0, 0);
    let mut progress = |d: u64, t: u64| {
        calls += 1;
        last = (d, t);
    };
    let (cache, stats) = scene.bake(&opts, Some(&mut progress)).unwrap();
    assert!(calls >= 1);
    assert_eq!(last, (30, 30));
    assert_eq!(stats.primary_rays, 72 * 30);
    assert_eq!((cache.width(), cache.height()), (72, 30));
    let covered = cache.plane("A").unwrap().iter().filter(|&&a| a > 0.0).count();
    assert!(covered > 72 * 30 / 2, "demo camera sees surfaces in only {covered} pixels");

    let dir = temp_dir("roundtrip");
    let path = dir.join("demo.exr");
    cache.write(&path).unwrap();
    let mut back = Cache::read(&path, None).unwrap();
    for name in Cache::channel_names() {
        let a = cache.plane(name).unwrap();
        let b = back.plane(name).unwrap();
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "channel {name} differs");
    }
    assert_eq!(cache.ids(), back.ids());
    assert_eq!(cache.header(), back.header());
    let text = back.describe(&path);
    assert!(text.contains("72 x 30") && text.contains("camera:   main"), "{text}");
    assert!(matches!(back.plane("Q.X"), Err(Error::InvalidArgument(m)) if m.contains("Q.X")));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn exr_images_round_trip_and_refuse_bad_sizes() {
    let dir = temp_dir("image");
    let path = dir.join("frame.exr");
    let r = [0.5f32, 1.5, 2.5, 3.5];
    let g = [0.0f32; 4];
    let b = [1.0f32; 4];
    write_exr(&path, 2, 2, &[("R", &r), ("G", &g), ("B", &b), ("key.R", &r)], false).unwrap();
    let (w, h, rgb) = read_exr_rgb(&path).unwrap();
    assert_eq!((w, h), (2, 2));
    assert_eq!(&rgb[..6], &[0.5, 0.0, 1.0, 1.5, 0.0, 1.0]);
    let short = [0.0f32; 3];
    assert!(matches!(write_exr(&path, 2, 2, &[("R", &short)], false), Err(Error::InvalidArgument(m)) if m.contains("3 values")));
    assert!(matches!(read_exr_rgb(&dir.join("none.exr")), Err(Error::Io(_))));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn encoded_exr_frames_are_the_bytes_of_the_written_file() {
    let dir = temp_dir("encode");
    let path = dir.join("frame.exr");
    // Values a half holds exactly, so the round trip compares with ==.
    let r = [0.25f32, 1.5, 2.0, 1024.0, 0.0, 3.0];
    let g = [0.5f32; 6];
    let b = [1.0f32; 6];
    let channels: [(&str, &[f32]); 3] = [("R", &r), ("G", &g), ("B", &b)];
    write_exr(&path, 3, 2, &channels, true).unwrap();
    let bytes = encode_exr(3, 2, &channels, true, None).unwrap();
    assert_eq!(bytes, std::fs::read(&path).unwrap(), "the in-memory encoder writes the file's bytes");
    let copy = dir.join("copy.exr");
    std::fs::write(&copy, &bytes).unwrap();
    let (w, h, rgb) = read_exr_rgb(&copy).unwrap();
    assert_eq!((w, h), (3, 2));
    assert_eq!(&rgb[9..12], &[1024.0, 0.5, 1.0]);
    assert!(matches!(encode_exr(0, 2, &channels, true, None), Err(Error::InvalidArgument(m)) if m.contains("EXR frame")));
    // A frame with its camera: the same bytes in memory and on disk, with both attributes.
    let camera = CacheHeader {
        version: 1,
        has_camera: true,
        world_to_camera: std::array::from_fn(|k| k as f32),
        world_to_ndc: std::array::from_fn(|k| -(k as f32)),
        camera_position: [0.0; 3],
    };
    let framed = dir.join("framed.exr");
    write_exr_frame(&framed, 3, 2, &channels, true, Some(&camera)).unwrap();
    let with = encode_exr(3, 2, &channels, true, Some(&camera)).unwrap();
    assert_eq!(with, std::fs::read(&framed).unwrap());
    let has = |b: &[u8], s: &[u8]| b.windows(s.len()).any(|w| w == s);
    assert!(has(&with, b"worldToCamera\0m44f") && has(&with, b"worldToNDC\0m44f"));
    assert!(!has(&bytes, b"worldToCamera"), "no camera, no matrices");
    // A header without a camera writes none.
    let none = CacheHeader { has_camera: false, ..camera };
    assert_eq!(encode_exr(3, 2, &channels, true, Some(&none)).unwrap(), bytes);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn shadow_masks_come_back_through_the_abi() {
    let scene = Scene::load("demo").unwrap();
    let (cache, _) = scene.bake(&BakeOptions { width: 48, height: 20, ao_samples: 0, ..Default::default() }, None).unwrap();
    assert_eq!(cache.scene(), "demo");
    assert_eq!(cache.camera(), scene.camera_names()[0], "the baked camera's name comes back");
    let tracer = ShadowTracer::new(&scene).unwrap();
    let n = 48 * 20;
    let light = ShadowLight::Point { position: [0.5, 4.0, 1.0], radius: 0.0 };
    let mut vis = vec![0.0f32; n];
    tracer.accumulate(&cache, &light, &[], 0, 1, &mut vis).unwrap();
    let shadowed = vis.iter().filter(|&&v| v == 0.0).count();
    assert!(shadowed > 10 && shadowed < n / 2, "{shadowed} of {n} pixels in shadow");
    // Nothing casts: everything is lit.
    let all: Vec<u32> = (1..=9).collect();
    let mut none = vec![0.0f32; n];
    tracer.accumulate(&cache, &light, &all, 0, 1, &mut none).unwrap();
    assert!(none.iter().all(|&v| v == 1.0));
    let mut short = vec![0.0f32; 3];
    assert!(matches!(tracer.accumulate(&cache, &light, &[], 0, 1, &mut short), Err(Error::InvalidArgument(_))));
}

#[test]
fn scene_hash_reaches_the_cache_and_survives_a_file() {
    let scene = Scene::load("demo").unwrap();
    let hash = scene.content_hash();
    assert_eq!(hash.len(), 16, "{hash}");
    assert!(hash.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()), "{hash}");
    assert_eq!(Scene::load("demo").unwrap().content_hash(), hash, "the demo hash must be stable");
    let (cache, _) = scene.bake(&BakeOptions { width: 16, height: 8, ao_samples: 0, ..Default::default() }, None).unwrap();
    assert_eq!(cache.scene_hash(), hash);
    let dir = temp_dir("hash");
    let path = dir.join("demo.exr");
    cache.write(&path).unwrap();
    let mut back = Cache::read(&path, None).unwrap();
    assert_eq!(back.scene_hash(), hash);
    assert!(back.describe(&path).contains(&hash));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn shadow_map_masks_come_back_through_the_abi_and_agree_with_the_tracer() {
    let scene = Scene::load("demo").unwrap();
    let (cache, _) = scene.bake(&BakeOptions { width: 96, height: 40, ao_samples: 0, ..Default::default() }, None).unwrap();
    let n = 96 * 40;
    let position = [0.5, 4.0, 1.0];
    let tracer = ShadowTracer::new(&scene).unwrap();
    let mut traced = vec![0.0f32; n];
    tracer.accumulate(&cache, &ShadowLight::Point { position, radius: 0.0 }, &[], 0, 1, &mut traced).unwrap();
    let mut light = ShadowMapLight::new(ShadowMapKind::Omni { position });
    light.resolution = 1024;
    let mut mask = vec![-1.0f32; n];
    shadow_map_mask(&scene, &cache, &light, &mut mask).unwrap();
    assert!(mask.iter().all(|&m| (0.0..=1.0).contains(&m)));
    // Hard map against hard rays: only pixels on a shadow edge may differ (0.7% of them when this
    // was written; 3% leaves room for demo changes and is still far below a wrong map's share).
    let differ = mask.iter().zip(&traced).filter(|(m, t)| (**m >= 0.5) != (**t > 0.0)).count();
    let shadowed = traced.iter().filter(|&&t| t == 0.0).count();
    assert!(shadowed > 50, "{shadowed} pixels in shadow");
    assert!(differ * 100 <= n * 3, "{differ} of {n} pixels differ from the ray tracer");

    // A spot aimed at the set, blurred: fractional values appear.
    let spot = ShadowMapLight {
        kind: ShadowMapKind::Spot { position, direction: [-0.5, -4.0, -2.5], up: [0.0, 0.0, -1.0], tan_half: [1.5, 1.5] },
        blur: 0.01,
        samples: 32,
        ..Default::default()
    };
    shadow_map_mask(&scene, &cache, &spot, &mut mask).unwrap();
    assert!(mask.iter().any(|&m| m > 0.0 && m < 1.0), "a blurred map has a penumbra");

    // Nothing casts: everything is lit.
    let none = ShadowMapLight { non_casters: (1..=9).collect(), ..spot.clone() };
    shadow_map_mask(&scene, &cache, &none, &mut mask).unwrap();
    assert!(mask.iter().all(|&m| m == 1.0));

    // Refusals name the field.
    let bad = ShadowMapLight { blur: 0.7, ..spot.clone() };
    assert!(matches!(shadow_map_mask(&scene, &cache, &bad, &mut mask), Err(Error::InvalidArgument(m)) if m.contains("blur")));
    let bad = ShadowMapLight { resolution: 0, ..spot.clone() };
    assert!(matches!(shadow_map_mask(&scene, &cache, &bad, &mut mask), Err(Error::InvalidArgument(m)) if m.contains("resolution")));
    let bad = ShadowMapLight { bias: f32::NAN, ..spot.clone() };
    assert!(matches!(shadow_map_mask(&scene, &cache, &bad, &mut mask), Err(Error::InvalidArgument(m)) if m.contains("bias")));
    let mut short = vec![0.0f32; 3];
    assert!(matches!(shadow_map_mask(&scene, &cache, &spot, &mut short), Err(Error::InvalidArgument(_))));
}

#[test]
fn probe_says_what_a_read_takes_without_reading() {
    let dir = temp_dir("probe");
    let (cache, _) =
        Scene::load("demo").unwrap().bake(&BakeOptions { width: 40, height: 17, ao_samples: 0, ..Default::default() }, None).unwrap();
    let path = dir.join("c.exr");
    cache.write(&path).unwrap();
    let p = Cache::probe(&path).unwrap();
    assert_eq!((p.width, p.height, p.channels), (40, 17, 23));
    // A fragment cache (the default bake): deep, ZIPS, a fragment per covered pixel at 1 spp.
    assert_eq!(p.compression, "zips");
    assert!(p.deep);
    let covered = cache.plane("A").unwrap().iter().filter(|&&a| a > 0.0).count() as u64;
    assert_eq!(p.fragments, covered);
    assert_eq!(p.file_bytes, std::fs::metadata(&path).unwrap().len());
    // 22 float planes and the ids, at least; OpenEXR's buffers come on top.
    assert!(p.read_bytes >= 40 * 17 * 92, "{p:?}");
    match Cache::probe(&dir.join("none.exr")) {
        Err(Error::Io(m)) => assert!(m.contains("no such file"), "{m}"),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A one-triangle glTF whose buffer is the file `uri` names (36 bytes of positions).
fn triangle_gltf(uri: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"uri":"{uri}","byteLength":36}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}]}}"#
    )
}

#[test]
fn scene_files_stay_inside_the_allowed_folder() {
    let dir = temp_dir("within");
    std::fs::create_dir_all(dir.join("shots")).unwrap();
    let tri: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(dir.join("tri.bin"), &tri).unwrap();
    let scene = dir.join("shots/tri.gltf");
    std::fs::write(&scene, triangle_gltf("../tri.bin")).unwrap();
    let spec = scene.to_str().unwrap();
    // By default the scene's own folder: the buffer beside it is outside.
    match Scene::load(spec) {
        Err(Error::Io(m)) => assert!(m.contains("URI '../tri.bin' is outside the allowed folder"), "{m}"),
        other => panic!("{:?}", other.map(|s| s.info())),
    }
    // With the parent as the allowed folder (a service's root) it loads.
    assert_eq!(Scene::load_within(spec, Some(&dir)).unwrap().info().triangles, 1);
    // A root named through `..` is the same folder.
    match Scene::load_within(spec, Some(&dir.join("shots/../shots/.."))) {
        Ok(s) => assert_eq!(s.info().triangles, 1),
        Err(e) => panic!("{e}"),
    }
    // A root that does not hold the scene refuses the scene itself.
    std::fs::create_dir_all(dir.join("inner")).unwrap();
    match Scene::load_within(spec, Some(&dir.join("inner"))) {
        Err(Error::Io(m)) => assert!(m.contains("the scene file is outside the allowed folder"), "{m}"),
        other => panic!("{:?}", other.map(|s| s.info())),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn glsl_compiles_and_refusals_name_the_file_and_line() {
    let lib = [("lib.glsl", "float twice(float x) { return 2.0 * x; }\n")];
    let shader = "#version 450\n#extension GL_GOOGLE_include_directive : require\n#include \"lib.glsl\"\n\
                  layout(local_size_x = 8) in;\nlayout(std430, binding = 0) writeonly buffer Out { float v[]; };\n\
                  void main() { v[gl_GlobalInvocationID.x] = twice(1.0); }\n";
    let words = compile_glsl("lights/t.comp", shader, &lib).unwrap();
    assert_eq!(words[0], 0x0723_0203);
    let bad = shader.replace("twice(1.0)", "twice(1.0, 2.0)");
    match compile_glsl("lights/t.comp", &bad, &lib) {
        Err(Error::Format(m)) => {
            assert!(m.starts_with("lights/t.comp:6: "), "{m}");
            assert!(m.contains("twice"), "{m}");
        }
        other => panic!("{other:?}"),
    }
    match compile_glsl("lights/t.comp", shader, &[]) {
        Err(Error::Format(m)) => assert!(m.contains("lights/t.comp:3:") && m.contains("lib.glsl"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(compile_glsl("a\0b", shader, &lib), Err(Error::InvalidArgument(_))));
}
