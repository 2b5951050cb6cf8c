//! Synthetic lighting caches, lights and comparisons for compute/tests/lights.rs.
#![allow(dead_code)] // not every test binary uses every helper

use relit_compute::light::gpu::{self, GpuCache, GpuLight};
use relit_compute::light::model::{BarnDoors, Blocker, Falloff, Image, Noise, Shadow, Shape, ZRange};
use relit_compute::light::{reference, CacheData, Light, LightType};
use relit_compute::Context;

use crate::common::Rng;

pub const WIDTH: u32 = 64;
pub const HEIGHT: u32 = 48;
/// World-space camera position of every test cache (looking down -Z at the origin).
pub const CAMERA: [f32; 3] = [0.0, 0.0, 10.0];
/// Object ids of the scene: the plane left of x = 0, the sphere, the plane right of x = 0.
pub const ID_LEFT: u32 = 1;
pub const ID_SPHERE: u32 = 2;
pub const ID_RIGHT: u32 = 3;

/// A `width` x `height` cache seen from [`CAMERA`]: pixel (px, py) looks at world (x, y) with
/// x in [-4, 4] and y in [3, -3] (row 0 at the top). A sphere of radius 1.6 at (1.2, 0.3, 0)
/// sits on the plane z = 0. Columns 0-1 are empty (A = 0), columns 2-3 half covered (A = 0.5).
/// Materials vary per pixel (deterministically): Kd in [0.2, 0.8], Ks in [0.04, 0.54],
/// rough in [0.25, 0.85], Kr in [0, 0.5], ao in [0.4, 1], small Ke.
pub fn scene(width: u32, height: u32, seed: u64) -> CacheData {
    let mut c = CacheData::blank(width, height);
    c.camera_position = CAMERA;
    let mut rng = Rng::new(seed);
    let (cx, cy, r) = (1.2f32, 0.3f32, 1.6f32);
    for py in 0..height {
        for px in 0..width {
            let i = (py * width + px) as usize;
            let x = -4.0 + 8.0 * (px as f32 + 0.5) / width as f32;
            let y = 3.0 - 6.0 * (py as f32 + 0.5) / height as f32;
            let (dx, dy) = (x - cx, y - cy);
            let (p, n, id) = if dx * dx + dy * dy < r * r {
                let dz = (r * r - dx * dx - dy * dy).sqrt();
                let n = [dx / r, dy / r, dz / r];
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                ([x, y, dz], [n[0] / len, n[1] / len, n[2] / len], ID_SPHERE)
            } else {
                ([x, y, 0.0], [0.0, 0.0, 1.0], if x < 0.0 { ID_LEFT } else { ID_RIGHT })
            };
            for k in 0..3 {
                c.p[k][i] = p[k];
                c.n[k][i] = n[k];
                c.kd[k][i] = rng.range(0.2, 0.8);
                c.ks[k][i] = rng.range(0.04, 0.54);
                c.kr[k][i] = rng.range(0.0, 0.5);
                c.ke[k][i] = rng.range(0.0, 0.05);
            }
            c.rough[i] = rng.range(0.25, 0.85);
            c.ao[i] = rng.range(0.4, 1.0);
            c.a[i] = match px {
                0 | 1 => 0.0,
                2 | 3 => 0.5,
                _ => 1.0,
            };
            c.z[i] = CAMERA[2] - p[2];
            c.ids[i] = id;
        }
    }
    c
}

/// The standard 64 x 48 test cache.
pub fn test_cache() -> CacheData {
    scene(WIDTH, HEIGHT, 11)
}

/// A coloured RGB image: smooth ramps plus a checker, so a bilinear lookup error shows.
pub fn test_image(name: &str, width: u32, height: u32) -> Image {
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for j in 0..height {
        for i in 0..width {
            let u = (i as f32 + 0.5) / width as f32;
            let v = (j as f32 + 0.5) / height as f32;
            let checker = if (i + j) % 2 == 0 { 1.0 } else { 0.3 };
            rgb.extend_from_slice(&[u * checker, v, (1.0 - u) * (0.5 + 0.5 * checker)]);
        }
    }
    Image { source: name.into(), width, height, rgb }
}

