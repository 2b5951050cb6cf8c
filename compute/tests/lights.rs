//! The light kernel (`kernels/light.comp`) against its CPU reference
//! (`relit_compute::light::reference`), on lavapipe: every light type with every component it
//! has, plus the model's fixed points (inverse square, white furnace, far rect = point light),
//! coverage, linking, shadows, specialization, warming and batching.
//!
//! Tolerances are per value: `|gpu - cpu| <= rel * |cpu| + abs * peak` (peak = the image's
//! largest reference value); each constant below says why it is what it is. Every component
//! case also checks that the component changes the image by far more than the tolerance
//! (`assert_effect`), so a kernel that ignored it would fail.

mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use std::sync::Arc;

use light_scenes::{self as ls, Tolerance};
use relit_compute::light::gpu::{self, GpuCache, GpuLight, LightDispatch, LightSpec};
use relit_compute::light::model::{Blocker, Falloff, Image, Linking, Noise, Shape};
use relit_compute::light::noise::noise2;
use relit_compute::light::{reference, CacheData, Components, Light, LightType, Rig};
use relit_compute::{Dispatch, Error};

/// Point-like lights (spot, omni, distant) without noise or cookie: the kernel and the reference
/// do the same f32 operations in the same order; they differ by the GPU's fused multiply-adds
/// (1 rounding instead of 2) and its pow/exp (Vulkan allows exp2 3 + 2|x| ULP, pow inherits
/// that through exp2(y log2 x)), a few ULP per step over ~50 dependent steps, amplified at most
/// ~10x by the steepest smoothstep edge used here (edge widths >= 0.05 at |p| <= 1): relative
/// 2e-5. The absolute floor (1e-5 of the peak) covers values that are differences of nearly
/// equal terms (the inside of soft edges) and the near-zero tails of GGX. Observed on lavapipe
/// (Mesa 22.3): at most 0.4 of this.
const POINT: Tolerance = Tolerance { rel: 2e-5, abs: 1e-5 };

/// Lights whose inputs pass through GPU atan or a texture position (cookie, omni noise on the
/// direction's lat-long): Vulkan allows atan 4096 ULP (lavapipe's is a polynomial good to about
/// 1e-6 rad); an angle or lookup position error is multiplied by the noise frequency or the image
/// size (16 texels) and by the texel-to-texel contrast of the test images (up to 70%, a
/// checker) before it shows: 1e-6 * 16 * 0.7 ~ 1e-5 of the value. Relative and absolute 5e-5.
/// Observed: at most 0.1 of this.
const LOOKUP: Tolerance = Tolerance { rel: 5e-5, abs: 5e-5 };

/// Rect lights: Lambert's polygon formula sums atan terms of a few 1e-1 each whose sum is the
/// form factor: GPU atan's ~1e-6 absolute error per term is relative to the terms, not the
/// (smaller, for oblique pixels) sum, and the horizon clip divides by a difference of dot
/// products. 64 specular samples each carry the point-light error. Relative 1e-4, absolute
/// 2e-5 of the peak. Observed: at most 0.3 of this.
const RECT: Tolerance = Tolerance { rel: 1e-4, abs: 2e-5 };

/// Dome: SH9 evaluation is a sum of 9 products of host-computed coefficients (the same bits on
/// both sides) with polynomials in N: a few ULP. The reflection's lat-long goes through GPU atan
/// (acos is computed as atan too: lavapipe's acos is only good to ~5e-5 rad) into a 32 x 16 sky
/// whose bright patch jumps by 6 over one texel: 1e-6 rad * 32 / (2 pi) texels * 6 ~ 3e-5
/// absolute against a peak of ~3, 1e-5 of the peak. Relative and absolute 3e-5. Observed: at most
/// 0.15 of this.
const DOME: Tolerance = Tolerance { rel: 3e-5, abs: 3e-5 };

fn with(base: &Light, edit: impl FnOnce(&mut Light)) -> Light {
    let mut l = base.clone();
    edit(&mut l);
    l
}

/// A white, unit, unexposed version of `base`: the "without" of the colour component.
fn white(base: &Light) -> Light {
    with(base, |l| {
        l.color = [1.0; 3];
        l.intensity = 1.0;
        l.exposure = 0.0;
    })
}

struct Case {
    name: String,
    with: Light,
    without: Light,
    mask: Option<Vec<f32>>,
    tol: Tolerance,
}

impl Case {
    fn new(name: &str, with: Light, without: Light, tol: Tolerance) -> Self {
        Case { name: name.into(), with, without, mask: None, tol }
    }

    fn masked(mut self, mask: Vec<f32>) -> Self {
        self.mask = Some(mask);
        self
    }
}

/// For each case: the component changes the reference image visibly, and the GPU matches the
/// reference within the case's tolerance. Prints each case's worst error / tolerance ratio.
fn run_cases(cases: Vec<Case>) {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    for case in &cases {
        let mask = case.mask.as_deref();
        let cpu = ls::cpu_shade(&cache, &case.with, mask);
        let cpu_without = ls::cpu_shade(&cache, &case.without, mask);
        ls::assert_effect(&case.name, &cpu, &cpu_without);
        let gpu = ls::gpu_shade(&ctx, &gcache, &case.with, mask);
        let ratio = ls::assert_close(&case.name, &gpu, &cpu, case.tol);
        println!(
            "{:<40} worst error {:.3} of tolerance, max |gpu - cpu| {:.3e} (peak {:.3})",
            case.name,
            ratio,
            ls::max_abs_diff(&gpu, &cpu),
            ls::max_abs(&cpu)
        );
    }
}

