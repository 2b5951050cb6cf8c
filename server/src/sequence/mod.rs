//! Render-farm sequences (docs/sequences.md): frame ranges (`frames`), per-frame paths
//! (`padding`), animated rigs (`animate`), a farm job's tasks (`tasks`), and what one process
//! rendering a chunk of frames needs besides: caches read ahead on a background thread ([`Prefetch`]) and a scheduler fed
//! only the lights that changed since the previous frame ([`update_lights`]).
pub mod animate;
pub mod chunk;
pub mod frames;
pub mod padding;
pub mod tasks;

use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use relit_compute::light::{CacheData, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::Context;
use relit_engine::Cache;

use crate::{cache_data, Result};

/// A cache read from disk: the engine's (shadow rays read it) and the compute side's copy.
pub struct LoadedCache {
    pub path: PathBuf,
    pub engine: Arc<Cache>,
    pub data: CacheData,
    /// Seconds spent reading and converting it (on the loader thread).
    pub secs: f64,
}

pub fn load_cache(path: PathBuf, mapping: Option<&str>) -> Result<LoadedCache> {
    let t = Instant::now();
    let engine = Cache::read(&path, mapping)?;
    let data = cache_data(&engine)?;
    Ok(LoadedCache { path, engine: Arc::new(engine), data, secs: t.elapsed().as_secs_f64() })
}

/// Reads caches in order on a background thread, at most `depth` ahead of the renderer
/// (a bounded channel: the next frame's cache loads while the current frame renders, and a
/// slow device never lets caches pile up in memory). The first error ends the stream.
pub struct Prefetch {
    rx: Option<Receiver<Result<LoadedCache>>>,
    thread: Option<JoinHandle<()>>,
}

impl Prefetch {
    pub fn new(paths: Vec<PathBuf>, mapping: Option<String>, depth: usize) -> Prefetch {
        let (tx, rx) = sync_channel(depth);
        let thread = std::thread::Builder::new()
            .name("relit-cache-prefetch".into())
            .spawn(move || {
                for path in paths {
                    let loaded = load_cache(path, mapping.as_deref());
                    let failed = loaded.is_err();
                    // The receiver hung up (the render stopped): stop reading.
                    if tx.send(loaded).is_err() || failed {
                        return;
                    }
                }
            })
            .expect("spawn the cache prefetch thread");
        Prefetch { rx: Some(rx), thread: Some(thread) }
    }

    /// The next cache, waiting for it if it is still being read; None after the last.
    pub fn next_cache(&mut self) -> Option<Result<LoadedCache>> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Drop for Prefetch {
    fn drop(&mut self) {
        // Hang up first so a loader blocked on a full channel returns, then wait for it.
        self.rx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Gives the scheduler frame `rig`'s lights, `set_light` for each light that differs from
/// `previous` (the rig of the scheduler's last frame) and nothing for the others, so only
/// changed lights re-render. Returns how many lights changed. The rigs must have the same
/// lights (an animated rig's frames always do).
pub fn update_lights(ctx: &Context, scheduler: &mut Scheduler, previous: &Rig, rig: &Rig) -> Result<usize> {
    assert_eq!(previous.lights.len(), rig.lights.len(), "an animated rig keeps its lights");
    let mut changed = 0;
    for (i, (old, new)) in previous.lights.iter().zip(&rig.lights).enumerate() {
        if old != new {
            scheduler.set_light(ctx, i, new.clone())?;
            changed += 1;
        }
    }
    Ok(changed)
}
