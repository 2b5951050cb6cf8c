//! Grabbing another light and settling, as the light count grows (issue 15): at 720x301, with
//! 10 and 1000 lights, the wall time of the first frame after editing a light that was not
//! being edited (the cold sum rebuilt around it, the light rendered) and of the settle after it
//! (the tree nodes over it summed again), each as a ratio to one edit of a rig of one simple
//! light measured in the same run, and the buffers each sums. Before the partial-sum tree both
//! summed every light's buffer (issue 15 measured 0.8-1.1 s for a grab with 1000 lights at
//! 360x150); that code path is gone. Before them, loading the rig (upload, pipelines, the first
//! whole-rig frame) and the whole rig rendered and summed again, with multi-light kernels
//! (lights of one specialization in batches, `gpu::LightBatch`) and with every light alone (the
//! path before them), both in units.
//!
//! Figures only: nothing here passes or fails on time.
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu;
use relit_compute::light::{CacheData, Rig};
use relit_compute::scheduler::{BuildOptions, Scheduler};
use relit_compute::Context;

use crate::{rig_of, simple, stats};

pub fn run(ctx: &Context, cache: &CacheData) {
    let reps = std::env::var("RELIT_BENCH_GRABS").ok().and_then(|v| v.parse().ok()).unwrap_or(20usize);
    let fmt = PixelFormat::SRGB8;
    // The unit: one edit of a simple light, the whole frame to RGBA8 in host memory.
    let one = Rig { light_groups: Vec::new(), lights: vec![simple(0)] };
    let mut s = Scheduler::new(ctx, cache, &one).expect("scheduler");
    let mut unit = Vec::new();
    for k in 0..reps + 5 {
        let mut l = one.lights[0].clone();
        l.position[0] += 0.01 * k as f32;
        let t = Instant::now();
        s.set_light(ctx, 0, l).expect("edit");
        s.render_pixels(ctx, 0.0, fmt).expect("frame");
        if k >= 5 {
            unit.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    drop(s);
    let unit = stats(unit).0;
    println!(
        "\n== grab another light, then settle, at {}x{} ==\none simple light edit (the unit): median {unit:.2} ms",
        cache.width, cache.height
    );
    let mut grab_10 = None;
    for n in [10usize, 1000] {
        let rig = rig_of(n);
        // Loading the rig (upload, pipelines, the first whole-rig frame) with every light
        // rendered alone (the path before multi-light kernels), then batched.
        let load_of = |batch| {
            let t = Instant::now();
            let options = BuildOptions { batch_size: Some(batch), ..Default::default() };
            let s = Scheduler::build(ctx, cache, &rig, options).expect("scheduler");
            (s, t.elapsed().as_secs_f64())
        };
        let (mut s, load_alone) = load_of(1);
        s.invalidate();
        let t = Instant::now();
        s.settle_pixels(ctx, 0.0, fmt).expect("whole rig");
        let whole_alone = t.elapsed().as_secs_f64() * 1e3;
        drop(s);
        let (mut s, load) = load_of(gpu::BATCH_CAPACITY);
        s.invalidate();
        let t = Instant::now();
        let (_, r) = s.settle_pixels(ctx, 0.0, fmt).expect("whole rig");
        let whole = t.elapsed().as_secs_f64() * 1e3;
        let gpu_ms = |ns: Option<u64>| ns.map_or(f64::NAN, |ns| ns as f64 / 1e6);
        println!(
            "{n:4} lights, the whole rig batched: GPU light kernels {:.1} ms, sums {:.1} ms",
            gpu_ms(r.gpu_ns_lights),
            gpu_ms(r.gpu_ns_reduce)
        );
        println!(
            "{n:4} lights: load {load:.2} s ({:.0} units; every light alone {load_alone:.2} s, {:.0} units: {:.2}x); \
             the whole rig again {whole:.1} ms in {} dispatches ({:.0} units; alone {whole_alone:.1} ms, {:.0} units: {:.2}x)",
            load * 1e3 / unit,
            load_alone * 1e3 / unit,
            load_alone / load,
            r.light_dispatches,
            whole / unit,
            whole_alone / unit,
            whole_alone / whole
        );
        let (mut grab, mut settle) = (Vec::new(), Vec::new());
        let (mut grab_sums, mut settle_sums) = (Vec::new(), Vec::new());
        for k in 0..reps {
            // A different light each time, spread over the rig.
            let i = (k * 7919 + 3) % n;
            let mut l = rig.lights[i].clone();
            l.intensity *= 1.0 + 0.01 * (k % 7) as f32;
            let t = Instant::now();
            s.set_light(ctx, i, l).expect("edit");
            let (_, r) = s.render_pixels(ctx, 0.0, fmt).expect("grab");
            grab.push(t.elapsed().as_secs_f64() * 1e3);
            grab_sums.push(r.buffers_summed as f64);
            let t = Instant::now();
            let (_, r) = s.settle_pixels(ctx, 0.0, fmt).expect("settle");
            settle.push(t.elapsed().as_secs_f64() * 1e3);
            settle_sums.push(r.buffers_summed as f64);
        }
        let (g, gp95, _, _) = stats(grab);
        let (st, sp95, _, _) = stats(settle);
        let both = g + st;
        let vs_10 = match grab_10 {
            None => {
                grab_10 = Some(both);
                String::new()
            }
            Some(ten) => format!("; grab + settle {:.2}x the same with 10 lights", both / ten),
        };
        println!(
            "{n:4} lights: grab median {g:.2} ms (p95 {gp95:.2}, {:.2} units, {:.0} buffers summed), \
             settle median {st:.2} ms (p95 {sp95:.2}, {:.2} units, {:.0} buffers){vs_10}",
            g / unit,
            stats(grab_sums).0,
            st / unit,
            stats(settle_sums).0,
        );
    }
}