/// The components every type has: contribution (diffuse only, specular only, multipliers) and
/// linking (include, exclude).
fn common_cases(kind: &str, base: &Light, tol: Tolerance) -> Vec<Case> {
    vec![
        Case::new(&format!("{kind} colour"), base.clone(), white(base), tol),
        Case::new(&format!("{kind} diffuse only (nonspecular)"), with(base, |l| l.specular = 0.0), base.clone(), tol),
        Case::new(&format!("{kind} specular only (nondiffuse)"), with(base, |l| l.diffuse = 0.0), base.clone(), tol),
        Case::new(
            &format!("{kind} contribution multipliers"),
            with(base, |l| {
                l.diffuse = 0.4;
                l.specular = 2.5;
            }),
            base.clone(),
            tol,
        ),
        Case::new(
            &format!("{kind} linking include"),
            with(base, |l| l.linking = Some(Linking::Include(vec![ls::ID_SPHERE, ls::ID_LEFT]))),
            base.clone(),
            tol,
        ),
        Case::new(
            &format!("{kind} linking exclude"),
            with(base, |l| l.linking = Some(Linking::Exclude(vec![ls::ID_SPHERE]))),
            base.clone(),
            tol,
        ),
    ]
}

/// Shadow: a mask with lit, occluded and partial regions and a coloured shadow.
fn shadow_case(kind: &str, base: &Light, tol: Tolerance) -> Case {
    Case::new(&format!("{kind} shadow"), with(base, |l| l.shadow = Some(ls::shadow())), base.clone(), tol)
        .masked(ls::shadow_mask(ls::WIDTH, ls::HEIGHT))
}

#[test]
fn spot_components_match_reference() {
    let base = ls::spot();
    let shaped = with(&base, |l| l.shape = Some(ls::round_shape()));
    let mut cases = common_cases("spot", &base, POINT);
    cases.extend([
        Case::new("spot shape roundness 1", shaped.clone(), base.clone(), POINT),
        Case::new("spot shape roundness 0", with(&base, |l| l.shape = Some(ls::square_shape())), base.clone(), POINT),
        Case::new("spot shape roundness 0.4", with(&base, |l| l.shape = Some(ls::superellipse_shape(0.0))), base.clone(), POINT),
        Case::new(
            "spot shape beamdistribution",
            with(&base, |l| l.shape = Some(ls::superellipse_shape(3.0))),
            with(&base, |l| l.shape = Some(ls::superellipse_shape(0.0))),
            POINT,
        ),
        Case::new("spot zrange", with(&base, |l| l.zrange = Some(ls::zrange(5.0, 0.8, 6.3, 0.4))), base.clone(), POINT),
        Case::new("spot falloff (smooth clamp)", with(&base, |l| l.falloff = Some(ls::falloff(2.0, 6.0, 3.0))), base.clone(), POINT),
        Case::new("spot falloff (min clamp, pow)", with(&base, |l| l.falloff = Some(ls::falloff(1.5, 6.0, 1.0))), base.clone(), POINT),
        Case::new("spot barn doors", with(&base, |l| l.barndoors = Some(ls::barn_doors())), base.clone(), POINT),
        Case::new(
            "spot barn doors with sheared shape",
            with(&shaped, |l| {
                l.barndoors = Some(ls::barn_doors());
                l.shape.as_mut().unwrap().width = 0.5;
                l.shape.as_mut().unwrap().height = 0.4;
            }),
            with(&shaped, |l| {
                l.shape.as_mut().unwrap().width = 0.5;
                l.shape.as_mut().unwrap().height = 0.4;
            }),
            POINT,
        ),
        Case::new("spot cookie (no shape)", with(&base, |l| l.cookie = Some(ls::test_image("slide", 16, 12))), base.clone(), LOOKUP),
        Case::new(
            "spot cookie over the shape's frustum",
            with(&shaped, |l| l.cookie = Some(ls::test_image("slide", 16, 12))),
            shaped.clone(),
            LOOKUP,
        ),
        Case::new("spot noise", with(&base, |l| l.noise = Some(ls::noise())), base.clone(), LOOKUP),
        Case::new("spot blockers", with(&base, |l| l.blockers = ls::blockers(3.0)), base.clone(), POINT),
        shadow_case("spot", &base, POINT),
    ]);
    run_cases(cases);
}

#[test]
fn omni_components_match_reference() {
    let base = ls::omni();
    let mut cases = common_cases("omni", &base, POINT);
    cases.extend([
        Case::new("omni zrange", with(&base, |l| l.zrange = Some(ls::zrange(4.0, 0.6, 5.2, 0.5))), base.clone(), POINT),
        Case::new("omni falloff (smooth clamp)", with(&base, |l| l.falloff = Some(ls::falloff(2.0, 4.5, 2.5))), base.clone(), POINT),
        Case::new("omni falloff (inverse square)", with(&base, |l| l.falloff = Some(ls::falloff(2.0, 1.0, 1.0))), base.clone(), POINT),
        // Every branch of pow_falloff (uberlight.glsl) but 0 (the light without falloff, which
        // no case can tell from the base): 1, 2 above, the exact cube, and pow() for the others.
        Case::new("omni falloff 1 (linear)", with(&base, |l| l.falloff = Some(ls::falloff(1.0, 2.0, 1.0))), base.clone(), POINT),
        Case::new("omni falloff 3 (cube)", with(&base, |l| l.falloff = Some(ls::falloff(3.0, 2.0, 1.0))), base.clone(), POINT),
        Case::new("omni falloff 3 (smooth clamp)", with(&base, |l| l.falloff = Some(ls::falloff(3.0, 4.5, 2.5))), base.clone(), POINT),
        Case::new("omni falloff 0.5 (pow)", with(&base, |l| l.falloff = Some(ls::falloff(0.5, 2.0, 1.0))), base.clone(), POINT),
        Case::new("omni falloff 4 (pow, smooth clamp)", with(&base, |l| l.falloff = Some(ls::falloff(4.0, 4.5, 3.0))), base.clone(), POINT),
        // Noise on the lat-long of the direction: atan2 on the GPU (LOOKUP).
        Case::new("omni noise", with(&base, |l| l.noise = Some(Noise { noisefreq: 8.0, ..ls::noise() })), base.clone(), LOOKUP),
        Case::new("omni blockers", with(&base, |l| l.blockers = ls::blockers(2.5)), base.clone(), POINT),
        shadow_case("omni", &base, POINT),
    ]);
    run_cases(cases);
}

