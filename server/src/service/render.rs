//! One session's render thread: it owns the GPU session (scheduler and shadow worker) and
//! renders when asked, first taking every light edit that arrived since the last frame (the
//! latest version of each light wins: a client that edits faster than frames render never
//! builds a queue).
//!
//! A subscribed session also renders on its own: after an edit, and when a shadow pass
//! arrives, it pushes a frame into a one-slot channel. It renders the next one only once the
//! connection has taken the last, so a slow reader gets the newest frame, never a backlog, and
//! never holds up another session's thread.
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use relit_compute::frame::PixelFormat;
use relit_compute::light::{CacheData, Light, Rig};
use relit_compute::scheduler::BuildOptions;
use relit_compute::Context;
use relit_engine::Cache;
use relit_proto::pb;
use tokio::sync::oneshot;
use tracing::{error, info};

use super::budget::Reservation;
use super::error::{Result, ServiceError};
use super::pixels::{self, Pixels, View};
use crate::numbers::readable;
use crate::session::{Session, ShadowState, StalePolicy};
use crate::shadows::ShadowGeometry;

/// Light edits waiting for the next frame: index -> the light's newest state, and the newest
/// client edit id they include.
#[derive(Default)]
pub struct Pending {
    pub lights: BTreeMap<usize, Light>,
    pub last_edit: u64,
}

pub type Reply<T> = oneshot::Sender<Result<T>>;

/// Dispatches per submission while a rig loads: small enough that another session's edit waits
/// for about one light kernel (a few ms on lavapipe), not for the whole rig.
const BUILD_SLICE: usize = 4;

/// Where a subscription's frames go: a channel of one slot, drained by the connection.
pub struct Subscription {
    pub request: pb::FrameRequest,
    pub frames: tokio::sync::mpsc::Sender<pb::Frame>,
    /// The shortest time between two pushed frames.
    pub interval: Duration,
}

pub enum Command {
    /// A new rig, built within the memory `Reservation` (which the thread then holds).
    SetRig(Rig, Reservation, Reply<()>),
    Frame(pb::FrameRequest, Reply<pb::Frame>),
    /// Boxed: a light is hundreds of bytes, and every `Wake` would carry its size.
    AddLight(Box<Light>, u64, Reply<()>),
    RemoveLight(usize, u64, Reply<()>),
    /// Lights given a new shader (LoadShader): kept only if the frame then renders.
    Replace(Vec<(usize, Light)>, u64, Reply<()>),
    Pick(u32, u32, Reply<pb::PickResult>),
    /// Starts (Some) or ends (None) pushing frames.
    Subscribe(Option<Subscription>),
    /// Something changed (an edit was queued, or a pushed frame was taken): push if subscribed.
    Wake,
}

