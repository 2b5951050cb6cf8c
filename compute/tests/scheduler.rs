//! The dirty-light scheduler on lavapipe: it dispatches only what changed, an edit costs the
//! same with 10 lights or 100, and a settled frame is bit-identical to a batch render.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::{Falloff, Shape};
use relit_compute::light::{CacheData, Light, LightType, Rig};
use relit_compute::scheduler::{render_batch, Scheduler};
use relit_compute::sum_tree::{Item, Shape as TreeShape};

/// A 40x30 cache: a tilted plane facing the camera, varied coefficients, a few empty pixels.
fn cache() -> CacheData {
    cache_of(40, 30)
}

/// [`cache`] at another size.
fn cache_of(w: u32, h: u32) -> CacheData {
    let mut c = CacheData::blank(w, h);
    c.camera_position = [0.0, 0.0, 5.0];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if x == 0 && y % 3 == 0 {
                continue; // no surface: A = 0
            }
            let (fx, fy) = (x as f32 / w as f32 * 4.0 - 2.0, 1.5 - y as f32 / h as f32 * 3.0);
            c.p[0][i] = fx;
            c.p[1][i] = fy;
            c.p[2][i] = -0.2 * fx;
            for (plane, v) in c.n.iter_mut().zip([0.196, 0.0, 0.981]) {
                plane[i] = v;
            }
            c.kd[0][i] = 0.2 + 0.6 * (x as f32 / w as f32);
            c.kd[1][i] = 0.5;
            c.kd[2][i] = 0.8 - 0.5 * (y as f32 / h as f32);
            for k in 0..3 {
                c.ks[k][i] = 0.04 + 0.01 * k as f32;
                c.ke[k][i] = if x + 5 > w { 0.25 } else { 0.0 };
            }
            c.rough[i] = 0.3 + 0.4 * (y as f32 / h as f32);
            c.a[i] = if x == w - 1 { 0.5 } else { 1.0 };
            c.z[i] = 5.0 + 0.2 * fx;
            c.ids[i] = 1 + (x / 10);
        }
    }
    c
}

fn light(i: usize) -> Light {
    let a = i as f32 * 0.9;
    if i.is_multiple_of(2) {
        let mut l = Light::new(&format!("omni{i}"), LightType::Omni, [2.0 * a.cos(), 2.0 * a.sin(), 2.0 + (i % 3) as f32]);
        l.intensity = 1.0 + (i % 4) as f32;
        l.falloff = Some(Falloff::default());
        l
    } else {
        let mut l = Light::new(&format!("spot{i}"), LightType::Spot, [1.5 * a.cos(), 1.0, 4.0]);
        l.aim = [0.3 * a.sin(), 0.0, 0.0];
        l.intensity = 5.0;
        l.shape = Some(Shape::default());
        l
    }
}

fn rig(n: usize) -> Rig {
    Rig { light_groups: Vec::new(), lights: (0..n).map(light).collect() }
}