/// Distant: orthographic projection, so shapes, doors and cookies are in world units.
fn distant_shape(roundness: f32) -> Shape {
    Shape { width: 2.0, height: 1.5, wedge: 0.6, hedge: 0.5, roundness, shearx: 0.3, sheary: -0.2, beamdistribution: 0.0 }
}

#[test]
fn distant_components_match_reference() {
    let base = ls::distant();
    let shaped = with(&base, |l| l.shape = Some(distant_shape(1.0)));
    let mut cases = common_cases("distant", &base, POINT);
    cases.extend([
        Case::new("distant shape roundness 1", shaped.clone(), base.clone(), POINT),
        Case::new("distant shape roundness 0", with(&base, |l| l.shape = Some(distant_shape(0.0))), base.clone(), POINT),
        Case::new("distant shape roundness 0.4", with(&base, |l| l.shape = Some(distant_shape(0.4))), base.clone(), POINT),
        Case::new("distant zrange", with(&base, |l| l.zrange = Some(ls::zrange(8.6, 0.6, 9.6, 0.3))), base.clone(), POINT),
        Case::new(
            "distant barn doors",
            with(&base, |l| {
                l.barndoors = Some(relit_compute::light::model::BarnDoors { left: 1.5, right: 2.0, top: 1.2, bottom: 1.8, softness: 0.3 })
            }),
            base.clone(),
            POINT,
        ),
        Case::new("distant cookie (no shape)", with(&base, |l| l.cookie = Some(ls::test_image("slide", 16, 12))), base.clone(), LOOKUP),
        Case::new(
            "distant cookie over the shape's frustum",
            with(&shaped, |l| l.cookie = Some(ls::test_image("slide", 16, 12))),
            shaped.clone(),
            LOOKUP,
        ),
        Case::new("distant noise", with(&base, |l| l.noise = Some(Noise { noisefreq: 1.5, ..ls::noise() })), base.clone(), LOOKUP),
        Case::new("distant blockers", with(&base, |l| l.blockers = ls::blockers(3.0)), base.clone(), POINT),
        shadow_case("distant", &base, POINT),
    ]);
    run_cases(cases);
}

#[test]
fn rect_components_match_reference() {
    let base = ls::rect();
    let mut cases = common_cases("rect", &base, RECT);
    cases.extend([
        Case::new("rect zrange", with(&base, |l| l.zrange = Some(ls::zrange(2.5, 0.5, 3.8, 0.3))), base.clone(), RECT),
        Case::new("rect falloff (smooth clamp)", with(&base, |l| l.falloff = Some(ls::falloff(2.0, 3.0, 2.0))), base.clone(), RECT),
        Case::new("rect falloff (min clamp)", with(&base, |l| l.falloff = Some(ls::falloff(1.0, 2.0, 1.0))), base.clone(), RECT),
        Case::new("rect blockers", with(&base, |l| l.blockers = ls::blockers(2.0)), base.clone(), RECT),
        shadow_case("rect", &base, RECT),
    ]);
    run_cases(cases);
}

#[test]
fn dome_components_match_reference() {
    let base = ls::dome();
    run_cases(common_cases("dome", &base, DOME));
}

/// Noise is bit-identical on the GPU and in Rust (noise.glsl / noise.rs). A distant light with
/// only noise (amplitude 1, white, intensity 1) over white Lambertian pixels facing it gives
/// exactly max(0, 1 + noise2(4 p + offset)) per pixel: every other factor is an exact 1, the
/// projection p = (P.x, P.y) is exact (axis-aligned frame), 4 p + offset is computed `precise`,
/// so any bit of difference is a difference in noise2.
#[test]
fn noise_is_bit_identical_on_gpu_and_cpu() {
    let ctx = common::context();
    let (w, h) = (64u32, 48u32);
    let mut cache = CacheData::blank(w, h);
    cache.camera_position = [0.0, 0.0, 10.0];
    for i in 0..(w * h) as usize {
        let (x, y) = ((i % w as usize) as f32, (i / w as usize) as f32);
        cache.p[0][i] = -3.0 + 6.0 * (x + 0.37) / w as f32;
        cache.p[1][i] = 2.5 - 5.0 * (y + 0.61) / h as f32;
        cache.n[2][i] = 1.0;
        for c in 0..3 {
            cache.kd[c][i] = 1.0;
        }
        cache.a[i] = 1.0;
    }
    let mut l = Light::new("noise", LightType::Distant, [0.0, 0.0, 10.0]);
    l.specular = 0.0;
    l.noise = Some(Noise { noiseamp: 1.0, noisefreq: 4.0, noiseoffset: [0.375, -1.25] });
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let gpu = ls::gpu_shade(&ctx, &gcache, &l, None);
    let cpu = ls::cpu_shade(&cache, &l, None);
    let mut distinct = std::collections::BTreeSet::new();
    for i in 0..(w * h) as usize {
        let expected = (1.0 + noise2(4.0 * cache.p[0][i] + 0.375, 4.0 * cache.p[1][i] - 1.25)).max(0.0);
        assert_eq!(cpu[0][i].to_bits(), expected.to_bits(), "reference at pixel {i}");
        for (c, plane) in gpu.iter().enumerate() {
            assert_eq!(plane[i].to_bits(), expected.to_bits(), "pixel {i} channel {c}: GPU {} vs Rust noise {}", plane[i], expected);
        }
        distinct.insert(expected.to_bits());
    }
    assert!(distinct.len() > 1000, "noise varies over the image ({} values)", distinct.len());
}