pub struct RenderThread {
    pub tx: mpsc::Sender<Command>,
    pub pending: Arc<Mutex<Pending>>,
    /// Set when the session ends: the thread stops the work in hand (a rig being loaded).
    abort: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for RenderThread {
    fn drop(&mut self) {
        self.abort.store(true, Ordering::Relaxed);
    }
}

impl RenderThread {
    /// Tells the thread to stop the work in hand and hands over its handle: once this (and with
    /// it the command channel) is dropped, the thread drops its GPU state and ends; joining it
    /// (blocking) tells a caller that the session's memory is back.
    pub fn stop(&mut self) -> Option<std::thread::JoinHandle<()>> {
        self.abort.store(true, Ordering::Relaxed);
        self.thread.take()
    }
}

/// How often a subscribed session looks for shadow passes while a shadow is not exact.
const SHADOW_POLL: Duration = Duration::from_millis(10);

/// How long a subscribed session's lights must rest (no edit) before it pushes the settled
/// frame. During a drag the next edit comes within a frame or two (a browser sends input
/// events at its 60 Hz refresh, 17 ms apart); settling between two of them would put the settle's
/// sums in front of the next edit. At rest the settled frame follows this much later: the
/// interactive frame differs from it only in the order of the float additions, and shadows refine
/// meanwhile whatever this is.
const SETTLE_REST: Duration = Duration::from_millis(50);

/// A session's frame budget (docs/architecture.md, "Frame budget").
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameBudget {
    /// ms; None: off.
    pub ms: Option<f64>,
    /// Limits::preview_factor.
    pub forced_factor: Option<u32>,
}

struct State {
    ctx: Arc<Context>,
    data: Arc<CacheData>,
    cache: Arc<Cache>,
    geometry: Option<Arc<ShadowGeometry>>,
    pending: Arc<Mutex<Pending>>,
    session: Option<Session>,
    edit_seen: u64,
    subscription: Option<Subscription>,
    /// Whether the last pushed frame was settled (nothing more would change it).
    pushed_settled: bool,
    /// When the last edit was taken into the session (the settled frame waits for a rest).
    edited_at: Option<Instant>,
    last_push: Option<Instant>,
    abort: Arc<AtomicBool>,
    /// What the session's memory is reserved by: the cache (from OpenSession) and the rig's
    /// scheduler. Dropped with the thread's state, after the GPU state itself.
    rig_memory: Option<Reservation>,
    /// The session's frame budget.
    frame_budget: FrameBudget,
    _held: Vec<Held>,
}

/// What a session holds for as long as its render thread runs, and gives back after its GPU
/// state is gone (held only to be dropped: nothing reads them).
#[allow(dead_code)]
pub enum Held {
    /// Budget reserved for the session's cache.
    Memory(Reservation),
    /// Shadow geometry shared with other sessions.
    Geometry(Arc<super::geometry::Loaded>),
}

impl RenderThread {
    pub fn spawn(
        ctx: Arc<Context>,
        data: Arc<CacheData>,
        cache: Arc<Cache>,
        geometry: Option<Arc<ShadowGeometry>>,
        held: Vec<Held>,
        frame_budget: FrameBudget,
        span: tracing::Span,
    ) -> std::io::Result<RenderThread> {
        let (tx, rx) = mpsc::channel::<Command>();
        let pending = Arc::new(Mutex::new(Pending::default()));
        let abort = Arc::new(AtomicBool::new(false));
        let mut st = State {
            ctx,
            data,
            cache,
            geometry,
            pending: pending.clone(),
            session: None,
            edit_seen: 0,
            subscription: None,
            pushed_settled: false,
            edited_at: None,
            last_push: None,
            abort: abort.clone(),
            rig_memory: None,
            frame_budget,
            _held: held,
        };
        let thread = std::thread::Builder::new().name("relit-session".into()).spawn(move || {
            let _entered = span.enter();
            {
                loop {
                    let next = if let Some(wait) = st.wait() {
                        match rx.recv_timeout(wait) {
                            Ok(c) => Some(c),
                            Err(mpsc::RecvTimeoutError::Timeout) => None,
                            Err(mpsc::RecvTimeoutError::Disconnected) => break,
                        }
                    } else {
                        match rx.recv() {
                            Ok(c) => Some(c),
                            Err(_) => break,
                        }
                    };
                    if let Some(cmd) = next {
                        st.command(cmd);
                    }
                    st.push();
                }
                // The GPU state goes first, then the reservations that paid for it.
                drop(st.session.take());
                drop(st);
                crate::heap::give_back();
                info!("render thread done");
            }
        })?;
        Ok(RenderThread { tx, pending, abort, thread: Some(thread) })
    }
}

impl State {
    /// How long a subscribed session may sleep before it looks again for something to push
    /// (shadow passes, or edits held back by the frame rate limit); `None`: until woken.
    fn wait(&self) -> Option<Duration> {
        let sub = self.subscription.as_ref()?;
        let s = self.session.as_ref()?;
        let edits = !self.pending.lock().unwrap_or_else(|e| e.into_inner()).lights.is_empty();
        if s.shadows_exact() && self.pushed_settled && !edits {
            return None;
        }
        let interval = self.last_push.map_or(Duration::ZERO, |t| sub.interval.saturating_sub(t.elapsed()));
        let rest = if edits { Duration::ZERO } else { self.rest_left() };
        Some(interval.max(rest).clamp(Duration::from_millis(1), SHADOW_POLL))
    }

