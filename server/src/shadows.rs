//! Ray-traced shadow masks for a rig's shadowed lights, from the scene the cache was baked from
//! (or a stand-in given explicitly), computed on the CPU with Embree (docs/architecture.md, "Shadows").
//!
//! [`masks`] computes them at once (batch renders). [`ShadowWorker`] computes them off the
//! frame path on its own thread: each request supersedes the last one for that light; work is
//! done in passes (a fast first pass, then more samples until the target), each pass published
//! as it finishes, and a pass for a superseded request is dropped, not published.
use std::collections::BTreeMap;
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use relit_compute::light::model::ShadowMode;
use relit_compute::light::{Light, LightType, Rig};
use relit_engine::{shadow_map_mask, Cache, Scene, ShadowLight, ShadowMapKind, ShadowMapLight, ShadowTracer};

use crate::{Error, Result};

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(a: [f32; 3]) -> [f32; 3] {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// What the tracer is asked for one light: where its shadow rays go, which objects do not cast,
/// and how many samples a converged shadow has. Equal requests give equal masks.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowRequest {
    pub geometry: ShadowLight,
    pub noncasters: Vec<u32>,
    pub target: u32,
    /// `shadowmode: map`: a filtered shadow map instead of rays (one pass).
    pub map: Option<ShadowMapLight>,
}

/// The geometry shadows are computed from: the scene (shadow maps) and its ray tracer.
pub struct ShadowGeometry {
    pub scene: Scene,
    pub tracer: ShadowTracer,
}

impl ShadowGeometry {
    /// Adds samples `first .. first + count` of `request` to `visible`: rays, or (for a map,
    /// whatever the count) the filtered map lookup counted as one sample.
    pub fn accumulate(&self, cache: &Cache, request: &ShadowRequest, first: u32, count: u32, visible: &mut [f32]) -> Result<()> {
        match &request.map {
            Some(map) => {
                let mut mask = vec![0.0f32; visible.len()];
                shadow_map_mask(&self.scene, cache, map, &mut mask)?;
                for (v, m) in visible.iter_mut().zip(mask) {
                    *v += m;
                }
                Ok(())
            }
            None => Ok(self.tracer.accumulate(cache, &request.geometry, &request.noncasters, first, count, visible)?),
        }
    }
}

/// How the tracer sees a light's shadow (docs/lights.md "Light space"; docs/rig.md "Shadows"):
/// None when the light has no shadow of its own (none, a dome, or it shares another light's).
/// A cheated `shadoworigin` moves where the rays go (and the centre of a soft or area light);
/// `shadowradius` makes a spot or omni a sphere light, `shadowangle` a distant light a sun disk.
/// Non-casters named by name or glob are matched against `objects`, the cache's object names.
pub fn shadow_request(light: &Light, objects: &[String]) -> Option<ShadowRequest> {
    let shadow = light.shadow.as_ref()?;
    if shadow.from.is_some() {
        return None;
    }
    let noncasters = shadow.resolved_noncasters(objects);
    let origin = shadow.origin.unwrap_or(light.position);
    let z = normalize(sub(light.aim, light.position));
    let soft_samples = shadow.samples.max(1);
    let (geometry, target) = match light.kind {
        // A shader light's shadow is a point light's, from its position (docs/light-shaders.md).
        LightType::Spot | LightType::Omni | LightType::Shader => {
            (ShadowLight::Point { position: origin, radius: shadow.radius }, if shadow.radius > 0.0 { soft_samples } else { 1 })
        }
        LightType::Distant => {
            (ShadowLight::Distant { direction: z, angle: shadow.angle }, if shadow.angle > 0.0 { soft_samples } else { 1 })
        }
        LightType::Rect => {
            let x = normalize(cross(z, light.up));
            let y = cross(x, z);
            (ShadowLight::Rect { position: origin, axis_x: x, axis_y: y, size: light.area_size }, soft_samples)
        }
        LightType::Dome => return None,
    };
    // Shadow maps (spot, distant, omni): the map looks from the (cheated) origin along the aim;
    // a spot's frustum is its shape's outer cross-section.
    let map = (shadow.mode == ShadowMode::Map).then(|| {
        let kind = match light.kind {
            LightType::Spot => {
                let tan_half = light.shape.as_ref().map_or([1.0, 1.0], |sh| [sh.width + sh.wedge, sh.height + sh.hedge]);
                ShadowMapKind::Spot { position: origin, direction: z, up: light.up, tan_half }
            }
            LightType::Distant => ShadowMapKind::Distant { direction: z },
            _ => ShadowMapKind::Omni { position: origin },
        };
        ShadowMapLight {
            kind,
            resolution: shadow.map_resolution,
            bias: shadow.bias,
            blur: shadow.blur,
            samples: shadow.samples.max(1),
            non_casters: noncasters.clone(),
        }
    });
    let target = if map.is_some() { 1 } else { target };
    Some(ShadowRequest { geometry, noncasters, target, map })
}