/// docs/lights.md: a light of intensity I with falloff 2 at distance d, head-on over a white
/// Lambertian surface, gives I / d^2. At d = 4 every step is exact in f32 (|P - position| = 4,
/// (1/4)^2, products with 1), so the reference gives 5/16 exactly and the GPU within 1e-6
/// relative (it may only differ by an inexact sqrt or division, which IEEE forbids here; the
/// slack is for drivers that approximate them).
#[test]
fn point_light_falloff_2_gives_inverse_square() {
    let ctx = common::context();
    let mut cache = CacheData::blank(1, 1);
    cache.camera_position = [0.0, 0.0, 10.0];
    cache.n[2][0] = 1.0;
    for c in 0..3 {
        cache.kd[c][0] = 1.0;
    }
    cache.a[0] = 1.0;
    let mut l = Light::new("bulb", LightType::Omni, [0.0, 0.0, 4.0]);
    l.intensity = 5.0;
    l.falloff = Some(Falloff { falloff: 2.0, falloffdist: 1.0, maxintensity: 1.0 });
    let expected = 5.0f32 / 16.0;
    let cpu = ls::cpu_shade(&cache, &l, None);
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let gpu = ls::gpu_shade(&ctx, &gcache, &l, None);
    for c in 0..3 {
        assert_eq!(cpu[c][0], expected, "reference channel {c}");
        assert!((gpu[c][0] - expected).abs() <= 1e-6 * expected, "GPU channel {c}: {} vs {expected}", gpu[c][0]);
    }
}

/// Pixels without coverage (A = 0) are exactly 0 for every type, on both sides, even where the
/// light would otherwise be brightest; half-covered pixels are half of what full ones would be.
#[test]
fn zero_coverage_pixels_are_black() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let mut full = cache.clone();
    full.a.iter_mut().for_each(|a| *a = 1.0);
    for light in [ls::spot(), ls::omni(), ls::distant(), ls::rect(), ls::dome()] {
        let gpu = ls::gpu_shade(&ctx, &gcache, &light, None);
        let cpu = ls::cpu_shade(&cache, &light, None);
        let cpu_full = ls::cpu_shade(&full, &light, None);
        let mut lit_uncovered = 0;
        for i in 0..cache.pixels() {
            for c in 0..3 {
                if cache.a[i] == 0.0 {
                    assert_eq!(gpu[c][i], 0.0, "{:?} GPU pixel {i}", light.kind);
                    assert_eq!(cpu[c][i], 0.0, "{:?} reference pixel {i}", light.kind);
                    lit_uncovered += usize::from(cpu_full[c][i] > 0.0);
                } else if cache.a[i] == 0.5 {
                    assert_eq!(cpu[c][i], 0.5 * cpu_full[c][i], "{:?} pixel {i}", light.kind);
                }
            }
        }
        assert!(lit_uncovered > 0, "{:?}: the A = 0 pixels would be lit", light.kind);
    }
}

/// Include lights exactly the listed objects, exclude exactly the others; include(S) +
/// exclude(S) = the unlinked light, pixel for pixel.
#[test]
fn linking_include_and_exclude_partition_the_objects() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let base = ls::spot();
    let all = ls::gpu_shade(&ctx, &gcache, &base, None);
    let inc = ls::gpu_shade(&ctx, &gcache, &with(&base, |l| l.linking = Some(Linking::Include(vec![ls::ID_SPHERE]))), None);
    let exc = ls::gpu_shade(&ctx, &gcache, &with(&base, |l| l.linking = Some(Linking::Exclude(vec![ls::ID_SPHERE]))), None);
    let none = ls::gpu_shade(&ctx, &gcache, &with(&base, |l| l.linking = Some(Linking::Include(vec![]))), None);
    let (mut sphere_lit, mut other_lit) = (0, 0);
    for i in 0..cache.pixels() {
        let on_sphere = cache.ids[i] == ls::ID_SPHERE;
        for c in 0..3 {
            if on_sphere {
                assert_eq!(inc[c][i], all[c][i], "include: sphere pixel {i}");
                assert_eq!(exc[c][i], 0.0, "exclude: sphere pixel {i}");
                sphere_lit += usize::from(all[c][i] > 0.0);
            } else {
                assert_eq!(inc[c][i], 0.0, "include: pixel {i} (id {})", cache.ids[i]);
                assert_eq!(exc[c][i], all[c][i], "exclude: pixel {i}");
                other_lit += usize::from(all[c][i] > 0.0);
            }
            assert_eq!(none[c][i], 0.0, "include of nothing: pixel {i}");
        }
    }
    assert!(sphere_lit > 100 && other_lit > 100);
}

