//! The dirty-light scheduler (docs/architecture.md, "The scheduler").
//!
//! Each light owns a buffer holding its last contribution and a version. A frame dispatches only
//! the lights whose version (parameters or shadow mask) changed since their buffer was written,
//! then sums. The sum is a tree of partial sums over the rig's lights in rig order
//! ([`crate::sum_tree`]: about 4 items a node, a shape that depends on the light names alone);
//! every node keeps its sum and a signature of what it holds, so a frame sums again only the
//! nodes whose lights changed: O(log N) of them for one changed light, a mute, a solo, an add or a
//! remove. The settled frame is the emission Ke * A plus the tree's top, summed in that one
//! canonical order, so it is bit-identical to a batch render of the same rig (`render_batch`,
//! which builds the same tree), whatever sequence of edits led to it.
//!
//! Lights being edited are "hot"; the sum of all the others ("cold", plus Ke * A) is kept in its
//! own buffer, built from the largest subtrees without a hot light (about 3 sums a level), so
//! a drag costs one light kernel fused with cold + light, whether the rig has 10 lights or 1000.
//! The cold sum is rebuilt when the hot set gains a light (an artist grabs another light) or the
//! set of active lights changes (mute, solo, add, remove).
//!
//! Per-light buffers cost 12 bytes a pixel each (1000 lights at 1920x1080: 25 GB), so they are
//! kept within a memory budget, spent on the lights that would cost most to render again
//! (noise, cookies, blockers first: `render_cost`); the others are "folded" and have no buffer
//! of their own;
//! whenever a sum needs one it is re-rendered into a scratch buffer right before the reduction
//! step that adds it (same kernel, same inputs: the same bits). Hot lights always get a buffer.
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::error::{Error, Result};
use crate::frame::{self, FrameDisplayPush, FramePipelines, PixelFormat, ReducePush};
use crate::light::gpu::{self, GpuCache, GpuLight, Variant};
use crate::light::model::Linking;
use crate::light::{CacheData, Light, LightType, Rig};
use crate::pipeline::Pipeline;
use crate::preview;
use crate::sum_tree::{self, Item, Shape};

/// What one frame did, for tests, logs and the protocol's timings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameReport {
    /// Lights rendered for this frame.
    pub lights_dispatched: usize,
    /// Light-kernel dispatches that rendered them: a batch of lights of one specialization
    /// ([`gpu::LightBatch`], whole-rig frames) is one.
    pub light_dispatches: usize,
    /// Buffers the reduction added: the items of the tree nodes summed again, the cold sum's
    /// and the frame's (on an interactive frame the hot lights, the cold sum not counted).
    pub buffers_summed: usize,
    /// Reduce dispatches.
    pub reduce_dispatches: usize,
    /// Partial-sum tree nodes summed again.
    pub nodes_summed: usize,
    /// Of those, the nodes a summing batch wrote while rendering their lights (lights without
    /// buffers of their own; [`gpu::LightBatch::summing`]) or a tree batch summed
    /// ([`gpu::LightBatch::tree`]; its inner nodes only in registers) instead of a reduce step.
    pub nodes_summed_by_batches: usize,
    /// Tree batches dispatched, and whether one of them summed the frame (or the cold sum)
    /// itself, from the emission.
    pub tree_batches: usize,
    pub frame_summed_by_batch: bool,
    /// Whether the cold sum was rebuilt for this frame.
    pub cold_rebuilt: bool,
    /// Whether this frame used the canonical order (bit-identical to a batch render).
    pub settled: bool,
    /// Whether the display pixels were written by this frame's reduction.
    pub displayed: bool,
    /// GPU time of the light kernels, the reduction and the display transform, in ns, when
    /// the device has timestamps.
    pub gpu_ns_lights: Option<u64>,
    pub gpu_ns_reduce: Option<u64>,
    pub gpu_ns_display: Option<u64>,
    /// Set when the frame budget made this frame render its moving light at reduced
    /// resolution ([`crate::preview`]): which light, and by what factor.
    pub reduced: Option<Reduction>,
    /// Lights this frame rendered with their type's general kernel (live: their own pipeline
    /// was not compiled yet; see [`BuildOptions::live`]).
    pub general: usize,
}

/// A frame's reduced-resolution preview of one light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reduction {
    /// Index of the light in the rig.
    pub light: usize,
    /// The light was shaded at 1/factor of the width and of the height.
    pub factor: u32,
}

struct Slot {
    light: Light,
    /// The light's linking with its names matched against the cache's objects: what its kernel
    /// shades with (kept, so an edit that leaves the linking alone matches nothing again).
    links: Option<Linking>,
    gpu: GpuLight,
    /// The light's contribution: planar RGB, premultiplied by coverage. None for a folded light
    /// (over the buffer budget): re-rendered into a scratch buffer whenever a sum needs it.
    out: Option<Buffer>,
    /// Unique in the scheduler's life: how tree nodes are known across adds and removes.
    uid: u64,
    /// The light's rank in the partial-sum tree ([`sum_tree::rank`] of its name).
    rank: u32,
    version: u64,
    /// Version whose contribution `out` holds.
    rendered: Option<u64>,
    /// Running mean of its full-resolution kernel's time, ms (the frame budget's estimate).
    full_ms: Option<f64>,
    /// Live: render with the type's general kernel until the settle (its own pipeline is not
    /// compiled yet), and whether `out` holds a general kernel's result.
    general: bool,
    general_out: bool,
}

/// What the current frame buffer holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FrameState {
    Stale,
    Interactive,
    Settled,
}

pub struct Scheduler {
    cache: GpuCache,
    camera_position: [f32; 3],
    /// The cache's object names: lights' linking names are matched against them.
    objects: Vec<String>,
    frame_pipelines: FramePipelines,
    slots: Vec<Slot>,
    /// The partial-sum tree over the lights (stale after an add, a remove or a rename), and
    /// its nodes' buffers.
    shape: Shape,
    shape_stale: bool,
    nodes: Vec<NodeSlot>,
    /// Buffers of nodes that are gone, for new ones.
    spare: Vec<Buffer>,
    next_uid: u64,
    /// Indices of lights being edited, ascending.
    hot: Vec<usize>,
    /// Ke * A + every active light not in `hot` (the tree's largest subtrees without a hot
    /// light); valid for `cold_for`.
    cold: Buffer,
    cold_for: Option<Vec<usize>>,
    frame: Buffer,
    /// Set by a drag frame whose upsample pass did not write `frame` (only its display pixels):
    /// [`Scheduler::write_pending_frame`] writes it when it is read.
    frame_pending: Option<PendingFrame>,
    state: FrameState,
    /// Display output (RGBA8 or RGBA16F words), sized for the larger format.
    pixels_out: Buffer,
    dummy: Buffer,
    next_version: u64,
    /// Scratch buffers for folded lights, one per light in a reduce step (at most 25).
    scratch: Vec<Buffer>,
    /// Bytes of per-light buffers allowed (hot lights may exceed it) and in use.
    budget: u64,
    persistent_bytes: u64,
    /// At most this many dispatches per submission (0: a frame's work in one submission).
    submit_slice: usize,
    /// Set by the owner to stop the work in hand (its client has gone): checked between
    /// lights while building and between sliced submissions.
    abort: Option<Arc<AtomicBool>>,
    /// The frame budget in ms ([`crate::preview`]), what frames cost, and the preview's
    /// buffers and upsample pipelines (made when a budget is set).
    frame_budget_ms: Option<f64>,
    costs: preview::Costs,
    preview: Option<preview::Preview>,
    /// [`Scheduler::force_preview_factor`].
    forced_factor: Option<u32>,
    /// [`BuildOptions::live`].
    live: bool,
    /// Most lights of one specialization rendered by one dispatch ([`Scheduler::set_batch_size`]).
    batch: usize,
    /// Per batch pipeline (a specialization with its [`gpu::BatchKind`]), how many lights frames
    /// rendered where it could have (see [`BATCH_AFTER`]).
    batch_seen: HashMap<gpu::LightSpec, usize>,
}

/// What a drag frame's upsample pass that skipped the float frame used, to write the frame as it
/// would have: the factor (its kept weights) and whether the light weighs Kr. The low planes and
/// the cold sum it read stay as they were until the next frame, which writes the frame itself.
#[derive(Clone, Copy, Debug)]
struct PendingFrame {
    factor: u32,
    specular_kr: bool,
}

/// A specialization's lights are batched once its batch pipeline is compiled, or once this many
/// of them have been rendered where a batch could have been (this frame's included): on lavapipe
/// the batch pipeline (8 lights unrolled) takes about 0.6 s to compile and saves about half of
/// a light kernel (7 ms at 720x301) per light, so a rig of 10 lights loaded once never pays for
/// it, while a 1000-light load or a sequence of frames does within its first frame or two.
pub const BATCH_AFTER: usize = 64;

/// How a scheduler is built ([`Scheduler::build`]).
#[derive(Clone, Default)]
pub struct BuildOptions {
    /// Bytes of per-light buffers allowed (None: [`default_buffer_budget`]).
    pub budget: Option<u64>,
    /// Submit the first (whole-rig) frame `n` dispatches at a time in the background
    /// ([`Scheduler::set_submit_slice`]), so that loading a big rig lets every other session's
    /// edits through between slices; 0: in one submission. Later frames are foreground.
    pub build_slice: usize,
    /// Stops the build (and later sliced work) with [`Error::Cancelled`] once set.
    pub abort: Option<Arc<AtomicBool>>,
    /// A frame budget in ms ([`Scheduler::set_frame_budget`]); None: every frame at full
    /// resolution.
    pub frame_budget_ms: Option<f64>,
    /// A live session (an artist editing): a light switched to a component set whose pipeline
    /// is not compiled yet renders at once with its type's general kernel (compiled with the
    /// rig, for each light type in it), and its own pipeline is compiled at the settle, which
    /// renders it with that. Without: an edit compiles what it needs first (lavapipe: 0.1-1 s).
    pub live: bool,
    /// [`Scheduler::force_preview_factor`] from the start (tests and benchmarks).
    pub preview_factor: Option<u32>,
    /// [`Scheduler::set_batch_size`] from the start (None: [`default_batch_size`]).
    pub batch_size: Option<usize>,
}

/// The frame budget a session gets unless it asks otherwise: `RELIT_FRAME_BUDGET_MS` (a number
/// of ms, or `off`), else 33 ms (30 frames a second) on a CPU device and none on a GPU.
pub fn default_frame_budget(ctx: &Context) -> Option<f64> {
    match std::env::var("RELIT_FRAME_BUDGET_MS") {
        Ok(v) if v.trim() == "off" => None,
        Ok(v) => v.trim().parse::<f64>().ok().filter(|ms| ms.is_finite() && *ms > 0.0),
        Err(_) => (ctx.device_kind() == crate::DeviceKind::Cpu).then_some(33.0),
    }
}