/// For each light that shares another's shadow (`shadowfrom`), the index of that light.
pub fn shared_sources(rig: &Rig) -> Vec<Option<usize>> {
    rig.lights
        .iter()
        .map(|l| {
            let from = l.shadow.as_ref()?.from.as_ref()?;
            rig.lights.iter().position(|o| &o.name == from)
        })
        .collect()
}

/// Loads the shadow geometry: `stand_in` if given, else the scene recorded in the cache.
/// `Ok(None)` (with a warning) when the cache does not say what it was baked from. The
/// recorded scene must still hash to what the cache recorded (an edited or replaced file is an
/// error naming both hashes); a stand-in may differ, with a warning.
///
/// `root`: a service's root folder (canonical), `None` for the CLI. With a root, whichever
/// scene is loaded (a stand-in, or the path a cache header names, which a crafted cache can set
/// to anything) is taken relative to the root, must lie inside it, and reads its buffers from
/// inside it only (the engine resolves every path, symlinks followed, and refuses naming the
/// path alone, so a refusal tells nothing about files outside). `"demo"` is built in.
pub fn load_geometry(cache: &Cache, stand_in: Option<&str>, root: Option<&std::path::Path>) -> Result<Option<ShadowGeometry>> {
    let spec = match stand_in {
        Some(s) => s.to_string(),
        None => cache.scene(),
    };
    if spec.is_empty() {
        tracing::warn!("the cache does not say what scene it was baked from; shadows are off (give --shadow-geometry)");
        return Ok(None);
    }
    let scene = match root {
        Some(root) if spec != "demo" => Scene::load_within(&root.join(&spec).to_string_lossy(), Some(root))?,
        _ => Scene::load(&spec)?,
    };
    let (want, got) = (cache.scene_hash(), scene.content_hash());
    if !want.is_empty() && want != got {
        if stand_in.is_some() {
            tracing::warn!(geometry = %spec, hash = %got, cache_hash = %want, "the shadow geometry is not the scene the cache was baked from");
        } else {
            return Err(Error::Session(format!(
                "shadow geometry {spec} has changed since the cache was baked (scene hash {got}, the cache recorded {want}): \
                 re-bake the cache, or give the geometry explicitly with --shadow-geometry"
            )));
        }
    }
    let tracer = ShadowTracer::new(&scene)?;
    Ok(Some(ShadowGeometry { scene, tracer }))
}

/// Masks (1 = lit) for every light with a shadow, in rig order (shared shadows copied from
/// their source); None for the others. Also returns the seconds it took.
/// One request's converged mask (all its samples), `n` cache slots, 1 = lit.
pub fn mask(geometry: &ShadowGeometry, cache: &Cache, r: &ShadowRequest, n: usize) -> Result<Vec<f32>> {
    let mut visible = vec![0.0f32; n];
    geometry.accumulate(cache, r, 0, r.target, &mut visible)?;
    let inv = 1.0 / r.target as f32;
    Ok(visible.into_iter().map(|v| v * inv).collect())
}

pub fn masks(geometry: &ShadowGeometry, cache: &Cache, rig: &Rig) -> Result<(Vec<Option<Vec<f32>>>, f64)> {
    let n = cache.slot_count();
    let t = Instant::now();
    let mut out = Vec::with_capacity(rig.lights.len());
    let objects = cache.object_names();
    for light in &rig.lights {
        out.push(match shadow_request(light, &objects) {
            Some(r) => Some(mask(geometry, cache, &r, n)?),
            None => None,
        });
    }
    for (i, src) in shared_sources(rig).into_iter().enumerate() {
        if let Some(src) = src {
            out[i] = out[src].clone();
        }
    }
    Ok((out, t.elapsed().as_secs_f64()))
}

/// One published pass of a light's shadow.
#[derive(Debug, Clone)]
pub struct ShadowUpdate {
    pub light: usize,
    /// The request it answers (see [`ShadowWorker::request`]).
    pub generation: u64,
    /// Samples per pixel so far, and the target.
    pub samples: u32,
    pub target: u32,
    /// 1 = lit, per cache pixel.
    pub mask: Vec<f32>,
}

struct Job {
    generation: u64,
    /// When it was asked for: a first pass waits for the light to rest (`settle`).
    requested: Instant,
    request: ShadowRequest,
    target: u32,
    done: u32,
    visible: Vec<f32>,
}

#[derive(Default)]
struct Queue {
    jobs: BTreeMap<usize, Job>,
    /// The newest generation requested per light: a pass for an older one is dropped.
    latest: BTreeMap<usize, u64>,
    stop: bool,
}

/// Computes shadow masks on a worker thread (each pass itself uses every core through Embree
/// and TBB). Dropping the worker stops it after the pass in flight.
pub struct ShadowWorker {
    shared: Arc<(Mutex<Queue>, Condvar)>,
    updates: mpsc::Receiver<ShadowUpdate>,
    thread: Option<JoinHandle<()>>,
    next_generation: u64,
    /// Passes dropped because their request was superseded while they ran.
    dropped: Arc<Mutex<u64>>,
}

/// Samples of a pass: the first is fast (1 for hard shadows, 4 for soft), then each pass
/// doubles what is there, up to the target.
fn pass_samples(done: u32, target: u32) -> u32 {
    let want = if done == 0 { target.min(4) } else { done };
    want.min(target - done).max(1)
}

