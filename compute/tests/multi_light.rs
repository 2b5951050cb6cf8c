//! Multi-light kernels (light.comp MULTI, `LightBatch`): several lights of one specialization in
//! one dispatch, each into its own output. Each output must hold the bits its light's own
//! dispatch writes, whatever its neighbours in the batch are, and a scheduler that batches its
//! whole-rig frames must give the frames it gives without batching.
mod common;
#[path = "common/light_scenes.rs"]
mod light_scenes;

use light_scenes as ls;
use relit_compute::frame::PixelFormat;
use relit_compute::light::gpu::{self, GpuCache, GpuLight, LightBatch, LightDispatch, BATCH_CAPACITY};
use relit_compute::light::model::{Components, Linking, Shape};
use relit_compute::light::{Light, LightType, Rig};
use relit_compute::scheduler::{self, render_batch, BuildOptions, Scheduler};
use relit_compute::{Buffer, Error};

/// Light `k` of a batch of `kind` with `components` (a [`Components`] mask): the same
/// specialization for every k, with parameters (position, colour, blockers, linked ids, shadow
/// mask or none) that differ from light to light, so a batch that mixed up its lights' data
/// would show.
fn variant(kind: LightType, components: u32, k: usize) -> Light {
    let base = match kind {
        LightType::Spot => ls::spot(),
        LightType::Omni => ls::omni(),
        LightType::Distant => ls::distant(),
        _ => ls::rect(),
    };
    let mut l = base.clone();
    let f = k as f32;
    l.name = format!("{kind:?}{k}");
    l.position = [base.position[0] + 0.3 * f, base.position[1] - 0.1 * f, base.position[2] + 0.05 * f];
    l.intensity = base.intensity * (1.0 + 0.25 * f);
    l.color = [1.0, 1.0 - 0.05 * f, 0.6 + 0.05 * f];
    let on = |c: u32| components & c != 0;
    if on(Components::SHAPE) {
        l.shape = Some(Shape { width: 0.4 + 0.05 * f, height: 0.35, ..ls::round_shape() });
    }
    if on(Components::ZRANGE) {
        l.zrange = Some(ls::zrange(3.0 + 0.2 * f, 0.5, 6.5, 0.5));
    }
    if on(Components::FALLOFF) {
        // Exponents 0-3 take exact products in the kernel, others pow(): both kinds here.
        l.falloff = Some(ls::falloff([2.0, 1.5, 1.0, 3.0, 0.5][k % 5], 5.0, 1.0 + (k % 3) as f32));
    }
    if on(Components::BARNDOORS) {
        l.barndoors = Some(ls::barn_doors());
    }
    if on(Components::NOISE) {
        let mut n = ls::noise();
        n.noiseoffset = [0.1 * f, -0.2 * f];
        l.noise = Some(n);
    }
    if on(Components::BLOCKERS) {
        // 1 to 3 blockers: the lights' blockers lie at different places in the batch's buffer.
        l.blockers = ls::blockers(3.0 - 0.1 * f).into_iter().take(1 + k % 3).collect();
    }
    if on(Components::SHADOW) {
        l.shadow = Some(ls::shadow());
    }
    if on(Components::LINKING) {
        l.linking =
            Some(if k.is_multiple_of(2) { Linking::Exclude(vec![ls::ID_RIGHT]) } else { Linking::Include(vec![ls::ID_RIGHT, 1, 7]) });
    }
    l.diffuse = if on(Components::DIFFUSE) { 1.0 - 0.1 * f } else { 0.0 };
    l.specular = if on(Components::SPECULAR) { 1.0 } else { 0.0 };
    l
}

/// The component sets tried for each type: none but diffuse, each alone with diffuse and
/// specular, and every batchable one together.
fn masks(kind: LightType) -> Vec<u32> {
    let allowed = relit_compute::light::params::allowed_components(kind) & !Components::COOKIE;
    let lit = Components::DIFFUSE | Components::SPECULAR;
    let mut m = vec![Components::DIFFUSE, allowed];
    m.extend((0..11).map(|b| 1u32 << b).filter(|b| allowed & b != 0).map(|b| b | lit));
    m.sort();
    m.dedup();
    m
}