/// Most lights of one specialization a dispatch renders unless a scheduler is told otherwise:
/// `RELIT_LIGHT_BATCH` (1 to [`gpu::BATCH_CAPACITY`]; 1 renders every light alone, the path
/// before multi-light kernels), else [`gpu::BATCH_CAPACITY`].
pub fn default_batch_size() -> usize {
    std::env::var("RELIT_LIGHT_BATCH").ok().and_then(|v| v.trim().parse::<usize>().ok()).unwrap_or(gpu::BATCH_CAPACITY)
}

/// Default budget for per-light buffers: `RELIT_LIGHT_BUFFER_BUDGET_MB`, else 4 GiB.
pub fn default_buffer_budget() -> u64 {
    std::env::var("RELIT_LIGHT_BUFFER_BUDGET_MB").ok().and_then(|v| v.parse::<u64>().ok()).map(|mb| mb << 20).unwrap_or(4 << 30)
}

impl Scheduler {
    /// Uploads the cache and every light, and warms every pipeline the rig needs (lavapipe
    /// compiles shaders at their first dispatch: no edit may pay that).
    pub fn new(ctx: &Context, cache: &CacheData, rig: &Rig) -> Result<Self> {
        Self::with_budget(ctx, cache, rig, default_buffer_budget())
    }

    /// [`Scheduler::new`] with at most `budget` bytes of per-light buffers (lights past it are
    /// folded, see the module docs).
    pub fn with_budget(ctx: &Context, cache: &CacheData, rig: &Rig, budget: u64) -> Result<Self> {
        Self::build(ctx, cache, rig, BuildOptions { budget: Some(budget), ..Default::default() })
    }

    /// [`Scheduler::new`] with a budget, a sliced first frame and a way to stop ([`BuildOptions`]).
    pub fn build(ctx: &Context, cache: &CacheData, rig: &Rig, options: BuildOptions) -> Result<Self> {
        let budget = options.budget.unwrap_or_else(default_buffer_budget);
        let gpu_cache = GpuCache::upload(ctx, cache)?;
        let n = gpu_cache.pixels();
        let frame_pipelines = FramePipelines::new(ctx)?;
        let mut s = Scheduler {
            camera_position: cache.camera_position,
            objects: cache.object_names.clone(),
            frame_pipelines,
            slots: Vec::with_capacity(rig.lights.len()),
            shape: Shape::default(),
            shape_stale: true,
            nodes: Vec::new(),
            spare: Vec::new(),
            next_uid: 0,
            hot: Vec::new(),
            cold: Buffer::zeroed::<f32>(ctx, 3 * n)?,
            cold_for: None,
            frame: Buffer::zeroed::<f32>(ctx, 3 * n)?,
            frame_pending: None,
            state: FrameState::Stale,
            pixels_out: Buffer::zeroed::<u32>(ctx, 2 * n)?,
            dummy: Buffer::zeroed::<f32>(ctx, 4)?,
            next_version: 1,
            scratch: Vec::new(),
            budget,
            persistent_bytes: 0,
            submit_slice: options.build_slice,
            abort: options.abort,
            frame_budget_ms: None,
            costs: preview::Costs::default(),
            preview: None,
            forced_factor: None,
            live: options.live,
            batch: options.batch_size.unwrap_or_else(default_batch_size).clamp(1, gpu::BATCH_CAPACITY),
            batch_seen: HashMap::new(),
            cache: gpu_cache,
        };
        // The buffer budget goes to the lights that would cost most to render again whenever
        // a sum needs them: most expensive first, rig order among equals.
        let mut by_cost: Vec<usize> = (0..rig.lights.len()).collect();
        by_cost.sort_by(|&a, &b| render_cost(&rig.lights[b]).total_cmp(&render_cost(&rig.lights[a])).then(a.cmp(&b)));
        let fit = (s.budget / s.buffer_bytes().max(1)) as usize;
        let mut keep = vec![false; rig.lights.len()];
        for &i in by_cost.iter().take(fit) {
            keep[i] = true;
        }
        for (light, keep) in rig.lights.iter().zip(keep) {
            s.check_abort()?;
            s.push_slot(ctx, light.clone(), keep)?;
        }
        gpu::warm(ctx, &rig.lights.iter().collect::<Vec<_>>(), s.cache.has_fragments())?;
        s.frame_pipelines.warm(ctx)?;
        s.set_frame_budget(ctx, options.frame_budget_ms)?;
        s.force_preview_factor(options.preview_factor)?;
        s.warm_live(ctx)?;
        tracing::debug!(lights = rig.lights.len(), slice = s.submit_slice, "scheduler: lights uploaded, first frame next");
        // One settled frame warms the reduce and display pipelines too.
        s.settle(ctx)?;
        s.submit_slice = 0;
        Ok(s)
    }

    fn check_abort(&self) -> Result<()> {
        match &self.abort {
            Some(a) if a.load(Ordering::Relaxed) => Err(Error::Cancelled("the scheduler's owner asked it to stop")),
            _ => Ok(()),
        }
    }

    /// Bytes a scheduler over a `width` x `height` cache of `slots` slots needs for `rig`
    /// besides its lights' own buffers: the cache on the device, the cold sum, the frame, the
    /// display output, the partial-sum tree's nodes and up to 25 scratch buffers for folded
    /// lights. Each light with a buffer of its own adds [`Scheduler::light_bytes`].
    pub fn fixed_bytes(width: u32, height: u32, slots: usize, rig: &Rig) -> u64 {
        let n = width as u64 * height as u64;
        let lights = rig.lights.len();
        let scratch = lights.min(frame::LIGHTS_PER_REDUCE + 1) as u64;
        let nodes = Shape::of_names(rig.lights.iter().map(|l| l.name.as_str())).nodes.len() as u64;
        GpuCache::device_bytes(n, slots as u64) + (3 + 3 + 2 + 3 * scratch + 3 * nodes) * 4 * n
    }

    /// Bytes of one light's own buffer over a `width` x `height` cache.
    pub fn light_bytes(width: u32, height: u32) -> u64 {
        3 * 4 * width as u64 * height as u64
    }

    fn bump(&mut self) -> u64 {
        let v = self.next_version;
        self.next_version += 1;
        v
    }

    fn buffer_bytes(&self) -> u64 {
        3 * 4 * self.cache.pixels() as u64
    }

    /// Appends a light; `keep`: it gets a buffer of its own if the budget has room.
    fn push_slot(&mut self, ctx: &Context, mut light: Light, keep: bool) -> Result<()> {
        let links = light.resolved_linking(&self.objects);
        let camera = self.camera_position;
        let gpu = with_links(&mut light, &links, |l| GpuLight::new(ctx, l, camera))?;
        let out = if keep && self.persistent_bytes + self.buffer_bytes() <= self.budget {
            self.persistent_bytes += self.buffer_bytes();
            Some(Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?)
        } else {
            None
        };
        let version = self.bump();
        let (uid, rank) = (self.next_uid, sum_tree::rank(&light.name));
        self.next_uid += 1;
        self.slots.push(Slot {
            light,
            links,
            gpu,
            out,
            uid,
            rank,
            version,
            rendered: None,
            full_ms: None,
            general: false,
            general_out: false,
        });
        self.shape_stale = true;
        Ok(())
    }

    /// Gives a folded light a buffer of its own (a light being dragged: it is summed every
    /// frame). Only a drag frame does ([`Scheduler::render`]): an edit that is settled at once
    /// (a sequence's next frame) keeps the light folded.
    fn make_persistent(&mut self, ctx: &Context, index: usize) -> Result<()> {
        if self.slots[index].out.is_none() {
            self.slots[index].out = Some(Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?);
            self.slots[index].rendered = None;
            self.persistent_bytes += self.buffer_bytes();
        }
        Ok(())
    }

    /// Bytes of device memory this scheduler's buffers hold: the cache, every light's
    /// parameters and contribution, the tree's nodes, the sums, scratch and display buffers.
    pub fn device_bytes(&self) -> u64 {
        let own = [&self.cold, &self.frame, &self.pixels_out, &self.dummy].iter().map(|b| b.size()).sum::<u64>();
        let lights: u64 = self.slots.iter().map(|s| s.gpu.buffer_bytes() + s.out.as_ref().map_or(0, |b| b.size())).sum();
        let nodes: u64 = self.nodes.iter().filter_map(|n| n.buf.as_ref()).chain(&self.spare).chain(&self.scratch).map(|b| b.size()).sum();
        self.cache.buffer_bytes() + own + lights + nodes
    }

    /// Whether light `index` has a buffer of its own (else it is folded: rendered whenever a sum
    /// needs it).
    pub fn has_buffer(&self, index: usize) -> bool {
        self.slots.get(index).is_some_and(|s| s.out.is_some())
    }

    /// How many lights have a buffer of their own (the rest are folded).
    pub fn persistent_lights(&self) -> usize {
        self.slots.iter().filter(|s| s.out.is_some()).count()
    }

    /// Sets the frame budget in ms (None or a non-positive value: off). With a budget, a frame
    /// dragging one light that would take longer renders that light at reduced resolution
    /// ([`crate::preview`]); the settle is always full quality. Setting one warms the preview's
    /// pipelines for the rig's lights.
    pub fn set_frame_budget(&mut self, ctx: &Context, budget_ms: Option<f64>) -> Result<()> {
        let budget_ms = budget_ms.filter(|ms| ms.is_finite() && *ms > 0.0);
        if budget_ms.is_some() && self.preview.is_none() {
            gpu::warm_reduced(ctx, &self.slots.iter().map(|s| &s.light).collect::<Vec<_>>())?;
            self.preview = Some(preview::Preview::new(ctx, self.width(), self.height())?);
            self.measure_pass(ctx)?;
            self.warm_live(ctx)?;
        }
        self.frame_budget_ms = budget_ms;
        Ok(())
    }

    /// Live: compiles the general kernels of the rig's light types (with the preview's variant
    /// when there is a frame budget), and the summing batch pipeline of each specialization with
    /// several lights over the buffer budget: a grab or a settle may sum nodes over them with it
    /// at any frame, and its compile (~0.6 s on lavapipe) belongs to the load, not to that frame.
    fn warm_live(&self, ctx: &Context) -> Result<()> {
        if self.live {
            let mut kinds: Vec<LightType> = self.slots.iter().map(|s| s.light.kind).collect();
            kinds.sort_by_key(|k| k.code());
            kinds.dedup();
            gpu::warm_general(ctx, &kinds, self.cache.has_fragments(), self.preview.is_some())?;
            let mut folded: HashMap<gpu::LightSpec, Vec<&Light>> = HashMap::new();
            for s in self.slots.iter().filter(|s| s.out.is_none()) {
                folded.entry(s.gpu.spec()).or_default().push(&s.light);
            }
            let several: Vec<&Light> = folded.into_values().filter(|l| l.len() > 1).flatten().collect();
            if self.batch > 1 {
                gpu::warm_batches(ctx, &several, gpu::BatchKind::Runs, self.cache.has_fragments())?;
            }
        }
        Ok(())
    }