    fn command(&mut self, cmd: Command) {
        match cmd {
            Command::SetRig(rig, memory, reply) => {
                let fixed = relit_compute::scheduler::Scheduler::fixed_bytes(self.data.width, self.data.height, self.data.slots(), &rig);
                let options = BuildOptions {
                    budget: Some(memory.bytes().saturating_sub(fixed)),
                    build_slice: BUILD_SLICE,
                    abort: Some(self.abort.clone()),
                    frame_budget_ms: self.frame_budget.ms,
                    preview_factor: self.frame_budget.forced_factor,
                    // An artist edits this session: a new component set renders at once with
                    // the general kernel instead of waiting for its pipeline.
                    live: true,
                    batch_size: None,
                };
                let r =
                    Session::build(&self.ctx, &self.data, self.cache.clone(), &rig, self.geometry.clone(), StalePolicy::KeepLast, options);
                let _ = reply.send(match r {
                    Ok(s) => {
                        self.session = Some(s);
                        self.rig_memory = Some(memory);
                        self.pushed_settled = false;
                        // Edits queued for the old rig do not apply to the new one.
                        self.pending.lock().unwrap_or_else(|e| e.into_inner()).lights.clear();
                        Ok(())
                    }
                    Err(e) => Err(ServiceError::bad_rig(e.to_string())),
                });
            }
            Command::Frame(req, reply) => {
                let t0 = Instant::now();
                let r = self.frame(&req, t0, true);
                let _ = reply.send(r);
            }
            Command::AddLight(light, edit_id, reply) => {
                let r = self.structural(edit_id, |ctx, s| s.add_light(ctx, *light).map(|_| ()));
                let _ = reply.send(r);
            }
            Command::RemoveLight(index, edit_id, reply) => {
                let r = self.structural(edit_id, |_, s| s.remove_light(index).map(|_| ()));
                let _ = reply.send(r);
            }
            Command::Replace(lights, edit_id, reply) => {
                let r = self.replace(lights, edit_id);
                let _ = reply.send(r);
            }
            Command::Pick(x, y, reply) => {
                let _ = reply.send(self.pick(x, y));
            }
            Command::Subscribe(sub) => {
                self.subscription = sub;
                self.pushed_settled = false;
                self.last_push = None;
            }
            Command::Wake => {}
        }
    }

    fn session(&mut self) -> Result<&mut Session> {
        self.session.as_mut().ok_or_else(|| ServiceError::unexpected("no rig yet: send SetRig first"))
    }

    /// Applies the queued edits to the session; returns the newest edit id they include.
    fn take_edits(&mut self) -> Result<()> {
        let (lights, last_edit) = {
            let mut q = self.pending.lock().unwrap_or_else(|e| e.into_inner());
            (std::mem::take(&mut q.lights), q.last_edit)
        };
        if !lights.is_empty() {
            self.pushed_settled = false;
            self.edited_at = Some(Instant::now());
        }
        let ctx = self.ctx.clone();
        let s = self.session()?;
        for (i, light) in lights {
            s.set_light(&ctx, i, light).map_err(|e| ServiceError::bad_rig(e.to_string()))?;
        }
        self.edit_seen = self.edit_seen.max(last_edit);
        Ok(())
    }

    /// Adds or removes a light after the edits queued before it (their indices are the old rig's).
    fn structural(&mut self, edit_id: u64, f: impl FnOnce(&Context, &mut Session) -> crate::Result<()>) -> Result<()> {
        self.take_edits()?;
        let ctx = self.ctx.clone();
        let s = self.session()?;
        f(&ctx, s).map_err(|e| ServiceError::bad_rig(e.to_string()))?;
        self.edit_seen = self.edit_seen.max(edit_id);
        self.pushed_settled = false;
        self.edited_at = Some(Instant::now());
        Ok(())
    }

    /// Sets `lights` (after the edits queued before) and renders the frame; if either fails (a
    /// shader whose loops were stopped), the lights already set are set back as they were and
    /// the error says so: the session keeps its last working shader.
    fn replace(&mut self, lights: Vec<(usize, Light)>, edit_id: u64) -> Result<()> {
        self.take_edits()?;
        let ctx = self.ctx.clone();
        let s = self.session()?;
        let mut old = Vec::with_capacity(lights.len());
        let mut outcome = Ok(());
        for (i, light) in lights {
            let Some(before) = s.scheduler().lights().nth(i).cloned() else {
                outcome = Err(crate::Error::Session(format!("no light {i}")));
                break;
            };
            outcome = s.set_light(&ctx, i, light);
            if outcome.is_err() {
                break;
            }
            old.push((i, before));
        }
        if outcome.is_ok() {
            outcome = s.frame_with(&ctx, 0.0, PixelFormat::SRGB8, true).map(|_| ());
        }
        if let Err(e) = outcome {
            for (i, light) in old {
                s.set_light(&ctx, i, light).map_err(|e| ServiceError::internal(format!("restoring the last working shader: {e}")))?;
            }
            return Err(ServiceError::bad_rig(format!("{e}; the lights keep their last working shader")));
        }
        self.edit_seen = self.edit_seen.max(edit_id);
        self.pushed_settled = false;
        self.edited_at = Some(Instant::now());
        Ok(())
    }