/// Each light's output from its own dispatch.
fn each_alone(ctx: &relit_compute::Context, cache: &GpuCache, lights: &[GpuLight]) -> Vec<Vec<f32>> {
    lights
        .iter()
        .map(|g| {
            let out = gpu::output_buffer(ctx, cache).unwrap();
            LightDispatch::new(ctx, cache, g, &out).unwrap().run(ctx).unwrap();
            out.read::<f32>().unwrap()
        })
        .collect()
}

#[test]
fn each_light_of_a_batch_gets_the_bits_of_its_own_dispatch() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let shadow = ls::shadow_mask(cache.width, cache.height);
    let other: Vec<f32> = shadow.iter().map(|v| 1.0 - 0.5 * v).collect();
    let mut cases = 0;
    for kind in [LightType::Spot, LightType::Omni, LightType::Distant, LightType::Rect] {
        for mask in masks(kind) {
            let lights: Vec<GpuLight> = (0..BATCH_CAPACITY)
                .map(|k| {
                    let mut g = GpuLight::new(&ctx, &variant(kind, mask, k), gcache.camera_position()).unwrap();
                    // Two masks and none: light k reads its own (or renders unoccluded).
                    let m = [Some(shadow.as_slice()), Some(other.as_slice()), None][k % 3];
                    g.set_shadow_mask(&ctx, m).unwrap();
                    g
                })
                .collect();
            let alone = each_alone(&ctx, &gcache, &lights);
            let peak = alone.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(peak > 0.0, "{kind:?} {mask:#x}: the lights light something");
            // Every batch size, and the first light of a batch in different places.
            for n in [1, 2, 3, 5, BATCH_CAPACITY] {
                let first = (BATCH_CAPACITY - n) / 2;
                let batch: Vec<&GpuLight> = lights[first..first + n].iter().collect();
                let outs: Vec<Buffer> = (0..n).map(|_| gpu::output_buffer(&ctx, &gcache).unwrap()).collect();
                let out_refs: Vec<&Buffer> = outs.iter().collect();
                LightBatch::new(&ctx, &gcache, &batch, &out_refs).unwrap().run(&ctx).unwrap();
                for (k, out) in outs.iter().enumerate() {
                    let got = out.read::<f32>().unwrap();
                    assert!(
                        common::bits_equal(&got, &alone[first + k]),
                        "{kind:?} components {mask:#x}: light {} as light {k} of a batch of {n} differs from its own dispatch",
                        first + k
                    );
                }
                cases += 1;
            }
        }
    }
    assert!(cases > 100, "{cases} batches compared");
}

/// A summing batch (light.comp MULTI = 2) writes each run's sum, and nothing of a light that
/// does not end a run: the sum of the run's lights' own dispatches, added in order from the
/// first (the f32 additions a reduce step makes; the host's IEEE adds give the same bits), for
/// every type, component set and several ways of cutting a batch into runs.
#[test]
fn a_summing_batch_writes_each_runs_sum_in_the_reduce_steps_order() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let shadow = ls::shadow_mask(cache.width, cache.height);
    let mut cases = 0;
    for kind in [LightType::Spot, LightType::Omni, LightType::Distant, LightType::Rect] {
        for mask in [Components::DIFFUSE, *masks(kind).last().unwrap()] {
            let lights: Vec<GpuLight> = (0..BATCH_CAPACITY)
                .map(|k| {
                    let mut g = GpuLight::new(&ctx, &variant(kind, mask, k), gcache.camera_position()).unwrap();
                    g.set_shadow_mask(&ctx, (k % 2 == 0).then_some(shadow.as_slice())).unwrap();
                    g
                })
                .collect();
            let alone = each_alone(&ctx, &gcache, &lights);
            for runs in [vec![BATCH_CAPACITY], vec![3, 1, 4], vec![2, 2, 2, 2], vec![1, 6]] {
                let n: usize = runs.iter().sum();
                let batch: Vec<&GpuLight> = lights[..n].iter().collect();
                // Outputs start as NaN: a run's output holds its sum and nothing else wrote it.
                let outs: Vec<Buffer> = runs.iter().map(|_| Buffer::from_slice(&ctx, &vec![f32::NAN; alone[0].len()]).unwrap()).collect();
                let out_refs: Vec<&Buffer> = outs.iter().collect();
                LightBatch::summing(&ctx, &gcache, &batch, &runs, &out_refs).unwrap().run(&ctx).unwrap();
                let mut first = 0;
                for (r, &len) in runs.iter().enumerate() {
                    let mut want = alone[first].clone();
                    for other in &alone[first + 1..first + len] {
                        for (w, v) in want.iter_mut().zip(other) {
                            *w += *v;
                        }
                    }
                    let got = outs[r].read::<f32>().unwrap();
                    assert!(common::bits_equal(&got, &want), "{kind:?} {mask:#x}: run {r} of {runs:?} is not the sum of its lights");
                    first += len;
                    cases += 1;
                }
            }
        }
    }
    assert!(cases > 50, "{cases} runs compared");
    // Runs must cover the lights, one output each.
    let l = GpuLight::new(&ctx, &variant(LightType::Omni, Components::DIFFUSE, 0), gcache.camera_position()).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    for (runs, outs) in [(vec![2], vec![&out]), (vec![1, 0], vec![&out, &out]), (vec![1], vec![])] {
        let r = LightBatch::summing(&ctx, &gcache, &[&l], &runs, &outs);
        assert!(matches!(r, Err(Error::InvalidBatch(_))), "runs {runs:?} with {} outputs over 1 light", outs.len());
    }
}