/// A sky-like environment: a vertical gradient with a bright warm patch (so the SH bands 1-2
/// and the reflection lookup both matter).
pub fn sky(width: u32, height: u32) -> Image {
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for j in 0..height {
        for i in 0..width {
            let v = (j as f32 + 0.5) / height as f32;
            let u = (i as f32 + 0.5) / width as f32;
            let sun = if (u - 0.3).abs() < 0.1 && (v - 0.3).abs() < 0.12 { 6.0 } else { 0.0 };
            rgb.extend_from_slice(&[0.3 + 0.7 * (1.0 - v) + sun, 0.4 + 0.5 * (1.0 - v) + 0.8 * sun, 0.9 - 0.5 * v + 0.5 * sun + 0.2 * u]);
        }
    }
    Image { source: "sky".into(), width, height, rgb }
}

/// A light aimed at `aim` with a non-white colour, intensity and exposure: the colour component.
pub fn light(kind: LightType, position: [f32; 3], aim: [f32; 3]) -> Light {
    let mut l = Light::new(kind.name(), kind, position);
    l.aim = aim;
    l.color = [1.0, 0.8, 0.6];
    l.intensity = 1.5;
    l.exposure = -0.5;
    l
}

pub fn spot() -> Light {
    light(LightType::Spot, [0.5, 1.0, 6.0], [0.3, 0.0, 0.0])
}

pub fn omni() -> Light {
    light(LightType::Omni, [-1.0, 2.0, 4.0], [0.0, 0.0, 0.0])
}

pub fn distant() -> Light {
    light(LightType::Distant, [2.0, 3.0, 8.0], [0.0, 0.0, 0.0])
}

pub fn rect() -> Light {
    let mut l = light(LightType::Rect, [0.5, 0.8, 3.5], [0.3, 0.0, 0.0]);
    l.area_size = [1.5, 1.0];
    l.intensity = 8.0;
    l
}

pub fn dome() -> Light {
    let mut l = light(LightType::Dome, [0.0; 3], [0.0, 0.0, -1.0]);
    l.intensity = 0.8;
    l.exposure = 0.0;
    l.environment = Some(sky(32, 16));
    l
}

pub fn round_shape() -> Shape {
    Shape { width: 0.3, height: 0.2, wedge: 0.1, hedge: 0.08, roundness: 1.0, shearx: 0.05, sheary: -0.03, beamdistribution: 0.0 }
}

pub fn square_shape() -> Shape {
    Shape { roundness: 0.0, ..round_shape() }
}

/// Roundness 0.4 (a rounded rectangle, re = 5) and a beam distribution (spot only).
pub fn superellipse_shape(beam: f32) -> Shape {
    Shape { roundness: 0.4, beamdistribution: beam, ..round_shape() }
}

pub fn barn_doors() -> BarnDoors {
    BarnDoors { left: 0.3, right: 0.35, top: 0.25, bottom: 0.3, softness: 0.06 }
}

pub fn noise() -> Noise {
    Noise { noiseamp: 0.8, noisefreq: 6.0, noiseoffset: [0.3, 0.7] }
}

pub fn zrange(cuton: f32, nearedge: f32, cutoff: f32, faredge: f32) -> ZRange {
    ZRange { cuton, cutoff, nearedge, faredge }
}

pub fn falloff(falloff: f32, falloffdist: f32, maxintensity: f32) -> Falloff {
    Falloff { falloff, falloffdist, maxintensity }
}

pub fn shadow() -> Shadow {
    Shadow { shadowcolor: [0.3, 0.2, 0.1], ..Default::default() }
}

/// Two blockers in a plane between the lights and the scene: a round one facing +z and a
/// square one on tilted axes.
pub fn blockers(z: f32) -> Vec<Blocker> {
    vec![
        Blocker {
            name: "flag".into(),
            center: [0.0, 0.3, z],
            xaxis: [1.0, 0.0, 0.0],
            yaxis: [0.0, 1.0, 0.0],
            width: 0.5,
            height: 0.3,
            wedge: 0.2,
            hedge: 0.2,
            roundness: 1.0,
        },
        Blocker {
            name: "card".into(),
            center: [1.2, -0.5, z],
            xaxis: [1.0, 0.0, 0.3],
            yaxis: [0.0, 1.0, 0.2],
            width: 0.3,
            height: 0.4,
            wedge: 0.1,
            hedge: 0.05,
            roundness: 0.0,
        },
    ]
}

