//! glTF KHR_lights_punctual lights as a starting rig (docs/gltf-lights.md): `relit bake
//! --rig-out` and `relit rig from-gltf` write the same rig, with the documented conversion (a
//! point light of I candela is an omni of intensity I / pi with inverse-square falloff from 1
//! unit), and the rendered floor under the bulb is what a physically based viewer shows.
mod common;

use std::path::Path;

use common::{relit, text, TempDir};
use relit_compute::light::model::LightType;
use relit_compute::light::rig::{parse_rig, rig_to_json};

/// A floor (y = 0, base colour 0.5, rough 1) seen from above, and three lights pointing down:
/// "bulb" (point, 100 cd at y = 2, range 10), "cone" (spot, 40 cd, cones 0.3 and 0.5 rad) and
/// "sun" (directional, 2 lux). `light_type` replaces the bulb's type (to test refusals).
fn write_scene(dir: &Path, bulb_type: &str) -> String {
    let floor: [[f32; 3]; 4] = [[-5.0, 0.0, 5.0], [5.0, 0.0, 5.0], [5.0, 0.0, -5.0], [-5.0, 0.0, -5.0]];
    let mut bin: Vec<u8> = floor.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend([[0.0f32, 1.0, 0.0]; 4].iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend([0u32, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("floor.bin"), &bin).unwrap();
    // -90 degrees about x: the node's -Z (where cameras look and lights shine) points down -Y.
    let down = "[-0.70710678, 0, 0, 0.70710678]";
    let gltf = format!(
        r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_lights_punctual"],"scene":0,"scenes":[{{"nodes":[0,1,2,3,4]}}],
"nodes":[{{"mesh":0}},{{"camera":0,"translation":[0,6,0],"rotation":{down}}},
  {{"name":"bulb node","translation":[0,2,0],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}},
  {{"translation":[1,3,0],"rotation":{down},"extensions":{{"KHR_lights_punctual":{{"light":1}}}}}},
  {{"translation":[0,8,0],"rotation":{down},"extensions":{{"KHR_lights_punctual":{{"light":2}}}}}}],
"extensions":{{"KHR_lights_punctual":{{"lights":[
  {{"name":"bulb","type":"{bulb_type}","color":[1,0.9,0.8],"intensity":100,"range":10}},
  {{"name":"cone","type":"spot","intensity":40,"spot":{{"innerConeAngle":0.3,"outerConeAngle":0.5}}}},
  {{"name":"sun","type":"directional","intensity":2}}]}}}},
"cameras":[{{"type":"perspective","perspective":{{"yfov":1.2,"znear":0.1}}}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"indices":2,"material":0}}]}}],
"materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.5,0.5,0.5,1],"metallicFactor":0,"roughnessFactor":1}}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-5,0,-5],"max":[5,0,5]}},
  {{"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"}},{{"bufferView":2,"componentType":5125,"count":6,"type":"SCALAR"}}],
"bufferViews":[{{"buffer":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":48}},{{"buffer":0,"byteOffset":96,"byteLength":24}}],
"buffers":[{{"byteLength":{},"uri":"floor.bin"}}]}}"#,
        bin.len()
    );
    let path = dir.join("lights.gltf");
    std::fs::write(&path, gltf).unwrap();
    path.display().to_string()
}

fn no_images(p: &Path) -> Result<relit_compute::light::model::Image, String> {
    Err(format!("no images: {}", p.display()))
}

