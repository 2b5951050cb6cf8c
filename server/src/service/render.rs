//! One session's render thread: it owns the GPU session (scheduler and shadow worker) and
//! renders when asked, first taking every light edit that arrived since the last frame (the
//! latest version of each light wins: a client that edits faster than frames render never
//! builds a queue).
use std::collections::BTreeMap;
use std::sync::{mpsc, Arc, Mutex};
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::light::{CacheData, Light, Rig};
use relit_compute::Context;
use relit_engine::Cache;
use relit_proto::pb;
use tokio::sync::oneshot;

use crate::session::{Session, ShadowState, StalePolicy};
use crate::shadows::ShadowGeometry;

/// Light edits waiting for the next frame: index -> the light's newest state, and the newest
/// client edit id they include.
#[derive(Default)]
pub struct Pending {
    pub lights: BTreeMap<usize, Light>,
    pub last_edit: u64,
}

pub type Reply<T> = oneshot::Sender<Result<T, (pb::ErrorCode, String)>>;

pub enum Command {
    SetRig(Rig, Reply<()>),
    Frame(pb::FrameRequest, Reply<pb::Frame>),
}

pub struct RenderThread {
    pub tx: mpsc::Sender<Command>,
    pub pending: Arc<Mutex<Pending>>,
}

impl RenderThread {
    pub fn spawn(
        ctx: Arc<Context>,
        data: Arc<CacheData>,
        cache: Arc<Cache>,
        geometry: Option<Arc<ShadowGeometry>>,
        log_id: u64,
    ) -> RenderThread {
        let (tx, rx) = mpsc::channel::<Command>();
        let pending = Arc::new(Mutex::new(Pending::default()));
        let p = pending.clone();
        std::thread::Builder::new()
            .name(format!("relit-session-{log_id}"))
            .spawn(move || {
                let mut session: Option<Session> = None;
                let mut edit_seen = 0u64;
                for cmd in rx {
                    match cmd {
                        Command::SetRig(rig, reply) => {
                            let r = Session::new(&ctx, &data, cache.clone(), &rig, geometry.clone(), StalePolicy::KeepLast);
                            let _ = reply.send(match r {
                                Ok(s) => {
                                    session = Some(s);
                                    // Edits queued for the old rig do not apply to the new one.
                                    let mut q = p.lock().unwrap_or_else(|e| e.into_inner());
                                    q.lights.clear();
                                    Ok(())
                                }
                                Err(e) => Err((pb::ErrorCode::BadRig, e.to_string())),
                            });
                        }
                        Command::Frame(req, reply) => {
                            let t0 = Instant::now();
                            let Some(s) = session.as_mut() else {
                                let _ = reply.send(Err((pb::ErrorCode::Unexpected, "no rig yet: send SetRig first".into())));
                                continue;
                            };
                            let _ = reply.send(render(&ctx, s, &p, &mut edit_seen, &req, t0));
                        }
                    }
                }
                eprintln!("relit: session {log_id}: render thread done");
            })
            .expect("spawn a session render thread");
        RenderThread { tx, pending }
    }
}

fn render(
    ctx: &Context,
    s: &mut Session,
    pending: &Mutex<Pending>,
    edit_seen: &mut u64,
    req: &pb::FrameRequest,
    t0: Instant,
) -> Result<pb::Frame, (pb::ErrorCode, String)> {
    if req.region.is_some() || req.scale > 1 {
        return Err((pb::ErrorCode::BadInput, "regions of interest and scaled frames are not served yet".into()));
    }
    let format = pb::PixelFormat::try_from(req.format).map_err(|_| (pb::ErrorCode::BadInput, format!("unknown pixel format {}", req.format)))?;
    if format == pb::PixelFormat::ExrHalf {
        return Err((pb::ErrorCode::BadInput, "EXR_HALF frames are not served yet: use RGBA8 or PNG".into()));
    }
    if !req.exposure.is_finite() {
        return Err((pb::ErrorCode::BadInput, format!("exposure {} is not finite", req.exposure)));
    }
    let (lights, last_edit) = {
        let mut q = pending.lock().unwrap_or_else(|e| e.into_inner());
        (std::mem::take(&mut q.lights), q.last_edit)
    };
    for (i, light) in lights {
        s.set_light(ctx, i, light).map_err(|e| (pb::ErrorCode::BadRig, e.to_string()))?;
    }
    *edit_seen = last_edit;
    let f = s
        .frame(ctx, req.exposure as f32, PixelFormat::Rgba8 { srgb: true })
        .map_err(|e| (pb::ErrorCode::Internal, e.to_string()))?;
    let (w, h) = (s.scheduler().width(), s.scheduler().height());
    let t_encode = Instant::now();
    let pixels = match format {
        pb::PixelFormat::Png => png_bytes(w, h, &f.pixels).map_err(|e| (pb::ErrorCode::Internal, e))?,
        _ => f.pixels,
    };
    let encode_ms = t_encode.elapsed().as_secs_f64() * 1e3;
    let names: Vec<String> = s.scheduler().lights().map(|l| l.name.clone()).collect();
    Ok(pb::Frame {
        session: req.session,
        last_edit_id: *edit_seen,
        width: w,
        height: h,
        format: format as i32,
        pixels,
        timings: Some(pb::Timings {
            lights_ms: f.report.gpu_ns_lights.unwrap_or(0) as f64 / 1e6,
            reduce_ms: f.report.gpu_ns_reduce.unwrap_or(0) as f64 / 1e6,
            encode_ms,
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
        }),
        shadows: f
            .shadows
            .iter()
            .zip(names)
            .map(|(st, light)| {
                let (state, samples, target) = match *st {
                    ShadowState::Off => (pb::ShadowState::ShadowOff, 0, 0),
                    ShadowState::Exact { samples } => (pb::ShadowState::ShadowExact, samples, samples),
                    ShadowState::Refining { samples, target } => (pb::ShadowState::ShadowRefining, samples, target),
                    ShadowState::Stale => (pb::ShadowState::ShadowStale, 0, 0),
                };
                pb::LightShadow { light, state: state as i32, samples, target }
            })
            .collect(),
        settled: f.report.settled,
        lights_dispatched: f.report.lights_dispatched as u32,
    })
}

fn png_bytes(w: u32, h: u32, rgba: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(rgba).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(out)
}