    /// Makes `light`'s pipelines ready for a frame now. Returns true when it is to render with
    /// its type's general kernel instead (live, its own not compiled, the general one is);
    /// otherwise its own are compiled now.
    fn prepare(&self, ctx: &Context, light: &Light) -> Result<bool> {
        let (fragments, reduced) = (self.cache.has_fragments(), self.preview.is_some());
        if self.live && !gpu::is_warm(ctx, light, fragments, reduced) && gpu::is_general_warm(ctx, light.kind, fragments, reduced) {
            return Ok(true);
        }
        self.warm_own(ctx, light)?;
        Ok(false)
    }

    /// Compiles `light`'s own pipelines: plain and fused, and the preview's with a budget.
    fn warm_own(&self, ctx: &Context, light: &Light) -> Result<()> {
        gpu::warm(ctx, &[light], self.cache.has_fragments())?;
        if self.preview.is_some() {
            gpu::warm_reduced(ctx, &[light])?;
        }
        Ok(())
    }

    /// With a frame budget set, previews every drag frame at `factor` (one of
    /// [`preview::FACTORS`]; 1: never) instead of choosing from measured costs: for tests and
    /// benchmarks that need a known factor. None: choose again.
    pub fn force_preview_factor(&mut self, factor: Option<u32>) -> Result<()> {
        if let Some(f) = factor.filter(|f| *f != 1 && !preview::FACTORS.contains(f)) {
            return Err(Error::InvalidOption(format!("preview factor {f}: expected 1 or one of {:?}", preview::FACTORS)));
        }
        self.forced_factor = factor;
        Ok(())
    }

    /// Whether the preview keeps factor `factor`'s weights for this cache (a frame at that factor
    /// reads them rather than computing them); false without a budget.
    pub fn preview_weights_ready(&self, factor: u32) -> bool {
        self.preview.as_ref().is_some_and(|p| p.ready(factor))
    }

    /// The frame budget's running mean of the upsample pass, ms (None before a budget is set).
    pub fn preview_pass_ms(&self) -> Option<f64> {
        self.costs.pass_ms
    }

    /// Pays lavapipe's JIT for the upsample pipelines (a one-workgroup dispatch each), computes
    /// every factor's weights (and the materials) over this cache, so that no drag frame pays
    /// the computing pass when the factor changes, then times a pass reading them at the first
    /// factor, displaying as a drag does ([`preview::COMPILED_DISPLAY`]): the measure for
    /// [`preview::choose_factor`]. The passes write a scratch frame.
    fn measure_pass(&mut self, ctx: &Context) -> Result<()> {
        let frame = Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?;
        for f in preview::FACTORS {
            self.preview.as_mut().expect("preview made").prepare(ctx, f)?;
        }
        let pushes = preview::FACTORS.map(|f| {
            let mut push = self.upsample_push(f, 0, 1.0);
            push.flags |= preview::COMPILED_DISPLAY;
            push
        });
        let bindings = preview::FACTORS.map(|f| self.upsample_bindings(f, &frame));
        let p = self.preview.as_ref().expect("preview made");
        // The computing variants write the same words the passes below do.
        let warm: Vec<Dispatch> = p.all_pipelines().map(|p| Dispatch::new(p, &bindings[0], 1, 1).push(&pushes[0])).collect();
        ctx.submit(&warm)?;
        let w = self.width();
        let compute: Vec<Dispatch> = (0..preview::FACTORS.len())
            .map(|k| {
                let (f, push) = (preview::FACTORS[k], &pushes[k]);
                Dispatch::new(p.pipeline(false, false, push.flags).0, &bindings[k], w, preview::bands(self.height(), f)).push(push)
            })
            .collect();
        ctx.submit(&compute)?;
        let h = preview::bands(self.height(), preview::FACTORS[0]);
        let t = std::time::Instant::now();
        let times = ctx.submit(&[Dispatch::new(p.pipeline(true, false, pushes[0].flags).0, &bindings[0], w, h).push(&pushes[0])])?;
        let ms = times.map_or(t.elapsed().as_secs_f64() * 1e3, |t| t[0] as f64 / 1e6);
        for f in preview::FACTORS {
            self.preview.as_mut().expect("preview made").computed(f);
        }
        self.costs.pass_ms = Some(ms);
        Ok(())
    }

    fn upsample_push(&self, factor: u32, display_flags: u32, scale: f32) -> preview::UpsamplePush {
        let mut flags = 0;
        if self.cache.has_fragments() {
            flags |= preview::FLAG_FRAGMENTS;
        }
        flags |= frame::display_bits(display_flags, [preview::FLAG_SRGB, preview::FLAG_HALF, preview::FLAG_STRAIGHT]);
        preview::UpsamplePush { width: self.width(), height: self.height(), slots: self.cache.slots() as u32, factor, flags, scale }
    }