#[test]
fn gltf_lights_become_a_rig_with_the_documented_units() {
    let dir = TempDir::new("gltf-lights");
    let scene = write_scene(&dir.0, "point");
    let (cache, from_bake, from_rig) = (dir.path("floor.exr"), dir.path("bake_rig.json"), dir.path("rig.json"));
    let o = relit(&["bake", "--scene", &scene, "--res", "65x65", "--ao-samples", "0", "--out", &cache, "--rig-out", &from_bake]);
    assert!(o.status.success(), "bake: {}", text(&o));
    assert!(text(&o).contains("range 10 is not carried over"), "the dropped range is reported: {}", text(&o));
    let o = relit(&["rig", "from-gltf", &scene, "--out", &from_rig]);
    assert!(o.status.success(), "rig from-gltf: {}", text(&o));
    let rig_text = std::fs::read_to_string(&from_rig).unwrap();
    assert_eq!(rig_text, std::fs::read_to_string(&from_bake).unwrap(), "both commands write the same rig");

    let rig = parse_rig(&rig_text, "rig.json", &no_images).unwrap();
    let pi = std::f32::consts::PI;
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs().max(1.0);
    let names: Vec<&str> = rig.lights.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["bulb", "cone", "sun"]);
    let (bulb, cone, sun) = (&rig.lights[0], &rig.lights[1], &rig.lights[2]);
    assert_eq!((bulb.kind, cone.kind, sun.kind), (LightType::Omni, LightType::Spot, LightType::Distant));
    assert!(close(bulb.intensity, 100.0 / pi) && close(cone.intensity, 40.0 / pi) && close(sun.intensity, 2.0 / pi));
    assert_eq!(bulb.color, [1.0, 0.9, 0.8]);
    let f = bulb.falloff.as_ref().expect("inverse-square falloff");
    assert_eq!((f.falloff, f.falloffdist, f.maxintensity), (2.0, 1.0, 1.0));
    assert!(sun.falloff.is_none(), "a directional light has no falloff");
    assert!(cone.position == [1.0, 3.0, 0.0] && close(cone.aim[1], 2.0) && close(cone.aim[0], 1.0), "aim {:?}", cone.aim);
    let s = cone.shape.as_ref().expect("the cone as a shape");
    assert!(close(s.width, 0.3f32.tan()) && close(s.wedge, 0.5f32.tan() - 0.3f32.tan()) && s.roundness == 1.0);

    // The bulb alone, diffuse only, over the floor: under it (d = 2, cos 1) relit gives
    // Kd * (I / pi) / d^2, which is a viewer's Kd / pi * E with E = I / d^2 lux. 1e-3: the
    // cache's Kd is half (0.5 exactly) and the GPU's f32 a few ULP.
    let mut alone = parse_rig(&rig_text, "rig.json", &no_images).unwrap();
    alone.lights.truncate(1);
    alone.lights[0].specular = 0.0;
    let alone_path = dir.join("bulb.json");
    std::fs::write(&alone_path, rig_to_json(&alone)).unwrap();
    let frame = dir.path("bulb.exr");
    let o = relit(&["render", "--cache", &cache, "--rig", alone_path.to_str().unwrap(), "--out", &frame]);
    assert!(o.status.success(), "render: {}", text(&o));
    let im = relit_server::diff::load(Path::new(&frame)).unwrap();
    let k = im.channels.len();
    let centre = (32 * 65 + 32) * k;
    for (c, tint) in [1.0f32, 0.9, 0.8].into_iter().enumerate() {
        let want = 0.5 / pi * (100.0 * tint) / 4.0;
        let got = im.values[centre + c];
        assert!((got - want).abs() <= 1e-3 * want, "channel {c}: {got} vs {want}");
    }
}

#[test]
fn bad_gltf_lights_are_refused_naming_them() {
    let dir = TempDir::new("gltf-lights-bad");
    let scene = write_scene(&dir.0, "area");
    let o = relit(&["rig", "from-gltf", &scene, "--out", &dir.path("rig.json")]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("lights.gltf") && t.contains("KHR_lights_punctual light 0") && t.contains("area"), "{t}");
    // A scene without lights: an error, not an empty rig.
    let o = relit(&["rig", "from-gltf", "demo", "--out", &dir.path("demo.json")]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("no lights"), "{}", text(&o));
    assert!(!dir.join("demo.json").exists());
}