/// A fragment cache (docs/cache.md "Version 2"; pixels with two and three surfaces): every type
/// shades each fragment and sums them weighted, with a shadow mask per fragment and linking per
/// fragment's object, as the reference does. The terms are positive, so a sum's relative error
/// is at most its worst term's: the single-surface tolerances hold. The extra fragments must
/// change the image, and a light linked to the hidden objects only lights the extra fragments.
#[test]
fn every_type_shades_each_fragment_like_the_reference() {
    let ctx = common::context();
    let flat = ls::test_cache();
    let cache = common::with_fragments(&flat);
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let flat_gpu = GpuCache::upload(&ctx, &flat).unwrap();
    let mask: Vec<f32> = (0..cache.slots()).map(|s| ((s as f32 * 0.37).sin() * 0.5 + 0.5).clamp(0.0, 1.0)).collect();
    let flat_mask = &mask[..flat.pixels()];
    let cases = [
        ("spot", ls::spot(), POINT),
        ("omni", ls::omni(), POINT),
        ("distant", ls::distant(), POINT),
        ("rect", ls::rect(), RECT),
        ("dome", ls::dome(), DOME),
    ];
    for (kind, base, tol) in cases {
        let shadowed = if kind == "dome" { base.clone() } else { with(&base, |l| l.shadow = Some(ls::shadow())) };
        let gpu = ls::gpu_shade(&ctx, &gcache, &shadowed, Some(&mask));
        let cpu = ls::cpu_shade(&cache, &shadowed, Some(&mask));
        ls::assert_close(&format!("{kind} over fragments"), &gpu, &cpu, tol);
        let front_only = ls::gpu_shade(&ctx, &flat_gpu, &shadowed, Some(flat_mask));
        ls::assert_effect(&format!("{kind}: the extra fragments"), &gpu, &front_only);
        // Linked to the objects behind only: the front surfaces get nothing.
        let hidden: Vec<u32> = (1..=3).flat_map(|id| [id + 100, id + 200]).collect();
        let linked = with(&shadowed, |l| l.linking = Some(Linking::Include(hidden.clone())));
        let gpu = ls::gpu_shade(&ctx, &gcache, &linked, Some(&mask));
        ls::assert_close(&format!("{kind} linked to the hidden objects"), &gpu, &ls::cpu_shade(&cache, &linked, Some(&mask)), tol);
        for i in (0..cache.pixels()).filter(|&i| cache.slots_of(i).count() == 1) {
            assert!(gpu.iter().all(|plane| plane[i] == 0.0), "{kind}: pixel {i} has no hidden fragment but is lit");
        }
        assert!(ls::max_abs(&gpu) > 0.0, "{kind}: the hidden fragments are lit");
    }
}

/// Shadow mask: where m = 0 the diffuse is the shadow colour times the unshadowed diffuse and
/// the highlight is gone; where m = 1 the light is as without shadow; the GPU agrees.
#[test]
fn shadow_mask_tints_diffuse_and_removes_highlights() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let n = cache.pixels();
    // Left half occluded, right half lit, a band in between half occluded.
    let mask: Vec<f32> = (0..n)
        .map(|i| match i % ls::WIDTH as usize {
            x if x < 28 => 0.0,
            x if x < 36 => 0.5,
            _ => 1.0,
        })
        .collect();
    let base = with(&ls::omni(), |l| l.shadow = Some(ls::shadow()));
    let diffuse = with(&base, |l| l.specular = 0.0);
    let specular = with(&base, |l| l.diffuse = 0.0);
    let sc = ls::shadow().shadowcolor;
    for (light, what) in [(&diffuse, "diffuse"), (&specular, "specular")] {
        let shadowed = ls::gpu_shade(&ctx, &gcache, light, Some(&mask));
        let unshadowed = ls::gpu_shade(&ctx, &gcache, light, None);
        let cpu = ls::cpu_shade(&cache, light, Some(&mask));
        ls::assert_close(&format!("shadowed {what}"), &shadowed, &cpu, POINT);
        let mut highlights_lost = 0;
        for i in 0..n {
            for c in 0..3 {
                let (s, u) = (shadowed[c][i], unshadowed[c][i]);
                let m = mask[i];
                if m == 1.0 {
                    assert_eq!(s, u, "{what} lit pixel {i}");
                } else if what == "diffuse" && m == 0.0 {
                    let want = sc[c] * u;
                    assert!((s - want).abs() <= 1e-6 * u, "{what} pixel {i}: {s} vs {want}");
                } else if what == "specular" && m == 0.0 {
                    assert_eq!(s, 0.0, "highlight at occluded pixel {i}");
                    highlights_lost += usize::from(u > 0.0);
                } else if what == "specular" {
                    assert!((s - 0.5 * u).abs() <= 1e-6 * u, "half-shadowed highlight at {i}");
                }
            }
        }
        if what == "specular" {
            assert!(highlights_lost > 100, "the occluded region had highlights to lose");
        }
    }
    // A mask of the wrong length is refused when the dispatch is built.
    let mut l = GpuLight::new(&ctx, &base, ls::CAMERA).unwrap();
    l.set_shadow_mask(&ctx, Some(&mask[..n - 1])).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let err = gpu::render_light(&ctx, &gcache, &l, &out).unwrap_err();
    assert!(matches!(err, Error::ImageSize { what, .. } if what.starts_with("shadow mask")), "{err}");
}

/// White furnace: a uniform white dome of intensity 1 gives Kd * ao (diffuse) and Kr * ao
/// (reflection) everywhere. A uniform environment is exactly representable in SH (band 0 only)
/// and the projection integrates texel cells exactly, so the only error is f32 rounding of the
/// SH coefficient and of a few products: relative 1e-6, on both sides.
#[test]
fn dome_white_furnace() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let mut dome = Light::new("furnace", LightType::Dome, [0.0; 3]);
    dome.environment = Some(Image { source: "white".into(), width: 16, height: 8, rgb: vec![1.0; 16 * 8 * 3] });
    let diffuse = with(&dome, |l| l.specular = 0.0);
    let reflect = with(&dome, |l| l.diffuse = 0.0);
    for (light, what) in [(&diffuse, "diffuse"), (&reflect, "reflection")] {
        let gpu = ls::gpu_shade(&ctx, &gcache, light, None);
        let cpu = ls::cpu_shade(&cache, light, None);
        for i in 0..cache.pixels() {
            for c in 0..3 {
                let k = if what == "diffuse" { cache.kd[c][i] } else { cache.kr[c][i] };
                let want = cache.a[i] * (k * cache.ao[i]);
                for (got, side) in [(gpu[c][i], "GPU"), (cpu[c][i], "reference")] {
                    assert!((got - want).abs() <= 1e-6 * want, "{what} {side} pixel {i} channel {c}: {got} vs Kd*ao {want}");
                }
            }
        }
    }
}

