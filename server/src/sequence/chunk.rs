//! Rendering the frames of a sequence one after the other, as `relit render --frames` and the
//! service's jobs do.
//!
//! Caches are read ahead on a background thread ([`Prefetch`]); the scheduler is kept while
//! the cache stays the same (a static-camera shot: only the lights that changed re-render),
//! and made anew for each new cache. Every frame is settled (the canonical summation order),
//! so a frame of a sequence is bit-identical to a single-frame render of the rig evaluated
//! there.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use relit_compute::light::Rig;
use relit_compute::scheduler::Scheduler;
use relit_compute::Context;
use relit_engine::Cache;

use super::animate::AnimatedRig;
use super::padding::FramePath;
use super::{update_lights, LoadedCache, Prefetch};
use crate::output::{write_frame, OutputOptions};
use crate::shadows::{load_geometry, mask, shadow_request, shared_sources, ShadowGeometry, ShadowRequest};
use crate::{Error, Result};

/// Seconds one frame spent in each stage.
#[derive(Debug, Default, Clone, Copy)]
pub struct Split {
    /// Waiting for the cache (the loader's own time is in [`Chunk::cache_read`]).
    pub cache: f64,
    /// Rig evaluation, scheduler updates, shadows and the GPU frame.
    pub lighting: f64,
    pub output: f64,
}

/// Loads a rig's images (cookies, environments) and light shaders, resolving their paths as the
/// caller allows ([`crate::images::Files`]).
pub type ImageLoader = Arc<dyn relit_compute::light::rig::Assets + Send + Sync>;

/// What a chunk renders.
pub struct ChunkSpec {
    /// The cache, with `#`/`@` padding for one cache per frame.
    pub cache: FramePath,
    pub mapping: Option<String>,
    /// The rig (its name for messages) and its content, possibly keyframed.
    pub rig_name: String,
    pub rig: AnimatedRig,
    pub images: ImageLoader,
    pub shadows: bool,
    pub shadow_geometry: Option<String>,
    /// A service's root: the shadow geometry (the scene a cache header names) must lie inside
    /// it (see [`load_geometry`]); `None` for the CLI.
    pub shadow_root: Option<PathBuf>,
    /// The frames to render, in order.
    pub frames: Vec<i64>,
    /// Rendering in the background of interactive sessions (a service's job): each frame's
    /// dispatches go to the device a few at a time, so an edit waits for a slice, not a frame.
    pub background: bool,
    /// The frames' light AOVs will be read (each light's own contribution).
    pub light_aovs: bool,
}

/// Dispatches per submission for background frames: a few light kernels, a few milliseconds
/// on lavapipe at 720x301. `RELIT_JOB_SUBMIT_SLICE` overrides it (0: whole frames).
fn background_slice() -> usize {
    std::env::var("RELIT_JOB_SUBMIT_SLICE").ok().and_then(|v| v.parse().ok()).unwrap_or(4)
}

/// What stays between frames: the scheduler, the cache it holds and the rig of its last frame.
struct State {
    scheduler: Scheduler,
    cache: Arc<Cache>,
    alpha: Vec<f32>,
    rig: Rig,
    /// Each light's own shadow (its request and mask) as the scheduler holds it.
    shadows: Vec<Option<(ShadowRequest, Vec<f32>)>>,
}

pub struct Chunk {
    spec: ChunkSpec,
    prefetch: Prefetch,
    state: Option<State>,
    geometry: Option<Option<Arc<ShadowGeometry>>>,
    next: usize,
    /// Seconds the prefetch thread spent reading caches (overlapping the renders).
    pub cache_read: f64,
    /// Schedulers made, and light updates given to them.
    pub schedulers: usize,
    pub lights_updated: usize,
    /// Shadow masks traced (a light whose shadow did not change keeps its mask).
    pub shadows_traced: usize,
}

impl Chunk {
    /// Starts reading the first frames' caches.
    pub fn new(spec: ChunkSpec) -> Chunk {
        let paths: Vec<PathBuf> =
            if spec.cache.is_padded() { spec.frames.iter().map(|&f| spec.cache.frame(f)).collect() } else { vec![spec.cache.frame(0)] };
        let prefetch = Prefetch::new(paths, spec.mapping.clone(), 1);
        Chunk { spec, prefetch, state: None, geometry: None, next: 0, cache_read: 0.0, schedulers: 0, lights_updated: 0, shadows_traced: 0 }
    }

    /// The rig at frame `f`, checked as a rig file; errors name the frame, the light and the field.
    pub fn rig_at(&self, f: i64) -> Result<Rig> {
        let source = if self.spec.rig.is_animated() { format!("{} at frame {f}", self.spec.rig_name) } else { self.spec.rig_name.clone() };
        let images = self.spec.images.clone();
        relit_compute::light::rig::parse_rig(&self.spec.rig.json_at(f as f64), &source, &*images).map_err(|e| Error::Rig(e.to_string()))
    }

    /// Whether every light of the rig differs between the chunk's first two frames (an
    /// animated rig whose every light moves: none is worth a buffer of its own).
    fn every_light_moves(&self) -> bool {
        let [a, b, ..] = self.spec.frames[..] else { return false };
        match (self.rig_at(a), self.rig_at(b)) {
            (Ok(a), Ok(b)) => a.lights.len() == b.lights.len() && a.lights.iter().zip(&b.lights).all(|(x, y)| x != y),
            _ => false,
        }
    }

