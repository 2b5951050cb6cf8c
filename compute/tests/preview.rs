//! The frame budget's reduced-resolution preview (compute/src/preview.rs) on lavapipe: a dragged
//! light over the budget is shaded at 1/f resolution and upsampled guided by the cache; the
//! frame says so; textures and silhouettes survive the upsampling; the settle is full quality,
//! bit-identical to a batch render.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::{Falloff, Linking};
use relit_compute::light::{CacheData, Light, Rig};
use relit_compute::scheduler::{render_batch, Reduction, Scheduler};

use light_scenes::{ID_LEFT, ID_RIGHT, ID_SPHERE};

/// 160 x 120: samples 2 to 8 pixels apart still cover the sphere (radius 20 pixels) well.
const W: u32 = 160;
const H: u32 = 120;

fn cache() -> CacheData {
    light_scenes::scene(W, H, 5)
}

/// A broad omni light with a gentle falloff: its irradiance is smooth on each surface.
fn soft_light() -> Light {
    let mut l = light_scenes::omni();
    l.name = "key".into();
    l.position = [-1.0, 2.0, 5.0];
    l.falloff = Some(Falloff { falloff: 1.0, ..Falloff::default() });
    l
}

fn rig(key: Light) -> Rig {
    let mut fill = light_scenes::spot();
    fill.name = "fill".into();
    Rig { light_groups: Vec::new(), lights: vec![fill, key] }
}

fn moved(l: &Light, dx: f32) -> Light {
    let mut l = l.clone();
    l.position[0] += dx;
    l
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The HDR frame after dragging `key` by `dx` (light 1 of [`rig`]): previewed at `factor`
/// (None: no budget, full resolution), with the frame's report.
fn drag_frame(cache: &CacheData, key: &Light, dx: f32, factor: Option<u32>) -> (Vec<f32>, Option<Reduction>) {
    let ctx = common::context();
    let r = rig(key.clone());
    let mut s = Scheduler::new(&ctx, cache, &r).unwrap();
    if let Some(f) = factor {
        s.set_frame_budget(&ctx, Some(1.0)).unwrap();
        s.force_preview_factor(Some(f)).unwrap();
    }
    s.set_light(&ctx, 1, moved(key, dx)).unwrap();
    let (_, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    (s.read_frame(&ctx).unwrap(), report.reduced)
}

/// Pixel i's value in plane k of a planar-RGB frame of `n` pixels.
fn at(frame: &[f32], n: usize, k: usize, i: usize) -> f32 {
    frame[k * n + i]
}

#[test]
fn a_drag_over_the_budget_is_previewed_and_says_so_and_the_settle_is_exact() {
    let ctx = common::context();
    for cache in [cache(), common::with_fragments(&cache())] {
        let r = rig(soft_light());
        let mut s = Scheduler::new(&ctx, &cache, &r).unwrap();
        // 0.001 ms: no frame fits; the factor is forced (the fastest prediction could be the
        // full frame on a tiny cache).
        s.set_frame_budget(&ctx, Some(0.001)).unwrap();
        s.force_preview_factor(Some(8)).unwrap();
        let mut key = soft_light();
        for step in 0..4 {
            key = moved(&key, 0.1);
            s.set_light(&ctx, 1, key.clone()).unwrap();
            let (_, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
            let want = Reduction { light: 1, factor: 8 };
            assert_eq!(report.reduced, Some(want), "drag frame {step}");
            assert!(!report.settled);
        }
        let (_, report) = s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.reduced, None, "the settle is full quality");
        assert!(report.settled);
        let batch = render_batch(&ctx, &cache, &Rig { light_groups: Vec::new(), lights: vec![r.lights[0].clone(), key] }).unwrap();
        assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&batch), "settled frame after previews (fragments: {})", cache.has_fragments());
    }
}

#[test]
fn a_budget_every_frame_fits_changes_nothing() {
    let ctx = common::context();
    let cache = cache();
    let r = rig(soft_light());
    let mut plain = Scheduler::new(&ctx, &cache, &r).unwrap();
    let mut budgeted = Scheduler::new(&ctx, &cache, &r).unwrap();
    budgeted.set_frame_budget(&ctx, Some(1e6)).unwrap();
    for step in 1..4 {
        let l = moved(&soft_light(), 0.2 * step as f32);
        plain.set_light(&ctx, 1, l.clone()).unwrap();
        budgeted.set_light(&ctx, 1, l).unwrap();
        let (a, _) = plain.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        let (b, report) = budgeted.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.reduced, None);
        assert_eq!(a, b, "step {step}");
    }
}