fn moved(l: &Light, dx: f32) -> Light {
    let mut l = l.clone();
    l.position[0] += dx;
    l
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn one_edit_dispatches_one_light_kernel() {
    let ctx = common::context();
    let rig = rig(10);
    let mut s = Scheduler::new(&ctx, &cache(), &rig).unwrap();
    // Nothing changed: nothing to dispatch.
    let r = s.render(&ctx).unwrap();
    assert_eq!(r.lights_dispatched, 0);
    s.set_light(&ctx, 3, moved(&rig.lights[3], 0.2)).unwrap();
    let r = s.render(&ctx).unwrap();
    assert_eq!(r.lights_dispatched, 1);
    assert!(r.cold_rebuilt, "the first edit of a light builds the cold sum");
    // Dragging the same light: one kernel, one buffer added to the cold sum.
    for k in 0..3 {
        s.set_light(&ctx, 3, moved(&rig.lights[3], 0.1 * k as f32)).unwrap();
        let r = s.render(&ctx).unwrap();
        assert_eq!((r.lights_dispatched, r.buffers_summed, r.cold_rebuilt), (1, 1, false));
        assert!(!r.settled);
    }
    // Grabbing a second light rebuilds the cold sum once, then both are hot.
    s.set_light(&ctx, 7, moved(&rig.lights[7], -0.3)).unwrap();
    let r = s.render(&ctx).unwrap();
    assert_eq!((r.lights_dispatched, r.cold_rebuilt), (1, true));
    s.set_light(&ctx, 7, moved(&rig.lights[7], -0.4)).unwrap();
    let r = s.render(&ctx).unwrap();
    assert_eq!((r.lights_dispatched, r.buffers_summed, r.cold_rebuilt), (1, 2, false));
    // Settling sums again the tree nodes over lights 3 and 7, dispatching nothing new.
    let r = s.settle(&ctx).unwrap();
    let (nodes, buffers) = settle_sums(&tree_of(&rig), &[3, 7]);
    assert_eq!((r.lights_dispatched, r.nodes_summed, r.buffers_summed, r.settled), (0, nodes, buffers, true));
}

#[test]
fn an_edit_sums_the_same_number_of_buffers_with_10_or_100_lights() {
    let ctx = common::context();
    let c = cache();
    for n in [10usize, 100] {
        let rig = rig(n);
        let mut s = Scheduler::new(&ctx, &c, &rig).unwrap();
        s.set_light(&ctx, 1, moved(&rig.lights[1], 0.1)).unwrap();
        s.render(&ctx).unwrap();
        s.set_light(&ctx, 1, moved(&rig.lights[1], 0.2)).unwrap();
        let r = s.render(&ctx).unwrap();
        assert_eq!((r.lights_dispatched, r.buffers_summed), (1, 1), "with {n} lights");
    }
}

#[test]
fn settled_frame_after_any_edits_equals_a_fresh_batch_render_bit_for_bit() {
    let ctx = common::context();
    let c = cache();
    let start = rig(12);
    let mut s = Scheduler::new(&ctx, &c, &start).unwrap();
    let mut current = start.clone();
    // A scripted session: drags, a mute, a solo and its release, an add and a remove.
    let apply = |s: &mut Scheduler, current: &mut Rig, i: usize, l: Light| {
        s.set_light(&ctx, i, l.clone()).unwrap();
        current.lights[i] = l;
        s.render(&ctx).unwrap();
    };
    for k in 0..5 {
        let l = moved(&current.lights[2], 0.07 * k as f32);
        apply(&mut s, &mut current, 2, l);
    }
    let mut l = current.lights[5].clone();
    l.intensity *= 3.0;
    apply(&mut s, &mut current, 5, l);
    let mut l = current.lights[8].clone();
    l.mute = true;
    apply(&mut s, &mut current, 8, l);
    let mut l = current.lights[4].clone();
    l.solo = true;
    apply(&mut s, &mut current, 4, l);
    let mut l = current.lights[4].clone();
    l.solo = false;
    apply(&mut s, &mut current, 4, l);
    let extra = light(31);
    s.add_light(&ctx, extra.clone()).unwrap();
    current.lights.push(extra);
    s.render(&ctx).unwrap();
    s.remove_light(0).unwrap();
    current.lights.remove(0);
    let interactive = {
        s.render(&ctx).unwrap();
        s.read_frame(&ctx).unwrap()
    };
    s.settle(&ctx).unwrap();
    let settled = s.read_frame(&ctx).unwrap();
    let batch = render_batch(&ctx, &c, &current).unwrap();
    assert_eq!(bits(&settled), bits(&batch), "settled frame differs from the batch render");
    // The interactive frame sums in another order: equal up to float reassociation
    // (12 terms of magnitude <= ~10: 1e-5 relative is ~100 ulp of headroom).
    for (a, b) in interactive.iter().zip(&batch) {
        assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "interactive {a} vs batch {b}");
    }
    // And the frame is not trivially zero.
    assert!(batch.iter().any(|&v| v > 0.01));
}

#[test]
fn muted_and_soloed_lights_follow_the_rig() {
    let ctx = common::context();
    let c = cache();
    let mut r = rig(4);
    let all = render_batch(&ctx, &c, &r).unwrap();
    r.lights[1].solo = true;
    let solo = render_batch(&ctx, &c, &r).unwrap();
    let mut only = Rig { light_groups: Vec::new(), lights: vec![r.lights[1].clone()] };
    only.lights[0].solo = false;
    let single = render_batch(&ctx, &c, &only).unwrap();
    assert_eq!(bits(&solo), bits(&single));
    assert_ne!(bits(&solo), bits(&all));
    r.lights[1].solo = false;
    for l in &mut r.lights {
        l.mute = true;
    }
    // Everything muted: only emission Ke * A remains.
    let dark = render_batch(&ctx, &c, &r).unwrap();
    for (i, d) in dark.iter().enumerate().take(c.pixels()) {
        assert_eq!(*d, c.ke[0][i] * c.a[i]);
    }
}