/// A random tree batch program over `n` lights (light.comp MULTI = 3): after each push, a
/// random number of additions that keeps the stack within TREE_STACK values, the last light
/// adding down to one value. `start`: the stack begins with one value.
fn random_program(rng: &mut common::Rng, n: usize, start: bool) -> Vec<u32> {
    let mut depth = usize::from(start);
    (0..n)
        .map(|k| {
            depth += 1;
            let adds = if k + 1 == n {
                depth - 1
            } else {
                // Most of the time nothing or one addition (deep stacks), sometimes all of them.
                let most = depth - 1;
                let pick = (rng.next_u64() % 4) as usize;
                let adds = match pick {
                    0 | 1 => 0,
                    2 => most.min(1),
                    _ => most,
                };
                if depth - adds >= gpu::TREE_STACK {
                    depth - gpu::TREE_STACK + 1
                } else {
                    adds
                }
            };
            depth -= adds;
            adds as u32
        })
        .collect()
}

/// The host's run of a tree program over the lights' own outputs: the same stack machine with
/// IEEE f32 additions (what a reduce step over the children's buffers gives, bit for bit).
fn run_program(values: &[&[f32]], adds: &[u32], start: Option<&[f32]>) -> (Vec<f32>, usize) {
    let mut stack: Vec<Vec<f32>> = start.map(|s| vec![s.to_vec()]).unwrap_or_default();
    let mut deepest = stack.len();
    for (v, &a) in values.iter().zip(adds) {
        stack.push(v.to_vec());
        deepest = deepest.max(stack.len());
        for _ in 0..a {
            let top = stack.pop().unwrap();
            let below = stack.last_mut().unwrap();
            for (b, t) in below.iter_mut().zip(&top) {
                *b += *t;
            }
        }
    }
    assert_eq!(stack.len(), 1, "a valid program leaves one value");
    (stack.pop().unwrap(), deepest)
}