    /// The upsample pass's bindings at `factor` (its weights buffer made by
    /// [`preview::Preview::prepare`]), writing the float frame into `frame`.
    fn upsample_bindings<'a>(&'a self, factor: u32, frame: &'a Buffer) -> [&'a Buffer; 13] {
        let c = &self.cache;
        let p = self.preview.as_ref().expect("a frame budget makes the preview");
        [
            &p.low,
            c.n(),
            c.kd(),
            c.ks(),
            c.kr(),
            c.misc(),
            c.ids(),
            c.next(),
            &self.cold,
            frame,
            &self.pixels_out,
            p.weights(factor),
            &p.materials,
        ]
    }

    /// The frame budget's estimate of light `index`'s full-resolution kernel, ms: its own last
    /// times, else the measured lights' mean per unit of [`render_cost`] times its cost.
    fn full_ms(&self, index: usize) -> Option<f64> {
        if let Some(ms) = self.slots[index].full_ms {
            return Some(ms);
        }
        let (ms, cost) = self
            .slots
            .iter()
            .filter_map(|s| s.full_ms.map(|m| (m, render_cost(&s.light) as f64)))
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        (cost > 0.0).then(|| ms / cost * render_cost(&self.slots[index].light) as f64)
    }

    pub fn width(&self) -> u32 {
        self.cache.width()
    }

    pub fn height(&self) -> u32 {
        self.cache.height()
    }

    pub fn lights(&self) -> impl Iterator<Item = &Light> {
        self.slots.iter().map(|s| &s.light)
    }

    pub fn light_count(&self) -> usize {
        self.slots.len()
    }

    /// Index of the light called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.slots.iter().position(|s| s.light.name == name)
    }

    /// Per light, whether it contributes to the frame: not muted, and either no light is
    /// soloed or this one is (what [`Rig::is_active`] says of the same lights).
    pub fn active_set(&self) -> Vec<bool> {
        let any_solo = self.slots.iter().any(|s| s.light.solo);
        self.slots.iter().map(|s| !s.light.mute && (!any_solo || s.light.solo)).collect()
    }

    fn check_index(&self, index: usize) -> Result<()> {
        if index >= self.slots.len() {
            return Err(Error::InvalidLight(format!("no light {index}: the rig has {} lights", self.slots.len())));
        }
        Ok(())
    }

    /// Replaces light `index`. It becomes hot; a change of mute or solo invalidates the cold sum.
    pub fn set_light(&mut self, ctx: &Context, index: usize, mut light: Light) -> Result<()> {
        self.check_index(index)?;
        let before = self.active_set();
        let general = self.prepare(ctx, &light)?;
        let slot = &mut self.slots[index];
        let links = if (&light.linking, &light.link_names) == (&slot.light.linking, &slot.light.link_names) {
            slot.links.clone()
        } else {
            light.resolved_linking(&self.objects)
        };
        with_links(&mut light, &links, |l| slot.gpu.update(ctx, l))?;
        if light.name != slot.light.name {
            slot.rank = sum_tree::rank(&light.name);
            self.shape_stale = true;
        }
        slot.light = light;
        slot.links = links;
        slot.general = general;
        let v = self.bump();
        self.slots[index].version = v;
        if self.active_set() != before {
            self.cold_for = None;
        }
        if let Err(pos) = self.hot.binary_search(&index) {
            self.hot.insert(pos, index);
        }
        self.state = FrameState::Stale;
        Ok(())
    }

    /// Sets (or clears) light `index`'s shadow mask: one value per pixel, 1 = lit.
    pub fn set_shadow_mask(&mut self, ctx: &Context, index: usize, mask: Option<&[f32]>) -> Result<()> {
        self.check_index(index)?;
        self.slots[index].gpu.set_shadow_mask(ctx, mask)?;
        let v = self.bump();
        self.slots[index].version = v;
        if let Err(pos) = self.hot.binary_search(&index) {
            self.hot.insert(pos, index);
        }
        self.state = FrameState::Stale;
        Ok(())
    }

    /// Appends a light (it joins the canonical order at the end).
    pub fn add_light(&mut self, ctx: &Context, light: Light) -> Result<usize> {
        let general = self.prepare(ctx, &light)?;
        self.push_slot(ctx, light, true)?;
        self.slots.last_mut().expect("just pushed").general = general;
        self.cold_for = None;
        self.state = FrameState::Stale;
        Ok(self.slots.len() - 1)
    }

    /// Removes light `index`; later lights move down one place.
    pub fn remove_light(&mut self, index: usize) -> Result<Light> {
        self.check_index(index)?;
        let slot = self.slots.remove(index);
        if slot.out.is_some() {
            self.persistent_bytes -= self.buffer_bytes();
        }
        self.hot.retain(|&h| h != index);
        for h in &mut self.hot {
            if *h > index {
                *h -= 1;
            }
        }
        self.cold_for = None;
        self.shape_stale = true;
        self.state = FrameState::Stale;
        Ok(slot.light)
    }

    /// Renders at most `n` lights of one specialization in one dispatch (clamped to 1 ..=
    /// [`gpu::BATCH_CAPACITY`], the default): 1 renders every light alone, the path before
    /// multi-light kernels (benchmarks compare the two; the frames are the same bits).
    pub fn set_batch_size(&mut self, n: usize) {
        self.batch = n.clamp(1, gpu::BATCH_CAPACITY);
    }

    /// Makes this a background scheduler (a render-farm job) submitting a frame's dispatches
    /// `n` at a time ([`Context::submit_background`]; 0: a foreground scheduler, a frame in
    /// one submission). Between slices the queue goes to any foreground submission waiting
    /// (an interactive session's edit), which then waits for one slice, not a whole frame. The
    /// same dispatches run in the same order: the bits are the same.
    pub fn set_submit_slice(&mut self, n: usize) {
        self.submit_slice = n;
    }

    /// Swaps in another cache of the same size (the next frame of a sequence): the lights, their
    /// buffers and the pipelines stay; every light renders again at the next frame. Shadow
    /// masks belong to the old cache's pixels: set them again (or to None) before a frame.
    pub fn set_cache(&mut self, ctx: &Context, cache: &CacheData) -> Result<()> {
        if (cache.width, cache.height) != (self.width(), self.height()) {
            return Err(Error::InvalidCache(format!(
                "a {}x{} cache cannot replace the scheduler's {}x{} one",
                cache.width,
                cache.height,
                self.width(),
                self.height()
            )));
        }
        // The frame a drag left unwritten is of the old cache.
        self.write_pending_frame(ctx)?;
        let had_fragments = self.cache.has_fragments();
        self.cache = GpuCache::upload(ctx, cache)?;
        if self.cache.has_fragments() != had_fragments {
            // The lights' pipelines for the other kind of cache (light_main.glsl FRAGMENTS; a
            // light on its general kernel still compiles its own in the background).
            let own: Vec<&Light> = self.slots.iter().filter(|s| !s.general).map(|s| &s.light).collect();
            gpu::warm(ctx, &own, self.cache.has_fragments())?;
            self.warm_live(ctx)?;
        }
        if let Some(p) = &mut self.preview {
            p.forget_weights();
        }
        self.camera_position = cache.camera_position;
        self.objects = cache.object_names.clone();
        let camera = self.camera_position;
        for slot in &mut self.slots {
            // Per-light constants depend on the camera (view vectors), linking on the names.
            slot.links = slot.light.resolved_linking(&self.objects);
            slot.gpu = with_links(&mut slot.light, &slot.links, |l| GpuLight::new(ctx, l, camera))?;
        }
        self.invalidate();
        Ok(())
    }

    /// Marks every light dirty and drops the cold sum and the tree's sums: the next frame
    /// re-renders and re-sums everything (benchmarks; a cache reload).
    pub fn invalidate(&mut self) {
        for s in &mut self.slots {
            s.rendered = None;
        }
        for n in &mut self.nodes {
            n.sig = None;
        }
        self.hot.clear();
        self.cold_for = None;
        self.state = FrameState::Stale;
    }

    /// Renders the frame for the current rig as fast as possible: dirty lights, then cold +
    /// hot. With no hot light this is [`Scheduler::settle`].
    pub fn render(&mut self, ctx: &Context) -> Result<FrameReport> {
        self.render_with(ctx, None)
    }

    /// [`Scheduler::render`], then the display pixels, with the display transform fused into
    /// the frame's last reduction step (one submission, one fence wait). Returns
    /// width*height*4 bytes (RGBA8) or *8 (RGBA16F, little-endian halves).
    pub fn render_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        let t = std::time::Instant::now();
        let report = self.render_with(ctx, Some(frame::display_flags(exposure, format)))?;
        let out = self.pixels_after(ctx, report, exposure, format)?;
        // A drag frame (one light kernel, whole or reduced): what it cost besides the GPU.
        let r = &out.1;
        if let (Some(_), false, 1, Some(gl)) = (self.frame_budget_ms, r.settled, r.lights_dispatched, r.gpu_ns_lights) {
            let gpu = (gl + r.gpu_ns_reduce.unwrap_or(0)) as f64 / 1e6;
            let rest = (t.elapsed().as_secs_f64() * 1e3 - gpu).max(0.0);
            self.costs.overhead_ms = preview::mean(Some(self.costs.overhead_ms), rest);
        }
        Ok(out)
    }

    /// [`Scheduler::settle`] with the display pixels, as [`Scheduler::render_pixels`].
    pub fn settle_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        let report = self.settle_with(ctx, Some(frame::display_flags(exposure, format)))?;
        self.pixels_after(ctx, report, exposure, format)
    }

    fn pixels_after(&mut self, ctx: &Context, report: FrameReport, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        if report.displayed {
            let mut bytes = vec![0u8; self.cache.pixels() * format.bytes_per_pixel()];
            self.pixels_out.read_into(0, &mut bytes)?;
            return Ok((bytes, report));
        }
        // The frame was already up to date: display it on its own.
        let (bytes, t) = self.read_pixels(ctx, exposure, format)?;
        Ok((bytes, FrameReport { gpu_ns_display: t, ..report }))
    }

    fn render_with(&mut self, ctx: &Context, display: Option<(u32, f32)>) -> Result<FrameReport> {
        if self.hot.is_empty() {
            return self.settle_with(ctx, display);
        }
        if self.state == FrameState::Interactive {
            return Ok(FrameReport { settled: false, ..Default::default() });
        }
        // This frame writes the frame (or fails, and the frame is not trusted).
        self.frame_pending = None;
        for i in self.hot.clone() {
            self.make_persistent(ctx, i)?;
        }
        self.reshape();
        let active = self.active_set();
        let eval = self.evaluate(&active);
        let rebuild = self.cold_for.as_ref() != Some(&self.hot);
        let hot: Vec<usize> = self.hot.iter().copied().filter(|&i| active[i]).collect();
        // The edit path of one light being dragged: its kernel adds the cold sum and writes the
        // display pixels itself (light.comp, FUSE), one dispatch for the whole frame.
        if let (Some((flags, scale)), [h]) = (display, hot.as_slice()) {
            let slot = &self.slots[*h];
            let dirty = slot.out.is_some() && slot.rendered != Some(slot.version);
            // A shader light has no reduced preview: it is always drawn at full resolution.
            let reducible = slot.gpu.shader().is_none();
            let factor = match (self.frame_budget_ms, self.forced_factor, self.full_ms(*h)) {
                _ if !reducible => 1,
                (Some(_), Some(f), _) if dirty => f,
                (Some(budget), None, Some(ms)) if dirty => preview::choose_factor(budget, ms, &self.costs),
                _ => 1,
            };
            if factor > 1 {
                let h = *h;
                let mut report = FrameReport::default();
                if rebuild {
                    // The cold sum first (an artist grabbed this light): then the preview.
                    let mut plan = Planner::new(self, &eval);
                    plan.cold(&self.shape.top);
                    let plan = plan.finish();
                    report = self.run(ctx, plan, None)?;
                    self.cold_for = Some(self.hot.clone());
                    report.cold_rebuilt = true;
                }
                let r = self.run_reduced(ctx, h, factor, flags, scale)?;
                self.state = FrameState::Interactive;
                let ns = |a: Option<u64>, b: Option<u64>| if rebuild { a.zip(b).map(|(a, b)| a + b) } else { b };
                return Ok(FrameReport {
                    lights_dispatched: report.lights_dispatched + r.lights_dispatched,
                    buffers_summed: report.buffers_summed + r.buffers_summed,
                    reduce_dispatches: report.reduce_dispatches,
                    nodes_summed: report.nodes_summed,
                    cold_rebuilt: rebuild,
                    gpu_ns_lights: ns(report.gpu_ns_lights, r.gpu_ns_lights),
                    gpu_ns_reduce: ns(report.gpu_ns_reduce, r.gpu_ns_reduce),
                    ..r
                });
            }
        }
        // The fused kernel displays in sRGB RGBA8 only (compiled in); another format takes the
        // plan below (the light into its buffer, then the reduce step with the display).
        let srgb8 = frame::display_flags(0.0, PixelFormat::SRGB8).0;
        if let (Some((flags, scale)), false, [h]) = (display, rebuild, hot.as_slice()) {
            let slot = &self.slots[*h];
            if flags == srgb8 && slot.out.is_some() && slot.rendered != Some(slot.version) {
                let report = self.run_fused(ctx, *h, scale)?;
                self.state = FrameState::Interactive;
                return Ok(report);
            }
        }
        let mut plan = Planner::new(self, &eval);
        if rebuild {
            // The cold sum: the emission and every subtree without a hot light, largest first
            // (about FANOUT - 1 items a level for each hot light).
            plan.cold(&self.shape.top);
        }
        let terms: Vec<Term> = hot.iter().map(|&i| plan.ensure(Item::Light(i))).collect();
        plan.sum(Target::Frame, Start::Base(Term::Cold), &terms, display.is_some());
        let plan = plan.finish();
        let report = self.run(ctx, plan, display)?;
        if rebuild {
            self.cold_for = Some(self.hot.clone());
        }
        self.state = FrameState::Interactive;
        Ok(FrameReport { cold_rebuilt: rebuild, ..report })
    }

    /// Renders the frame in the canonical order (the emission, then the partial-sum tree's
    /// top, every node summed from its items in rig order) and ends the edit: no light is hot
    /// afterwards. Only the nodes whose lights changed are summed again (O(log N) of them for
    /// one changed light). Bit-identical to [`render_batch`].
    pub fn settle(&mut self, ctx: &Context) -> Result<FrameReport> {
        self.settle_with(ctx, None)
    }

    fn settle_with(&mut self, ctx: &Context, display: Option<(u32, f32)>) -> Result<FrameReport> {
        if self.state == FrameState::Settled {
            return Ok(FrameReport { settled: true, ..Default::default() });
        }
        self.frame_pending = None;
        // Lights rendered with a general kernel get their own pipeline now, and render again
        // with it: the settled frame is the batch render's, bit for bit.
        for i in 0..self.slots.len() {
            if self.slots[i].general {
                self.warm_own(ctx, &self.slots[i].light)?;
                self.slots[i].general = false;
            }
            if self.slots[i].general_out {
                self.slots[i].general_out = false;
                self.slots[i].version = self.bump();
            }
        }
        self.reshape();
        let active = self.active_set();
        let eval = self.evaluate(&active);
        let mut plan = Planner::new(self, &eval);
        let terms: Vec<Term> = self.shape.top.iter().filter(|&&item| eval.nonempty(item)).map(|&item| plan.ensure(item)).collect();
        plan.sum(Target::Frame, Start::Ke, &terms, display.is_some());
        let plan = plan.finish();
        let report = self.run(ctx, plan, display)?;
        self.hot.clear();
        self.cold_for = None;
        self.state = FrameState::Settled;
        Ok(FrameReport { settled: true, ..report })
    }

    /// Rebuilds the tree's shape after lights were added, removed or renamed. A node over the
    /// same first and last light as before keeps its buffer (and, where its items are the
    /// same, its sum); buffers of nodes that are gone are kept for new ones.
    fn reshape(&mut self) {
        if !self.shape_stale {
            return;
        }
        let shape = Shape::build(&self.slots.iter().map(|s| s.rank).collect::<Vec<_>>());
        let uid = |(a, b): (usize, usize)| (self.slots[a].uid, self.slots[b].uid);
        let mut old: HashMap<(u64, u64), NodeSlot> = std::mem::take(&mut self.nodes).into_iter().map(|n| (n.span, n)).collect();
        let nodes: Vec<NodeSlot> =
            shape.spans.iter().map(|&span| old.remove(&uid(span)).unwrap_or(NodeSlot { span: uid(span), buf: None, sig: None })).collect();
        self.spare.extend(old.into_values().filter_map(|n| n.buf));
        self.nodes = nodes;
        self.shape = shape;
        self.shape_stale = false;
        self.cold_for = None;
    }

    /// What every node sums now: its items with an active light, and a signature of its sum
    /// (equal signatures: equal bits).
    fn evaluate(&self, active: &[bool]) -> Eval {
        let n = self.shape.nodes.len();
        let mut eval =
            Eval { leaf: Vec::with_capacity(self.slots.len()), sig: vec![None; n], kids: vec![Vec::new(); n], hot: vec![false; n] };
        for (i, s) in self.slots.iter().enumerate() {
            eval.leaf.push(active[i].then(|| mix(mix(s.uid) ^ s.version)));
        }
        let hot_light = |i: usize| self.hot.binary_search(&i).is_ok();
        for (j, items) in self.shape.nodes.iter().enumerate() {
            let kids: Vec<Item> = items.iter().copied().filter(|&c| eval.nonempty(c)).collect();
            eval.sig[j] = match kids.as_slice() {
                [] => None,
                [one] => eval.item_sig(*one),
                many => Some(many.iter().fold(0x9e37_79b9_7f4a_7c15, |h, &c| mix(h ^ eval.item_sig(c).unwrap()))),
            };
            eval.hot[j] = items.iter().any(|&c| match c {
                Item::Light(i) => hot_light(i),
                Item::Node(k) => eval.hot[k],
            });
            eval.kids[j] = kids;
        }
        eval
    }

    /// One submission: the planned light kernels, then the reduce steps (a folded light summed
    /// by a step is rendered into a scratch buffer right before it).
    fn run(&mut self, ctx: &Context, plan: Plan, display: Option<(u32, f32)>) -> Result<FrameReport> {
        // Subtrees over lights without buffers of their own, summed whole by tree batches (their
        // inner nodes never stored), then nodes over such lights summed by the batch that
        // renders them: which steps a batch does instead of a reduce dispatch.
        let mut seen = self.batch_seen.clone();
        let trees = self.tree_batches(ctx, &plan, &mut seen);
        let mut by_batch = vec![false; plan.steps.len()];
        let mut inner = vec![false; self.nodes.len()];
        for t in &trees {
            t.steps.iter().for_each(|&k| by_batch[k] = true);
            t.inner.iter().for_each(|&j| inner[j] = true);
        }
        let summed = self.summing_batches(ctx, &plan, &by_batch, &mut seen);
        for &(k, _) in summed.iter().flatten() {
            by_batch[k] = true;
        }
        // Buffers first: nodes summed for the first time (not those a tree sums in registers
        // only), and enough scratch buffers.
        for step in &plan.steps {
            if let Target::Node(j) = step.target {
                if self.nodes[j].buf.is_none() && !inner[j] {
                    self.nodes[j].buf = Some(match self.spare.pop() {
                        Some(b) => b,
                        None => Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?,
                    });
                }
            }
        }
        let folded = |t: &Term| matches!(t, Term::Light(i) if self.slots[*i].out.is_none());
        let need = plan
            .steps
            .iter()
            .zip(&by_batch)
            .filter(|(_, &b)| !b)
            .map(|(s, _)| s.terms.iter().chain(s.base()).filter(|t| folded(t)).count())
            .max()
            .unwrap_or(0);
        while self.scratch.len() < need {
            self.scratch.push(Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?);
        }

        // Everything the dispatches borrow, built first. A light dispatch is (slot, target).
        let (w, h) = (self.cache.width(), self.cache.height());
        let slots = &self.slots;
        let nodes = &self.nodes;
        let mut light_jobs: Vec<(usize, &Buffer)> = plan.render.iter().map(|&i| (i, slots[i].out.as_ref().unwrap())).collect();
        let first_jobs = light_jobs.len();
        let mut step_jobs: Vec<(usize, usize)> = Vec::new(); // light jobs (first, end) before each step
        let mut steps: Vec<(Vec<&Buffer>, ReducePush, Arc<Pipeline>)> = Vec::new();
        for (step, _) in plan.steps.iter().zip(&by_batch).filter(|(_, &b)| !b) {
            let first = light_jobs.len();
            let mut scratch = self.scratch.iter();
            let mut buffer = |t: &Term| -> &Buffer {
                match *t {
                    Term::Cold => &self.cold,
                    Term::Node(j) => nodes[j].buf.as_ref().expect("summed nodes have buffers"),
                    Term::Light(i) => match &slots[i].out {
                        Some(b) => b,
                        None => {
                            let b = scratch.next().expect("scratch buffers were allocated for this step");
                            light_jobs.push((i, b));
                            b
                        }
                    },
                }
            };
            let base = step.base().map(&mut buffer);
            let bufs: Vec<&Buffer> = step.terms.iter().map(&mut buffer).collect();
            step_jobs.push((first, light_jobs.len()));
            let acc = match step.target {
                Target::Cold => &self.cold,
                Target::Frame => &self.frame,
                Target::Node(j) => nodes[j].buf.as_ref().unwrap(),
            };
            let start = match step.start {
                Start::Ke => self.cache.ke(),
                Start::Base(_) => base.expect("a step from a base has its buffer"),
                Start::Acc => acc,
            };
            let (shown, scale) = match (step.show, display) {
                (true, Some((f, s))) => (Some(f), s),
                _ => (None, 1.0),
            };
            let pipeline = self.frame_pipelines.reduce(ctx, bufs.len(), frame::ReduceSpec::display_of(shown))?;
            let bindings = frame::reduce_bindings(acc, start, self.cache.coverage(), &bufs, &self.pixels_out, &self.dummy);
            steps.push((bindings, ReducePush { width: w, height: h, scale, unused: 0 }, pipeline));
        }
        // The light jobs before the first step and before each step, as dispatches: lights of one
        // specialization in batches where there are several, the others alone.
        let ranges: Vec<std::ops::Range<usize>> =
            std::iter::once(0..first_jobs).chain(step_jobs.iter().map(|&(first, end)| first..end)).collect();
        let mut units: Vec<Vec<Unit>> = ranges.into_iter().map(|r| self.batch_units(ctx, &light_jobs, r, &mut seen)).collect();
        // The tree and summing batches go first: they read no other sum.
        let lights_summed: usize =
            summed.iter().flatten().map(|(_, run)| run.len()).sum::<usize>() + trees.iter().map(|t| t.lights.len()).sum::<usize>();
        let nodes_summed_by_batches: usize = summed.iter().map(Vec::len).sum::<usize>()
            + trees.iter().map(|t| t.inner.len() + usize::from(matches!(t.target, Target::Node(_)))).sum::<usize>();
        let frame_summed_by_batch = trees.iter().any(|t| matches!(t.target, Target::Frame | Target::Cold));
        let tree_batches = trees.len();
        // Whether the display pixels are written by a reduce step (a tree batch writes none:
        // the caller displays the frame on its own).
        let shown = plan.steps.iter().zip(&by_batch).any(|(s, &b)| s.show && !b);
        units[0].splice(0..0, summed.into_iter().map(Unit::Sums));
        units[0].splice(0..0, trees.into_iter().map(Unit::Tree));
        let batches: Vec<gpu::LightBatch> = units
            .iter()
            .flatten()
            .filter_map(|u| match u {
                Unit::Batch(ks) => {
                    let lights: Vec<&GpuLight> = ks.iter().map(|&k| &slots[light_jobs[k].0].gpu).collect();
                    let outs: Vec<&Buffer> = ks.iter().map(|&k| light_jobs[k].1).collect();
                    Some(gpu::LightBatch::new(ctx, &self.cache, &lights, &outs))
                }
                Unit::Sums(group) => {
                    let lights: Vec<&GpuLight> = group.iter().flat_map(|(_, run)| run).map(|&i| &slots[i].gpu).collect();
                    let lens: Vec<usize> = group.iter().map(|(_, run)| run.len()).collect();
                    let outs: Vec<&Buffer> = group
                        .iter()
                        .map(|&(k, _)| match plan.steps[k].target {
                            Target::Node(j) => nodes[j].buf.as_ref().expect("summed nodes have buffers"),
                            _ => unreachable!("only nodes are summed by batches"),
                        })
                        .collect();
                    Some(gpu::LightBatch::summing(ctx, &self.cache, &lights, &lens, &outs))
                }
                Unit::Tree(tree) => {
                    let lights: Vec<&GpuLight> = tree.lights.iter().map(|&i| &slots[i].gpu).collect();
                    let out = match tree.target {
                        Target::Node(j) => nodes[j].buf.as_ref().expect("a tree's node has a buffer"),
                        Target::Cold => &self.cold,
                        Target::Frame => &self.frame,
                    };
                    let start = tree.ke.then(|| self.cache.ke());
                    Some(gpu::LightBatch::tree(ctx, &self.cache, &lights, &tree.adds, start, out))
                }
                Unit::One(_) => None,
            })
            .collect::<Result<_>>()?;
        let batch_bindings: Vec<_> = batches.iter().map(|b| b.bindings()).collect();
        // The lights rendered alone, in the order of their units: pipeline, bindings, push. Only
        // theirs: a light pipeline in the context's cache stands for one that is compiled
        // (gpu::warm), so none is made that is not dispatched.
        let mut singles = Vec::new();
        for u in units.iter().flatten() {
            if let Unit::One(k) = *u {
                let (i, out) = light_jobs[k];
                let gpu = &slots[i].gpu;
                singles.push((
                    gpu.pipeline_of(ctx, &self.cache, Variant::Plain, slots[i].general)?,
                    gpu.bindings(&self.cache, out),
                    gpu.push(&self.cache),
                ));
            }
        }
        let general = light_jobs.iter().filter(|&&(i, _)| slots[i].general).count();

        let mut dispatches: Vec<Dispatch> = Vec::with_capacity(light_jobs.len() + steps.len());
        // Per dispatch: what it renders.
        let mut light_of: Vec<Rendered> = Vec::new();
        let (mut next_single, mut next_batch) = (0, 0);
        // units[0]: the lights before the steps; units[r]: those of step r - 1, then the step.
        for (r, units) in units.iter().enumerate() {
            for u in units {
                match u {
                    Unit::One(k) => {
                        let (pipeline, bindings, push) = &singles[next_single];
                        next_single += 1;
                        dispatches.push(Dispatch::new(pipeline, bindings, w, h).push(push));
                        light_of.push(Rendered::Light(light_jobs[*k].0));
                    }
                    Unit::Batch(_) | Unit::Sums(_) | Unit::Tree(_) => {
                        let batch = &batches[next_batch];
                        dispatches.push(batch.dispatch(&batch_bindings[next_batch]));
                        next_batch += 1;
                        light_of.push(Rendered::Batch(batch.len()));
                    }
                }
            }
            if let Some((bindings, push, pipeline)) = r.checked_sub(1).map(|s| &steps[s]) {
                dispatches.push(Dispatch::new(pipeline, bindings, w, h).push(push));
                light_of.push(Rendered::Sum);
            }
        }
        let light_dispatches = light_of.iter().filter(|r| !matches!(r, Rendered::Sum)).count();
        let times = if self.submit_slice == 0 {
            ctx.submit(&dispatches)
        } else {
            // Slices of about submit_slice lights: a batch weighs its lights.
            let weights: Vec<usize> = light_of.iter().map(|r| if let Rendered::Batch(n) = r { *n } else { 1 }).collect();
            let mut all = Some(Vec::with_capacity(dispatches.len()));
            let mut r = Ok(());
            for slice in slices(&weights, self.submit_slice).into_iter().map(|s| &dispatches[s]) {
                r = self.check_abort().and_then(|_| ctx.submit_background(slice)).map(|t| match (t, all.as_mut()) {
                    (Some(t), Some(a)) => a.extend(t),
                    _ => all = None,
                });
                if r.is_err() {
                    break;
                }
            }
            r.map(|_| all)
        };
        let mut report = FrameReport {
            lights_dispatched: light_jobs.len() + lights_summed,
            light_dispatches,
            buffers_summed: plan
                .steps
                .iter()
                .map(|s| s.terms.len() + usize::from(matches!(s.start, Start::Base(Term::Light(_) | Term::Node(_)))))
                .sum(),
            reduce_dispatches: steps.len(),
            nodes_summed: plan.computed.len(),
            nodes_summed_by_batches,
            tree_batches,
            frame_summed_by_batch,
            general,
            displayed: display.is_some() && shown,
            ..Default::default()
        };
        drop(dispatches);
        drop(steps);
        drop(singles);
        drop(batch_bindings);
        drop(batches);
        // Every light rendered, into its own buffer or a scratch one (a folded light).
        let mut rendered: Vec<usize> = light_jobs.iter().map(|&(i, _)| i).collect();
        rendered.sort_unstable();
        rendered.dedup();
        drop(light_jobs);
        // A shader light whose loops ran to their limit wrote an output not to be used: the
        // frame fails as a failed submission does, and the light renders again next time.
        // (Every light's status is read, so that each is cleared for the next frame.)
        let times = times.and_then(|t| {
            let stopped: Vec<Error> = rendered.iter().filter_map(|&i| self.slots[i].gpu.check_status().err()).collect();
            stopped.into_iter().next().map_or(Ok(t), Err)
        });
        let times = match times {
            Ok(t) => t,
            Err(e) => {
                // A failed or stopped submission leaves sums half written: trust none of them.
                self.distrust_sums();
                return Err(e);
            }
        };
        if let Some(t) = times {
            let sum = |f: fn(&Rendered) -> bool| t.iter().zip(&light_of).filter(|(_, r)| f(r)).map(|(t, _)| t).sum();
            report.gpu_ns_lights = Some(sum(|r| !matches!(r, Rendered::Sum)));
            report.gpu_ns_reduce = Some(sum(|r| matches!(r, Rendered::Sum)));
            // A light's own kernel time, for the frame budget's predictions (a batch's share
            // of its dispatch is not what the light costs alone).
            for (t, r) in t.iter().zip(&light_of) {
                if let Rendered::Light(i) = *r {
                    self.slots[i].full_ms = Some(preview::mean(self.slots[i].full_ms, *t as f64 / 1e6));
                }
            }
        }
        for &i in &plan.render {
            self.slots[i].rendered = Some(self.slots[i].version);
            self.slots[i].general_out = self.slots[i].general;
        }
        for &(j, sig) in &plan.computed {
            // A tree's inner node was summed in registers: its buffer holds what it held.
            self.nodes[j].sig = if inner[j] { None } else { Some(sig) };
        }
        self.batch_seen = seen;
        Ok(report)
    }

    /// The subtrees of the plan that tree batches sum whole ([`gpu::LightBatch::tree`]): a
    /// target (a node, the cold sum or the frame) whose steps' items are all lights without a
    /// buffer of their own, batchable without a shadow mask, not on their general kernel and of
    /// one specialization, or nodes of such items summed in this plan, at most
    /// [`gpu::TREE_CAPACITY`] lights and [`gpu::TREE_STACK`] values deep: the largest such
    /// subtrees of at least a batch's worth of lights, where the tree pipeline pays (the rule of
    /// [`Scheduler::batch_units`]). Their inner nodes are summed in registers only, so never in
    /// a live session, whose later grabs and edits read the tree's inner sums: only where every
    /// frame renders its lights again (a sequence with a cache per frame) or renders once.
    fn tree_batches(&self, ctx: &Context, plan: &Plan, seen: &mut HashMap<gpu::LightSpec, usize>) -> Vec<TreeBatch> {
        if self.live || self.batch < 2 {
            return Vec::new();
        }
        // Each target's steps and items: its start's term (or the emission), then its terms.
        let mut sums: HashMap<Target, Sum> = HashMap::new();
        let mut order = Vec::new();
        let mut refs = vec![0usize; self.nodes.len()];
        for (k, step) in plan.steps.iter().enumerate() {
            let sum = sums.entry(step.target).or_insert_with(|| {
                order.push(step.target);
                Sum::default()
            });
            match step.start {
                // A second start: the target is summed twice (not a tree's).
                Start::Ke | Start::Base(_) if !sum.steps.is_empty() => sum.twice = true,
                Start::Ke => sum.ke = true,
                Start::Base(t) => sum.items.push(t),
                Start::Acc => {}
            }
            sum.steps.push(k);
            sum.items.extend(step.terms.iter().copied());
        }
        for t in sums.values().flat_map(|s| &s.items) {
            if let Term::Node(j) = *t {
                refs[j] += 1;
            }
        }
        let mut out = Vec::new();
        let mut todo: Vec<Target> = order.into_iter().filter(|t| !matches!(t, Target::Node(j) if refs[*j] > 0)).collect();
        while let Some(target) = todo.pop() {
            let mut tree = TreeBatch { target, steps: Vec::new(), inner: Vec::new(), lights: Vec::new(), adds: Vec::new(), ke: false };
            let mut spec = None;
            let fits = self.tree_program(&sums, &refs, target, true, &mut spec, &mut tree)
                && tree.lights.len() <= gpu::TREE_CAPACITY
                && gpu::check_tree_program(&tree.adds, tree.ke).is_none();
            match spec {
                Some(spec) if fits && tree.lights.len() >= gpu::BATCH_CAPACITY => {
                    let kind = gpu::BatchKind::Tree;
                    let count = seen.entry(gpu::LightSpec { multi: kind as u32, ..spec }).or_default();
                    *count += tree.lights.len();
                    if *count >= BATCH_AFTER || gpu::is_batch_warm(ctx, spec, kind, self.cache.has_fragments()) {
                        out.push(tree);
                    }
                }
                // Too small to pay for a dispatch of its own: the summing batches' part.
                Some(_) if fits => {}
                // Its children may be trees.
                _ => todo.extend(sums[&target].items.iter().filter_map(|t| match *t {
                    Term::Node(j) if sums.contains_key(&Target::Node(j)) => Some(Target::Node(j)),
                    _ => None,
                })),
            }
        }
        out
    }

    /// Appends `target`'s sum to `tree` as a stack program (post-order: each item, then one
    /// addition for every item after the first, or for every item after the emission at a
    /// `root` that starts from it). False where an item cannot be a tree's: a light that is not
    /// tree-batchable or of another specialization than `spec` (the first light's), a node not
    /// summed in this plan or read twice, the cold sum.
    fn tree_program(
        &self,
        sums: &HashMap<Target, Sum>,
        refs: &[usize],
        target: Target,
        root: bool,
        spec: &mut Option<gpu::LightSpec>,
        tree: &mut TreeBatch,
    ) -> bool {
        let Some(sum) = sums.get(&target) else { return false };
        if sum.twice || (sum.ke && !root) {
            return false;
        }
        if root {
            tree.ke = sum.ke;
        }
        tree.steps.extend(&sum.steps);
        for (n, item) in sum.items.iter().enumerate() {
            match *item {
                Term::Light(i) => {
                    let slot = &self.slots[i];
                    let own = slot.gpu.spec();
                    if slot.out.is_some() || slot.general || !gpu::tree_batchable(&self.cache, &slot.gpu) || *spec.get_or_insert(own) != own
                    {
                        return false;
                    }
                    tree.lights.push(i);
                    tree.adds.push(0);
                }
                Term::Node(j) => {
                    if refs[j] != 1 || !self.tree_program(sums, refs, Target::Node(j), false, spec, tree) {
                        return false;
                    }
                    tree.inner.push(j);
                }
                Term::Cold => return false,
            }
            if n > 0 || sum.ke {
                *tree.adds.last_mut().expect("an item pushed a light") += 1;
            }
        }
        true
    }

    /// The plan's steps that summing batches do ([`gpu::LightBatch::summing`]), grouped into
    /// batches: a node's step whose items are all lights without a buffer of their own (over
    /// the buffer budget, which the step would otherwise render into scratch buffers and sum),
    /// batchable, not on their general kernel and of one specialization, at most a batch's
    /// worth; steps of one specialization share a batch while their lights fit. The same pays
    /// rule as [`Scheduler::batch_units`], on the summing pipeline. Each batch lists its steps
    /// with their lights (the step's start, then its terms).
    fn summing_batches(
        &self,
        ctx: &Context,
        plan: &Plan,
        taken: &[bool],
        seen: &mut HashMap<gpu::LightSpec, usize>,
    ) -> Vec<Vec<(usize, Vec<usize>)>> {
        if self.batch < 2 {
            return Vec::new();
        }
        let mut groups: std::collections::BTreeMap<gpu::LightSpec, Vec<(usize, Vec<usize>)>> = Default::default();
        for (k, step) in plan.steps.iter().enumerate().filter(|&(k, _)| !taken[k]) {
            let (Target::Node(_), Start::Base(first)) = (step.target, step.start) else { continue };
            let lights: Option<Vec<usize>> =
                std::iter::once(&first).chain(&step.terms).map(|t| if let Term::Light(i) = *t { Some(i) } else { None }).collect();
            let Some(lights) = lights else { continue };
            let spec = self.slots[lights[0]].gpu.spec();
            let fits = lights.len() <= self.batch
                && lights.iter().all(|&i| {
                    let slot = &self.slots[i];
                    slot.out.is_none() && !slot.general && slot.gpu.spec() == spec && gpu::batchable(&self.cache, &slot.gpu)
                });
            if fits {
                groups.entry(spec).or_default().push((k, lights));
            }
        }
        let mut out = Vec::new();
        for (spec, steps) in groups {
            // Counted apart from the plain batches' lights (each pipeline pays for itself): the
            // lights of a declined step are counted again there, as scratch renders.
            let count = seen.entry(gpu::LightSpec { multi: gpu::BatchKind::Runs as u32, ..spec }).or_default();
            *count += steps.iter().map(|(_, run)| run.len()).sum::<usize>();
            if *count < BATCH_AFTER && !gpu::is_batch_warm(ctx, spec, gpu::BatchKind::Runs, self.cache.has_fragments()) {
                continue;
            }
            let (mut group, mut lights) = (Vec::new(), 0);
            for (k, run) in steps {
                if lights + run.len() > self.batch {
                    out.push(std::mem::take(&mut group));
                    lights = 0;
                }
                lights += run.len();
                group.push((k, run));
            }
            out.push(group);
        }
        out
    }

    /// The light jobs `range` of `jobs` as dispatches: lights that can be batched
    /// ([`gpu::batchable`], not on their general kernel) grouped by specialization in batches of
    /// up to `self.batch` where the batch pipeline pays ([`BATCH_AFTER`], counted in `seen`),
    /// the rest (and a group of one) alone.
    fn batch_units(
        &self,
        ctx: &Context,
        jobs: &[(usize, &Buffer)],
        range: std::ops::Range<usize>,
        seen: &mut HashMap<gpu::LightSpec, usize>,
    ) -> Vec<Unit> {
        let mut groups: std::collections::BTreeMap<gpu::LightSpec, Vec<usize>> = Default::default();
        let mut units = Vec::new();
        for k in range {
            let slot = &self.slots[jobs[k].0];
            if self.batch > 1 && !slot.general && gpu::batchable(&self.cache, &slot.gpu) {
                groups.entry(slot.gpu.spec()).or_default().push(k);
            } else {
                units.push(Unit::One(k));
            }
        }
        for (spec, ks) in groups {
            let count = seen.entry(gpu::LightSpec { multi: gpu::BatchKind::Outputs as u32, ..spec }).or_default();
            if ks.len() > 1 {
                *count += ks.len();
            }
            if ks.len() == 1
                || (*count < BATCH_AFTER && !gpu::is_batch_warm(ctx, spec, gpu::BatchKind::Outputs, self.cache.has_fragments()))
            {
                units.extend(ks.into_iter().map(Unit::One));
                continue;
            }
            for chunk in ks.chunks(self.batch) {
                units.push(if chunk.len() == 1 { Unit::One(chunk[0]) } else { Unit::Batch(chunk.to_vec()) });
            }
        }
        units
    }

    /// After a failed frame: no partial sum, and not the cold sum, is trusted again.
    fn distrust_sums(&mut self) {
        for n in &mut self.nodes {
            n.sig = None;
        }
        self.cold_for = None;
    }

    /// One dispatch: light `index`'s kernel, fused with frame = cold + it and the display in
    /// [`PixelFormat::SRGB8`] (compiled in: light_main.glsl FUSE).
    fn run_fused(&mut self, ctx: &Context, index: usize, scale: f32) -> Result<FrameReport> {
        let slot = &self.slots[index];
        let pipeline = slot.gpu.pipeline_of(ctx, &self.cache, Variant::Fused, slot.general)?;
        let general = slot.general;
        let out = slot.out.as_ref().expect("a hot light has a buffer of its own");
        let bindings = slot.gpu.fused_bindings(&self.cache, out, &self.cold, &self.frame, &self.pixels_out);
        let mut push = slot.gpu.push(&self.cache);
        push.display_scale = scale;
        let t = std::time::Instant::now();
        let times = ctx.submit(&[Dispatch::new(&pipeline, &bindings, self.cache.width(), self.cache.height()).push(&push)])?;
        if let Err(e) = self.slots[index].gpu.check_status() {
            // The frame holds the stopped shader's output: sum it again next time.
            self.distrust_sums();
            return Err(e);
        }
        let ms = times.as_ref().map_or(t.elapsed().as_secs_f64() * 1e3, |t| t[0] as f64 / 1e6);
        self.slots[index].full_ms = Some(preview::mean(self.slots[index].full_ms, ms));
        self.slots[index].rendered = Some(self.slots[index].version);
        self.slots[index].general_out = general;
        Ok(FrameReport {
            lights_dispatched: 1,
            buffers_summed: 1,
            displayed: true,
            general: usize::from(general),
            gpu_ns_lights: times.map(|t| t[0]),
            ..Default::default()
        })
    }

    /// Two dispatches: light `index` at 1/`factor` resolution into the preview's low planes,
    /// then the upsample pass writing frame = cold + the upsampled light and the display pixels.
    /// The light's own buffer is left as it was and the light stays dirty: the settle renders
    /// it at full resolution.
    fn run_reduced(&mut self, ctx: &Context, index: usize, factor: u32, display_flags: u32, scale: f32) -> Result<FrameReport> {
        let ready = self.preview.as_mut().expect("a frame budget makes the preview").prepare(ctx, factor)?;
        let slot = &self.slots[index];
        let pipeline = slot.gpu.pipeline_of(ctx, &self.cache, Variant::Reduced, slot.general)?;
        let general = usize::from(slot.general);
        let preview = self.preview.as_ref().expect("a frame budget makes the preview");
        let bindings = slot.gpu.bindings(&self.cache, &preview.low);
        let push = slot.gpu.reduced_push(&self.cache, factor);
        let kr = slot.light.kind == crate::light::LightType::Dome;
        let up_push = self.upsample_push(factor, display_flags, scale);
        let up_bindings = self.upsample_bindings(factor, &self.frame);
        let (w, h) = (self.width(), self.height());
        let (upsample, writes_frame) = preview.pipeline(ready, kr, up_push.flags);
        let t = std::time::Instant::now();
        let times = ctx.submit(&[
            Dispatch::new(&pipeline, &bindings, w.div_ceil(factor), h.div_ceil(factor)).push(&push),
            Dispatch::new(upsample, &up_bindings, w, preview::bands(h, factor)).push(&up_push),
        ])?;
        self.frame_pending = (!writes_frame).then_some(PendingFrame { factor, specular_kr: kr });
        let wall = t.elapsed().as_secs_f64() * 1e3;
        let ff = (factor * factor) as f64;
        let (light_ms, pass_ms) = match &times {
            Some(t) => (t[0] as f64 / 1e6, t[1] as f64 / 1e6),
            None => {
                let light_ms = self.slots[index].full_ms.unwrap_or(0.0) / ff;
                (light_ms, (wall - light_ms).max(0.0))
            }
        };
        if times.is_some() {
            self.slots[index].full_ms = Some(preview::mean(self.slots[index].full_ms, light_ms * ff));
        }
        if ready {
            // The pass that computed the weights is a one-off: the mean is of passes reading them.
            self.costs.pass_ms = Some(preview::mean(self.costs.pass_ms, pass_ms));
        } else {
            self.preview.as_mut().expect("a frame budget makes the preview").computed(factor);
        }
        Ok(FrameReport {
            lights_dispatched: 1,
            buffers_summed: 1,
            displayed: true,
            gpu_ns_lights: times.as_ref().map(|t| t[0]),
            gpu_ns_reduce: times.as_ref().map(|t| t[1]),
            reduced: Some(Reduction { light: index, factor }),
            general,
            ..Default::default()
        })
    }

    /// The HDR frame: planar RGB (premultiplied by coverage), width*height floats per plane.
    pub fn frame_buffer(&mut self, ctx: &Context) -> Result<&Buffer> {
        self.write_pending_frame(ctx)?;
        Ok(&self.frame)
    }

    /// Writes the float frame a drag frame left unwritten ([`PendingFrame`]): the same pass, from
    /// the same low planes and cold sum, with the pipeline that writes it (and display pixels,
    /// which whoever reads them writes again).
    fn write_pending_frame(&mut self, ctx: &Context) -> Result<()> {
        let Some(p) = self.frame_pending else {
            return Ok(());
        };
        let push = self.upsample_push(p.factor, 0, 1.0);
        let bindings = self.upsample_bindings(p.factor, &self.frame);
        let pipeline = self.preview.as_ref().expect("a frame budget makes the preview").frame_pipeline(p.specular_kr);
        ctx.submit(&[Dispatch::new(pipeline, &bindings, self.width(), preview::bands(self.height(), p.factor)).push(&push)])?;
        self.frame_pending = None;
        Ok(())
    }

    /// Light `index`'s contribution (planar RGB floats, premultiplied), e.g. for light-group
    /// AOVs: its buffer's content after a frame, or rendered now for a folded light.
    pub fn light_contribution(&mut self, ctx: &Context, index: usize) -> Result<Vec<f32>> {
        self.check_index(index)?;
        if let (Some(out), Some(v)) = (&self.slots[index].out, self.slots[index].rendered) {
            if v == self.slots[index].version {
                return out.read::<f32>();
            }
        }
        let tmp = Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?;
        gpu::render_light(ctx, &self.cache, &self.slots[index].gpu, &tmp)?;
        // A shader light stopped at its loop limit gives no contribution to use.
        self.slots[index].gpu.check_status()?;
        tmp.read::<f32>()
    }

    /// Runs the display transform on the current frame and reads the pixels back:
    /// width*height*4 bytes (RGBA8) or *8 (RGBA16F, little-endian halves).
    pub fn read_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, Option<u64>)> {
        self.write_pending_frame(ctx)?;
        let push = FrameDisplayPush::new(self.width(), self.height(), exposure, format);
        let bindings = [&self.frame, self.cache.coverage(), &self.pixels_out];
        let t = ctx.dispatch(&frame::display_dispatch(&self.frame_pipelines, &bindings, &push))?;
        let n = self.cache.pixels() * format.bytes_per_pixel();
        let mut bytes = vec![0u8; n];
        self.pixels_out.read_into(0, &mut bytes)?;
        Ok((bytes, t))
    }

    /// The cache's own emission as the frame adds it (premultiplied, planar RGB floats): the
    /// part of the frame no light contributes, for an emission AOV.
    pub fn emission(&self) -> Result<Vec<f32>> {
        self.cache.ke().read::<f32>()
    }

    /// The HDR frame read back: planar RGB floats.
    pub fn read_frame(&mut self, ctx: &Context) -> Result<Vec<f32>> {
        self.write_pending_frame(ctx)?;
        self.frame.read::<f32>()
    }
}