#[test]
fn pixels_come_back_in_both_formats() {
    let ctx = common::context();
    let c = cache();
    let mut s = Scheduler::new(&ctx, &c, &rig(3)).unwrap();
    let (rgba8, _) = s.read_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!(rgba8.len(), c.pixels() * 4);
    let (half, _) = s.read_pixels(&ctx, 1.0, PixelFormat::Rgba16f).unwrap();
    assert_eq!(half.len(), c.pixels() * 8);
    let frame = s.read_frame(&ctx).unwrap();
    // Pixel 5: R as a half at exposure +1 is 2 * frame within half precision (2^-11 relative).
    let r = half_to_f32(u16::from_le_bytes([half[5 * 8], half[5 * 8 + 1]]));
    assert!((r - 2.0 * frame[5]).abs() <= 2.0 * frame[5].abs() * 1.0 / 1024.0 + 1e-6, "{r} vs {}", 2.0 * frame[5]);
    // Alpha is coverage.
    assert_eq!(rgba8[3], 0, "pixel 0 has no surface");
    assert_eq!(rgba8[4 + 3], 255, "pixel 1 is covered");
}

fn half_to_f32(h: u16) -> f32 {
    let s = if h >> 15 == 1 { -1.0 } else { 1.0 };
    let e = ((h >> 10) & 31) as i32;
    let m = (h & 1023) as f32;
    match e {
        0 => s * m * 2f32.powi(-24),
        31 => f32::NAN,
        _ => s * (1.0 + m / 1024.0) * 2f32.powi(e - 15),
    }
}

#[test]
fn fused_display_gives_the_same_bytes_as_the_separate_display_kernel() {
    let ctx = common::context();
    let rig = rig(30);
    let (_, settle_buffers) = settle_sums(&tree_of(&rig), &[5]);
    let mut s = Scheduler::new(&ctx, &cache(), &rig).unwrap();
    for format in [PixelFormat::SRGB8, PixelFormat::PNG8, PixelFormat::Rgba8 { srgb: false, straight: false }, PixelFormat::Rgba16f] {
        for k in 1..3 {
            s.set_light(&ctx, 5, moved(&rig.lights[5], 0.1 * k as f32)).unwrap();
            let (fused, report) = s.render_pixels(&ctx, 0.5, format).unwrap();
            assert!(report.displayed && !report.settled);
            if k == 2 {
                // The cold sum is built: sRGB RGBA8 is displayed by the light kernel itself (its
                // encoding compiled in), another format by a reduce step after it.
                assert_eq!(report.reduce_dispatches == 0, format == PixelFormat::SRGB8, "{format:?}: fused only in sRGB RGBA8");
            }
            let (separate, _) = s.read_pixels(&ctx, 0.5, format).unwrap();
            assert_eq!(fused, separate, "{format:?}");
        }
        let (fused, report) = s.settle_pixels(&ctx, 0.5, format).unwrap();
        assert!(report.displayed && report.settled);
        assert_eq!(report.buffers_summed, settle_buffers, "the nodes over light 5 and the top");
        let (separate, _) = s.read_pixels(&ctx, 0.5, format).unwrap();
        assert_eq!(fused, separate, "{format:?} settled");
        // Nothing changed: the frame is displayed on its own and still matches.
        let (again, report) = s.settle_pixels(&ctx, 0.5, format).unwrap();
        assert!(!report.displayed);
        assert_eq!(again, separate);
    }
}

#[test]
fn fused_edit_frame_equals_the_reduce_path_bit_for_bit() {
    let ctx = common::context();
    let c = cache();
    let rig = rig(8);
    let mut fused = Scheduler::new(&ctx, &c, &rig).unwrap();
    let mut plain = Scheduler::new(&ctx, &c, &rig).unwrap();
    let fmt = PixelFormat::SRGB8;
    for k in 0..4 {
        let l = moved(&rig.lights[2], 0.05 * k as f32);
        fused.set_light(&ctx, 2, l.clone()).unwrap();
        plain.set_light(&ctx, 2, l).unwrap();
        let (px_fused, report) = fused.render_pixels(&ctx, 0.0, fmt).unwrap();
        let r = plain.render(&ctx).unwrap();
        assert_eq!(r.lights_dispatched, 1);
        if k > 0 {
            // After the first edit built the cold sum: one fused dispatch, no reduction.
            assert_eq!((report.lights_dispatched, report.buffers_summed, report.cold_rebuilt), (1, 1, false));
            assert_eq!(report.gpu_ns_reduce, None);
        }
        let (px_plain, _) = plain.read_pixels(&ctx, 0.0, fmt).unwrap();
        assert_eq!(bits(&fused.read_frame(&ctx).unwrap()), bits(&plain.read_frame(&ctx).unwrap()), "edit {k}");
        assert_eq!(px_fused, px_plain, "edit {k}");
    }
}

