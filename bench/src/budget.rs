//! A drag under a frame budget (issue 15, item 3): at 720x301 and 1920x1080, one light of a
//! 10-light rig dragged for `RELIT_BENCH_DRAGS` edits (default 30), each edit to the RGBA8 frame
//! in host memory, without a budget (every frame full resolution, the old path) and with
//! `--frame-budget-ms 33` (the default on a CPU device): median and p95 wall time, the factors
//! the budget chose, and how long the full-quality frame takes after the light rests (the
//! service pushes it 50 ms after the last edit: that, plus the settle measured here). Then a
//! component switched on during the drag (noise, then a cookie with barn doors): the worst edit
//! against the budget (a new component set compiles its pipeline on that edit).
//!
//! Each figure sits beside one simple light's edit at the same size, measured in the same run.
//! Figures only: nothing here passes or fails on time.
use std::collections::BTreeMap;
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::{BarnDoors, Image, Noise};
use relit_compute::light::{CacheData, Light, Rig};
use relit_compute::scheduler::{BuildOptions, Scheduler};
use relit_compute::Context;

use crate::{average, rig_of, simple, stats};

const BUDGET_MS: f64 = 33.0;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Edits of light `index` moved a little each time: wall ms per frame and the factors used.
fn drag(ctx: &Context, s: &mut Scheduler, index: usize, light: &Light, edits: usize) -> (Vec<f64>, BTreeMap<u32, usize>) {
    let mut times = Vec::new();
    let mut factors = BTreeMap::new();
    for k in 0..edits {
        let mut l = light.clone();
        l.position[0] += 0.02 * k as f32;
        let t = Instant::now();
        s.set_light(ctx, index, l).expect("edit");
        let (_, r) = s.render_pixels(ctx, 0.0, PixelFormat::SRGB8).expect("frame");
        times.push(ms(t));
        *factors.entry(r.reduced.map_or(1, |r| r.factor)).or_insert(0) += 1;
        // Frames rendered with the general kernel: key 0.
        if r.general > 0 {
            *factors.entry(0).or_insert(0) += 1;
        }
    }
    (times, factors)
}

fn factors_text(f: &BTreeMap<u32, usize>) -> String {
    f.iter()
        .map(|(k, n)| match k {
            0 => format!("{n} with the general kernel"),
            1 => format!("{n} full"),
            k => format!("{n} at 1/{k}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn run(ctx: &Context, cache: &CacheData) {
    let edits = std::env::var("RELIT_BENCH_DRAGS").ok().and_then(|v| v.parse().ok()).unwrap_or(30usize);
    let fmt = PixelFormat::SRGB8;
    println!("\n== a drag under a {BUDGET_MS} ms frame budget at {}x{} ==", cache.width, cache.height);
    // The unit: one simple light's edit, no budget.
    let one = Rig { light_groups: Vec::new(), lights: vec![simple(0)] };
    let mut s = Scheduler::new(ctx, cache, &one).expect("scheduler");
    let (unit, _) = drag(ctx, &mut s, 0, &one.lights[0], edits.max(10));
    let unit = stats(unit).0;
    drop(s);
    println!("one simple light edit, no budget (the unit): median {unit:.1} ms");

    let rig = rig_of(10);
    // Light 1 is an average spot (shape, z range, falloff, barn doors).
    let key = average(1);
    // Live, as the service's sessions are (a new component set renders with the general kernel).
    let build = |budget: Option<f64>| {
        Scheduler::build(ctx, cache, &rig, BuildOptions { frame_budget_ms: budget, live: true, ..Default::default() }).expect("scheduler")
    };
    for budget in [None, Some(BUDGET_MS)] {
        let mut s = build(budget);
        let (times, factors) = drag(ctx, &mut s, 1, &key, edits);
        let t = Instant::now();
        s.settle_pixels(ctx, 0.0, fmt).expect("settle");
        let settle = ms(t);
        let (p50, p95, _, max) = stats(times);
        let label = budget.map_or("no budget (full resolution)".to_string(), |b| format!("--frame-budget-ms {b}"));
        println!(
            "drag an average spot, {label}: median {p50:.1} ms ({:.2} units), p95 {p95:.1} ms, max {max:.1} ms; frames: {}{}; \
             full quality after rest: settle {settle:.1} ms, pushed {:.1} ms after the last edit",
            p50 / unit,
            factors_text(&factors),
            s.preview_pass_ms().map_or(String::new(), |p| format!(" (upsample pass {p:.1} ms)")),
            50.0 + settle
        );
    }

    // Components switched on mid-drag, with the budget.
    let mut s = build(Some(BUDGET_MS));
    let (warm, _) = drag(ctx, &mut s, 1, &key, 5);
    let mut noisy = key.clone();
    noisy.noise = Some(Noise { noiseamp: 0.5, ..Noise::default() });
    let mut cookie = noisy.clone();
    let rgb = (0..64 * 64).flat_map(|i| [(((i % 64) / 8 + (i / 64) / 8) % 2) as f32; 3]).collect();
    cookie.cookie = Some(Image { source: "checker".into(), width: 64, height: 64, rgb });
    cookie.barndoors = Some(BarnDoors { left: 0.2, right: 0.25, top: 0.2, bottom: 0.15, softness: 0.05 });
    let (a, fa) = drag(ctx, &mut s, 1, &noisy, edits / 2);
    let (b, fb) = drag(ctx, &mut s, 1, &cookie, edits / 2);
    let worst = |v: &[f64]| v.iter().cloned().fold(0.0f64, f64::max);
    println!(
        "switching components on during the drag (budget {BUDGET_MS} ms; before the switch median {:.1} ms): \
         + noise: first edit {:.1} ms ({:.1}x the budget), then median {:.1} ms ({}); \
         + cookie and barn doors: first edit {:.1} ms ({:.1}x), then median {:.1} ms ({}); worst edit {:.1}x the budget",
        stats(warm).0,
        a[0],
        a[0] / BUDGET_MS,
        stats(a[1..].to_vec()).0,
        factors_text(&fa),
        b[0],
        b[0] / BUDGET_MS,
        stats(b[1..].to_vec()).0,
        factors_text(&fb),
        worst(&a).max(worst(&b)) / BUDGET_MS
    );
}