    /// Renders the next frame of the spec, which must be `f`, and settles it.
    pub fn render(&mut self, ctx: &Context, f: i64) -> Result<Split> {
        let expected = self.spec.frames.get(self.next).copied();
        if expected != Some(f) {
            return Err(Error::Session(format!("frame {f} asked for; the chunk's next frame is {expected:?}")));
        }
        self.next += 1;
        let mut split = Split::default();
        let t = Instant::now();
        let loaded: Option<LoadedCache> = if self.spec.cache.is_padded() || self.state.is_none() {
            let l = self.prefetch.next_cache().ok_or_else(|| Error::Session("the cache reader stopped early".into()))??;
            self.cache_read += l.secs;
            Some(l)
        } else {
            None
        };
        split.cache = t.elapsed().as_secs_f64();

        let t = Instant::now();
        let rig = self.rig_at(f)?;
        let same_size = |l: &LoadedCache, s: &State| (l.data.width, l.data.height) == (s.scheduler.width(), s.scheduler.height());
        match (loaded, self.state.as_mut()) {
            (None, Some(s)) if s.rig.lights.len() == rig.lights.len() => {
                self.lights_updated += update_lights(ctx, &mut s.scheduler, &s.rig, &rig)?;
                s.rig = rig;
            }
            // The next frame's cache, same size, same lights: the scheduler takes it in place
            // (its light buffers and pipelines stay); every light renders again.
            (Some(l), Some(s)) if s.rig.lights.len() == rig.lights.len() && same_size(&l, s) => {
                s.scheduler.set_cache(ctx, &l.data)?;
                update_lights(ctx, &mut s.scheduler, &s.rig, &rig)?;
                self.lights_updated += rig.lights.len();
                s.cache = l.engine;
                s.alpha = l.data.coverage();
                s.shadows = vec![None; rig.lights.len()]; // masks are per slot of a cache
                s.rig = rig;
            }
            (loaded, _) => {
                let (cache, alpha, scheduler) = match loaded {
                    Some(l) => {
                        // With a cache per frame, or a rig whose every light moves, every
                        // light renders again every frame, so a buffer of its own would never
                        // be read again (unless for its AOV): without them, the whole frame is
                        // summed by the batches that render the lights (one tree batch where
                        // the lights share a specialization: scheduler::Scheduler::tree_batches),
                        // which saves each light's store and the sums' loads.
                        let scheduler = if (self.spec.cache.is_padded() || self.every_light_moves()) && !self.spec.light_aovs {
                            Scheduler::with_budget(ctx, &l.data, &rig, 0)?
                        } else {
                            Scheduler::new(ctx, &l.data, &rig)?
                        };
                        (l.engine, l.data.coverage(), scheduler)
                    }
                    None => {
                        // The rig changed its lights: a new scheduler on the same cache.
                        let s = self.state.take().expect("a state");
                        let data = crate::cache_data(&s.cache)?;
                        (s.cache, s.alpha, Scheduler::new(ctx, &data, &rig)?)
                    }
                };
                self.schedulers += 1;
                self.lights_updated += rig.lights.len();
                let mut scheduler = scheduler;
                if self.spec.background {
                    scheduler.set_submit_slice(background_slice());
                }
                self.state = Some(State { scheduler, cache, alpha, shadows: vec![None; rig.lights.len()], rig });
            }
        }
        let s = self.state.as_mut().expect("a state");
        let objects = s.cache.object_names();
        let shadowed = s.rig.lights.iter().any(|l| shadow_request(l, &objects).is_some()) || s.shadows.iter().any(Option::is_some);
        if self.spec.shadows && shadowed {
            let g = match &self.geometry {
                Some(g) => g.clone(),
                None => {
                    let g = load_geometry(&s.cache, self.spec.shadow_geometry.as_deref(), self.spec.shadow_root.as_deref())?.map(Arc::new);
                    self.geometry = Some(g.clone());
                    g
                }
            };
            if let Some(g) = g {
                // Only a light whose shadow changed (or that is new with this cache) is traced:
                // a light at rest keeps its mask.
                let n = s.cache.slot_count(); // a mask value per cache slot (per fragment)
                let shared = shared_sources(&s.rig);
                let mut changed = vec![false; s.rig.lights.len()];
                for (i, light) in s.rig.lights.iter().enumerate() {
                    let want = shadow_request(light, &objects);
                    let same = match (&want, &s.shadows[i]) {
                        (Some(r), Some((had, _))) => r == had,
                        (None, None) => true,
                        _ => false,
                    };
                    if !same {
                        s.shadows[i] = match want {
                            Some(r) => {
                                let m = mask(&g, &s.cache, &r, n)?;
                                Some((r, m))
                            }
                            None => None,
                        };
                        changed[i] = true;
                        self.shadows_traced += 1;
                    }
                }
                for i in 0..s.rig.lights.len() {
                    // A shared shadow is its source's mask (`shadowfrom`).
                    let src = shared[i].unwrap_or(i);
                    if changed[src] || changed[i] {
                        let m = s.shadows[src].as_ref().map(|(_, m)| m.as_slice());
                        s.scheduler.set_shadow_mask(ctx, i, m)?;
                    }
                }
            }
        }
        // The canonical order: the same bits as a single-frame render of this frame's rig.
        s.scheduler.settle(ctx)?;
        split.lighting = t.elapsed().as_secs_f64();
        Ok(split)
    }

    /// Writes the last rendered frame to `path` (atomically); returns the seconds it took.
    pub fn write(&mut self, ctx: &Context, path: &Path, opts: &OutputOptions) -> Result<f64> {
        let t = Instant::now();
        let s = self.state.as_mut().ok_or_else(|| Error::Session("no frame rendered yet".into()))?;
        let camera = s.cache.header();
        write_frame(ctx, &mut s.scheduler, &s.alpha, &s.rig, path, opts, Some(&camera))?;
        Ok(t.elapsed().as_secs_f64())
    }
}