/// On a fragment cache (pixels with two and three surfaces) the edit path, the fused display
/// and the settled frame agree bit for bit with the batch render, and the alpha is the pixels'
/// coverage; the frame differs from the front surfaces' alone where the extra fragments are.
#[test]
fn a_fragment_cache_gives_the_same_bits_on_every_path() {
    let ctx = common::context();
    let flat = cache();
    let c = common::with_fragments(&flat);
    assert!(c.slots() > c.pixels() + 100, "{} slots for {} pixels", c.slots(), c.pixels());
    let rig = rig(6);
    let batch = render_batch(&ctx, &c, &rig).unwrap();
    // Against the host reference, which shades every slot of each pixel: the cache's emission
    // plus each light. The lights are point-like without noise or cookie, so each term is
    // within compute/tests/lights.rs's POINT tolerance (relative 2e-5, 1e-5 of the peak); the
    // terms are positive, so the sum's relative error is at most its worst term's, plus the
    // host sum's 6 f32 roundings (6 * 6e-8, far under 2e-5).
    let n = c.pixels();
    let mut want = c.emission();
    for l in &rig.lights {
        for (sum, term) in want.iter_mut().zip(light_scenes::cpu_shade(&c, l, None)) {
            sum.iter_mut().zip(term).for_each(|(s, t)| *s += t);
        }
    }
    let got: [Vec<f32>; 3] = std::array::from_fn(|ch| batch[ch * n..(ch + 1) * n].to_vec());
    light_scenes::assert_close("the batch frame over fragments", &got, &want, light_scenes::Tolerance { rel: 2e-5, abs: 1e-5 });
    let mut fused = Scheduler::new(&ctx, &c, &rig).unwrap();
    let mut plain = Scheduler::new(&ctx, &c, &rig).unwrap();
    let fmt = PixelFormat::Rgba8 { srgb: false, straight: false };
    for k in 0..3 {
        let l = moved(&rig.lights[1], 0.05 * k as f32);
        fused.set_light(&ctx, 1, l.clone()).unwrap();
        plain.set_light(&ctx, 1, l).unwrap();
        let (px_fused, _) = fused.render_pixels(&ctx, 0.0, fmt).unwrap();
        plain.render(&ctx).unwrap();
        let (px_plain, _) = plain.read_pixels(&ctx, 0.0, fmt).unwrap();
        assert_eq!(bits(&fused.read_frame(&ctx).unwrap()), bits(&plain.read_frame(&ctx).unwrap()), "edit {k}");
        assert_eq!(px_fused, px_plain, "edit {k}: fused and reduced display bytes");
    }
    fused.set_light(&ctx, 1, rig.lights[1].clone()).unwrap();
    let (settled, _) = fused.settle_pixels(&ctx, 0.0, fmt).unwrap();
    assert_eq!(bits(&fused.read_frame(&ctx).unwrap()), bits(&batch), "settled vs batch");
    let coverage = c.coverage();
    for (i, px) in settled.chunks_exact(4).enumerate() {
        let want = (coverage[i].clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8;
        assert_eq!(px[3], want, "alpha of pixel {i} (coverage {})", coverage[i]);
    }
    let front_only = render_batch(&ctx, &flat, &rig).unwrap();
    let changed = (0..n).filter(|&i| (0..3).any(|ch| batch[ch * n + i] != front_only[ch * n + i])).count();
    let layered = (0..c.pixels()).filter(|&i| c.slots_of(i).count() > 1).count();
    assert!(changed >= layered * 9 / 10, "{changed} pixels changed, {layered} have fragments");
}

#[test]
fn folded_lights_over_the_buffer_budget_give_the_same_frames() {
    let ctx = common::context();
    let c = cache();
    let rig = rig(30);
    let per_light = 3 * 4 * c.pixels() as u64;
    // Room for 5 lights' buffers: 25 of the 30 are folded and re-rendered in every sum.
    let mut s = Scheduler::with_budget(&ctx, &c, &rig, 5 * per_light).unwrap();
    assert_eq!(s.persistent_lights(), 5);
    let batch = render_batch(&ctx, &c, &rig).unwrap();
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&batch));
    // Dragging a folded light gives it a buffer (at the first drag frame: an edit settled at
    // once keeps it folded); each edit then dispatches just that light.
    s.set_light(&ctx, 20, moved(&rig.lights[20], 0.1)).unwrap();
    assert_eq!(s.persistent_lights(), 5);
    let first = s.render(&ctx).unwrap();
    assert_eq!(s.persistent_lights(), 6);
    assert!(first.cold_rebuilt);
    // The cold sum adds the largest subtrees without light 20 (their sums kept from the build):
    // only the folded lights among them that are lights, not nodes, are rendered again.
    let t = tree_of(&rig);
    let over: Vec<usize> = path(&t, 20);
    let mut items: Vec<Item> = t.top.clone();
    for &j in &over {
        items.extend(t.nodes[j].iter().copied());
    }
    let folded_in_cover = items.iter().filter(|&&c| matches!(c, Item::Light(i) if !s.has_buffer(i))).count();
    assert_eq!(first.lights_dispatched, 1 + folded_in_cover, "the hot light plus the folded lights beside its path");
    s.set_light(&ctx, 20, moved(&rig.lights[20], 0.2)).unwrap();
    let r = s.render(&ctx).unwrap();
    assert_eq!((r.lights_dispatched, r.buffers_summed), (1, 1));
    let mut moved_rig = rig.clone();
    moved_rig.lights[20] = moved(&rig.lights[20], 0.2);
    s.settle(&ctx).unwrap();
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &c, &moved_rig).unwrap()));
    // A folded light's contribution is rendered on demand and equals the persistent one.
    let folded = s.light_contribution(&ctx, 25).unwrap();
    let full = Scheduler::new(&ctx, &c, &moved_rig).unwrap().light_contribution(&ctx, 25).unwrap();
    assert_eq!(bits(&folded), bits(&full));
}