impl ShadowWorker {
    /// A worker on its own thread. It starts a light's first pass only once its request is
    /// `settle` old (zero: at once; a newer request for the light restarts the wait). While a
    /// light is dragged its shadow would be superseded anyway; on a machine where the lighting also runs on the CPU
    /// (lavapipe), skipping those passes leaves the cores to the frames. Refinement passes,
    /// for a light at rest, do not wait.
    pub fn new(geometry: Arc<ShadowGeometry>, cache: Arc<Cache>, settle: Duration) -> ShadowWorker {
        let shared = Arc::new((Mutex::new(Queue::default()), Condvar::new()));
        let (tx, updates) = mpsc::channel();
        let dropped = Arc::new(Mutex::new(0u64));
        let (s, d) = (shared.clone(), dropped.clone());
        let thread = std::thread::Builder::new()
            .name("relit-shadows".into())
            .spawn(move || worker_loop(&s, &geometry, &cache, &tx, &d, settle))
            .expect("spawn the shadow worker thread");
        ShadowWorker { shared, updates, thread: Some(thread), next_generation: 1, dropped }
    }

    /// Asks for light `index`'s shadow, superseding any earlier request for that light.
    /// Returns the request's generation.
    pub fn request(&mut self, index: usize, request: &ShadowRequest, pixels: usize) -> u64 {
        let generation = self.next_generation;
        self.next_generation += 1;
        let (lock, cv) = &*self.shared;
        let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
        q.latest.insert(index, generation);
        q.jobs.insert(
            index,
            Job {
                generation,
                requested: Instant::now(),
                request: request.clone(),
                target: request.target.max(1),
                done: 0,
                visible: vec![0.0; pixels],
            },
        );
        cv.notify_one();
        generation
    }

    /// Forgets light `index` (removed, or its shadow turned off).
    pub fn cancel(&mut self, index: usize) {
        let (lock, _) = &*self.shared;
        let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
        q.jobs.remove(&index);
        q.latest.remove(&index);
    }

    /// Every pass published since the last call, oldest first.
    pub fn poll(&self) -> Vec<ShadowUpdate> {
        self.updates.try_iter().collect()
    }

    /// Waits up to `timeout` for the next published pass.
    pub fn wait(&self, timeout: std::time::Duration) -> Option<ShadowUpdate> {
        self.updates.recv_timeout(timeout).ok()
    }

    /// Whether no request is waiting or running.
    pub fn idle(&self) -> bool {
        let (lock, _) = &*self.shared;
        lock.lock().unwrap_or_else(|p| p.into_inner()).jobs.is_empty()
    }

    pub fn dropped_passes(&self) -> u64 {
        *self.dropped.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Drop for ShadowWorker {
    fn drop(&mut self) {
        {
            let (lock, cv) = &*self.shared;
            lock.lock().unwrap_or_else(|p| p.into_inner()).stop = true;
            cv.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn worker_loop(
    shared: &(Mutex<Queue>, Condvar),
    geometry: &ShadowGeometry,
    cache: &Cache,
    tx: &mpsc::Sender<ShadowUpdate>,
    dropped: &Mutex<u64>,
    settle: Duration,
) {
    let (lock, cv) = shared;
    loop {
        // Take the job with the fewest samples so far: every moved light gets its fast first
        // pass before any light is refined. A first pass waits until its request is `settle` old.
        let (index, mut job) = {
            let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
            loop {
                if q.stop {
                    return;
                }
                let waiting = |j: &Job| if j.done == 0 { settle.saturating_sub(j.requested.elapsed()) } else { Duration::ZERO };
                let pick = q.jobs.iter().filter(|(_, j)| waiting(j).is_zero()).min_by_key(|(_, j)| j.done).map(|(&i, _)| i);
                if let Some(i) = pick {
                    let job = q.jobs.remove(&i).unwrap();
                    break (i, job);
                }
                q = match q.jobs.values().map(waiting).min() {
                    Some(rest) => cv.wait_timeout(q, rest).unwrap_or_else(|p| p.into_inner()).0,
                    None => cv.wait(q).unwrap_or_else(|p| p.into_inner()),
                };
            }
        };
        let count = pass_samples(job.done, job.target);
        if geometry.accumulate(cache, &job.request, job.done, count, &mut job.visible).is_err() {
            continue; // a bad light was validated before; nothing sensible to publish
        }
        job.done += count;
        let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
        if q.latest.get(&index) != Some(&job.generation) {
            *dropped.lock().unwrap_or_else(|p| p.into_inner()) += 1;
            continue; // superseded while it ran: never published
        }
        let inv = 1.0 / job.done as f32;
        let update = ShadowUpdate {
            light: index,
            generation: job.generation,
            samples: job.done,
            target: job.target,
            mask: job.visible.iter().map(|v| v * inv).collect(),
        };
        if job.done < job.target && !q.jobs.contains_key(&index) {
            q.jobs.insert(index, job);
        }
        drop(q);
        if tx.send(update).is_err() {
            return; // the session is gone
        }
    }
}