    fn pick(&mut self, x: u32, y: u32) -> Result<pb::PickResult> {
        self.take_edits()?;
        let data = self.data.clone();
        let s = self.session()?;
        let lights: Vec<Light> = s.scheduler().lights().cloned().collect();
        let masks: Vec<Option<&[f32]>> = (0..lights.len()).map(|i| s.shadow_mask(i)).collect();
        let picked = crate::manipulate::pick(&data, &Rig { light_groups: Vec::new(), lights: lights.clone() }, &masks, x, y)
            .map_err(ServiceError::bad_input)?;
        Ok(pb::PickResult {
            object_id: picked.object_id,
            brightest_light: picked.lights.first().map(|l| l.0.clone()).unwrap_or_default(),
            lights: picked.lights.into_iter().map(|l| l.0).collect(),
            object_name: self.cache.object_name(picked.object_id).unwrap_or_default(),
        })
    }

    /// How long until the lights have rested [`SETTLE_REST`] since the last edit.
    fn rest_left(&self) -> Duration {
        self.edited_at.map_or(Duration::ZERO, |t| SETTLE_REST.saturating_sub(t.elapsed()))
    }

    /// Pushes a frame when subscribed, the last one was taken, and this one would differ.
    fn push(&mut self) {
        let Some(sub) = &self.subscription else { return };
        if sub.frames.is_closed() {
            self.subscription = None;
            return;
        }
        // A frame still waiting in the slot: the connection wakes this thread when it takes it.
        if sub.frames.capacity() == 0 {
            return;
        }
        if self.last_push.is_some_and(|t| t.elapsed() < sub.interval) {
            return; // too soon: the loop comes back when the interval is over
        }
        let Some(s) = self.session.as_mut() else { return };
        let edits = !self.pending.lock().unwrap_or_else(|e| e.into_inner()).lights.is_empty();
        let changed = match s.poll_shadows(&self.ctx) {
            Ok(c) => c,
            Err(e) => {
                error!(error = %e, "shadow update failed");
                false
            }
        };
        // After the last change, one more frame: the settled one, once the lights rest.
        let settle = s.shadows_exact() && !self.pushed_settled && self.rest_left().is_zero();
        if !(edits || changed || settle) {
            return;
        }
        let request = sub.request;
        // The rate limit counts from the start of a render, so a frame that takes most of
        // the interval to render does not halve the rate.
        let started = Instant::now();
        let may_settle = self.rest_left().is_zero();
        match self.frame(&request, started, may_settle) {
            Ok(frame) => {
                self.pushed_settled = frame.settled;
                self.last_push = Some(started);
                if edits {
                    // The rest counts from when the client can have seen the edit's frame:
                    // an edit that took longer than the rest to render is no rest.
                    self.edited_at = Some(Instant::now());
                }
                if let Some(sub) = &self.subscription {
                    let _ = sub.frames.try_send(frame);
                }
            }
            Err(e) if e.code == pb::ErrorCode::BadRig => {
                // A light shader's loops were stopped: the rig's problem, not the subscription's.
                // The next edit (or LoadShader) renders again.
                error!(error = %e.message, "pushed frame failed");
                self.pushed_settled = true;
                self.last_push = Some(started);
            }
            Err(e) => {
                // The subscription was checked when it started; a failure now ends it.
                error!(code = e.code.as_str_name(), error = %e.message, "pushed frame failed; subscription ended");
                self.subscription = None;
            }
        }
    }