/// The buffer budget goes where re-rendering would cost most: with room for four buffers, the
/// four heaviest lights (noise, a cookie, blockers) keep theirs wherever they stand in the rig,
/// and the cheap ones are folded; the frames are the same bits either way.
#[test]
fn the_buffer_budget_goes_to_the_most_expensive_lights() {
    let ctx = common::context();
    let c = cache();
    let mut r = rig(12);
    for &i in &[2usize, 5, 8, 11] {
        let l = &mut r.lights[i];
        l.noise = Some(light_scenes::noise());
        l.blockers = light_scenes::blockers(2.0);
    }
    let budget = 4 * Scheduler::light_bytes(c.width, c.height);
    let mut s = Scheduler::with_budget(&ctx, &c, &r, budget).unwrap();
    let kept: Vec<usize> = (0..12).filter(|&i| s.has_buffer(i)).collect();
    assert_eq!(kept, [2, 5, 8, 11], "the heavy lights keep their buffers");
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &c, &r).unwrap()));
    // Grabbing a cheap light re-renders only cheap folded lights for the cold sum.
    r.lights[0] = moved(&r.lights[0], 0.2);
    s.set_light(&ctx, 0, r.lights[0].clone()).unwrap();
    s.render(&ctx).unwrap();
    s.settle(&ctx).unwrap();
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &c, &r).unwrap()));
}

#[test]
fn a_swapped_cache_renders_as_a_fresh_scheduler_on_it_bit_for_bit() {
    let ctx = common::context();
    let a = cache();
    // The next frame's cache: the camera moved and the surfaces changed colour.
    let mut b = cache();
    b.camera_position = [0.5, 0.2, 4.5];
    for v in b.kd[0].iter_mut() {
        *v *= 0.5;
    }
    let r = rig(6);
    let mut s = Scheduler::new(&ctx, &a, &r).unwrap();
    s.set_cache(&ctx, &b).unwrap();
    s.settle(&ctx).unwrap();
    let swapped = s.read_frame(&ctx).unwrap();
    let fresh = render_batch(&ctx, &b, &r).unwrap();
    assert_eq!(bits(&swapped), bits(&fresh), "the swapped cache's frame differs from a fresh scheduler's");
    assert_ne!(bits(&swapped), bits(&render_batch(&ctx, &a, &r).unwrap()), "the caches differ, so must the frames");
    // A cache of another size is refused, naming both sizes; the scheduler keeps its own.
    let e = s.set_cache(&ctx, &CacheData::blank(8, 8)).unwrap_err().to_string();
    assert!(e.contains("8x8") && e.contains("40x30"), "{e}");
    s.settle(&ctx).unwrap();
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&fresh));
}

#[test]
fn a_frame_submitted_in_slices_has_the_same_bits() {
    let ctx = common::context();
    let c = cache();
    let r = rig(12);
    // Every light moves: the sliced frame must run every kernel and reduction again.
    let moved_rig = Rig { light_groups: Vec::new(), lights: r.lights.iter().map(|l| moved(l, 0.3)).collect() };
    let whole = render_batch(&ctx, &c, &moved_rig).unwrap();
    let mut s = Scheduler::new(&ctx, &c, &r).unwrap();
    s.set_submit_slice(3);
    for (i, l) in moved_rig.lights.iter().enumerate() {
        s.set_light(&ctx, i, l.clone()).unwrap();
    }
    let report = s.settle(&ctx).unwrap();
    assert_eq!(report.lights_dispatched, 12, "every light rendered again, in slices of 3");
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&whole));
    assert_ne!(bits(&whole), bits(&render_batch(&ctx, &c, &r).unwrap()), "the move changes the frame");
}