/// Linking by name: a light whose rig includes `"stone*"` lights only the stone's pixels (the
/// demo names its objects in the cache: relit.objects), one excluding `"*wall"` lights all but
/// the walls, and the names survive writing the rig back. Ids keep working beside names.
#[test]
fn a_rig_links_lights_by_object_name_and_glob() {
    let ctx = relit_compute::Context::new(relit_compute::DeviceSelector::from_env()).unwrap();
    let scene = relit_engine::Scene::load("demo").unwrap();
    let options = relit_engine::BakeOptions { width: 120, height: 50, spp: 4, ao_samples: 0, ..Default::default() };
    let (cache, _) = scene.bake(&options, None).unwrap();
    let data = relit_server::cache_data(&cache).unwrap();
    assert_eq!(data.object_names[5], "stone_blob", "object 6 is the stone");
    let rig_text = r#"{"relit_rig": 1, "lights": [
      {"name": "on_stone", "type": "omni", "position": [0, 3, 4], "intensity": 4, "include": ["stone*"]},
      {"name": "not_walls", "type": "omni", "position": [0, 3, 4], "intensity": 4, "exclude": ["*wall", 1]}]}"#;
    let rig = parse_rig(rig_text, "names.json", &no_images).unwrap();
    assert_eq!(rig.lights[0].link_names, ["stone*"]);
    let written = rig_to_json(&rig);
    assert!(written.contains(r#""include": ["stone*"]"#) && written.contains(r#""exclude": [1, "*wall"]"#), "{written}");
    let mut s = relit_compute::scheduler::Scheduler::new(&ctx, &data, &rig).unwrap();
    // An edit that leaves the linking alone keeps it (the matched ids are reused, not lost).
    let mut moved = rig.lights[0].clone();
    moved.position[0] += 0.5;
    s.set_light(&ctx, 0, moved).unwrap();
    let n = data.pixels();
    for (k, lit_when) in [(0usize, &(|id: u32| id == 6) as &dyn Fn(u32) -> bool), (1, &|id: u32| id != 1 && id != 2 && id != 3)] {
        let c = s.light_contribution(&ctx, k).unwrap();
        let (mut lit, mut dark) = (0, 0);
        for i in 0..n {
            // Every fragment of the pixel of a linked object may light it; a pixel of only
            // unlinked objects must be black.
            let any_linked = data.slots_of(i).any(|sl| data.a[sl] > 0.0 && lit_when(data.ids[sl]));
            let v = c[i] + c[n + i] + c[2 * n + i];
            if any_linked {
                lit += usize::from(v > 0.0);
            } else {
                assert_eq!(v, 0.0, "light {k}: pixel {i} (object {}) is lit", data.ids[i]);
                dark += 1;
            }
        }
        assert!(lit > 100 && dark > 100, "light {k}: {lit} lit and {dark} dark pixels");
    }
}

/// Shadow linking by name: `"shadownoncasters": ["stone*"]` gives exactly the mask of the
/// stone's id (6), which differs from the mask with the stone casting; the names survive
/// writing the rig back.
#[test]
fn a_rig_shadow_links_objects_by_name_and_glob() {
    let scene = relit_engine::Scene::load("demo").unwrap();
    let options = relit_engine::BakeOptions { width: 120, height: 50, spp: 4, ao_samples: 0, ..Default::default() };
    let (cache, _) = scene.bake(&options, None).unwrap();
    assert_eq!(cache.object_names()[5], "stone_blob", "object 6 is the stone");
    let geometry = relit_server::shadows::load_geometry(&cache, None, None).unwrap().expect("the demo's geometry");
    let light = |extra: &str| {
        format!(r#"{{"name": "key{}", "type": "omni", "position": [0.5, 3, 2], "intensity": 4, "shadow": true{extra}}}"#, extra.len())
    };
    let rig_text = format!(
        r#"{{"relit_rig": 1, "lights": [{}, {}, {}]}}"#,
        light(""),
        light(r#", "shadownoncasters": [6]"#),
        light(r#", "shadownoncasters": ["stone*"]"#)
    );
    let rig = parse_rig(&rig_text, "shadow-names.json", &no_images).unwrap();
    assert!(rig_to_json(&rig).contains(r#""shadownoncasters": ["stone*"]"#), "{}", rig_to_json(&rig));
    let (masks, _) = relit_server::shadows::masks(&geometry, &cache, &rig).unwrap();
    let (all, by_id, by_name) = (masks[0].as_ref().unwrap(), masks[1].as_ref().unwrap(), masks[2].as_ref().unwrap());
    assert_eq!(by_id, by_name, "the glob names the stone as its id does");
    let lit_more = all.iter().zip(by_id).filter(|(a, b)| **b > **a).count();
    assert!(lit_more > 20, "without the stone casting, {lit_more} slots come out of its shadow");
}

/// Objects by name from a glTF file's node hierarchy: a floor (node "Floor", mesh "Ground") and
/// a crate lid above it (node "crate_01" under "Shelf", mesh "Crate"). The cache names them by
/// path ("Shelf/crate_01/Crate/0", listed by `relit info`), and a light whose rig includes
/// `"crate*"` lights only the crate's pixels while `"Floor/*"` lights only the floor's.
#[test]
fn a_rig_including_crate_glob_lights_only_the_crates_pixels() {
    let dir = TempDir::new("gltf-names");
    let quad = |half: f32, y: f32| -> Vec<u8> {
        [[-half, y, half], [half, y, half], [half, y, -half], [-half, y, -half]].iter().flatten().flat_map(|f| f.to_le_bytes()).collect()
    };
    let mut bin = quad(5.0, 0.0);
    bin.extend(quad(1.0, 0.5));
    bin.extend([[0.0f32, 1.0, 0.0]; 4].iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend([0u32, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("crate.bin"), &bin).unwrap();
    let gltf = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1,3]}],
"nodes":[{"name":"Floor","mesh":0},{"name":"Shelf","children":[2]},{"name":"crate_01","mesh":1},
  {"camera":0,"translation":[0,6,0],"rotation":[-0.70710678,0,0,0.70710678]}],
"cameras":[{"type":"perspective","perspective":{"yfov":1.2,"znear":0.1}}],
"meshes":[{"name":"Ground","primitives":[{"attributes":{"POSITION":0,"NORMAL":2},"indices":3}]},
  {"name":"Crate","primitives":[{"attributes":{"POSITION":1,"NORMAL":2},"indices":3}]}],
"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-5,0,-5],"max":[5,0,5]},
  {"bufferView":1,"componentType":5126,"count":4,"type":"VEC3","min":[-1,0.5,-1],"max":[1,0.5,1]},
  {"bufferView":2,"componentType":5126,"count":4,"type":"VEC3"},{"bufferView":3,"componentType":5125,"count":6,"type":"SCALAR"}],
"bufferViews":[{"buffer":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":48},
  {"buffer":0,"byteOffset":96,"byteLength":48},{"buffer":0,"byteOffset":144,"byteLength":24}],
"buffers":[{"byteLength":168,"uri":"crate.bin"}]}"#;
    let scene = dir.path("crate.gltf");
    std::fs::write(&scene, gltf).unwrap();
    let cache_path = dir.path("crate.exr");
    let o = relit(&["bake", "--scene", &scene, "--res", "64x64", "--ao-samples", "0", "--out", &cache_path]);
    assert!(o.status.success(), "bake: {}", text(&o));
    let o = relit(&["info", &cache_path]);
    assert!(text(&o).contains("Shelf/crate_01/Crate/0") && text(&o).contains("Floor/Ground/0"), "info: {}", text(&o));

    let ctx = relit_compute::Context::new(relit_compute::DeviceSelector::from_env()).unwrap();
    let cache = relit_engine::Cache::read(Path::new(&cache_path), None).unwrap();
    let data = relit_server::cache_data(&cache).unwrap();
    assert_eq!(data.object_names, ["Floor/Ground/0", "Shelf/crate_01/Crate/0"]);
    let rig_text = r#"{"relit_rig": 1, "lights": [
      {"name": "crates", "type": "omni", "position": [0, 4, 0], "intensity": 8, "include": ["crate*"]},
      {"name": "floor", "type": "omni", "position": [0, 4, 0], "intensity": 8, "include": ["Floor/*"]}]}"#;
    let rig = parse_rig(rig_text, "crate.json", &no_images).unwrap();
    let mut s = relit_compute::scheduler::Scheduler::new(&ctx, &data, &rig).unwrap();
    let n = data.pixels();
    for (k, object) in [(0usize, 2u32), (1, 1)] {
        let c = s.light_contribution(&ctx, k).unwrap();
        let (mut lit, mut dark) = (0, 0);
        for i in 0..n {
            let v = c[i] + c[n + i] + c[2 * n + i];
            if data.ids[i] == object {
                assert!(v > 0.0, "light {k}: pixel {i} of object {object} is dark");
                lit += 1;
            } else {
                assert_eq!(v, 0.0, "light {k}: pixel {i} (object {}) is lit", data.ids[i]);
                dark += 1;
            }
        }
        assert!(lit > 100 && dark > 100, "light {k}: {lit} lit and {dark} dark pixels");
    }
}
