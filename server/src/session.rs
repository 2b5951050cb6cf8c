//! A lighting session: the GPU scheduler plus asynchronous shadows (docs/architecture.md, "Shadows").
//!
//! When a shadowed light moves, the next frame comes back at once with its last shadow (or
//! none, per [`StalePolicy`]); the shadow worker computes the new one in passes, and each pass
//! that answers the light's current position is applied in a later frame. A pass computed for a
//! position the light has since left is dropped by the worker, and the session double-checks the
//! generation of every update before applying it, so no frame ever shows a shadow as current
//! when it was computed for an older position. Every frame reports each light's shadow state.
//!
//! A frame is settled (the scheduler's canonical order, bit-identical to a batch render) when
//! nothing was edited since the previous frame and every shadow is exact.
use std::sync::Arc;
use std::time::{Duration, Instant};

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::WhileMoving;
use relit_compute::light::{CacheData, Light, Rig};
use relit_compute::scheduler::{BuildOptions, FrameReport, Scheduler};
use relit_compute::Context;
use relit_engine::Cache;

use crate::shadows::{shadow_request, shared_sources, ShadowGeometry, ShadowRequest, ShadowUpdate, ShadowWorker};
use crate::{Error, Result};

/// What a moved light shows until its new shadow's first pass arrives, for lights whose rig
/// does not say (`shadowwhilemoving` in the rig wins).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StalePolicy {
    /// Its last shadow (reported as stale).
    KeepLast,
    /// No shadow at all.
    Clear,
}

/// A light's shadow in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShadowState {
    /// The light casts no shadow (or the session has no shadow geometry).
    Off,
    /// Converged for the light's current position.
    Exact { samples: u32 },
    /// For the current position, with more samples to come.
    Refining { samples: u32, target: u32 },
    /// Computed for an earlier position (or none yet): the new one is on its way.
    Stale,
}

#[derive(Debug, Clone, Default)]
struct ShadowSlot {
    /// The request for the light's current shadow and its generation.
    wanted: Option<(u64, ShadowRequest)>,
    /// What the scheduler holds: (generation, samples, target), and the mask itself (picking
    /// reads it on the CPU).
    shown: Option<(u64, u32, u32)>,
    mask: Option<Arc<Vec<f32>>>,
}

/// One frame: its pixels, what the scheduler did, and each light's shadow state.
#[derive(Debug, Clone)]
pub struct Frame {
    pub pixels: Vec<u8>,
    pub report: FrameReport,
    pub shadows: Vec<ShadowState>,
    /// Generation of the shadow each light shows, if any (see [`ShadowWorker::request`]).
    pub shown_generations: Vec<Option<u64>>,
    pub wanted_generations: Vec<Option<u64>>,
}

/// How long a moved light must rest before its shadow's first pass starts: 40 ms when the
/// lighting runs on the CPU too (lavapipe; a pass during a drag is superseded anyway, and it
/// takes the cores from the frames), none on a GPU. `RELIT_SHADOW_SETTLE_MS` overrides it.
pub fn shadow_settle(ctx: &Context) -> Duration {
    if let Some(ms) = std::env::var("RELIT_SHADOW_SETTLE_MS").ok().and_then(|v| v.parse::<u64>().ok()) {
        return Duration::from_millis(ms);
    }
    match ctx.device_kind() {
        relit_compute::DeviceKind::Cpu => Duration::from_millis(40),
        _ => Duration::ZERO,
    }
}

pub struct Session {
    scheduler: Scheduler,
    worker: Option<ShadowWorker>,
    slots: Vec<ShadowSlot>,
    /// Shadow masks hold one value per cache slot: this many.
    mask_len: usize,
    /// The cache's object names (id i + 1 is objects[i]), for shadow linking by name.
    objects: Vec<String>,
    policy: StalePolicy,
    edited: bool,
    /// For lights sharing another light's shadow (`shadowfrom`): that light's index.
    shared: Vec<Option<usize>>,
    /// Each light's key with the shadow worker: stable while lights before it are removed.
    keys: Vec<usize>,
    next_key: usize,
    /// The rig's light groups (its AOV layers); lights come and go, the groups stay, matched
    /// against the lights' names when a frame's layers are made.
    light_groups: Vec<relit_compute::light::LightGroup>,
}

impl Session {
    /// Opens a session on `cache` (the compute side's copy and the engine's, which the shadow
    /// tracer reads) with `rig`. Without shadow geometry, shadows are off. Shadows are requested for
    /// every shadowed light at once; call [`Session::wait_for_shadows`] for a first exact frame.
    pub fn new(
        ctx: &Context,
        data: &CacheData,
        cache: Arc<Cache>,
        rig: &Rig,
        geometry: Option<Arc<ShadowGeometry>>,
        policy: StalePolicy,
    ) -> Result<Session> {
        Session::build(ctx, data, cache, rig, geometry, policy, BuildOptions::default())
    }