/// Renders a rig from scratch in the canonical order: the reference a settled interactive
/// frame must equal bit for bit. Returns planar RGB floats.
pub fn render_batch(ctx: &Context, cache: &CacheData, rig: &Rig) -> Result<Vec<f32>> {
    let mut s = Scheduler::new(ctx, cache, rig)?;
    s.read_frame(ctx)
}

/// A light kernel's cost, relative to a light of colour and falloff only (1): what re-rendering
/// a folded light costs, to spend the buffer budget on the lights that would cost most. From
/// compute/tests/lights.rs kernel_time_report on lavapipe at 720x301 (simple 3.1 ms, shape + z
/// range + falloff + barn doors 6.2, every component 12.7) and bench/ (noise and cookies the
/// heaviest single parts); only the order matters.
fn render_cost(light: &Light) -> f32 {
    let mut cost = 1.0;
    cost += 0.6 * [light.shape.is_some(), light.zrange.is_some(), light.barndoors.is_some()].iter().filter(|&&b| b).count() as f32;
    cost += if light.cookie.is_some() { 1.5 } else { 0.0 };
    cost += if light.noise.is_some() { 2.0 } else { 0.0 };
    cost += 0.8 * light.blockers.len() as f32;
    cost += if light.shadow.is_some() { 0.5 } else { 0.0 };
    cost += if light.environment.is_some() { 1.0 } else { 0.0 };
    cost
}

