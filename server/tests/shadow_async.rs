//! Asynchronous shadows during a scripted drag (issue: "no settled frame ever shows a shadow
//! computed for an older light position, and the final frame equals the batch render").
use std::sync::Arc;
use std::time::Duration;

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::{Shadow, Shape};
use relit_compute::light::{CacheData, Light, LightType, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::{Context, DeviceSelector};
use relit_engine::{BakeOptions, Cache, Scene, ShadowTracer};
use relit_server::session::{Session, ShadowState, StalePolicy};
use relit_server::shadows;

fn cache_data(cache: &Cache) -> CacheData {
    let p = |n: &str| cache.plane(n).unwrap().to_vec();
    CacheData {
        width: cache.width(),
        height: cache.height(),
        camera_position: cache.header().camera_position,
        p: [p("P.X"), p("P.Y"), p("P.Z")],
        n: [p("N.X"), p("N.Y"), p("N.Z")],
        kd: [p("Kd.R"), p("Kd.G"), p("Kd.B")],
        ks: [p("Ks.R"), p("Ks.G"), p("Ks.B")],
        kr: [p("Kr.R"), p("Kr.G"), p("Kr.B")],
        ke: [p("Ke.R"), p("Ke.G"), p("Ke.B")],
        rough: p("rough"),
        ao: p("ao"),
        a: p("A"),
        z: p("Z"),
        ids: cache.ids().to_vec(),
    }
}

fn key_at(x: f32) -> Light {
    let mut l = Light::new("key", LightType::Spot, [x, 3.5, 2.5]);
    l.aim = [0.0, 0.6, -1.0];
    l.intensity = 25.0;
    l.shape = Some(Shape { width: 0.9, height: 0.9, ..Shape::default() });
    l.shadow = Some(Shadow::default());
    l
}

fn rect_fill() -> Light {
    let mut l = Light::new("fill", LightType::Rect, [-2.0, 2.5, 2.0]);
    l.aim = [0.0, 0.5, -1.0];
    l.area_size = [1.0, 0.8];
    l.intensity = 6.0;
    l.shadow = Some(Shadow::default()); // soft: 64 samples over the rect, refined in passes
    l
}

/// A second spot that shares the key's shadow (Barzel's shared shadows).
fn kicker() -> Light {
    let mut l = Light::new("kicker", LightType::Spot, [1.0, 3.0, 3.0]);
    l.aim = [0.0, 0.5, -1.0];
    l.intensity = 8.0;
    l.shadow = Some(Shadow { from: Some("key".into()), ..Shadow::default() });
    l
}

/// The batch render: every shadow computed at once for the final rig, then one settled frame.
fn batch(ctx: &Context, data: &CacheData, cache: &Cache, tracer: &ShadowTracer, rig: &Rig) -> Vec<u8> {
    let mut s = Scheduler::new(ctx, data, rig).unwrap();
    let (masks, _) = shadows::masks(tracer, cache, rig).unwrap();
    for (i, m) in masks.iter().enumerate() {
        if let Some(m) = m {
            s.set_shadow_mask(ctx, i, Some(m)).unwrap();
        }
    }
    s.settle_pixels(ctx, 0.0, PixelFormat::Rgba8 { srgb: true }).unwrap().0
}

#[test]
fn a_drag_never_shows_an_old_shadow_as_current_and_ends_at_the_batch_render() {
    let ctx = Context::new(DeviceSelector::from_env()).unwrap();
    let scene = Scene::load("demo").unwrap();
    let (cache, _) = scene.bake(&BakeOptions { width: 96, height: 40, ao_samples: 0, ..Default::default() }, None).unwrap();
    let data = cache_data(&cache);
    let tracer = Arc::new(ShadowTracer::new(&scene).unwrap());
    let cache = Arc::new(cache);
    let rig = Rig { lights: vec![key_at(2.0), rect_fill(), kicker()] };
    let mut session =
        Session::new(&ctx, &data, cache.clone(), &rig, Some(tracer.clone()), StalePolicy::KeepLast).unwrap();
    assert!(session.wait_for_shadows(&ctx, Duration::from_secs(60)).unwrap());
    let fmt = PixelFormat::Rgba8 { srgb: true };
    let first = session.frame(&ctx, 0.0, fmt).unwrap();
    assert!(matches!(first.shadows[0], ShadowState::Exact { samples: 1 }));
    assert!(matches!(first.shadows[1], ShadowState::Exact { samples: 64 }));

    // The drag: one edit per frame, never waiting for shadows.
    let mut current = rig.clone();
    let mut stale_frames = 0;
    for k in 1..=12 {
        let key = key_at(2.0 - 0.25 * k as f32);
        current.lights[0] = key.clone();
        session.set_light(&ctx, 0, key).unwrap();
        let f = session.frame(&ctx, 0.0, fmt).unwrap();
        // The key's shadow is either for this position or reported stale: a shadow computed for
        // an older position is never reported exact or refining.
        match f.shadows[0] {
            ShadowState::Exact { .. } | ShadowState::Refining { .. } => {
                assert_eq!(f.shown_generations[0], f.wanted_generations[0], "frame {k} shows an old shadow as current");
            }
            ShadowState::Stale => stale_frames += 1,
            ShadowState::Off => panic!("the key has a shadow"),
        }
        assert!(!f.report.settled, "a frame right after an edit is interactive");
        // The kicker shares the key's shadow: always in the key's state.
        assert_eq!(f.shadows[2], f.shadows[0], "frame {k}");
        // The fill did not move: its shadow stays exact throughout.
        assert!(matches!(f.shadows[1], ShadowState::Exact { samples: 64 }), "frame {k}: {:?}", f.shadows[1]);
    }
    assert!(stale_frames > 0, "with no wait, some frames must come back before the new shadow");

    assert!(session.wait_for_shadows(&ctx, Duration::from_secs(60)).unwrap());
    let last = session.frame(&ctx, 0.0, fmt).unwrap();
    assert!(matches!(last.shadows[0], ShadowState::Exact { .. }));
    // Nothing edited since and every shadow exact: the next frame is settled, and equals a
    // batch render of the final rig bit for bit.
    let settled = session.frame(&ctx, 0.0, fmt).unwrap();
    assert!(settled.report.settled);
    assert_eq!(settled.pixels, batch(&ctx, &data, &cache, &tracer, &current));
}

#[test]
fn clear_policy_shows_no_shadow_until_the_first_pass() {
    let ctx = Context::new(DeviceSelector::from_env()).unwrap();
    let scene = Scene::load("demo").unwrap();
    let (cache, _) = scene.bake(&BakeOptions { width: 64, height: 27, ao_samples: 0, ..Default::default() }, None).unwrap();
    let data = cache_data(&cache);
    let tracer = Arc::new(ShadowTracer::new(&scene).unwrap());
    let rig = Rig { lights: vec![key_at(2.0)] };
    let mut session = Session::new(&ctx, &data, Arc::new(cache), &rig, Some(tracer), StalePolicy::Clear).unwrap();
    assert!(session.wait_for_shadows(&ctx, Duration::from_secs(60)).unwrap());
    let fmt = PixelFormat::Rgba8 { srgb: true };
    let with_shadow = session.frame(&ctx, 0.0, fmt).unwrap();
    // Move the key and immediately render: under Clear the frame has no key shadow at all,
    // which is the same as rendering the moved light unshadowed.
    session.set_light(&ctx, 0, key_at(1.0)).unwrap();
    let f = session.frame(&ctx, 0.0, fmt).unwrap();
    if f.shadows[0] == ShadowState::Stale {
        assert_eq!(f.shown_generations[0], None);
        let mut unshadowed = Scheduler::new(&ctx, &data, &Rig { lights: vec![key_at(1.0)] }).unwrap();
        let (px, _) = unshadowed.settle_pixels(&ctx, 0.0, fmt).unwrap();
        assert_eq!(f.pixels, px);
    }
    assert_ne!(with_shadow.pixels, f.pixels);
}