    /// [`Session::new`] with the scheduler's [`BuildOptions`]: the service builds a session's
    /// scheduler within its memory grant, loads big rigs in background slices, and stops the
    /// build when the client leaves.
    pub fn build(
        ctx: &Context,
        data: &CacheData,
        cache: Arc<Cache>,
        rig: &Rig,
        geometry: Option<Arc<ShadowGeometry>>,
        policy: StalePolicy,
        options: BuildOptions,
    ) -> Result<Session> {
        let scheduler = Scheduler::build(ctx, data, rig, options)?;
        let settle = shadow_settle(ctx);
        let worker = geometry.map(|g| ShadowWorker::new(g, cache, settle));
        let mut s = Session {
            scheduler,
            worker,
            slots: vec![ShadowSlot::default(); rig.lights.len()],
            mask_len: data.slots(),
            objects: data.object_names.clone(),
            policy,
            edited: true,
            shared: shared_sources(rig),
            keys: (0..rig.lights.len()).collect(),
            next_key: rig.lights.len(),
            light_groups: rig.light_groups.clone(),
        };
        for (i, light) in rig.lights.iter().enumerate() {
            s.request(i, light);
        }
        Ok(s)
    }

    pub fn scheduler(&self) -> &Scheduler {
        &self.scheduler
    }

    /// The current frame's AOV layers (crate::output::aov_layers): each active light, each
    /// light group of the rig, the emission; exposed by `scale`.
    pub fn aov_layers(&mut self, ctx: &Context, scale: f32) -> Result<Vec<(String, Vec<f32>)>> {
        crate::output::aov_layers(ctx, &mut self.scheduler, &self.light_groups, scale)
    }

    fn request(&mut self, index: usize, light: &Light) {
        let Some(worker) = self.worker.as_mut() else { return };
        let key = self.keys[index];
        match shadow_request(light, &self.objects) {
            Some(request) => {
                let same = matches!(&self.slots[index].wanted, Some((_, r)) if *r == request);
                if !same {
                    let generation = worker.request(key, &request, self.mask_len);
                    self.slots[index].wanted = Some((generation, request));
                }
            }
            None => {
                worker.cancel(key);
                self.slots[index].wanted = None;
            }
        }
    }

    /// Replaces light `index`; its shadow is recomputed in the background if its shadow
    /// geometry changed. Returns at once.
    pub fn set_light(&mut self, ctx: &Context, index: usize, light: Light) -> Result<()> {
        if index >= self.slots.len() {
            return Err(Error::Session(format!("no light {index}: the rig has {} lights", self.slots.len())));
        }
        // The rig's choice (`shadowwhilemoving`) overrides the session's default policy.
        let clear = match light.shadow.as_ref().map(|s| s.while_moving) {
            Some(WhileMoving::None) => true,
            Some(WhileMoving::Last) => false,
            None => self.policy == StalePolicy::Clear,
        };
        let before = self.slots[index].wanted.as_ref().map(|w| w.0);
        self.request(index, &light);
        let moved = self.slots[index].wanted.as_ref().map(|w| w.0) != before;
        self.scheduler.set_light(ctx, index, light)?;
        self.reshare();
        if (moved || self.slots[index].wanted.is_none()) && clear && self.slots[index].shown.is_some() {
            self.scheduler.set_shadow_mask(ctx, index, None)?;
            self.slots[index].shown = None;
            self.slots[index].mask = None;
        }
        self.edited = true;
        Ok(())
    }

    /// Appends a light (last in the canonical order); its shadow is requested at once.
    /// Returns its index.
    pub fn add_light(&mut self, ctx: &Context, light: Light) -> Result<usize> {
        let index = self.scheduler.add_light(ctx, light.clone())?;
        self.slots.push(ShadowSlot::default());
        self.keys.push(self.next_key);
        self.next_key += 1;
        self.request(index, &light);
        self.reshare();
        self.edited = true;
        Ok(index)
    }

    /// Removes light `index` (later lights move down one place); its shadow work is dropped.
    pub fn remove_light(&mut self, index: usize) -> Result<Light> {
        let light = self.scheduler.remove_light(index)?;
        if let Some(w) = self.worker.as_mut() {
            w.cancel(self.keys[index]);
        }
        self.slots.remove(index);
        self.keys.remove(index);
        self.reshare();
        self.edited = true;
        Ok(light)
    }

    fn reshare(&mut self) {
        let lights: Vec<Light> = self.scheduler.lights().cloned().collect();
        self.shared = shared_sources(&Rig { light_groups: Vec::new(), lights });
    }