/// A tree batch (light.comp MULTI = 3) writes the sum of a subtree, each node's items added in
/// order, for every type, a plain and a full component set, flat and nested programs up to
/// the stack's depth and past a batch's worth of lights, with and without a start; and refuses
/// a program that is not one.
#[test]
fn a_tree_batch_sums_its_subtree_in_the_reduce_steps_order() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let mut rng = common::Rng::new(15);
    let (mut cases, mut deepest) = (0, 0);
    // A front-only cache and a fragment cache (a tree batch shades every slot).
    for cache in [cache.clone(), common::with_fragments(&cache)] {
        let gcache = GpuCache::upload(&ctx, &cache).unwrap();
        let ke = gcache.ke().read::<f32>().unwrap();
        for kind in [LightType::Spot, LightType::Omni, LightType::Distant, LightType::Rect] {
            for mask in [Components::DIFFUSE, *masks(kind).last().unwrap()] {
                let lights: Vec<GpuLight> = (0..40)
                    .map(|k| {
                        let l = variant(kind, mask, k % BATCH_CAPACITY);
                        let l = Light { intensity: l.intensity * (1.0 + 0.01 * k as f32), ..l };
                        GpuLight::new(&ctx, &l, gcache.camera_position()).unwrap()
                    })
                    .collect();
                let alone = each_alone(&ctx, &gcache, &lights);
                let flat: Vec<u32> = (0..BATCH_CAPACITY).map(|k| u32::from(k > 0)).collect();
                let programs = [
                    (flat, false),
                    (vec![1; BATCH_CAPACITY], true),
                    (random_program(&mut rng, 12, false), false),
                    (random_program(&mut rng, 40, true), true),
                    (random_program(&mut rng, 1, false), false),
                ];
                for (adds, with_start) in programs {
                    let n = adds.len();
                    let batch: Vec<&GpuLight> = lights[..n].iter().collect();
                    let values: Vec<&[f32]> = alone[..n].iter().map(Vec::as_slice).collect();
                    let (want, depth) = run_program(&values, &adds, with_start.then_some(ke.as_slice()));
                    deepest = deepest.max(depth);
                    let out = Buffer::from_slice(&ctx, &vec![f32::NAN; alone[0].len()]).unwrap();
                    LightBatch::tree(&ctx, &gcache, &batch, &adds, with_start.then(|| gcache.ke()), &out).unwrap().run(&ctx).unwrap();
                    let got = out.read::<f32>().unwrap();
                    let fragments = gcache.has_fragments();
                    assert!(
                        common::bits_equal(&got, &want),
                        "{kind:?} {mask:#x}: program {adds:?} (start: {with_start}, fragments: {fragments})"
                    );
                    cases += 1;
                }
            }
        }
    }
    assert!(cases >= 80 && deepest >= gpu::TREE_STACK - 1, "{cases} programs, the deepest {deepest} values");
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();

    let l = GpuLight::new(&ctx, &variant(LightType::Omni, Components::DIFFUSE, 0), gcache.camera_position()).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let short = Buffer::zeroed::<f32>(&ctx, 3).unwrap();
    let many = vec![&l; gpu::TREE_CAPACITY + 1];
    // (what, lights, additions, start, what the error says)
    type Case<'a> = (&'a str, Vec<&'a GpuLight>, Vec<u32>, Option<&'a Buffer>, &'a str);
    let mut masked =
        GpuLight::new(&ctx, &variant(LightType::Omni, Components::DIFFUSE | Components::SHADOW, 0), gcache.camera_position()).unwrap();
    masked.set_shadow_mask(&ctx, Some(&ls::shadow_mask(cache.width, cache.height))).unwrap();
    let cases: [Case; 7] = [
        ("too many lights", many.clone(), (0..many.len()).map(|k| u32::from(k > 0)).collect(), None, "129 lights"),
        ("a full stack", vec![&l; gpu::TREE_STACK + 1], vec![0; gpu::TREE_STACK + 1], None, "full stack"),
        ("an addition without two values", vec![&l], vec![1], None, "adds 1 times with 1 values"),
        ("two values left", vec![&l, &l], vec![0, 0], None, "leaves 2 values"),
        ("counts for another program", vec![&l, &l], vec![0], None, "2 lights and 1 addition counts"),
        ("a short start", vec![&l], vec![1], Some(&short), "tree batch start"),
        ("a shadow mask", vec![&masked], vec![0], None, "shadow mask in one"),
    ];
    for (what, lights, adds, start, says) in cases {
        match LightBatch::tree(&ctx, &gcache, &lights, &adds, start, &out) {
            Err(e @ (Error::InvalidBatch(_) | Error::ImageSize { .. })) => assert!(e.to_string().contains(says), "{what}: {e}"),
            Err(e) => panic!("{what}: unexpected error {e}"),
            Ok(_) => panic!("{what}: accepted"),
        }
    }
}

