//! Shadow geometry shared between sessions: every session on caches of the same scene traces
//! its shadows against one loaded copy (the demo set's BVH is hundreds of MB; a department's
//! sessions on one shot would otherwise each load their own). An entry lives while a session
//! holds it, and its memory is reserved in the server's budget once.
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, Weak};

use relit_engine::Cache;

use super::budget::{Budget, Reservation};
use super::error::{Result, ServiceError};
use crate::shadows::ShadowGeometry;

/// Host bytes per triangle of loaded shadow geometry: the scene's meshes and Embree's BVH. The
/// demo set (1.41M triangles) measured about 230 B a triangle of RSS here; rounded up.
pub const BYTES_PER_TRIANGLE: u64 = 256;

/// A loaded scene and the memory reserved for it.
pub struct Loaded {
    pub geometry: Arc<ShadowGeometry>,
    _memory: Reservation,
}

#[derive(Default)]
pub struct Geometries {
    loaded: Mutex<HashMap<String, Weak<Loaded>>>,
}

/// What identifies a scene on disk: its path and the file's size and time of change (a scene
/// re-exported under the same name is loaded again, and its hash checked again).
fn key(spec: &str) -> String {
    match std::fs::metadata(spec) {
        Ok(m) => format!("{spec}\u{0}{}\u{0}{:?}", m.len(), m.modified().ok()),
        Err(_) => spec.to_string(),
    }
}

impl Geometries {
    /// The shadow geometry for `cache` (`stand_in`: an explicit scene instead of the one the
    /// cache records), loaded at most once while any session holds it; None when the cache
    /// names no scene. Blocking: call from a blocking thread.
    /// Scenes and the files they name resolve under `root`.
    pub fn get(&self, cache: &Cache, stand_in: Option<&str>, root: &Path, budget: &Arc<Budget>) -> Result<Option<Arc<Loaded>>> {
        let spec = stand_in.map(str::to_string).unwrap_or_else(|| cache.scene());
        if spec.is_empty() {
            return Ok(None);
        }
        let k = format!("{}\u{0}{}", key(&spec), cache.scene_hash());
        if let Some(l) = self.lock().get(&k).and_then(Weak::upgrade) {
            return Ok(Some(l));
        }
        // Loaded outside the lock: another session's open does not wait for this one's BVH.
        let Some(geometry) =
            crate::shadows::load_geometry(cache, stand_in, Some(root)).map_err(|e| ServiceError::bad_input(e.to_string()))?
        else {
            return Ok(None);
        };
        let bytes = geometry.scene.info().triangles * BYTES_PER_TRIANGLE;
        let memory = budget.open_bytes(bytes, &format!("shadow geometry {spec}"))?;
        let mut map = self.lock();
        if let Some(l) = map.get(&k).and_then(Weak::upgrade) {
            return Ok(Some(l)); // loaded meanwhile by another session: ours is dropped
        }
        let l = Arc::new(Loaded { geometry: Arc::new(geometry), _memory: memory });
        map.retain(|_, w| w.strong_count() > 0);
        map.insert(k, Arc::downgrade(&l));
        Ok(Some(l))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Weak<Loaded>>> {
        self.loaded.lock().unwrap_or_else(|e| e.into_inner())
    }
}