/// A rect light far away (distance 60, size 1 x 0.8) is a point light of intensity I cos(theta_e)
/// with inverse-square falloff: the diffuse's far-field error is O((size / distance)^2) ~ 3e-4,
/// plus f32 cancellation in Lambert's sum (terms ~ size/distance, sum ~ (size/distance)^2: lose
/// distance/size ~ 60x of f32's 6e-8): tolerance 2e-3 relative. The 64-sample specular sees the
/// GGX lobe vary over the rect's 1/60 rad: 2% relative (rough >= 0.25). Pixels that see the
/// light within 0.05 of grazing (N.L < 0.05) are not compared: there the rect, 1/60 rad across,
/// is partly below the horizon and only a much farther light is point-like.
#[test]
fn rect_far_away_is_a_point_light_with_cosine() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let (pos, aim) = ([10.0, 15.0, 57.0], [30.0, 0.0, 0.0]);
    let mut rect = Light::new("far rect", LightType::Rect, pos);
    rect.aim = aim;
    rect.area_size = [1.0, 0.8];
    rect.intensity = 4000.0;
    let mut point = with(&rect, |l| l.kind = LightType::Omni);
    point.falloff = Some(Falloff { falloff: 2.0, falloffdist: 1.0, maxintensity: 1.0 });
    let z = relit_compute::light::params::LightFrame::of(&rect).z;
    for (edit, what, rel) in [
        (Box::new(|l: &mut Light| l.specular = 0.0) as Box<dyn Fn(&mut Light)>, "diffuse", 2e-3f32),
        (Box::new(|l: &mut Light| l.diffuse = 0.0), "specular", 2e-2),
    ] {
        let r = with(&rect, &edit);
        let p = with(&point, &edit);
        let gpu = ls::gpu_shade(&ctx, &gcache, &r, None);
        let cpu = ls::cpu_shade(&cache, &r, None);
        let pt = ls::cpu_shade(&cache, &p, None);
        let peak = ls::max_abs(&pt);
        let mut checked = 0;
        for i in 0..cache.pixels() {
            let d = [cache.p[0][i] - pos[0], cache.p[1][i] - pos[1], cache.p[2][i] - pos[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let cos_e = (d[0] * z.x + d[1] * z.y + d[2] * z.z) / len;
            let n_dot_l = -(cache.n[0][i] * d[0] + cache.n[1][i] * d[1] + cache.n[2][i] * d[2]) / len;
            if n_dot_l < 0.05 {
                continue;
            }
            for c in 0..3 {
                let want = pt[c][i] * cos_e;
                for (got, side) in [(gpu[c][i], "GPU"), (cpu[c][i], "reference")] {
                    assert!(
                        (got - want).abs() <= rel * want + 1e-6 * peak,
                        "{what} {side} pixel {i} channel {c}: rect {got} vs point * cos {want}"
                    );
                }
                checked += usize::from(want > 0.01 * peak);
            }
        }
        assert!(checked > 1000, "{what}: {checked} lit values");
        assert!(cos_e_varies(&cache, pos, z), "the test must exercise cos(theta_e)");
    }
}

fn cos_e_varies(cache: &CacheData, pos: [f32; 3], z: relit_compute::light::vec3::Vec3) -> bool {
    let cos = |i: usize| {
        let d = [cache.p[0][i] - pos[0], cache.p[1][i] - pos[1], cache.p[2][i] - pos[2]];
        (d[0] * z.x + d[1] * z.y + d[2] * z.z) / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    let (lo, hi) = (0..cache.pixels()).map(cos).fold((1.0f32, 0.0f32), |(a, b), c| (a.min(c), b.max(c)));
    lo < 0.95 && hi - lo > 0.01
}

/// The heavy light of the timing report: every component a spot has.
fn heavy_spot() -> Light {
    let mut l = ls::spot();
    l.shape = Some(Shape { width: 0.5, height: 0.4, ..ls::round_shape() });
    l.zrange = Some(ls::zrange(4.0, 0.5, 6.5, 0.5));
    l.falloff = Some(ls::falloff(2.0, 5.0, 2.0));
    l.barndoors = Some(ls::barn_doors());
    l.cookie = Some(ls::test_image("slide", 64, 64));
    l.noise = Some(ls::noise());
    let mut b = ls::blockers(3.0);
    b.extend(ls::blockers(2.0).into_iter().map(|mut b| {
        b.center[0] -= 1.5;
        b
    }));
    l.blockers = b;
    l.shadow = Some(ls::shadow());
    l.linking = Some(Linking::Exclude(vec![ls::ID_RIGHT]));
    l
}

/// A light with only colour + falloff is specialized into a different pipeline from one with
/// every component; both are cached (asking again returns the same pipelines, no new ones),
/// and both render correctly. (That the small one is smaller shows in `kernel_time_report`;
/// Vulkan gives no portable way to assert a pipeline's size.)
#[test]
fn specialization_makes_distinct_cached_pipelines() {
    let ctx = common::context();
    let simple = with(&ls::spot(), |l| l.falloff = Some(ls::falloff(2.0, 1.0, 1.0)));
    let heavy = heavy_spot();
    let (ss, hs) = (LightSpec::of(&simple), LightSpec::of(&heavy));
    assert_eq!(ss.components, Components::FALLOFF | Components::DIFFUSE | Components::SPECULAR);
    assert_eq!(hs.components, Components::ALL);
    let before = ctx.cached_pipelines();
    let a = gpu::light_pipeline(&ctx, ss).unwrap();
    let b = gpu::light_pipeline(&ctx, hs).unwrap();
    assert!(!Arc::ptr_eq(&a, &b));
    assert_eq!(ctx.cached_pipelines(), before + 2);
    assert!(Arc::ptr_eq(&a, &gpu::light_pipeline(&ctx, ss).unwrap()));
    assert!(Arc::ptr_eq(&b, &gpu::light_pipeline(&ctx, hs).unwrap()));
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let mask = ls::shadow_mask(ls::WIDTH, ls::HEIGHT);
    for (light, m) in [(&simple, None), (&heavy, Some(&mask[..]))] {
        let g = GpuLight::new(&ctx, light, ls::CAMERA).unwrap();
        assert!(Arc::ptr_eq(&g.pipeline_of(&ctx, &gcache, gpu::Variant::Plain, false).unwrap(), if light == &simple { &a } else { &b }));
        let gpu = ls::gpu_shade(&ctx, &gcache, light, m);
        ls::assert_close("specialized", &gpu, &ls::cpu_shade(&cache, light, m), LOOKUP);
    }
    assert_eq!(ctx.cached_pipelines(), before + 2, "rendering reused the cached pipelines");
}

/// warm() creates every pipeline a rig needs, dispatches each new one once, and does nothing
/// the second time.
#[test]
fn warm_creates_and_runs_each_new_pipeline_once() {
    let ctx = common::context();
    let a = ls::spot();
    let b = with(&ls::spot(), |l| l.intensity = 7.0); // same specialization as a
    let c = with(&ls::omni(), |l| l.falloff = Some(ls::falloff(2.0, 1.0, 1.0)));
    let d = ls::dome();
    let before = ctx.cached_pipelines();
    // Three specializations, each in its plain and its fused (single hot light) variant.
    assert_eq!(gpu::warm(&ctx, &[&a, &b, &c, &d], false).unwrap(), 6);
    assert_eq!(ctx.cached_pipelines(), before + 6);
    assert_eq!(gpu::warm(&ctx, &[&a, &b, &c, &d], false).unwrap(), 0);
    assert_eq!(ctx.cached_pipelines(), before + 6);
    // Over a fragment cache, their variants that shade every slot (light_main.glsl FRAGMENTS).
    assert_eq!(gpu::warm(&ctx, &[&a, &b, &c, &d], true).unwrap(), 6);
    assert_eq!(ctx.cached_pipelines(), before + 12);
    assert_eq!(gpu::warm(&ctx, &[&a, &b, &c, &d], true).unwrap(), 0);
}

/// Several lights' dispatches built with LightDispatch and submitted together give the same
/// bits as rendering each alone (same pipelines and inputs: the kernel is deterministic).
#[test]
fn batched_light_dispatches_match_single_renders() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let lights: Vec<GpuLight> =
        [ls::spot(), ls::rect(), ls::dome(), ls::distant()].iter().map(|l| GpuLight::new(&ctx, l, ls::CAMERA).unwrap()).collect();
    let outs: Vec<_> = lights.iter().map(|_| gpu::output_buffer(&ctx, &gcache).unwrap()).collect();
    let parts: Vec<LightDispatch> = lights.iter().zip(&outs).map(|(l, o)| LightDispatch::new(&ctx, &gcache, l, o).unwrap()).collect();
    let dispatches: Vec<Dispatch> = parts.iter().map(LightDispatch::dispatch).collect();
    let times = ctx.submit(&dispatches).unwrap();
    if let Some(t) = times {
        assert_eq!(t.len(), lights.len());
    }
    for (l, o) in lights.iter().zip(&outs) {
        let alone = gpu::output_buffer(&ctx, &gcache).unwrap();
        gpu::render_light(&ctx, &gcache, l, &alone).unwrap();
        assert_eq!(o.read::<f32>().unwrap(), alone.read::<f32>().unwrap(), "{:?}", l.kind());
    }
}

/// update() rewrites a light's buffers in place (and grows them when needed): after each edit
/// the GPU matches the reference of the edited light.
#[test]
fn update_rewrites_the_light_in_place() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let mut light = ls::spot();
    let mut g = GpuLight::new(&ctx, &light, ls::CAMERA).unwrap();
    let check = |g: &GpuLight, light: &Light, what: &str| {
        gpu::render_light(&ctx, &gcache, g, &out).unwrap();
        let got = gpu::read_planes(&out, cache.pixels()).unwrap();
        ls::assert_close(what, &got, &ls::cpu_shade(&cache, light, None), LOOKUP);
        assert_eq!(g.components(), light.components(), "{what}");
        assert_eq!(g.kind(), light.kind, "{what}");
    };
    type Edit = Box<dyn Fn(&mut Light)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("intensity", Box::new(|l| l.intensity = 4.0)),
        ("one blocker", Box::new(|l| l.blockers = ls::blockers(3.0)[..1].to_vec())),
        (
            "more blockers (buffer grows)",
            Box::new(|l| {
                let mut b: Vec<Blocker> = ls::blockers(3.0);
                b.extend(ls::blockers(2.0));
                l.blockers = b;
            }),
        ),
        ("cookie", Box::new(|l| l.cookie = Some(ls::test_image("a", 4, 4)))),
        ("larger cookie", Box::new(|l| l.cookie = Some(ls::test_image("b", 32, 16)))),
        ("linking", Box::new(|l| l.linking = Some(Linking::Include(vec![1, 2, 3, 4, 5])))),
        ("fewer blockers", Box::new(|l| l.blockers.truncate(1))),
        (
            "type change to omni",
            Box::new(|l| {
                l.kind = LightType::Omni;
                l.cookie = None;
            }),
        ),
    ];
    for (what, edit) in &edits {
        edit(&mut light);
        g.update(&ctx, &light).unwrap();
        check(&g, &light, what);
    }
    // An invalid edit is refused and leaves the light as it was.
    let mut bad = light.clone();
    bad.shape = Some(ls::round_shape()); // omni lights have no shape
    assert!(matches!(g.update(&ctx, &bad), Err(Error::InvalidLight(_))));
    check(&g, &light, "after a refused edit");
}