#[test]
fn a_scheduler_built_in_slices_within_a_budget_gives_the_batch_bits_and_stops_when_told() {
    use relit_compute::scheduler::BuildOptions;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let ctx = common::context();
    let c = cache();
    let r = rig(12);
    let whole = render_batch(&ctx, &c, &r).unwrap();
    // Room for 5 of the 12 lights' buffers; the first frame in slices of 4 dispatches.
    let budget = 5 * Scheduler::light_bytes(c.width, c.height);
    let abort = Arc::new(AtomicBool::new(false));
    let options = BuildOptions { budget: Some(budget), build_slice: 4, abort: Some(abort.clone()), ..Default::default() };
    let mut s = Scheduler::build(&ctx, &c, &r, options.clone()).unwrap();
    assert_eq!(s.persistent_lights(), 5);
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&whole), "sliced and folded: the same bits");
    // Later frames are the foreground's again, and still exact.
    s.set_light(&ctx, 3, moved(&r.lights[3], 0.2)).unwrap();
    s.settle(&ctx).unwrap();
    // Told to stop before it starts, a build gives up at once, naming why.
    abort.store(true, Ordering::Relaxed);
    let e = Scheduler::build(&ctx, &c, &r, options).err().expect("an aborted build fails");
    assert!(e.to_string().contains("cancelled"), "{e}");
}

// -- the partial-sum tree ------------------------------------------------------------------

fn tree_of(r: &Rig) -> TreeShape {
    TreeShape::of_names(r.lights.iter().map(|l| l.name.as_str()))
}

/// The tree nodes over light `i`, top first, and the items of each.
fn path(t: &TreeShape, i: usize) -> Vec<usize> {
    fn find(t: &TreeShape, item: Item, i: usize, out: &mut Vec<usize>) -> bool {
        match item {
            Item::Light(k) => k == i,
            Item::Node(j) => {
                out.push(j);
                if t.nodes[j].iter().any(|&c| find(t, c, i, out)) {
                    return true;
                }
                out.pop();
                false
            }
        }
    }
    let mut out = Vec::new();
    assert!(t.top.iter().any(|&c| find(t, c, i, &mut out)), "light {i} is in the tree");
    out
}

/// Buffers a settle sums after the lights `changed` changed (every light active): the items of
/// every node over them, and the top's.
fn settle_sums(t: &TreeShape, changed: &[usize]) -> (usize, usize) {
    let mut nodes: Vec<usize> = changed.iter().flat_map(|&i| path(t, i)).collect();
    nodes.sort();
    nodes.dedup();
    (nodes.len(), nodes.iter().map(|&j| t.nodes[j].len()).sum::<usize>() + t.top.len())
}

#[test]
fn settles_sum_again_only_the_nodes_over_the_changed_lights() {
    let ctx = common::context();
    let r = rig(40);
    let t = tree_of(&r);
    assert!(!t.nodes.is_empty(), "40 lights make a tree of more than its top");
    let mut s = Scheduler::new(&ctx, &cache(), &r).unwrap();
    s.set_light(&ctx, 3, moved(&r.lights[3], 0.2)).unwrap();
    s.render(&ctx).unwrap();
    s.set_light(&ctx, 31, moved(&r.lights[31], 0.2)).unwrap();
    s.render(&ctx).unwrap();
    let report = s.settle(&ctx).unwrap();
    let (nodes, buffers) = settle_sums(&t, &[3, 31]);
    assert_eq!((report.lights_dispatched, report.nodes_summed, report.buffers_summed), (0, nodes, buffers));
    let mut now = r.clone();
    now.lights[3] = moved(&r.lights[3], 0.2);
    now.lights[31] = moved(&r.lights[31], 0.2);
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &cache(), &now).unwrap()));
}