/// A scheduler whose lights have no buffers of their own (a budget of 0, as a sequence with a
/// cache per frame uses) sums the nodes over them in the batches that render them, and its
/// frames keep the batch render's bits: the whole rig, after an edit, after a mute.
#[test]
fn lights_without_buffers_are_summed_by_their_batches_and_change_no_bit() {
    let ctx = common::context();
    let cache = ls::test_cache();
    // More than BATCH_AFTER omni lights (their summing pipeline pays at once) and a spot near
    // the end: nodes of omni lights only, several to a batch, and one that mixes the two
    // (summed by a reduce step).
    let lights: Vec<Light> = (0..scheduler::BATCH_AFTER + 6)
        .map(|i| {
            let kind = if i == scheduler::BATCH_AFTER + 2 { LightType::Spot } else { LightType::Omni };
            let l = variant(kind, Components::DIFFUSE | Components::SPECULAR, i % BATCH_CAPACITY);
            Light { name: format!("l{i}"), intensity: l.intensity * 0.05, ..l }
        })
        .collect();
    let rig = Rig { light_groups: Vec::new(), lights };
    // Live: a session keeps the inner sums for its grabs, so no tree batch sums them (see the
    // test below).
    let options = BuildOptions { budget: Some(0), live: true, ..Default::default() };
    let mut s = Scheduler::build(&ctx, &cache, &rig, options).unwrap();
    assert_eq!(s.persistent_lights(), 0);
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &rig).unwrap()), "the first frame");
    let mut summed_by_batches = 0;
    let mut rig = rig;
    for k in 0..3 {
        match k {
            0 => s.invalidate(),
            1 => {
                let mut l = rig.lights[9].clone();
                l.position[0] += 0.3;
                s.set_light(&ctx, 9, l.clone()).unwrap();
                rig.lights[9] = l;
            }
            _ => {
                let mut l = rig.lights[13].clone();
                l.mute = true;
                s.set_light(&ctx, 13, l.clone()).unwrap();
                rig.lights[13] = l;
            }
        }
        let r = s.settle(&ctx).unwrap();
        // A node is summed by a batch or by a reduce step (the frame's step is the other one).
        assert_eq!(r.nodes_summed_by_batches + r.reduce_dispatches, r.nodes_summed + 1, "frame {k}");
        assert_eq!(r.tree_batches, 0, "frame {k}");
        summed_by_batches += r.nodes_summed_by_batches;
        assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &rig).unwrap()), "frame {k}");
    }
    assert!(summed_by_batches > 0, "no node was summed by a batch");

    // A live rig with a few folded lights of a kind (fewer than BATCH_AFTER: the first frames
    // would not compile it) has their summing pipeline compiled by its load, so no later grab
    // or settle compiles it.
    let ctx = common::context();
    let few = Rig { light_groups: Vec::new(), lights: rig.lights[..10].to_vec() };
    let spec = gpu::LightSpec::of(&few.lights[0]);
    assert!(!gpu::is_batch_warm(&ctx, spec, gpu::BatchKind::Runs, false));
    let mut s = Scheduler::build(&ctx, &cache, &few, BuildOptions { budget: Some(0), live: true, ..Default::default() }).unwrap();
    assert!(gpu::is_batch_warm(&ctx, spec, gpu::BatchKind::Runs, false), "the load compiled the summing pipeline");
    s.invalidate();
    let r = s.settle(&ctx).unwrap();
    assert!(r.nodes_summed_by_batches > 0, "{r:?}");
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &render_batch(&ctx, &cache, &few).unwrap()));
}

/// `n` lights of one specialization (omni, diffuse + specular + shadow), dim enough to add up.
fn omni_rig(n: usize) -> Rig {
    let lights = (0..n)
        .map(|i| {
            let l = variant(LightType::Omni, Components::DIFFUSE | Components::SPECULAR | Components::SHADOW, i % BATCH_CAPACITY);
            Light { name: format!("l{i}"), intensity: l.intensity * 0.05, ..l }
        })
        .collect();
    Rig { light_groups: Vec::new(), lights }
}

/// The frame of a scheduler with buffers for every light (the reduce steps' path), with a
/// shadow mask on some lights.
fn reference_frame(
    ctx: &relit_compute::Context,
    cache: &relit_compute::light::CacheData,
    rig: &Rig,
    masks: &[(usize, &[f32])],
) -> Vec<f32> {
    let mut s = Scheduler::new(ctx, cache, rig).unwrap();
    for &(i, m) in masks {
        s.set_shadow_mask(ctx, i, Some(m)).unwrap();
    }
    s.settle(ctx).unwrap();
    s.read_frame(ctx).unwrap()
}