#[test]
fn invalid_inputs_are_named_errors() {
    let ctx = common::context();
    let mut l = ls::spot();
    l.falloff = Some(Falloff { falloff: 2.0, falloffdist: -1.0, maxintensity: 1.0 });
    match GpuLight::new(&ctx, &l, ls::CAMERA) {
        Err(Error::InvalidLight(msg)) => assert!(msg.contains("falloffdist"), "{msg}"),
        other => panic!("expected InvalidLight, got {:?}", other.err()),
    }
    let mut cache = ls::test_cache();
    cache.kd[1].pop();
    match GpuCache::upload(&ctx, &cache) {
        Err(Error::ImageSize { what, expected, got, .. }) => {
            assert_eq!((what, expected, got), ("cache Kd.G", 3072, 3071));
        }
        other => panic!("expected ImageSize, got {:?}", other.err()),
    }
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let g = GpuLight::new(&ctx, &ls::spot(), ls::CAMERA).unwrap();
    let small = relit_compute::Buffer::zeroed::<f32>(&ctx, cache.pixels()).unwrap();
    assert!(matches!(gpu::render_light(&ctx, &gcache, &g, &small), Err(Error::ImageSize { what: "light output (3 planes)", .. })));
}

/// The frame is Ke * A plus the active lights in rig order; mute and solo select them.
#[test]
fn render_frame_sums_emission_and_active_lights() {
    let cache = ls::test_cache();
    let mut rig = Rig { light_groups: Vec::new(), lights: vec![ls::spot(), ls::omni(), ls::rect()] };
    let mask = ls::shadow_mask(ls::WIDTH, ls::HEIGHT);
    rig.lights[1].shadow = Some(ls::shadow());
    rig.lights[2].mute = true;
    let masks = [None, Some(&mask[..])];
    let frame = reference::render_frame(&cache, &rig, &masks);
    let l0 = reference::shade_light(&cache, &rig.lights[0], None);
    let l1 = reference::shade_light(&cache, &rig.lights[1], Some(&mask));
    for c in 0..3 {
        for i in 0..cache.pixels() {
            let want = cache.ke[c][i] * cache.a[i] + l0[c][i] + l1[c][i];
            assert_eq!(frame[c][i], want, "pixel {i}");
        }
    }
    rig.lights[2].mute = false;
    rig.lights[2].solo = true;
    let solo = reference::render_frame(&cache, &rig, &[]);
    let l2 = reference::shade_light(&cache, &rig.lights[2], None);
    for c in 0..3 {
        for i in 0..cache.pixels() {
            assert_eq!(solo[c][i], cache.ke[c][i] * cache.a[i] + l2[c][i], "solo pixel {i}");
        }
    }
}