/// Runs `f` on `light` with `links` (its linking with names matched against the cache's
/// objects) in place of its own linking: what its kernel shades, without copying the light (its
/// cookie or environment can be megabytes). A light without names is its own links.
fn with_links<T>(light: &mut Light, links: &Option<Linking>, f: impl FnOnce(&Light) -> T) -> T {
    if light.link_names.is_empty() {
        return f(light);
    }
    let own = std::mem::replace(&mut light.linking, links.clone());
    let out = f(light);
    light.linking = own;
    out
}

/// A node's buffer and what it holds.
struct NodeSlot {
    /// The node's first and last light (their uids): how a reshaped tree finds its buffer.
    span: (u64, u64),
    buf: Option<Buffer>,
    /// The signature ([`Eval`]) of the sum `buf` holds.
    sig: Option<u64>,
}

/// The tree's state for one frame ([`Scheduler::evaluate`]).
struct Eval {
    /// Per light: its signature (uid and version) if active, None if not.
    leaf: Vec<Option<u64>>,
    /// Per node: the signature of its sum (None: no active light under it).
    sig: Vec<Option<u64>>,
    /// Per node: its items that have an active light under them.
    kids: Vec<Vec<Item>>,
    /// Per node: whether a hot light is under it.
    hot: Vec<bool>,
}

