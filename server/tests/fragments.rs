//! Fragment caches against an independent reference (docs/cache.md "Version 2", docs/baking.md
//! "Fragments"): a scene of silhouettes over a lit background, thin posts and soft cast shadows,
//! baked at 16 samples per pixel, rendered by `relit render` (lavapipe, Embree shadows per
//! fragment) from the merged fragment cache, and compared with a box-filtered reference that
//! shades each of the 16 samples on its own: the samples of the same bake kept apart
//! (`--keep-samples`), each weighted exactly 1/16, lit by the CPU reference model
//! (relit_compute::light::reference) with Embree visibility traced from each sample.
mod common;

use std::path::Path;

use common::{relit, text, TempDir};
use relit_compute::light::{reference, rig::parse_rig};

/// One mesh of the test scene: flat-shaded boxes and quads, a smooth sphere.
struct Mesh {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    indices: Vec<u32>,
    material: usize,
    /// COLOR_0's alpha per vertex (written as an RGBA float colour), or empty.
    alphas: Vec<f32>,
}

/// A glTF metallic-roughness material: base colour, metallic, roughness, and its alpha with the
/// alphaMode ("OPAQUE", "MASK" with alphaCutoff 0.5, "BLEND").
struct Mat {
    color: [f32; 3],
    metallic: f32,
    rough: f32,
    alpha: f32,
    mode: &'static str,
}

impl Mat {
    fn opaque(color: [f32; 3], metallic: f32, rough: f32) -> Self {
        Mat { color, metallic, rough, alpha: 1.0, mode: "OPAQUE" }
    }
}

impl Mesh {
    fn new(material: usize) -> Self {
        Mesh { positions: Vec::new(), normals: Vec::new(), indices: Vec::new(), material, alphas: Vec::new() }
    }

    /// A quad a, b, c, d (counter-clockwise seen from its front) with a flat normal.
    fn quad(&mut self, corners: [[f32; 3]; 4]) {
        let [a, b, c, _] = corners;
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let first = self.positions.len() as u32;
        for p in corners {
            self.positions.push(p);
            self.normals.push([n[0] / len, n[1] / len, n[2] / len]);
        }
        self.indices.extend([first, first + 1, first + 2, first, first + 2, first + 3]);
    }

    /// An axis-aligned box, faces outwards.
    fn cuboid(min: [f32; 3], max: [f32; 3], material: usize) -> Self {
        let mut m = Mesh::new(material);
        let [x0, y0, z0] = min;
        let [x1, y1, z1] = max;
        m.quad([[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]); // +z
        m.quad([[x1, y0, z0], [x0, y0, z0], [x0, y1, z0], [x1, y1, z0]]); // -z
        m.quad([[x1, y0, z1], [x1, y0, z0], [x1, y1, z0], [x1, y1, z1]]); // +x
        m.quad([[x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0]]); // -x
        m.quad([[x0, y1, z1], [x1, y1, z1], [x1, y1, z0], [x0, y1, z0]]); // +y
        m.quad([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]); // -y
        m
    }

    /// A UV sphere with smooth normals.
    fn sphere(center: [f32; 3], radius: f32, material: usize) -> Self {
        let (rings, segments) = (48u32, 96u32);
        let mut m = Mesh::new(material);
        for r in 0..=rings {
            let theta = std::f32::consts::PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let phi = 2.0 * std::f32::consts::PI * s as f32 / segments as f32;
                let n = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
                m.normals.push(n);
                m.positions.push([center[0] + radius * n[0], center[1] + radius * n[1], center[2] + radius * n[2]]);
            }
        }
        let row = segments + 1;
        for r in 0..rings {
            for s in 0..segments {
                let (a, b) = (r * row + s, (r + 1) * row + s);
                m.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
            }
        }
        m
    }
}