/// GPU kernel times at 720x301 (the paper's resolution) for a simple, an average and a heavy
/// spot light, and one light of each other type. Printed, never asserted (run with
/// `--nocapture`; alone, `--test-threads 1`, for quieter numbers).
#[test]
fn kernel_time_report() {
    let ctx = common::context();
    let (w, h) = (720u32, 301u32);
    let cache = ls::scene(w, h, 5);
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let mask = ls::shadow_mask(w, h);
    let simple = with(&ls::spot(), |l| l.falloff = Some(ls::falloff(2.0, 1.0, 1.0)));
    let mut average = simple.clone();
    average.shape = Some(Shape { width: 0.5, height: 0.4, ..ls::round_shape() });
    average.zrange = Some(ls::zrange(4.0, 0.5, 6.5, 0.5));
    average.barndoors = Some(ls::barn_doors());
    let heavy = heavy_spot();
    let lights: Vec<(&str, Light, Option<&[f32]>)> = vec![
        ("simple (spot: colour + falloff)", simple, None),
        ("average (spot: shape + falloff + zrange + barn doors)", average, None),
        ("heavy (spot: all, 4 blockers, cookie, noise, shadow, linking)", heavy, Some(&mask[..])),
        ("omni + falloff", with(&ls::omni(), |l| l.falloff = Some(ls::falloff(2.0, 1.0, 1.0))), None),
        ("distant + shape", with(&ls::distant(), |l| l.shape = Some(distant_shape(1.0))), None),
        ("rect (analytic diffuse, 64-sample specular)", ls::rect(), None),
        ("dome (SH9 + reflection)", ls::dome(), None),
    ];
    let refs: Vec<&Light> = lights.iter().map(|(_, l, _)| l).collect();
    gpu::warm(&ctx, &refs, gcache.has_fragments()).unwrap();
    println!("light kernel at {w}x{h} on {}:", ctx.describe());
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let gpu_lights: Vec<GpuLight> = lights
        .iter()
        .map(|(_, light, m)| {
            let mut g = GpuLight::new(&ctx, light, gcache.camera_position()).unwrap();
            g.set_shadow_mask(&ctx, *m).unwrap();
            g
        })
        .collect();
    // The machines are shared and noisy: the lights take turns (8 rounds of 3 runs each), so a
    // busy spell slows all of them alike; the minimum is the figure to compare.
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); lights.len()];
    for _round in 0..8 {
        for (g, t) in gpu_lights.iter().zip(&mut times) {
            for _ in 0..3 {
                if let Some(ns) = gpu::render_light(&ctx, &gcache, g, &out).unwrap() {
                    t.push(ns as f64 / 1e6);
                }
            }
        }
    }
    for ((name, _, _), t) in lights.iter().zip(&mut times) {
        if t.is_empty() {
            println!("  {name}: no timestamps on this device");
            continue;
        }
        t.sort_by(f64::total_cmp);
        println!("  {name:<64} min {:6.2} ms, median {:6.2} ms ({} runs)", t[0], t[t.len() / 2], t.len());
    }
}