/// A rig of 1000 lights at 8x8 (the kernels are cheap; the counts are what is measured): every
/// kind of edit sums O(log N) buffers, and the settled frame after it equals a batch render.
#[test]
fn grab_mute_solo_add_and_remove_on_1000_lights_sum_log_n_buffers() {
    let ctx = common::context();
    let c = small_cache(8, 8);
    let mut r = rig(1000);
    let mut s = Scheduler::new(&ctx, &c, &r).unwrap();
    let depth = tree_of(&r).depth();
    // About FANOUT items a node over `depth` levels for the settle, and as many for the cold sum
    // of a grab: 8 a level is twice the expected fan-out, room for the hash's luck on a path.
    let bound = 8 * depth;
    let check = |what: &str, report: &relit_compute::scheduler::FrameReport| {
        assert!(report.buffers_summed <= bound, "{what}: {} buffers summed (bound {bound}, depth {depth})", report.buffers_summed);
        assert!(report.reduce_dispatches <= 2 * depth + 2, "{what}: {} reduce dispatches", report.reduce_dispatches);
    };
    let step = |s: &mut Scheduler, r: &Rig, what: &str| {
        let grab = s.render(&ctx).unwrap();
        check(&format!("{what} (interactive)"), &grab);
        let settle = s.settle(&ctx).unwrap();
        check(&format!("{what} (settle)"), &settle);
        eprintln!(
            "{what}: interactive {} buffers in {} reduces, settle {} in {} ({} nodes)",
            grab.buffers_summed, grab.reduce_dispatches, settle.buffers_summed, settle.reduce_dispatches, settle.nodes_summed
        );
        assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &c, r).unwrap()), "{what}: settled vs batch");
    };
    for (i, what) in [(17usize, "grab"), (640, "grab another"), (999, "grab the last")] {
        r.lights[i] = moved(&r.lights[i], 0.1);
        s.set_light(&ctx, i, r.lights[i].clone()).unwrap();
        step(&mut s, &r, what);
    }
    r.lights[300].mute = true;
    s.set_light(&ctx, 300, r.lights[300].clone()).unwrap();
    step(&mut s, &r, "mute");
    r.lights[512].solo = true;
    s.set_light(&ctx, 512, r.lights[512].clone()).unwrap();
    step(&mut s, &r, "solo");
    r.lights[512].solo = false;
    s.set_light(&ctx, 512, r.lights[512].clone()).unwrap();
    step(&mut s, &r, "unsolo");
    let extra = light(1000);
    r.lights.push(extra.clone());
    s.add_light(&ctx, extra).unwrap();
    step(&mut s, &r, "add");
    for i in [0usize, 444, 998] {
        r.lights.remove(i);
        s.remove_light(i).unwrap();
        step(&mut s, &r, &format!("remove light {i}"));
    }
}

fn small_cache(w: u32, h: u32) -> CacheData {
    let big = cache();
    let mut c = CacheData::blank(w, h);
    c.camera_position = big.camera_position;
    for y in 0..h {
        for x in 0..w {
            let (i, j) = ((y * w + x) as usize, (y * 3 * big.width + x * 4) as usize);
            for k in 0..3 {
                c.p[k][i] = big.p[k][j];
                c.n[k][i] = big.n[k][j];
                c.kd[k][i] = big.kd[k][j];
                c.ks[k][i] = big.ks[k][j];
                c.ke[k][i] = big.ke[k][j];
            }
            c.rough[i] = big.rough[j];
            c.a[i] = big.a[j];
            c.z[i] = big.z[j];
            c.ids[i] = big.ids[j];
        }
    }
    c
}