/// Writes `scene.gltf` and `scene.bin`: each mesh a node (an object id), one camera looking down
/// -z from `eye`.
fn write_gltf(dir: &Path, meshes: &[Mesh], materials: &[Mat], eye: [f32; 3], yfov: f32) -> String {
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accessors, mut json_meshes, mut nodes) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, m) in meshes.iter().enumerate() {
        let mut view = |bytes: Vec<u8>, target: u32| {
            let offset = bin.len();
            bin.extend(&bytes);
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            views.push(format!(r#"{{"buffer":0,"byteOffset":{offset},"byteLength":{},"target":{target}}}"#, bytes.len()));
            views.len() - 1
        };
        let floats = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
        let (lo, hi) = m.positions.iter().fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
            (std::array::from_fn(|i| lo[i].min(p[i])), std::array::from_fn(|i| hi[i].max(p[i])))
        });
        let pv = view(floats(&m.positions), 34962);
        let nv = view(floats(&m.normals), 34962);
        let iv = view(m.indices.iter().flat_map(|i| i.to_le_bytes()).collect(), 34963);
        let count = m.positions.len();
        accessors.push(format!(r#"{{"bufferView":{pv},"componentType":5126,"count":{count},"type":"VEC3","min":{lo:?},"max":{hi:?}}}"#));
        accessors.push(format!(r#"{{"bufferView":{nv},"componentType":5126,"count":{count},"type":"VEC3"}}"#));
        accessors.push(format!(r#"{{"bufferView":{iv},"componentType":5125,"count":{},"type":"SCALAR"}}"#, m.indices.len()));
        let a = accessors.len() - 3;
        let mut colour = String::new();
        if !m.alphas.is_empty() {
            let rgba: Vec<u8> = m.alphas.iter().flat_map(|&al| [1.0f32, 1.0, 1.0, al]).flat_map(|f| f.to_le_bytes()).collect();
            let cv = view(rgba, 34962);
            accessors.push(format!(r#"{{"bufferView":{cv},"componentType":5126,"count":{count},"type":"VEC4"}}"#));
            colour = format!(r#","COLOR_0":{}"#, accessors.len() - 1);
        }
        json_meshes.push(format!(
            r#"{{"primitives":[{{"attributes":{{"POSITION":{a},"NORMAL":{}{colour}}},"indices":{},"material":{}}}]}}"#,
            a + 1,
            a + 2,
            m.material
        ));
        nodes.push(format!(r#"{{"mesh":{k}}}"#));
    }
    nodes.push(format!(r#"{{"camera":0,"translation":{eye:?}}}"#));
    let mats: Vec<String> = materials
        .iter()
        .map(|m| {
            format!(
                r#"{{"pbrMetallicRoughness":{{"baseColorFactor":[{},{},{},{}],"metallicFactor":{},"roughnessFactor":{}}},"alphaMode":"{}"}}"#,
                m.color[0], m.color[1], m.color[2], m.alpha, m.metallic, m.rough, m.mode
            )
        })
        .collect();
    std::fs::write(dir.join("scene.bin"), &bin).unwrap();
    let node_list: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
    let gltf = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[{}]}}],"nodes":[{}],
"cameras":[{{"type":"perspective","perspective":{{"yfov":{yfov},"znear":0.1}}}}],
"meshes":[{}],"materials":[{}],"accessors":[{}],"bufferViews":[{}],
"buffers":[{{"byteLength":{},"uri":"scene.bin"}}]}}"#,
        node_list.join(","),
        nodes.join(","),
        json_meshes.join(","),
        mats.join(","),
        accessors.join(","),
        views.join(","),
        bin.len()
    );
    let path = dir.join("scene.gltf");
    std::fs::write(&path, gltf).unwrap();
    path.display().to_string()
}

/// The scene: a floor and a back wall (the lit background), a glossy sphere and a box standing
/// in front of it, and five posts 0.3 to 2 pixels wide at the test's resolution.
fn test_scene(dir: &Path) -> String {
    let mut floor = Mesh::new(0);
    floor.quad([[-6.0, 0.0, 3.0], [6.0, 0.0, 3.0], [6.0, 0.0, -3.0], [-6.0, 0.0, -3.0]]);
    let mut wall = Mesh::new(1);
    wall.quad([[-6.0, 0.0, -2.5], [6.0, 0.0, -2.5], [6.0, 5.0, -2.5], [-6.0, 5.0, -2.5]]);
    let mut meshes = vec![floor, wall, Mesh::sphere([-1.1, 0.9, 0.0], 0.9, 2), Mesh::cuboid([1.9, 0.0, -0.1], [2.7, 0.8, 0.7], 3)];
    for (k, width) in [0.012f32, 0.02, 0.03, 0.05, 0.08].into_iter().enumerate() {
        let x = 0.35 + 0.3 * k as f32;
        meshes.push(Mesh::cuboid([x, 0.0, -1.0], [x + width, 2.3, -1.0 + width], 4));
    }
    let materials = [
        Mat::opaque([0.45, 0.45, 0.42], 0.0, 0.8), // floor
        Mat::opaque([0.75, 0.68, 0.6], 0.0, 0.9),  // wall
        Mat::opaque([0.8, 0.18, 0.12], 0.0, 0.3),  // sphere: a highlight
        Mat::opaque([0.15, 0.3, 0.75], 0.0, 0.5),  // box
        Mat::opaque([0.9, 0.85, 0.2], 0.0, 0.6),   // posts
    ];
    write_gltf(dir, &meshes, &materials, [0.0, 1.3, 6.0], 0.55)
}

const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "spot", "position": [3.0, 4.5, 4.0], "aim": [0.0, 0.6, -1.0],
   "color": [1.0, 0.95, 0.88], "intensity": 1.1, "width": 0.9, "height": 0.9, "wedge": 0.2, "hedge": 0.2,
   "shadow": true, "shadowradius": 0.25, "shadowsamples": 256},
  {"name": "sun", "type": "distant", "position": [-4.0, 6.0, 3.0], "aim": [0.0, 0.0, 0.0],
   "color": [0.9, 0.95, 1.0], "intensity": 0.5, "shadow": true, "shadowangle": 2.0, "shadowsamples": 256},
  {"name": "fill", "type": "omni", "position": [-3.0, 2.5, 4.0], "color": [0.6, 0.7, 0.9], "intensity": 0.25}
]}"#;

/// PSNR in dB of `got` against `want` (planar RGB) over the pixels `keep` selects; the peak is
/// the reference's largest value over the whole image.
fn psnr(got: &[Vec<f32>; 3], want: &[Vec<f32>; 3], keep: impl Fn(usize) -> bool) -> f64 {
    let peak = want.iter().flatten().fold(0.0f32, |m, &v| m.max(v)) as f64;
    let (mut sum, mut count) = (0.0f64, 0usize);
    for i in (0..want[0].len()).filter(|&i| keep(i)) {
        for c in 0..3 {
            let d = got[c][i] as f64 - want[c][i] as f64;
            sum += d * d;
            count += 1;
        }
    }
    10.0 * (peak * peak / (sum / count as f64)).log10()
}

/// An EXR frame of `relit render` as planar RGB (premultiplied linear, as the frame is).
fn frame_rgb(path: &Path) -> [Vec<f32>; 3] {
    let im = relit_server::diff::load(path).unwrap();
    let k = im.channels.len();
    assert!(k >= 3, "{}: channels {:?}", path.display(), im.channels);
    std::array::from_fn(|c| im.values.chunks_exact(k).map(|px| px[c]).collect())
}

#[test]
fn a_16_spp_fragment_cache_matches_the_per_sample_reference_at_every_edge() {
    let dir = TempDir::new("fragments-reference");
    let scene = test_scene(&dir.0);
    let rig_path = dir.join("rig.json");
    std::fs::write(&rig_path, RIG).unwrap();
    let res = "200x100";
    let bake = |out: &str, extra: &[&str]| {
        let mut args = vec!["bake", "--scene", &scene, "--res", res, "--spp", "16", "--ao-samples", "0", "--out", out];
        args.extend_from_slice(extra);
        let o = relit(&args);
        assert!(o.status.success(), "bake {out}: {}", text(&o));
    };
    let (frag, flat, samples) = (dir.path("frag.exr"), dir.path("flat.exr"), dir.path("samples.exr"));
    bake(&frag, &[]);
    bake(&flat, &["--flat"]);
    bake(&samples, &["--keep-samples", "--max-fragments", "16"]);

    // relit: the real tool, each cache rendered with its ray-traced shadows.
    let render = |cache: &str, out: &str| {
        let o = relit(&["render", "--cache", cache, "--rig", rig_path.to_str().unwrap(), "--out", out]);
        assert!(o.status.success(), "render {cache}: {}", text(&o));
        frame_rgb(Path::new(out))
    };
    let got = render(&frag, &dir.path("frag_frame.exr"));
    let old = render(&flat, &dir.path("flat_frame.exr"));

    // The reference: every sample its own surface, weighted exactly 1/16 (a box filter), shaded
    // by the CPU model with Embree visibility traced from that sample.
    let cache = relit_engine::Cache::read(Path::new(&samples), None).unwrap();
    let mut data = relit_server::cache_data(&cache).unwrap();
    for w in data.a.iter_mut().filter(|w| **w > 0.0) {
        *w = 1.0 / 16.0;
    }
    let rig = parse_rig(RIG, "test rig", &|p: &Path| Err(format!("no images here: {}", p.display()))).unwrap();
    let geometry = relit_server::shadows::load_geometry(&cache, None, None).unwrap().expect("the scene's geometry");
    let (masks, _) = relit_server::shadows::masks(&geometry, &cache, &rig).unwrap();
    let masks: Vec<Option<&[f32]>> = masks.iter().map(|m| m.as_deref()).collect();
    let want = reference::render_frame(&data, &rig, &masks);

    // Edge pixels: the samples saw more than one object, or only some of them hit anything.
    let n = data.pixels();
    let edge: Vec<bool> = (0..n)
        .map(|i| {
            let ids: Vec<u32> = data.slots_of(i).filter(|&s| data.a[s] > 0.0).map(|s| data.ids[s]).collect();
            !ids.is_empty() && (ids.len() < 16 || ids.iter().any(|&id| id != ids[0]))
        })
        .collect();
    let edges = edge.iter().filter(|&&e| e).count();
    assert!(edges > n / 50, "the scene has edges to test: {edges} of {n} pixels");
    let (all, at_edges) = (psnr(&got, &want, |_| true), psnr(&got, &want, |i| edge[i]));
    let (old_all, old_edges) = (psnr(&old, &want, |_| true), psnr(&old, &want, |i| edge[i]));
    println!("against the 16-sample reference ({res}, {edges} edge pixels):");
    println!("  fragment cache:            {all:.2} dB whole image, {at_edges:.2} dB on edge pixels");
    println!("  averaged (flat) cache:     {old_all:.2} dB whole image, {old_edges:.2} dB on edge pixels");
    // Where the fragment cache is furthest off, for whoever reads a failure.
    let w = data.width as usize;
    let mut worst: Vec<(f32, usize)> = (0..n).map(|i| ((0..3).map(|c| (got[c][i] - want[c][i]).abs()).fold(0.0, f32::max), i)).collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(e, i) in worst.iter().take(5) {
        let slots = data.slots_of(i).count();
        println!(
            "  worst: pixel ({}, {}) off by {e:.4} (red {:.4} vs {:.4}), edge {}, {slots} samples",
            i % w,
            i / w,
            got[0][i],
            want[0][i],
            edge[i]
        );
    }
    assert!(all >= 45.0, "fragment cache: {all:.2} dB over the whole image (at least 45)");
    assert!(at_edges >= 35.0, "fragment cache: {at_edges:.2} dB on edge pixels (at least 35)");
    assert!(old_all < all && old_edges < at_edges, "the averaged cache should be worse: {old_all:.2} / {old_edges:.2} dB");
}

/// No self-shadowing acne: the demo baked at 4 spp and lit from the camera's own position, from
/// where every surface the camera sees is unoccluded, so any shadow on a visible surface is the
/// surface shadowing itself. On the displaced stone (object 6) fewer than 0.1% of the pixels may
/// be darkened; the averaged (flat) cache's figure is printed beside it.
#[test]
fn the_demo_stone_at_4_spp_does_not_shadow_itself() {
    const STONE: u32 = 6; // engine/src/demo_scene.cpp: mesh i is object i + 1
    let dir = TempDir::new("fragments-acne");
    let darkened = |extra: &[&str]| -> (usize, usize) {
        let out = dir.path(&format!("demo{}.exr", extra.len()));
        let mut args = vec!["bake", "--scene", "demo", "--res", "720x301", "--spp", "4", "--ao-samples", "0", "--out", &out];
        args.extend_from_slice(extra);
        let o = relit(&args);
        assert!(o.status.success(), "bake: {}", text(&o));
        let cache = relit_engine::Cache::read(Path::new(&out), None).unwrap();
        let data = relit_server::cache_data(&cache).unwrap();
        let eye = cache.header().camera_position;
        let rig_text = format!(r#"{{"relit_rig": 1, "lights": [{{"name": "eye", "type": "omni", "position": {eye:?}, "shadow": true}}]}}"#);
        let rig = parse_rig(&rig_text, "eye light", &|p: &Path| Err(format!("no images: {}", p.display()))).unwrap();
        let geometry = relit_server::shadows::load_geometry(&cache, None, None).unwrap().expect("the demo's geometry");
        let (masks, _) = relit_server::shadows::masks(&geometry, &cache, &rig).unwrap();
        let mask = masks[0].as_ref().expect("a shadow mask");
        let stone: Vec<usize> = (0..data.pixels()).filter(|&i| data.a[i] > 0.0 && data.ids[i] == STONE).collect();
        // A pixel's visibility: its fragments' masks weighted as the kernels weight them.
        let dark = stone
            .iter()
            .filter(|&&i| {
                let (seen, total) = data.slots_of(i).fold((0.0, 0.0), |(v, t), s| (v + data.a[s] * mask[s], t + data.a[s]));
                seen < 0.999 * total
            })
            .count();
        (dark, stone.len())
    };
    let (dark, stone) = darkened(&[]);
    let (flat_dark, flat_stone) = darkened(&["--flat"]);
    let share = |d: usize, n: usize| 100.0 * d as f64 / n as f64;
    println!("stone pixels darkened by their own shadow at 4 spp, lit from the camera:");
    println!("  fragment cache: {dark} of {stone} ({:.3}%)", share(dark, stone));
    println!("  averaged (flat) cache: {flat_dark} of {flat_stone} ({:.3}%)", share(flat_dark, flat_stone));
    assert!(stone > 5000, "the stone covers {stone} pixels");
    assert!(share(dark, stone) < 0.1, "{dark} of {stone} stone pixels shadow themselves ({:.3}%)", share(dark, stone));
}

/// A one-sample fragment cache renders exactly as today's flat cache of the same bake: every
/// pixel one fragment of weight 1, shaded by the same kernel, shadowed from the same point.
#[test]
fn a_1_spp_fragment_cache_renders_bit_identically_to_the_flat_cache() {
    let dir = TempDir::new("fragments-1spp");
    let rig = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/rigs/demo.json");
    let frame = |extra: &[&str]| {
        let (cache, out) = (dir.path(&format!("c{}.exr", extra.len())), dir.path(&format!("f{}.exr", extra.len())));
        let mut args = vec!["bake", "--scene", "demo", "--res", "240x100", "--ao-samples", "4", "--out", &cache];
        args.extend_from_slice(extra);
        let o = relit(&args);
        assert!(o.status.success(), "bake: {}", text(&o));
        let o = relit(&["render", "--cache", &cache, "--rig", rig, "--out", &out]);
        assert!(o.status.success(), "render: {}", text(&o));
        let im = relit_server::diff::load(Path::new(&out)).unwrap();
        (
            relit_engine::Cache::probe(Path::new(&cache)).unwrap().deep,
            im.channels.clone(),
            im.values.iter().map(|v| v.to_bits()).collect::<Vec<u32>>(),
        )
    };
    let (deep, channels, fragments) = frame(&[]);
    let (flat_deep, flat_channels, flat) = frame(&["--flat"]);
    assert!(deep && !flat_deep, "one fragment cache (deep) and one flat cache");
    assert_eq!(channels, flat_channels);
    let differ = fragments.iter().zip(&flat).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "{differ} of {} values differ", flat.len());
}

/// Transparency (docs/baking.md, "Transparency"): over a lit wall, a 50% BLEND pane gives the
/// analytic blend of the two surfaces, a MASK leaf (vertex alpha 1 at its edges, 0 down its
/// middle, cutoff 0.5) shows the wall through its cut, and a 50% pane out of view casts a 50%
/// shadow on the wall. Tolerance 1/255 on linear values: the cache stores Kd as half (2^-11
/// relative, under 5e-4 here) and the blend is one weighted sum; nothing else is approximate.
#[test]
fn transparency_blends_cuts_through_and_casts_partial_shadows() {
    let dir = TempDir::new("fragments-alpha");
    let quad = |corners: [[f32; 3]; 4], material: usize| {
        let mut m = Mesh::new(material);
        m.quad(corners);
        m
    };
    let wall = quad([[-6.0, -4.0, -1.0], [6.0, -4.0, -1.0], [6.0, 4.0, -1.0], [-6.0, 4.0, -1.0]], 0);
    let pane = quad([[-2.0, -1.0, 0.0], [-0.2, -1.0, 0.0], [-0.2, 1.0, 0.0], [-2.0, 1.0, 0.0]], 1);
    // The leaf: two quads side by side, alpha 1 at x = 0.2 and 2.0, 0 at x = 1.1.
    let mut leaf = Mesh::new(2);
    leaf.quad([[0.2, -1.0, 0.0], [1.1, -1.0, 0.0], [1.1, 1.0, 0.0], [0.2, 1.0, 0.0]]);
    leaf.quad([[1.1, -1.0, 0.0], [2.0, -1.0, 0.0], [2.0, 1.0, 0.0], [1.1, 1.0, 0.0]]);
    leaf.alphas = vec![1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
    // Out of the camera's view (it sees y within +-1.7 at z = 0.5), in the oblique light's way.
    let top = quad([[-6.0, 2.0, 0.5], [6.0, 2.0, 0.5], [6.0, 4.0, 0.5], [-6.0, 4.0, 0.5]], 3);
    let (kd_wall, kd_pane, kd_leaf) = ([0.6f32, 0.5, 0.4], [0.2f32, 0.4, 0.8], [0.1f32, 0.7, 0.2]);
    let materials = [
        Mat::opaque(kd_wall, 0.0, 1.0),
        Mat { color: kd_pane, metallic: 0.0, rough: 1.0, alpha: 0.5, mode: "BLEND" },
        Mat { color: kd_leaf, metallic: 0.0, rough: 1.0, alpha: 1.0, mode: "MASK" },
        Mat { color: [0.5; 3], metallic: 0.0, rough: 1.0, alpha: 0.5, mode: "BLEND" },
    ];
    let scene = write_gltf(&dir.0, &[wall, pane, leaf, top], &materials, [0.0, 0.0, 4.0], 0.9);
    let cache = dir.path("alpha.exr");
    let o = relit(&["bake", "--scene", &scene, "--res", "160x120", "--spp", "4", "--ao-samples", "0", "--out", &cache]);
    assert!(o.status.success(), "bake: {}", text(&o));
    let render = |rig: &str, name: &str| {
        let (rig_path, out) = (dir.join(&format!("{name}.json")), dir.path(&format!("{name}.exr")));
        std::fs::write(&rig_path, rig).unwrap();
        let o = relit(&["render", "--cache", &cache, "--rig", rig_path.to_str().unwrap(), "--out", &out]);
        assert!(o.status.success(), "render {name}: {}", text(&o));
        frame_rgb(Path::new(&out))
    };
    let engine = relit_engine::Cache::read(Path::new(&cache), None).unwrap();
    let data = relit_server::cache_data(&engine).unwrap();
    let p = |i: usize| [data.p[0][i], data.p[1][i], data.p[2][i]];
    // The wall point of pixel i seen through z = 0 (the camera is at z = 4, the wall at z = -1).
    let at_z0 = |i: usize| (p(i)[0] * 0.8, p(i)[1] * 0.8);
    let check = |frame: &[Vec<f32>; 3], pixels: &[usize], want: [f32; 3], what: &str| {
        assert!(pixels.len() > 50, "{what}: {} pixels to look at", pixels.len());
        for &i in pixels {
            for c in 0..3 {
                let got = frame[c][i];
                assert!((got - want[c]).abs() <= 1.0 / 255.0, "{what}: pixel {i} channel {c}: {got} vs {}", want[c]);
            }
        }
    };

    // Lit head-on by a distant light (N.L = 1, no specular): a surface gives its Kd.
    let front = render(
        r#"{"relit_rig": 1, "lights": [{"name": "front", "type": "distant", "position": [0, 0, 10], "aim": [0, 0, 0], "specular": 0}]}"#,
        "front",
    );
    let inside = |i: usize, x0: f32, x1: f32| {
        let (x, y) = (p(i)[0], p(i)[1]);
        x > x0 && x < x1 && y.abs() < 0.9
    };
    let pane_px: Vec<usize> = (0..data.pixels()).filter(|&i| data.ids[i] == 2 && inside(i, -1.9, -0.3)).collect();
    assert!(pane_px.iter().all(|&i| data.slots_of(i).count() == 2), "the pane's pixels hold the pane and the wall");
    check(&front, &pane_px, std::array::from_fn(|c| 0.5 * kd_pane[c] + 0.5 * kd_wall[c]), "50% pane over the wall");
    let leaf_px: Vec<usize> =
        (0..data.pixels()).filter(|&i| data.ids[i] == 3 && (inside(i, 0.25, 0.55) || inside(i, 1.65, 1.95))).collect();
    check(&front, &leaf_px, kd_leaf, "the leaf where it is opaque");
    let cut_px: Vec<usize> = (0..data.pixels())
        .filter(|&i| {
            let (x, y) = at_z0(i);
            data.ids[i] == 1 && x > 0.75 && x < 1.45 && y.abs() < 0.9
        })
        .collect();
    assert!(cut_px.iter().all(|&i| data.slots_of(i).count() == 1), "the cut holds the wall alone");
    check(&front, &cut_px, kd_wall, "the wall through the leaf's cut");

    // Lit from above and in front (N.L = cos 45 degrees) with a hard ray-traced shadow: the top
    // pane's shadow falls on the wall between y = 0.5 and 2.5 (the light travels along (0, -1, -1)).
    let oblique = render(
        r#"{"relit_rig": 1, "lights": [{"name": "sun", "type": "distant", "position": [0, 10, 10], "aim": [0, 0, 0],
            "specular": 0, "shadow": true}]}"#,
        "oblique",
    );
    let wall_at = |x: f32, y: f32| -> Vec<usize> {
        (0..data.pixels()).filter(|&i| data.ids[i] == 1 && (p(i)[0] - x).abs() < 0.3 && (p(i)[1] - y).abs() < 0.3).collect()
    };
    let cos45 = std::f32::consts::FRAC_1_SQRT_2;
    check(&oblique, &wall_at(3.0, -0.8), std::array::from_fn(|c| kd_wall[c] * cos45), "the wall in the open");
    check(&oblique, &wall_at(3.0, 1.5), std::array::from_fn(|c| 0.5 * kd_wall[c] * cos45), "the wall behind the 50% pane");
}