    /// Applies the newest pass per light that answers its current request; drops the rest.
    fn apply(&mut self, ctx: &Context, updates: Vec<ShadowUpdate>) -> Result<()> {
        let mut newest: Vec<Option<ShadowUpdate>> = vec![None; self.slots.len()];
        for u in updates {
            let Some(light) = self.keys.iter().position(|&k| k == u.light) else { continue };
            let current = self.slots[light].wanted.as_ref().map(|w| w.0);
            if current == Some(u.generation) {
                newest[light] = Some(u);
            }
        }
        for (i, u) in newest.into_iter().enumerate() {
            if let Some(u) = u {
                let mask = Arc::new(u.mask);
                self.scheduler.set_shadow_mask(ctx, i, Some(&mask))?;
                self.slots[i].shown = Some((u.generation, u.samples, u.target));
                // Lights sharing this light's shadow get the same mask.
                for j in 0..self.shared.len() {
                    if self.shared[j] == Some(i) {
                        self.scheduler.set_shadow_mask(ctx, j, Some(&mask))?;
                    }
                }
                self.slots[i].mask = Some(mask);
            }
        }
        Ok(())
    }

    fn states(&self) -> Vec<ShadowState> {
        let own: Vec<ShadowState> = self.slots.iter().map(Self::state_of).collect();
        // A shared shadow is in its source's state.
        (0..own.len()).map(|i| self.shared.get(i).copied().flatten().map_or(own[i], |src| own[src])).collect()
    }

    fn state_of(s: &ShadowSlot) -> ShadowState {
        match (&s.wanted, s.shown) {
            (None, _) => ShadowState::Off,
            (Some((g, _)), Some((sg, samples, target))) if *g == sg => {
                if samples >= target {
                    ShadowState::Exact { samples }
                } else {
                    ShadowState::Refining { samples, target }
                }
            }
            _ => ShadowState::Stale,
        }
    }

    /// The shadow mask light `index` shows (its source's, for a shared shadow), if any.
    pub fn shadow_mask(&self, index: usize) -> Option<&[f32]> {
        let src = self.shared.get(index).copied().flatten().unwrap_or(index);
        self.slots.get(src)?.mask.as_deref().map(|m| m.as_slice())
    }

    /// Applies the shadow passes that arrived; returns whether the next frame would differ
    /// from the last one (an edit, or a new pass).
    pub fn poll_shadows(&mut self, ctx: &Context) -> Result<bool> {
        if let Some(w) = &self.worker {
            let updates = w.poll();
            let any = !updates.is_empty();
            self.apply(ctx, updates)?;
            self.edited |= any;
        }
        Ok(self.edited)
    }

    /// Whether every shadow is exact for its light's current position.
    pub fn shadows_exact(&self) -> bool {
        self.states().iter().all(|s| matches!(s, ShadowState::Off | ShadowState::Exact { .. }))
    }

    /// Renders a frame now with whatever shadows have arrived.
    pub fn frame(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<Frame> {
        self.frame_with(ctx, exposure, format, true)
    }

    /// [`Session::frame`]; with `may_settle` false an interactive frame even at rest (a
    /// subscription holds the settle back until the lights have rested a while).
    pub fn frame_with(&mut self, ctx: &Context, exposure: f32, format: PixelFormat, may_settle: bool) -> Result<Frame> {
        self.poll_shadows(ctx)?;
        let settle = may_settle && !self.edited && self.shadows_exact();
        let (pixels, report) = if settle {
            self.scheduler.settle_pixels(ctx, exposure, format)?
        } else {
            self.scheduler.render_pixels(ctx, exposure, format)?
        };
        self.edited = false;
        Ok(Frame {
            pixels,
            report,
            shadows: self.states(),
            shown_generations: self.slots.iter().map(|s| s.shown.map(|x| x.0)).collect(),
            wanted_generations: self.slots.iter().map(|s| s.wanted.as_ref().map(|w| w.0)).collect(),
        })
    }

    /// Blocks until every shadow is exact (applying passes as they arrive) or `timeout` passes.
    /// Returns whether they all are.
    pub fn wait_for_shadows(&mut self, ctx: &Context, timeout: Duration) -> Result<bool> {
        let deadline = Instant::now() + timeout;
        while !self.shadows_exact() {
            let Some(w) = &self.worker else { return Ok(true) };
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            let mut updates: Vec<ShadowUpdate> = w.wait(left).into_iter().collect();
            updates.extend(w.poll());
            if !updates.is_empty() {
                self.apply(ctx, updates)?;
                self.edited = true;
            }
        }
        Ok(true)
    }

    /// Passes the worker dropped because their light had moved on.
    pub fn dropped_shadow_passes(&self) -> u64 {
        self.worker.as_ref().map_or(0, |w| w.dropped_passes())
    }
}