impl Eval {
    fn item_sig(&self, item: Item) -> Option<u64> {
        match item {
            Item::Light(i) => self.leaf[i],
            Item::Node(j) => self.sig[j],
        }
    }

    fn nonempty(&self, item: Item) -> bool {
        self.item_sig(item).is_some()
    }
}

/// splitmix64's finaliser: mixes signatures.
fn mix(mut h: u64) -> u64 {
    h = h.wrapping_add(0x9e37_79b9_7f4a_7c15);
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// A light dispatch of a frame: light job k alone, or a batch of jobs.
enum Unit {
    One(usize),
    Batch(Vec<usize>),
    /// A summing batch: these plan steps (nodes over lights without buffers of their own) with
    /// their lights, each step's sum into its node.
    Sums(Vec<(usize, Vec<usize>)>),
    /// A tree batch: a subtree's sum into its target.
    Tree(TreeBatch),
}

/// A target's part of a plan ([`Scheduler::tree_batches`]): its steps, whether it starts from
/// the emission, its items in order, and whether a later step starts it again.
#[derive(Default)]
struct Sum {
    steps: Vec<usize>,
    ke: bool,
    items: Vec<Term>,
    twice: bool,
}

/// A subtree summed by one tree batch ([`gpu::LightBatch::tree`]).
struct TreeBatch {
    target: Target,
    /// The plan's steps it does instead of reduce dispatches: the target's and its nodes'.
    steps: Vec<usize>,
    /// The nodes under the target: summed in registers, their buffers not written.
    inner: Vec<usize>,
    /// The program: its lights (slot indices) with the additions after each.
    lights: Vec<usize>,
    adds: Vec<u32>,
    /// Whether the stack starts with the emission.
    ke: bool,
}

/// What a submitted dispatch did.
enum Rendered {
    /// Rendered this light (slot index) alone.
    Light(usize),
    /// Rendered a batch of this many lights.
    Batch(usize),
    /// A reduce step.
    Sum,
}

/// Consecutive ranges of `weights` of about `limit` each (at least one item a range).
fn slices(weights: &[usize], limit: usize) -> Vec<std::ops::Range<usize>> {
    let (mut out, mut start, mut acc) = (Vec::new(), 0, 0);
    for (k, &w) in weights.iter().enumerate() {
        if acc > 0 && acc + w > limit {
            out.push(start..k);
            start = k;
            acc = 0;
        }
        acc += w;
    }
    if start < weights.len() {
        out.push(start..weights.len());
    }
    out
}

/// Where a value to sum lives.
#[derive(Clone, Copy, Debug)]
enum Term {
    /// A light's buffer (a scratch buffer rendered just before, for a folded light).
    Light(usize),
    /// A node's buffer.
    Node(usize),
    /// The cold sum.
    Cold,
}

/// What a reduce step writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Target {
    Node(usize),
    Cold,
    Frame,
}