/// Seeded sequences of every kind of operation (edit the hot light, grab another, mute, solo,
/// add, remove, a new shadow mask, all with lights over the buffer budget): after every step
/// the interactive frame matches a fresh scheduler's within float reassociation, and the
/// settled frame (every few steps) equals it bit for bit.
#[test]
fn random_operation_sequences_match_a_fresh_render_after_every_step() {
    let ctx = common::context();
    let c = cache();
    let per_light = Scheduler::light_bytes(c.width, c.height);
    for seed in 1..=6u64 {
        let mut rng = common::Rng::new(seed * 7919);
        let mut r = rig(6 + (seed as usize * 5) % 14);
        let mut masks: Vec<Option<Vec<f32>>> = vec![None; r.lights.len()];
        // Odd seeds: room for 4 light buffers, the others folded.
        let budget = if seed % 2 == 1 { 4 * per_light } else { 1 << 30 };
        let mut s = Scheduler::with_budget(&ctx, &c, &r, budget).unwrap();
        let mut next_light = 100;
        let mut hot: Option<usize> = None;
        for k in 0..40 {
            let n = r.lights.len();
            let pick = (rng.next_u64() % n as u64) as usize;
            let what = match rng.next_u64() % 10 {
                0..=2 if hot.is_some() => {
                    let i = hot.unwrap();
                    r.lights[i] = moved(&r.lights[i], rng.range(-0.2, 0.2));
                    s.set_light(&ctx, i, r.lights[i].clone()).unwrap();
                    format!("edit hot light {i}")
                }
                0..=3 => {
                    r.lights[pick].intensity = rng.range(0.5, 6.0);
                    s.set_light(&ctx, pick, r.lights[pick].clone()).unwrap();
                    hot = Some(pick);
                    format!("grab light {pick}")
                }
                4 => {
                    r.lights[pick].mute = !r.lights[pick].mute;
                    s.set_light(&ctx, pick, r.lights[pick].clone()).unwrap();
                    format!("mute {pick}: {}", r.lights[pick].mute)
                }
                5 => {
                    r.lights[pick].solo = !r.lights[pick].solo;
                    s.set_light(&ctx, pick, r.lights[pick].clone()).unwrap();
                    format!("solo {pick}: {}", r.lights[pick].solo)
                }
                6 if n < 24 => {
                    r.lights.push(light(next_light));
                    next_light += 1;
                    masks.push(None);
                    s.add_light(&ctx, r.lights[n].clone()).unwrap();
                    format!("add light {n}")
                }
                7 if n > 2 => {
                    r.lights.remove(pick);
                    masks.remove(pick);
                    s.remove_light(pick).unwrap();
                    hot = hot.and_then(|h| match h.cmp(&pick) {
                        std::cmp::Ordering::Less => Some(h),
                        std::cmp::Ordering::Equal => None,
                        std::cmp::Ordering::Greater => Some(h - 1),
                    });
                    format!("remove light {pick}")
                }
                _ => {
                    let mask = (!rng.next_u64().is_multiple_of(3)).then(|| {
                        let cut = rng.range(0.0, 40.0);
                        (0..c.pixels()).map(|p| if ((p % 40) as f32) < cut { 1.0 } else { 0.25 }).collect::<Vec<f32>>()
                    });
                    s.set_shadow_mask(&ctx, pick, mask.as_deref()).unwrap();
                    masks[pick] = mask;
                    format!("shadow mask of {pick}")
                }
            };
            let fresh = {
                let mut f = Scheduler::new(&ctx, &c, &r).unwrap();
                for (i, m) in masks.iter().enumerate() {
                    if m.is_some() {
                        f.set_shadow_mask(&ctx, i, m.as_deref()).unwrap();
                    }
                }
                f.settle(&ctx).unwrap();
                f.read_frame(&ctx).unwrap()
            };
            s.render(&ctx).unwrap();
            let interactive = s.read_frame(&ctx).unwrap();
            // Sums of up to ~24 terms of magnitude <= ~10 in another order: 1e-5 relative is
            // about 100 ulp of headroom over the reassociation error.
            for (p, (a, b)) in interactive.iter().zip(&fresh).enumerate() {
                assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "seed {seed} step {k} ({what}): value {p} interactive {a} vs fresh {b}");
            }
            if k % 3 == 2 {
                s.settle(&ctx).unwrap();
                hot = None;
                assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&fresh), "seed {seed} step {k} ({what}): settled vs fresh");
            }
        }
    }
}

/// 5000 lights at 64x64: with a device allocation per buffer they would take over 35000 (each
/// light's contribution and six parameter buffers), past the 4096 that Vulkan guarantees
/// (`maxMemoryAllocationCount`); sub-allocated from 4 MiB blocks they take under a hundred, and the
/// frame is the batch render's. Each frame's scheduler says the device memory it holds.
#[test]
fn five_thousand_lights_at_64x64_stay_far_under_the_allocation_count() {
    let ctx = common::context();
    let c = cache_of(64, 64);
    let r = rig(5000);
    let before = ctx.memory();
    let mut s = Scheduler::new(&ctx, &c, &r).unwrap();
    let used = ctx.memory();
    let blocks = used.blocks - before.blocks;
    // 5000 contributions of 48 KiB and their small parameter buffers: about 300 MB, some 75
    // blocks of 4 MiB; a quarter more leaves room for the allocator's packing.
    let full_blocks = (used.allocated_bytes - before.allocated_bytes).div_ceil(4 << 20) as usize;
    assert!(blocks <= full_blocks * 5 / 4 + 4, "{blocks} device allocations for 5000 lights ({full_blocks} blocks' worth)");
    assert!(used.blocks < ctx.max_memory_allocations().min(4096) as usize);
    let bytes = s.device_bytes();
    assert!(bytes >= 5000 * Scheduler::light_bytes(64, 64), "the scheduler says it holds {bytes} bytes");
    assert!(used.allocated_bytes - before.allocated_bytes >= bytes, "the allocator has at least what the scheduler holds");
    // An edit and a settle on the sub-allocated buffers give the batch render's bits.
    let mut moved_rig = r.clone();
    moved_rig.lights[2500] = moved(&r.lights[2500], 0.3);
    s.set_light(&ctx, 2500, moved_rig.lights[2500].clone()).unwrap();
    s.render(&ctx).unwrap();
    s.settle(&ctx).unwrap();
    assert_eq!(bits(&s.read_frame(&ctx).unwrap()), bits(&render_batch(&ctx, &c, &moved_rig).unwrap()));
    drop(s);
    // Given back: what the allocator holds is what it held before (blocks may stay reserved).
    assert_eq!(ctx.memory().allocated_bytes, before.allocated_bytes);
}