/// A smooth shadow mask: fully lit, fully occluded and partial regions.
pub fn shadow_mask(width: u32, height: u32) -> Vec<f32> {
    (0..width * height)
        .map(|i| {
            let (x, y) = ((i % width) as f32, (i / width) as f32);
            (0.5 + 0.8 * (x * 0.21).sin() * (y * 0.17 + 0.4).cos()).clamp(0.0, 1.0)
        })
        .collect()
}

/// Renders `light` on the GPU over an uploaded cache.
pub fn gpu_shade(ctx: &Context, cache: &GpuCache, light: &Light, mask: Option<&[f32]>) -> [Vec<f32>; 3] {
    let mut l = GpuLight::new(ctx, light, cache.camera_position()).expect("valid light");
    l.set_shadow_mask(ctx, mask).unwrap();
    let out = gpu::output_buffer(ctx, cache).unwrap();
    gpu::render_light(ctx, cache, &l, &out).unwrap();
    gpu::read_planes(&out, cache.pixels()).unwrap()
}

pub fn cpu_shade(cache: &CacheData, light: &Light, mask: Option<&[f32]>) -> [Vec<f32>; 3] {
    reference::shade_light(cache, light, mask)
}

pub fn max_abs(a: &[Vec<f32>; 3]) -> f32 {
    a.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()))
}

pub fn max_abs_diff(a: &[Vec<f32>; 3], b: &[Vec<f32>; 3]) -> f32 {
    a.iter().flatten().zip(b.iter().flatten()).fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
}

/// Per value: `|gpu - cpu| <= rel * |cpu| + abs * max|cpu|`. `abs` is relative to the image's
/// peak so one tolerance serves bright and dim lights; the reason for each pair is written at
/// the call. Returns the worst ratio error / allowed (for calibration messages).
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    pub rel: f32,
    pub abs: f32,
}

#[allow(clippy::neg_cmp_op_on_partial_ord)] // !(ratio <= worst) on purpose: NaN is the worst
pub fn assert_close(case: &str, gpu: &[Vec<f32>; 3], cpu: &[Vec<f32>; 3], tol: Tolerance) -> f32 {
    let peak = max_abs(cpu);
    assert!(peak.is_finite(), "{case}: reference has non-finite values");
    let mut worst = (0.0f32, 0usize, 0usize);
    for c in 0..3 {
        assert_eq!(gpu[c].len(), cpu[c].len(), "{case}: plane {c} length");
        for (i, (&g, &r)) in gpu[c].iter().zip(&cpu[c]).enumerate() {
            let allowed = tol.rel * r.abs() + tol.abs * peak;
            let err = (g - r).abs();
            let ratio = if err == 0.0 {
                0.0
            } else if allowed > 0.0 {
                err / allowed
            } else {
                f32::INFINITY
            };
            if !(ratio <= worst.0) {
                worst = (if ratio.is_nan() { f32::INFINITY } else { ratio }, c, i);
            }
        }
    }
    let (ratio, c, i) = worst;
    let w = WIDTH as usize;
    assert!(
        ratio <= 1.0,
        "{case}: GPU {} vs reference {} at pixel {i} (x {}, y {} for a {WIDTH}-wide image), \
         channel {c}: error {:e} is {ratio:.2}x the tolerance {tol:?} (image peak {peak})",
        gpu[c][i],
        cpu[c][i],
        i % w,
        i / w,
        (gpu[c][i] - cpu[c][i]).abs(),
    );
    ratio
}

/// The component must visibly change the image: somewhere by at least 5% of the peak, which is
/// far above every comparison tolerance (<= 0.1% of the peak), so a kernel that ignores the
/// component cannot pass the comparison.
pub fn assert_effect(case: &str, with: &[Vec<f32>; 3], without: &[Vec<f32>; 3]) {
    let peak = max_abs(with).max(max_abs(without));
    let diff = max_abs_diff(with, without);
    assert!(
        diff > 0.05 * peak,
        "{case}: the component changes the image by at most {diff} (peak {peak}): the test \
         would not notice a kernel that ignores it"
    );
}
