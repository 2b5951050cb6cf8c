//! OpenSession and CloseSession: a session is a cache under the root, its shadow geometry and
//! a render thread that owns its GPU state. Opening one reserves its memory in the server's
//! budget first, and counts against the connection's and the server's session caps.
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use relit_compute::light::gpu::GpuCache;
use relit_compute::preview;
use relit_proto::pb::{self, envelope::Body};
use tracing::info;

use super::{blocking, Reply};
use crate::sandbox;
use crate::service::error::{Result, ServiceError};
use crate::service::handler::{Handler, OpenSession};
use crate::service::render::{FrameBudget, Held, RenderThread};

static SESSIONS: AtomicU64 = AtomicU64::new(1);

/// Host bytes a session on a cache of `pixels` pixels holds, `fragments` of them in all for a
/// fragment cache (0 for a flat one): the engine's copy (the shadow passes read it) and the
/// kernels' (CacheData), each about the device's layout. A fragment cache's engine copy holds
/// its flattened planes, its fragments (with per-pixel counts and offsets) and its slots; a
/// cache has at most pixels + fragments slots.
pub fn cache_host_bytes(pixels: u64, fragments: u64) -> u64 {
    let flat = GpuCache::device_bytes(pixels, pixels);
    if fragments == 0 {
        return 2 * flat;
    }
    let slots = GpuCache::device_bytes(pixels, pixels + fragments);
    flat + fragments * GpuCache::bytes_per_slot() + 12 * pixels + 2 * slots
}

pub async fn open(h: &mut Handler, o: pb::OpenSession) -> Result<Reply> {
    let limits = &h.config.limits;
    if h.sessions.len() >= limits.max_sessions_per_connection {
        return Err(ServiceError::busy(format!(
            "this connection has {} sessions open, its limit (--max-sessions-per-connection {}); close one first",
            h.sessions.len(),
            limits.max_sessions_per_connection
        )));
    }
    let root = h.config.root.clone();
    let path = sandbox::resolve(&root, &o.cache).map_err(ServiceError::path)?;
    let cache_path = path.clone();
    let mapping = sandbox::mapping(&root, &o.mapping).map_err(ServiceError::path)?;
    let stand_in = match o.shadow_geometry.as_str() {
        "" => None,
        "demo" => Some("demo".to_string()),
        g => Some(sandbox::resolve(&root, g).map_err(ServiceError::path)?.display().to_string()),
    };
    let frame_budget_ms = match o.frame_budget_ms {
        None => limits.frame_budget_ms,
        Some(ms) => preview::requested_budget(ms).ok_or_else(|| {
            ServiceError::bad_input(format!(
                "frame_budget_ms {} is not 0 (off) or a number of ms in (0, {}]",
                crate::numbers::readable(ms),
                preview::MAX_BUDGET_MS
            ))
        })?,
    };
    let (config, no_shadows, name) = (h.config.clone(), o.no_shadows, o.cache.clone());
    let (cache, data, geometry, memory) = blocking("opening the session", move || {
        // The header says how big the cache is: its memory is reserved before it is read.
        let probe = relit_engine::Cache::probe(&path).map_err(|e| ServiceError::bad_input(e.to_string()))?;
        let pixels = probe.width as u64 * probe.height as u64;
        let what = format!("a session on {name} ({}x{})", probe.width, probe.height);
        let memory = config.budget.open_session(cache_host_bytes(pixels, probe.fragments).max(probe.read_bytes), &what)?;
        let cache = relit_engine::Cache::read(&path, mapping.as_deref()).map_err(|e| ServiceError::bad_input(e.to_string()))?;
        let data = crate::cache_data(&cache).map_err(|e| ServiceError::bad_input(e.to_string()))?;
        let geometry = match no_shadows {
            true => None,
            false => config.geometries.get(&cache, stand_in.as_deref(), &config.root, &config.budget)?,
        };
        Ok((cache, data, geometry, memory))
    })
    .await?;
    let session = SESSIONS.fetch_add(1, Ordering::Relaxed);
    let (w, hgt) = (data.width, data.height);
    let scene_hash = cache.scene_hash();
    let cache_camera = cache.camera();
    let data = Arc::new(data);
    // A render-farm job may not write over the cache while the session reads it (as long as
    // `data` lives: the render thread holds it to the end).
    if let Some(jobs) = &h.config.jobs {
        jobs.files_in_use().add(&cache_path, &format!("session {session} (its cache)"), &data);
    }
    let span = tracing::info_span!(parent: None, "session", conn = h.conn, session);
    let shadows = if geometry.is_some() { "on" } else { "off" };
    let mut held = vec![Held::Memory(memory)];
    let traced = geometry.map(|g| {
        let geometry = g.geometry.clone();
        held.push(Held::Geometry(g));
        geometry
    });
    let budget = FrameBudget { ms: frame_budget_ms, forced_factor: h.config.limits.preview_factor };
    let render = RenderThread::spawn(h.config.ctx.clone(), data.clone(), Arc::new(cache), traced, held, budget, span)
        .map_err(|e| ServiceError::internal(format!("starting the session's render thread: {e}")))?;
    h.sessions.insert(session, OpenSession { render, data, lights: Vec::new(), light_groups: Vec::new(), rigged: false, forwarder: None });
    info!(session, cache = %o.cache, size = %format!("{w}x{hgt}"), shadows, "session opened");
    let camera = cache_camera;
    Ok(Reply::Body(Body::SessionOpened(pb::SessionOpened { session, width: w, height: hgt, camera, scene_hash })))
}

/// Answers once the session's render thread has ended: its memory and its slot are back, so a
/// client that closes one session to open another is not refused in between.
pub async fn close(h: &mut Handler, c: pb::CloseSession) -> Result<Reply> {
    let mut s = h.sessions.remove(&c.session).ok_or_else(|| ServiceError::no_session(c.session))?;
    let thread = s.render.stop();
    drop(s);
    if let Some(t) = thread {
        blocking("closing the session", move || t.join().map_err(|_| ServiceError::internal("the session's render thread panicked")))
            .await?;
    }
    info!(session = c.session, "session closed");
    Ok(Reply::Ack)
}