/// A scheduler that keeps no light buffers outside a live session (a sequence with a cache per
/// frame) sums whole subtrees of one specialization with tree batches: a rig of one kind in
/// one dispatch, frame included, after every kind of change; a mixed rig's and a shadowed
/// light's neighbours in subtrees; a rig past TREE_CAPACITY in several; a fragment cache's
/// slots. Every frame has the bits of the reduce steps' path, and the display pixels its bytes.
#[test]
fn subtrees_of_lights_without_buffers_are_summed_by_tree_batches_and_change_no_bit() {
    let ctx = common::context();
    let cache = ls::test_cache();
    // More than BATCH_AFTER lights: the tree pipeline pays at once.
    let mut rig = omni_rig(scheduler::BATCH_AFTER + 6);
    let mut s = Scheduler::with_budget(&ctx, &cache, &rig, 0).unwrap();
    let check = |s: &mut Scheduler, rig: &Rig, what: &str| {
        let r = s.settle(&ctx).unwrap();
        assert_eq!((r.tree_batches, r.light_dispatches, r.reduce_dispatches), (1, 1, 0), "{what}: the frame in one dispatch");
        assert!(r.frame_summed_by_batch && r.nodes_summed_by_batches == r.nodes_summed, "{what}: {r:?}");
        assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &reference_frame(&ctx, &cache, rig, &[])), "{what}");
    };
    s.invalidate();
    check(&mut s, &rig, "the whole rig");
    let mut l = rig.lights[9].clone();
    l.position[0] += 0.3;
    s.set_light(&ctx, 9, l.clone()).unwrap();
    rig.lights[9] = l;
    check(&mut s, &rig, "an edit");
    let mut l = rig.lights[13].clone();
    l.mute = true;
    s.set_light(&ctx, 13, l.clone()).unwrap();
    rig.lights[13] = l;
    check(&mut s, &rig, "a mute");
    let added = Light { name: "added".into(), ..rig.lights[3].clone() };
    s.add_light(&ctx, added.clone()).unwrap();
    rig.lights.push(added);
    check(&mut s, &rig, "an added light");
    s.remove_light(20).unwrap();
    rig.lights.remove(20);
    check(&mut s, &rig, "a removed light");
    let other = ls::scene(ls::WIDTH, ls::HEIGHT, 11);
    s.set_cache(&ctx, &other).unwrap();
    let r = s.settle(&ctx).unwrap();
    assert_eq!(r.tree_batches, 1);
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &reference_frame(&ctx, &other, &rig, &[])), "another cache");
    // The display pixels: a tree batch writes none, the frame is displayed after it.
    s.invalidate();
    let (pixels, r) = s.settle_pixels(&ctx, 0.5, PixelFormat::SRGB8).unwrap();
    assert!(r.frame_summed_by_batch);
    let mut reference = Scheduler::new(&ctx, &other, &rig).unwrap();
    reference.invalidate();
    let (want, rr) = reference.settle_pixels(&ctx, 0.5, PixelFormat::SRGB8).unwrap();
    assert!(rr.displayed && rr.tree_batches == 0);
    assert_eq!(pixels, want, "display pixels");

    // A light that reads a shadow mask, and a spot among the omni lights: the subtrees without
    // them are trees, the frame a reduce step.
    let mut rig = omni_rig(scheduler::BATCH_AFTER + 6);
    let at = rig.lights.len() / 2;
    rig.lights[at] = Light { name: rig.lights[at].name.clone(), intensity: 0.2, ..ls::spot() };
    let mask = ls::shadow_mask(cache.width, cache.height);
    let mut s = Scheduler::with_budget(&ctx, &cache, &rig, 0).unwrap();
    s.set_shadow_mask(&ctx, 5, Some(&mask)).unwrap();
    s.invalidate();
    let r = s.settle(&ctx).unwrap();
    assert!(r.tree_batches >= 1 && !r.frame_summed_by_batch && r.reduce_dispatches >= 1, "{r:?}");
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &reference_frame(&ctx, &cache, &rig, &[(5, &mask)])), "mixed");

    // Past a tree batch's capacity: several subtrees, the top a reduce step.
    let rig = omni_rig(gpu::TREE_CAPACITY * 5 / 2);
    let mut s = Scheduler::with_budget(&ctx, &cache, &rig, 0).unwrap();
    s.invalidate();
    let r = s.settle(&ctx).unwrap();
    assert!(r.tree_batches >= 3 && !r.frame_summed_by_batch, "{r:?}");
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &reference_frame(&ctx, &cache, &rig, &[])), "big rig");

    // A fragment cache: the same, every slot shaded.
    let deep = common::with_fragments(&cache);
    let rig = omni_rig(scheduler::BATCH_AFTER + 6);
    let mut s = Scheduler::with_budget(&ctx, &deep, &rig, 0).unwrap();
    s.invalidate();
    let r = s.settle(&ctx).unwrap();
    assert!(r.frame_summed_by_batch && r.light_dispatches == 1, "{r:?}");
    assert!(common::bits_equal(&s.read_frame(&ctx).unwrap(), &reference_frame(&ctx, &deep, &rig, &[])), "fragment cache");
}