    /// Renders and encodes a frame; `may_settle`: see [`Session::frame_with`].
    fn frame(&mut self, req: &pb::FrameRequest, t0: Instant, may_settle: bool) -> Result<pb::Frame> {
        let (format, view) = check_request(req, self.data.width, self.data.height)?;
        if req.light_aovs && (format != pb::PixelFormat::ExrHalf || !view.is_whole(self.data.width, self.data.height)) {
            return Err(ServiceError::bad_input(
                "light_aovs: layers come in EXR_HALF frames of the whole image (no region, scale 1); ask for that format",
            ));
        }
        self.take_edits()?;
        let ctx = self.ctx.clone();
        let edit_seen = self.edit_seen;
        // A region or a scale is still the cache's camera: the matrices name the full frame.
        let camera = self.cache.header();
        let s = self.session()?;
        let half = matches!(format, pb::PixelFormat::Rgba16f | pb::PixelFormat::ExrHalf);
        // PNG holds straight alpha (the colour of the covered part); raw RGBA8 stays
        // premultiplied, as clients composite it.
        let display = match format {
            _ if half => PixelFormat::Rgba16f,
            pb::PixelFormat::Png => PixelFormat::PNG8,
            _ => PixelFormat::SRGB8,
        };
        let f = s.frame_with(&ctx, req.exposure as f32, display, may_settle).map_err(frame_error)?;
        let (w, h) = (s.scheduler().width(), s.scheduler().height());
        let t_encode = Instant::now();
        let px = if half { Pixels::Half(f.pixels) } else { Pixels::Srgb8(f.pixels) };
        let (ow, oh, bytes) = if req.light_aovs {
            let layers = s
                .aov_layers(&ctx, relit_compute::display::exposure_scale(req.exposure as f32))
                .map_err(|e| ServiceError::bad_input(e.to_string()))?;
            pixels::exr_with_layers(&px, w, h, &layers, Some(&camera)).map_err(ServiceError::internal)?
        } else {
            pixels::encode(&px, w, h, &view, format, Some(&camera)).map_err(ServiceError::internal)?
        };
        let encode_ms = t_encode.elapsed().as_secs_f64() * 1e3;
        let names: Vec<String> = s.scheduler().lights().map(|l| l.name.clone()).collect();
        Ok(pb::Frame {
            session: req.session,
            last_edit_id: edit_seen,
            width: ow,
            height: oh,
            format: format as i32,
            pixels: bytes,
            timings: Some(pb::Timings {
                lights_ms: f.report.gpu_ns_lights.unwrap_or(0) as f64 / 1e6,
                reduce_ms: f.report.gpu_ns_reduce.unwrap_or(0) as f64 / 1e6,
                encode_ms,
                total_ms: t0.elapsed().as_secs_f64() * 1e3,
            }),
            shadows: f.shadows.iter().zip(names).map(|(st, light)| shadow_state(light, *st)).collect(),
            // Bit-identical to a batch render: the scheduler's sums are settled and every
            // shadow is exact (a stale or refining mask is not the batch render's).
            settled: f.report.settled && f.shadows.iter().all(|s| matches!(s, ShadowState::Off | ShadowState::Exact { .. })),
            lights_dispatched: f.report.lights_dispatched as u32,
            device_bytes: s.scheduler().device_bytes(),
            reduced_factor: f.report.reduced.map_or(0, |r| r.factor),
            reduced_light: f.report.reduced.and_then(|r| s.scheduler().lights().nth(r.light)).map(|l| l.name.clone()).unwrap_or_default(),
        })
    }
}

/// A frame that failed: a light shader whose loops were stopped is the rig's problem (BAD_RIG,
/// naming the file); anything else is the server's.
fn frame_error(e: crate::Error) -> ServiceError {
    match e {
        crate::Error::Gpu(e @ relit_compute::Error::ShaderLoopLimit { .. }) => ServiceError::bad_rig(e.to_string()),
        e => ServiceError::internal(e.to_string()),
    }
}

/// The request's format and view, once its fields are checked (region and scale against the frame).
pub fn check_request(req: &pb::FrameRequest, width: u32, height: u32) -> Result<(pb::PixelFormat, View)> {
    let format =
        pb::PixelFormat::try_from(req.format).map_err(|_| ServiceError::bad_input(format!("unknown pixel format {}", req.format)))?;
    if !req.exposure.is_finite() || req.exposure.abs() > 64.0 {
        return Err(ServiceError::bad_input(format!("exposure {} is not a finite number of stops within +-64", readable(req.exposure))));
    }
    let view = View::of(req, width, height).map_err(ServiceError::bad_input)?;
    Ok((format, view))
}

fn shadow_state(light: String, st: ShadowState) -> pb::LightShadow {
    let (state, samples, target) = match st {
        ShadowState::Off => (pb::ShadowState::ShadowOff, 0, 0),
        ShadowState::Exact { samples } => (pb::ShadowState::ShadowExact, samples, samples),
        ShadowState::Refining { samples, target } => (pb::ShadowState::ShadowRefining, samples, target),
        ShadowState::Stale => (pb::ShadowState::ShadowStale, 0, 0),
    };
    pb::LightShadow { light, state: state as i32, samples, target }
}