/// Textures come back sharp: the preview multiplies each pixel's own Kd back in. The test cache's
/// Kd is random per pixel in [0.2, 0.8], so upsampling the lit colour itself (what a plain
/// resize would do) is off by up to 4x at single pixels.
#[test]
fn the_preview_keeps_per_pixel_textures() {
    let cache = cache();
    let n = cache.pixels();
    let mut key = soft_light();
    key.specular = 0.0; // roughness is random per pixel too: GGX would make its own texture
    let (full, _) = drag_frame(&cache, &key, 0.3, None);
    for f in [2u32, 4] {
        let (preview, reduced) = drag_frame(&cache, &key, 0.3, Some(f));
        assert_eq!(reduced, Some(Reduction { light: 1, factor: f }));
        let peak = full.iter().fold(0.0f32, |m, v| m.max(*v));
        let (mut worst, mut naive_worst) = (0.0f32, 0.0f32);
        for y in 0..H {
            for x in 4..W {
                let i = (y * W + x) as usize;
                // Where a sample f pixels away sits on another surface the guide says so; the
                // irradiance within one surface changes little over f pixels.
                for k in 0..3 {
                    let (want, got) = (at(&full, n, k, i), at(&preview, n, k, i));
                    worst = worst.max((got - want).abs() / peak);
                    // A plain resize: the full frame at the nearest sample's pixel.
                    let (sx, sy) = ((x / f) * f + f / 2, (y / f) * f + f / 2);
                    let j = (sy.min(H - 1) * W + sx.min(W - 1)) as usize;
                    naive_worst = naive_worst.max((at(&full, n, k, j) - want).abs() / peak);
                }
            }
        }
        eprintln!("factor {f}: preview off by at most {worst} of the peak, a plain resize {naive_worst}");
        // 2% of the peak: the irradiance of a light 5 units away changes by about 1% over 4
        // pixels (0.2 units) of the plane, and bilinear interpolation takes out most of that
        // (measured 0.4% at factor 2, 0.7% at 4); Kd alone varies by 4x between neighbours.
        assert!(worst <= 0.02, "factor {f}: preview off by {worst} of the peak");
        assert!(naive_worst >= 4.0 * worst, "factor {f}: a plain resize ({naive_worst}) should be far worse than the preview ({worst})");
    }
}

/// Silhouettes stay sharp: a light linked to the sphere alone leaves the planes exactly unlit in
/// the preview too (the guide never takes a sphere sample for a plane pixel), and the sphere's
/// pixels are close to the full frame up to its edge.
#[test]
fn the_preview_does_not_bleed_across_objects() {
    let cache = cache();
    let n = cache.pixels();
    let mut key = soft_light();
    key.specular = 0.0;
    key.linking = Some(Linking::Include(vec![ID_SPHERE]));
    let (full, _) = drag_frame(&cache, &key, 0.3, None);
    let peak = full.iter().fold(0.0f32, |m, v| m.max(*v));
    for f in [2u32, 4, 8] {
        let (preview, _) = drag_frame(&cache, &key, 0.3, Some(f));
        let mut worst_sphere = 0.0f32;
        for i in 0..n {
            if cache.a[i] == 0.0 {
                continue;
            }
            for k in 0..3 {
                let (want, got) = (at(&full, n, k, i), at(&preview, n, k, i));
                match cache.ids[i] {
                    ID_LEFT | ID_RIGHT => assert_eq!(got.to_bits(), want.to_bits(), "factor {f}: plane pixel {i} took light"),
                    _ => worst_sphere = worst_sphere.max((got - want).abs() / peak),
                }
            }
        }
        eprintln!("factor {f}: sphere pixels off by at most {worst_sphere} of the peak");
        // 4% of the peak: the sphere's irradiance follows its normal, which turns fastest near
        // the rim, by up to ~20 degrees between samples 8 pixels apart (measured 0.4%, 0.7% and
        // 1.3% at factors 2, 4 and 8).
        assert!(worst_sphere <= 0.04, "factor {f}: sphere off by {worst_sphere} of the peak");
    }
}

#[test]
fn a_preview_factor_outside_the_list_is_refused() {
    let ctx = common::context();
    let mut s = Scheduler::new(&ctx, &cache(), &rig(soft_light())).unwrap();
    let e = s.force_preview_factor(Some(5)).unwrap_err().to_string();
    assert!(e.contains("preview factor 5"), "{e}");
}

/// What the upsample pass costs beside one simple light's kernel at 720x301 (printed, for
/// tuning; asserts only that both were measured).
#[test]
fn upsample_pass_cost_is_reported() {
    let ctx = common::context();
    let cache = light_scenes::scene(720, 301, 5);
    let mut s = Scheduler::new(&ctx, &cache, &rig(soft_light())).unwrap();
    s.set_frame_budget(&ctx, Some(33.0)).unwrap();
    let pass = s.preview_pass_ms().expect("measured when the budget was set");
    s.force_preview_factor(Some(1)).unwrap();
    let mut light = Vec::new();
    for k in 0..5 {
        s.set_light(&ctx, 1, moved(&soft_light(), 0.01 * k as f32)).unwrap();
        let (_, r) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        if let Some(ns) = r.gpu_ns_lights {
            light.push(ns as f64 / 1e6);
        }
    }
    light.sort_by(f64::total_cmp);
    eprintln!(
        "720x301: upsample pass {pass:.2} ms, a simple light's fused kernel {:.2} ms (median)",
        light.get(light.len() / 2).copied().unwrap_or(f64::NAN)
    );
    assert!(pass > 0.0);
}