#[test]
fn a_batch_refuses_what_it_cannot_render() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let gcache = GpuCache::upload(&ctx, &cache).unwrap();
    let spot = GpuLight::new(&ctx, &variant(LightType::Spot, Components::DIFFUSE, 0), gcache.camera_position()).unwrap();
    let omni = GpuLight::new(&ctx, &variant(LightType::Omni, Components::DIFFUSE, 0), gcache.camera_position()).unwrap();
    let mut with_cookie = ls::spot();
    with_cookie.cookie = Some(ls::test_image("slide", 8, 8));
    let cookie = GpuLight::new(&ctx, &with_cookie, gcache.camera_position()).unwrap();
    let dome = GpuLight::new(&ctx, &ls::dome(), gcache.camera_position()).unwrap();
    let out = gpu::output_buffer(&ctx, &gcache).unwrap();
    let short = Buffer::zeroed::<f32>(&ctx, 3).unwrap();
    let cases: [(&str, Vec<&GpuLight>, Vec<&Buffer>, &str); 6] = [
        ("empty", vec![], vec![], "0 lights"),
        ("too many", vec![&spot; BATCH_CAPACITY + 1], vec![&out; BATCH_CAPACITY + 1], "9 lights"),
        ("mixed", vec![&spot, &omni], vec![&out, &out], "another specialization"),
        ("cookie", vec![&cookie], vec![&out], "cannot be batched"),
        ("dome", vec![&dome], vec![&out], "cannot be batched"),
        ("short output", vec![&spot], vec![&short], "light output"),
    ];
    for (what, lights, outs, says) in cases {
        match LightBatch::new(&ctx, &gcache, &lights, &outs) {
            Err(e @ (Error::InvalidBatch(_) | Error::ImageSize { .. })) => {
                assert!(e.to_string().contains(says), "{what}: {e}")
            }
            Err(e) => panic!("{what}: unexpected error {e}"),
            Ok(_) => panic!("{what}: accepted"),
        }
    }
    // A fragment cache: front slots only in a batch.
    let deep = GpuCache::upload(&ctx, &common::with_fragments(&cache)).unwrap();
    let light = GpuLight::new(&ctx, &ls::spot(), deep.camera_position()).unwrap();
    let out = gpu::output_buffer(&ctx, &deep).unwrap();
    assert!(!gpu::batchable(&deep, &light));
    assert!(matches!(LightBatch::new(&ctx, &deep, &[&light], &[&out]), Err(Error::InvalidBatch(_))));
}

/// 40 lights in 4 specializations, a few with cookies or as a dome (rendered alone).
fn mixed_rig() -> Rig {
    let kinds = [LightType::Spot, LightType::Omni, LightType::Distant, LightType::Rect];
    let mut lights: Vec<Light> = (0..40)
        .map(|i| {
            let kind = kinds[i % 4];
            let mask = Components::DIFFUSE | Components::SPECULAR | Components::FALLOFF | if i % 4 == 0 { Components::SHAPE } else { 0 };
            let mut l = variant(kind, mask & relit_compute::light::params::allowed_components(kind), i / 4 % BATCH_CAPACITY);
            l.name = format!("l{i}");
            l.intensity *= 0.1;
            l
        })
        .collect();
    lights[4].cookie = Some(ls::test_image("slide", 8, 8));
    lights.push(Light { name: "sky".into(), intensity: 0.2, ..ls::dome() });
    Rig { light_groups: Vec::new(), lights }
}

