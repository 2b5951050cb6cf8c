//! The general kernel (light.comp, GENERAL): one pipeline per light type that takes the light's
//! components at run time, so a light switched to a component set whose own pipeline is not
//! compiled yet renders at once. It must give what the light's own pipeline gives; a live
//! scheduler renders with it during the drag and settles with the light's own, bit for bit as a
//! batch render.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use light_scenes as ls;
use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu::{self, GpuCache, GpuLight, LightDispatch};
use relit_compute::light::model::{Components, Linking, Shape};
use relit_compute::light::{reference, Light, LightType, Rig};
use relit_compute::scheduler::{render_batch, BuildOptions, Scheduler};
use relit_compute::Buffer;

/// Every component a type takes, each given its test value.
fn component(base: &Light, bit: u32) -> Light {
    let mut l = base.clone();
    match bit {
        Components::SHAPE => l.shape = Some(Shape { width: 0.5, height: 0.4, ..ls::round_shape() }),
        Components::ZRANGE => l.zrange = Some(ls::zrange(4.0, 0.5, 6.5, 0.5)),
        Components::FALLOFF => l.falloff = Some(ls::falloff(1.5, 5.0, 2.0)),
        Components::BARNDOORS => l.barndoors = Some(ls::barn_doors()),
        Components::COOKIE => l.cookie = Some(ls::test_image("slide", 32, 32)),
        Components::NOISE => l.noise = Some(ls::noise()),
        Components::BLOCKERS => l.blockers = ls::blockers(3.0),
        Components::SHADOW => l.shadow = Some(ls::shadow()),
        Components::LINKING => l.linking = Some(Linking::Exclude(vec![ls::ID_RIGHT])),
        _ => {}
    }
    l
}

/// `base` with exactly the components of `mask` (diffuse and specular by their multipliers).
fn with_mask(base: &Light, mask: u32) -> Light {
    let mut l = base.clone();
    for bit in (0..11).map(|b| 1u32 << b) {
        if mask & bit != 0 {
            l = component(&l, bit);
        }
    }
    l.diffuse = if mask & Components::DIFFUSE != 0 { 1.0 } else { 0.0 };
    l.specular = if mask & Components::SPECULAR != 0 { 1.0 } else { 0.0 };
    l
}

fn bases() -> [Light; 5] {
    [ls::spot(), ls::omni(), ls::distant(), ls::rect(), ls::dome()]
}

/// Every mask of a type's components: 2^k of them.
fn masks(kind: LightType) -> Vec<u32> {
    let allowed = relit_compute::light::params::allowed_components(kind);
    let bits: Vec<u32> = (0..11).map(|b| 1u32 << b).filter(|b| allowed & b != 0).collect();
    (0..1u32 << bits.len()).map(|m| bits.iter().enumerate().filter(|(k, _)| m & (1 << k) != 0).fold(0, |acc, (_, b)| acc | b)).collect()
}

fn render(ctx: &relit_compute::Context, cache: &GpuCache, light: &Light, mask: Option<&[f32]>, general: bool) -> Vec<f32> {
    let mut g = GpuLight::new(ctx, light, cache.camera_position()).unwrap();
    g.set_shadow_mask(ctx, mask).unwrap();
    let out = Buffer::zeroed::<f32>(ctx, 3 * cache.pixels()).unwrap();
    LightDispatch::with_kernel(ctx, cache, &g, &out, general).unwrap().run(ctx).unwrap();
    out.read::<f32>().unwrap()
}

/// The general kernel runs the arithmetic of the light's own pipeline on every path it takes, but
/// the driver compiles two different programs and may contract a multiply-add differently: one
/// rounding (2^-24 relative) in a few of a contribution's terms.
const BOUND: f32 = 1e-6;

fn relative(a: &[f32], b: &[f32]) -> f32 {
    let peak = a.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-20);
    a.iter().zip(b).fold(0.0f32, |m, (x, y)| m.max((x - y).abs() / peak))
}

/// Against the light's own pipeline: each type with no component, each component alone, each
/// left out of all the others, and all of them (the own pipelines compile one by one on lavapipe,
/// 0.1-0.3 s each, so not all 2^k masks here; the next test covers every mask).
#[test]
fn the_general_kernel_gives_what_the_light_s_own_pipeline_gives() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let shadow = ls::shadow_mask(cache.width, cache.height);
    let (mut cases, mut exact) = (0, 0);
    for base in bases() {
        let allowed = relit_compute::light::params::allowed_components(base.kind);
        let bits: Vec<u32> = (0..11).map(|b| 1u32 << b).filter(|b| allowed & b != 0).collect();
        let mut chosen = vec![0, allowed];
        chosen.extend(bits.iter().map(|b| b | Components::DIFFUSE));
        chosen.extend(bits.iter().map(|b| allowed & !b));
        chosen.sort();
        chosen.dedup();
        for mask in chosen {
            let l = with_mask(&base, mask);
            let own = render(&ctx, &gcache, &l, Some(&shadow), false);
            let general = render(&ctx, &gcache, &l, Some(&shadow), true);
            let worst = relative(&own, &general);
            assert!(worst <= BOUND, "{:?} mask {mask:#x}: the general kernel is {worst:e} of the peak from the light's own", base.kind);
            cases += 1;
            exact += usize::from(common::bits_equal(&own, &general));
        }
    }
    println!("{exact} of {cases} cases bit for bit");
    assert!(cases > 60);
}