/// Setting the budget computes every factor's weights and the pixels' materials over the cache,
/// and a new cache (`set_cache`, as a sequence's next frame) drops them: its first preview at a
/// factor computes them again. Frames after a new cache have the bits of a fresh scheduler's
/// on that cache. Its Kd differs per pixel, so materials kept from the old cache would show.
#[test]
fn kept_weights_and_materials_are_the_caches_own() {
    let ctx = common::context();
    let (a, b) = (light_scenes::scene(W, H, 5), light_scenes::scene(W, H, 6));
    let preview = |s: &mut Scheduler, l: &Light| {
        s.set_light(&ctx, 1, l.clone()).unwrap();
        let (pixels, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.reduced, Some(Reduction { light: 1, factor: 4 }));
        (pixels, bits(&s.read_frame(&ctx).unwrap()))
    };
    let budgeted = |cache: &CacheData| {
        let mut s = Scheduler::new(&ctx, cache, &rig(soft_light())).unwrap();
        s.set_frame_budget(&ctx, Some(0.001)).unwrap();
        s.force_preview_factor(Some(4)).unwrap();
        s
    };
    let (l1, l2) = (moved(&soft_light(), 0.1), moved(&soft_light(), 0.2));
    let mut s = budgeted(&a);
    // Both read the weights the budget computed.
    preview(&mut s, &l1);
    let last = preview(&mut s, &l2);
    assert_eq!(last, preview(&mut budgeted(&a), &l2), "a frame reading the kept weights");
    s.set_light(&ctx, 1, l1.clone()).unwrap();
    s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    s.set_cache(&ctx, &b).unwrap();
    // Until a frame is rendered on the new cache, the frame is the last one (a drag frame's,
    // which its pass did not write: written from the old cache's weights and materials).
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), preview(&mut budgeted(&a), &l1).1, "the frame before one on the new cache");
    s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!(preview(&mut s, &l1), preview(&mut budgeted(&b), &l1), "the first preview on a new cache");
    assert_eq!(preview(&mut s, &l2), preview(&mut budgeted(&b), &l2), "a later one");
}

/// A preview's display pixels, in every format and with an exposure, are the display transform
/// of its HDR frame (frame_display.comp, what `read_pixels` runs): the upsample pass compiles
/// one encoding in (sRGB premultiplied) and reads the others from its push constants, and the
/// pass that computes a factor's weights differs from those that read them.
#[test]
fn preview_pixels_are_the_display_of_its_frame_in_every_format() {
    let ctx = common::context();
    let cache = cache();
    for format in PixelFormat::ALL {
        let mut s = Scheduler::new(&ctx, &cache, &rig(soft_light())).unwrap();
        s.set_frame_budget(&ctx, Some(0.001)).unwrap();
        s.force_preview_factor(Some(4)).unwrap();
        // The first reads the weights the budget computed; a new cache (the same one again)
        // drops them, so the second computes them and the third reads them.
        for (k, dx) in [0.1, 0.2, 0.3].into_iter().enumerate() {
            if k == 1 {
                s.set_cache(&ctx, &cache).unwrap();
                s.settle_pixels(&ctx, 0.7, format).unwrap();
            }
            s.set_light(&ctx, 1, moved(&soft_light(), dx)).unwrap();
            let (pixels, report) = s.render_pixels(&ctx, 0.7, format).unwrap();
            assert_eq!(report.reduced, Some(Reduction { light: 1, factor: 4 }));
            let (displayed, _) = s.read_pixels(&ctx, 0.7, format).unwrap();
            assert!(pixels == displayed, "{format:?}, preview {k}: pixels differ from the display of the frame");
        }
    }
}

/// Every factor's weights are ready once the budget is set (no drag frame pays the computing
/// pass), and they are what a pass computing them anew gives: a preview at each factor before
/// and after `set_cache` to the same cache has the same bits.
#[test]
fn every_factors_weights_are_computed_with_the_budget() {
    let ctx = common::context();
    let cache = cache();
    let mut s = Scheduler::new(&ctx, &cache, &rig(soft_light())).unwrap();
    s.set_frame_budget(&ctx, Some(0.001)).unwrap();
    let factors = relit_compute::preview::FACTORS;
    assert!(factors.iter().all(|&f| s.preview_weights_ready(f)), "weights ready at every factor");
    for (k, f) in factors.into_iter().enumerate() {
        s.force_preview_factor(Some(f)).unwrap();
        let preview = |s: &mut Scheduler| {
            s.set_light(&ctx, 1, moved(&soft_light(), 0.1 * (k + 1) as f32)).unwrap();
            let (pixels, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
            assert_eq!(report.reduced, Some(Reduction { light: 1, factor: f }));
            s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
            s.set_light(&ctx, 1, soft_light()).unwrap();
            s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
            pixels
        };
        let kept = preview(&mut s);
        s.set_cache(&ctx, &cache).unwrap();
        s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert!(!s.preview_weights_ready(f), "a new cache drops factor {f}'s weights");
        let computed = preview(&mut s);
        assert!(s.preview_weights_ready(f));
        assert!(kept == computed, "factor {f}: a preview reading the budget's weights differs from one computing them");
    }
}