#[test]
fn a_scheduler_batches_its_whole_rig_frames_and_changes_no_bit() {
    let ctx = common::context();
    let cache = ls::test_cache();
    let rig = mixed_rig();
    let lights: Vec<&Light> = rig.lights.iter().collect();
    let mut alone = Scheduler::new(&ctx, &cache, &rig).unwrap();
    alone.set_batch_size(1);
    alone.invalidate();
    let (_, ra) = alone.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!((ra.lights_dispatched, ra.light_dispatches), (rig.lights.len(), rig.lights.len()), "unbatched: a dispatch a light");
    // 10 lights a specialization are too few to pay for compiling a batch pipeline.
    let mut batched = Scheduler::new(&ctx, &cache, &rig).unwrap();
    batched.invalidate();
    let (_, rb) = batched.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!(rb.light_dispatches, rig.lights.len(), "no batch pipeline compiled for 10 lights of a kind");
    // Compiled, they are batched: 10 omni, 10 distant, 10 rect and 9 spot lights (one has a
    // cookie) in batches of up to 8, the cookie light and the dome alone.
    // Over a fragment cache no batch of outputs renders (batchable): nothing to compile.
    assert_eq!(gpu::warm_batches(&ctx, &lights, gpu::BatchKind::Outputs, true).unwrap(), 0);
    assert_eq!(gpu::warm_batches(&ctx, &lights, gpu::BatchKind::Outputs, false).unwrap(), 4);
    batched.invalidate();
    let (_, rb) = batched.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    assert_eq!(rb.lights_dispatched, rig.lights.len());
    assert_eq!(rb.light_dispatches, 4 * 2 + 2, "{} dispatches for {} lights", rb.light_dispatches, rig.lights.len());
    let fb = batched.read_frame(&ctx).unwrap();
    assert!(common::bits_equal(&fb, &alone.read_frame(&ctx).unwrap()), "batched and unbatched whole-rig frames are equal");
    assert!(common::bits_equal(&fb, &render_batch(&ctx, &cache, &rig).unwrap()), "and equal the batch render");
    // Edits after a batched frame read the lights' buffers the batch wrote.
    for s in [&mut batched, &mut alone] {
        let mut l = rig.lights[6].clone();
        l.position[1] += 0.2;
        s.set_light(&ctx, 6, l).unwrap();
        s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
    }
    assert!(common::bits_equal(&batched.read_frame(&ctx).unwrap(), &alone.read_frame(&ctx).unwrap()), "after an edit");
}

/// Without a compiled batch pipeline, a specialization is batched once BATCH_AFTER of its lights
/// have been rendered where a batch could have been: at once for a big rig, after a few frames
/// for a sequence that re-renders the same lights.
#[test]
fn lights_are_batched_once_the_batch_pipeline_pays() {
    let ctx = common::context();
    let cache = ls::scene(24, 16, 5);
    let rig = |n: usize| Rig {
        light_groups: Vec::new(),
        lights: (0..n)
            .map(|i| Light { name: format!("o{i}"), intensity: 0.05, ..variant(LightType::Omni, Components::DIFFUSE, i % 8) })
            .collect(),
    };
    let big = rig(scheduler::BATCH_AFTER);
    let s = Scheduler::new(&ctx, &cache, &big).unwrap();
    drop(s);
    assert!(
        gpu::is_batch_warm(&ctx, gpu::LightSpec::of(&big.lights[0]), gpu::BatchKind::Outputs, false),
        "a rig of BATCH_AFTER lights of a kind loads batched"
    );
    let ctx = common::context();
    let small = rig(20);
    let mut s = Scheduler::new(&ctx, &cache, &small).unwrap();
    let mut frames = 0;
    let batched = loop {
        s.invalidate();
        let (_, r) = s.settle_pixels(&ctx, 0.0, PixelFormat::SRGB8).unwrap();
        frames += 1;
        if r.light_dispatches < small.lights.len() || frames > 5 {
            break r.light_dispatches;
        }
    };
    // 20 lights a frame: the first (at load) and the next two alone, the fourth passes 64.
    assert_eq!((frames, batched), (3, 3), "batched after {frames} frames in {batched} dispatches");
}