/// Every component mask of every type, against the CPU reference at the tolerance the light
/// kernel's own tests use (compute/tests/lights.rs: float evaluation order and lavapipe's
/// transcendental functions), through one pipeline per type.
#[test]
fn the_general_kernel_renders_every_component_mask() {
    let ctx = common::context();
    let cache = ls::scene(16, 12, 3);
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let shadow = ls::shadow_mask(cache.width, cache.height);
    let mut total = 0;
    for base in bases() {
        for mask in masks(base.kind) {
            let l = with_mask(&base, mask);
            let general = render(&ctx, &gcache, &l, Some(&shadow), true);
            let cpu = reference::shade_light(&cache, &l, Some(&shadow));
            let cpu: Vec<f32> = cpu.iter().flatten().copied().collect();
            let peak = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            for (k, (g, c)) in general.iter().zip(&cpu).enumerate() {
                // 2e-3 relative + 1e-3 of the peak: lights.rs's tolerance for every component
                // together (noise and GGX evaluated in another order, lavapipe's atan / pow).
                assert!(
                    (g - c).abs() <= 2e-3 * c.abs() + 1e-3 * peak,
                    "{:?} mask {mask:#x} value {k}: general {g}, reference {c}",
                    base.kind
                );
            }
            total += 1;
        }
    }
    // spot 2^11 + omni 2^8 + distant 2^10 + rect 2^7 + dome 2^3 masks.
    assert_eq!(total, 2048 + 256 + 1024 + 128 + 8);
}

fn rig(n: usize) -> Rig {
    let lights = (0..n)
        .map(|i| {
            let mut l = ls::light(LightType::Spot, [1.5 * (i as f32).cos(), 1.0 + 0.2 * i as f32, 4.0], [0.0, 0.0, 0.0]);
            l.name = format!("spot{i}");
            l
        })
        .collect();
    Rig { light_groups: Vec::new(), lights }
}

#[test]
fn a_component_switched_on_during_a_live_drag_renders_at_once_and_settles_exactly() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let mut r = rig(5);
    for budget in [None, Some(1e-3)] {
        // With the budget, every drag frame a preview at 1/4 (the factor the budget would choose
        // depends on this machine's timings).
        let options = BuildOptions { live: true, frame_budget_ms: budget, preview_factor: budget.map(|_| 4), ..Default::default() };
        let mut s = Scheduler::build(&ctx, &cache, &r, options).unwrap();
        r.lights[2].position[0] += 0.1;
        s.set_light(&ctx, 2, r.lights[2].clone()).unwrap();
        s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        // Noise and barn doors with a shape of its own: a component set no pipeline has yet.
        r.lights[2].noise = Some(ls::noise());
        r.lights[2].barndoors = Some(ls::barn_doors());
        r.lights[2].shape = Some(Shape { width: 0.61, ..ls::square_shape() });
        assert!(
            !gpu::is_warm(&ctx, &r.lights[2], cache.has_fragments(), budget.is_some()),
            "the test needs a component set not compiled yet"
        );
        let before = ctx.cached_pipelines();
        s.set_light(&ctx, 2, r.lights[2].clone()).unwrap();
        assert_eq!(ctx.cached_pipelines(), before, "the edit compiled nothing");
        let (_, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.general, 1, "the edit rendered with the general kernel");
        assert_eq!(report.reduced.is_some(), budget.is_some());
        // The settle compiles the light's own pipeline and renders with it: the batch render's bits.
        let (_, report) = s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.general, 0);
        assert!(gpu::is_warm(&ctx, &r.lights[2], cache.has_fragments(), budget.is_some()));
        let batch = render_batch(&ctx, &cache, &r).unwrap();
        let frame = s.read_frame(&ctx).unwrap();
        assert!(common::bits_equal(&frame, &batch), "settled frame (budget {budget:?}) equals the batch render");
        // The next edit of that light uses its own pipeline.
        r.lights[2].position[0] += 0.1;
        s.set_light(&ctx, 2, r.lights[2].clone()).unwrap();
        let (_, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        assert_eq!(report.general, 0);
        // A new set for the next round.
        r.lights[2].noise = None;
        r.lights[2].cookie = Some(ls::test_image("slide", 16, 16));
    }
}

#[test]
fn without_live_an_edit_compiles_the_light_s_own_pipeline() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let mut r = rig(3);
    let mut s = Scheduler::new(&ctx, &cache, &r).unwrap();
    r.lights[1].blockers = ls::blockers(3.0);
    r.lights[1].zrange = Some(ls::zrange(4.0, 0.5, 6.5, 0.5));
    s.set_light(&ctx, 1, r.lights[1].clone()).unwrap();
    assert!(gpu::is_warm(&ctx, &r.lights[1], cache.has_fragments(), false));
    let (_, report) = s.render_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!(report.general, 0);
}