/// What a reduce step starts from.
#[derive(Clone, Copy, Debug)]
enum Start {
    /// The cache's emission.
    Ke,
    /// A copy of another sum.
    Base(Term),
    /// The target's own content (a later step of a chain).
    Acc,
}

/// One reduce dispatch: target = start + terms, in order.
struct Step {
    target: Target,
    start: Start,
    terms: Vec<Term>,
    show: bool,
}

impl Step {
    fn base(&self) -> Option<&Term> {
        match &self.start {
            Start::Base(t) => Some(t),
            _ => None,
        }
    }
}

/// A frame's work: light kernels into the lights' own buffers, then the reduce steps in order;
/// the nodes summed, with the signatures their buffers hold afterwards.
struct Plan {
    render: Vec<usize>,
    steps: Vec<Step>,
    computed: Vec<(usize, u64)>,
}

/// Builds a [`Plan`]: what must be rendered and summed, children before parents, for the sums
/// a frame reads to be up to date.
struct Planner<'a> {
    s: &'a Scheduler,
    eval: &'a Eval,
    queued: Vec<bool>,
    planned: Vec<bool>,
    plan: Plan,
}

impl<'a> Planner<'a> {
    fn new(s: &'a Scheduler, eval: &'a Eval) -> Self {
        Planner {
            s,
            eval,
            queued: vec![false; s.slots.len()],
            planned: vec![false; s.nodes.len()],
            plan: Plan { render: Vec::new(), steps: Vec::new(), computed: Vec::new() },
        }
    }

    fn finish(self) -> Plan {
        self.plan
    }

    /// Where an item's sum lives: a node with one active item is that item's sum.
    fn term(&self, item: Item) -> Term {
        match item {
            Item::Light(i) => Term::Light(i),
            Item::Node(j) => match self.eval.kids[j].as_slice() {
                [one] => self.term(*one),
                _ => Term::Node(j),
            },
        }
    }

    /// Plans what makes `item`'s sum current (its light rendered, its node summed again from
    /// its items) and says where it lives.
    fn ensure(&mut self, item: Item) -> Term {
        let t = self.term(item);
        match t {
            Term::Light(i) => {
                let slot = &self.s.slots[i];
                if slot.out.is_some() && slot.rendered != Some(slot.version) && !self.queued[i] {
                    self.queued[i] = true;
                    self.plan.render.push(i);
                }
            }
            Term::Node(j) => {
                let sig = self.eval.sig[j];
                if !self.planned[j] && self.s.nodes[j].sig != sig {
                    self.planned[j] = true;
                    let kids = self.eval.kids[j].clone();
                    let terms: Vec<Term> = kids.into_iter().map(|k| self.ensure(k)).collect();
                    self.sum(Target::Node(j), Start::Base(terms[0]), &terms[1..], false);
                    self.plan.computed.push((j, sig.expect("a summed node has active lights")));
                }
            }
            Term::Cold => {}
        }
        t
    }

    /// The cold sum's step: the emission and every subtree under `top` without a hot light,
    /// largest first (about FANOUT - 1 items a level for each hot light).
    fn cold(&mut self, top: &[Item]) {
        let mut cover = Vec::new();
        for &item in top {
            self.cover(item, &mut cover);
        }
        self.sum(Target::Cold, Start::Ke, &cover, false);
    }

    /// Adds to `out` the sums under `item` that hold no hot light: the biggest such subtrees.
    fn cover(&mut self, item: Item, out: &mut Vec<Term>) {
        if !self.eval.nonempty(item) {
            return;
        }
        match item {
            Item::Light(i) if self.s.hot.binary_search(&i).is_ok() => {}
            Item::Node(j) if self.eval.hot[j] => {
                for k in self.eval.kids[j].clone() {
                    self.cover(k, out);
                }
            }
            _ => out.push(self.ensure(item)),
        }
    }

    /// target = start + terms, as a chain of reduce steps (24 terms at most each); `show`: the
    /// last step also writes the display pixels.
    fn sum(&mut self, target: Target, start: Start, terms: &[Term], show: bool) {
        let mut sizes = frame::reduce_chunks(terms.len());
        if sizes.is_empty() {
            sizes.push(0); // nothing to add: the step still sets the start value
        }
        let (last, mut at) = (sizes.len() - 1, 0);
        for (k, size) in sizes.into_iter().enumerate() {
            let start = if k == 0 { start } else { Start::Acc };
            self.plan.steps.push(Step { target, start, terms: terms[at..at + size].to_vec(), show: show && k == last });
            at += size;
        }
    }
}
