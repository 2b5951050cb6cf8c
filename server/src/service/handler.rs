//! One connection: handshake, then requests until the peer closes, idles out or breaks the
//! framing. Every reply echoes the request id; log lines carry the connection and request ids.
//!
//! The connection's reads and writes are separate tasks: requests are answered in order, and
//! subscribed frames are written between replies as they come. Outgoing frames wait in a
//! short queue; a peer that stops reading fills it, and then this connection (and only this
//! one) stops reading requests until the peer catches up.
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use relit_compute::light::rig::parse_rig;
use relit_compute::light::Light;
use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};
use relit_proto::{read_frame_timed, write_frame, FrameError, PROTOCOL_VERSION};
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::sync::{mpsc, oneshot};

use super::log::Log;
use super::render::{check_request, Command, RenderThread, Subscription};
use super::{delta, Config};

static SESSIONS: AtomicU64 = AtomicU64::new(1);

/// Replies and pushed frames waiting to be written.
const OUTGOING: usize = 16;

struct OpenSession {
    render: RenderThread,
    /// The cache as the kernels see it (direct manipulation reads positions and normals).
    data: Arc<relit_compute::light::CacheData>,
    /// The session's lights as the client has edited them (deltas are validated against it).
    lights: Vec<Light>,
    /// Has a rig (SetRig answered Ack).
    rigged: bool,
    /// The task forwarding this session's pushed frames, while subscribed.
    forwarder: Option<tokio::task::JoinHandle<()>>,
}

impl Drop for OpenSession {
    fn drop(&mut self) {
        if let Some(f) = self.forwarder.take() {
            f.abort();
        }
    }
}

fn error(request_id: u64, code: ErrorCode, message: impl Into<String>) -> Envelope {
    Envelope { request_id, body: Some(Body::Error(pb::Error { code: code as i32, message: message.into() })) }
}

fn ack(request_id: u64) -> Envelope {
    Envelope { request_id, body: Some(Body::Ack(pb::Ack {})) }
}

/// Answers a connection over the cap with BUSY and closes it.
pub async fn refuse_busy<S: AsyncWrite + Unpin>(mut stream: S, id: u64, peer: &str) {
    Log::conn(id).warn("refused: connection cap reached", &[("peer", peer)]);
    let _ = write_frame(&mut stream, &error(0, ErrorCode::Busy, "too many connections; try again later")).await;
    let _ = stream.shutdown().await;
}

/// `rel` under `root`, refusing anything that leaves it (.., absolute paths, symlinks out).
pub fn resolve(root: &Path, rel: &str) -> Result<PathBuf, String> {
    if rel.is_empty() {
        return Err("empty path".into());
    }
    let p = root.join(rel);
    let canon = p.canonicalize().map_err(|e| format!("{rel}: {e}"))?;
    if !canon.starts_with(root) {
        return Err(format!("{rel}: outside the server's root directory"));
    }
    Ok(canon)
}

/// A frame to write, and for a pushed frame who to tell once it is written.
struct Outgoing {
    env: Envelope,
    written: Option<oneshot::Sender<()>>,
}

impl From<Envelope> for Outgoing {
    fn from(env: Envelope) -> Outgoing {
        Outgoing { env, written: None }
    }
}

async fn write_loop<W: AsyncWrite + Unpin>(mut wr: W, mut rx: mpsc::Receiver<Outgoing>) {
    while let Some(o) = rx.recv().await {
        if write_frame(&mut wr, &o.env).await.is_err() {
            return; // the peer went away; the reader notices on its next send
        }
        if let Some(w) = o.written {
            let _ = w.send(());
        }
    }
    let _ = wr.shutdown().await;
}

pub async fn handle<S>(stream: S, peer: String, config: Arc<Config>, id: u64, mut stop: tokio::sync::watch::Receiver<bool>)
where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    let log = Log::conn(id);
    let (mut rd, wr) = tokio::io::split(stream);
    let (out, out_rx) = mpsc::channel::<Outgoing>(OUTGOING);
    let writer = tokio::spawn(write_loop(wr, out_rx));
    log.info("connected", &[("peer", &peer)]);
    let mut hello = false;
    let mut sessions: HashMap<u64, OpenSession> = HashMap::new();
    let mut watches = Watches::default();
    let end = loop {
        // A request being served finishes; only the wait for the next one is cut short.
        let next = tokio::select! {
            r = read_frame_timed(&mut rd, config.max_frame, config.idle, config.read_timeout) => r,
            _ = stop.changed() => {
                let _ = out.send(error(0, ErrorCode::Busy, "the server is shutting down").into()).await;
                break "server shutting down".into();
            }
        };
        let env = match next {
            Ok(Some(env)) => env,
            Ok(None) => break "closed by the peer".to_string(),
            Err(FrameError::UnknownMessage { request_id }) if hello => {
                // The framing is intact: answer and go on (a newer client's message type).
                let e = error(request_id, ErrorCode::Unexpected, "unknown message type: this server speaks relit protocol v1");
                log.request(request_id).warn("unknown message type", &[]);
                if out.send(e.into()).await.is_err() {
                    break "the peer went away".into();
                }
                continue;
            }
            Err(e) => {
                let code = match e {
                    FrameError::TooLarge { .. } => Some(ErrorCode::TooLarge),
                    FrameError::Empty | FrameError::Decode(_) => Some(ErrorCode::BadFrame),
                    FrameError::UnknownMessage { .. } => Some(ErrorCode::Unexpected),
                    FrameError::Truncated { .. } | FrameError::Io(_) | FrameError::Idle(_) | FrameError::Stalled(_) => None,
                };
                if let Some(code) = code {
                    let _ = out.send(error(0, code, e.to_string()).into()).await;
                }
                break e.to_string();
            }
        };
        let rid = env.request_id;
        let rlog = log.request(rid);
        let body = env.body.expect("read_frame refuses envelopes without a body");
        if !hello {
            let reply = match body {
                Body::Hello(h) if h.protocol_version != PROTOCOL_VERSION => Err(error(
                    rid,
                    ErrorCode::Version,
                    format!("protocol version {} is not spoken here (this server speaks {PROTOCOL_VERSION})", h.protocol_version),
                )),
                Body::Hello(h) if config.token.as_deref().is_some_and(|t| t != h.token) => {
                    Err(error(rid, ErrorCode::Auth, "missing or wrong token"))
                }
                Body::Hello(h) => {
                    rlog.info("hello", &[("client", &h.client)]);
                    Ok(Envelope {
                        request_id: rid,
                        body: Some(Body::HelloReply(pb::HelloReply {
                            protocol_version: PROTOCOL_VERSION,
                            server: format!("relit {}", env!("CARGO_PKG_VERSION")),
                            device: config.ctx.device_name().to_string(),
                        })),
                    })
                }
                _ => Err(error(rid, ErrorCode::Unexpected, "the first message must be Hello")),
            };
            match reply {
                Ok(r) => {
                    hello = true;
                    if out.send(r.into()).await.is_err() {
                        break "the peer went away".into();
                    }
                }
                Err(e) => {
                    if let Some(Body::Error(err)) = &e.body {
                        rlog.warn("handshake refused", &[("error", &err.message)]);
                    }
                    let _ = out.send(e.into()).await;
                    break "handshake refused".into();
                }
            }
            continue;
        }
        let reply = request(&config, rlog, rid, body, &mut sessions, &mut watches.0, &out).await;
        if let Some(reply) = reply {
            if let Some(Body::Error(e)) = &reply.body {
                let code = ErrorCode::try_from(e.code).map(|c| c.as_str_name()).unwrap_or("?");
                rlog.warn("request refused", &[("code", code), ("error", &e.message)]);
            }
            if out.send(reply.into()).await.is_err() {
                break "the peer went away".into();
            }
        }
    };
    // Sessions end with the connection; the writer flushes what is queued (a last error).
    drop(sessions);
    drop(watches);
    drop(out);
    let _ = writer.await;
    log.info("disconnected", &[("reason", &end)]);
}

/// Records light `i`'s new state for the next frame (the latest state of a light wins).
fn queue_edit(s: &mut OpenSession, i: usize, light: Light, edit_id: u64) {
    s.lights[i] = light.clone();
    {
        let mut q = s.render.pending.lock().unwrap_or_else(|e| e.into_inner());
        q.lights.insert(i, light);
        q.last_edit = q.last_edit.max(edit_id);
    }
    let _ = s.render.tx.send(Command::Wake);
}

/// Sends `cmd` to the session's render thread and waits for its answer.
async fn ask<T>(s: &OpenSession, cmd: impl FnOnce(oneshot::Sender<Result<T, (ErrorCode, String)>>) -> Command) -> Result<T, (ErrorCode, String)> {
    let (tx, rx) = oneshot::channel();
    let stopped = || (ErrorCode::Internal, "the session's render thread has stopped".to_string());
    s.render.tx.send(cmd(tx)).map_err(|_| stopped())?;
    rx.await.map_err(|_| stopped())?
}

fn light_index(s: &OpenSession, name: &str) -> Result<usize, (ErrorCode, String)> {
    s.lights
        .iter()
        .position(|l| l.name == name)
        .ok_or_else(|| (ErrorCode::BadRig, format!("light \"{name}\": no light of that name in the session's rig")))
}

fn get<'a>(sessions: &'a mut HashMap<u64, OpenSession>, id: u64) -> Result<&'a mut OpenSession, (ErrorCode, String)> {
    sessions.get_mut(&id).ok_or_else(|| (ErrorCode::NoSession, format!("no session {id} on this connection")))
}

fn rigged<'a>(sessions: &'a mut HashMap<u64, OpenSession>, id: u64) -> Result<&'a mut OpenSession, (ErrorCode, String)> {
    let s = get(sessions, id)?;
    if !s.rigged {
        return Err((ErrorCode::Unexpected, format!("session {id} has no rig yet: send SetRig first")));
    }
    Ok(s)
}

/// The connection's job watchers (job id -> the task pushing its JobInfo), ended with it.
#[derive(Default)]
struct Watches(HashMap<u64, tokio::task::JoinHandle<()>>);

impl Drop for Watches {
    fn drop(&mut self) {
        for (_, w) in self.0.drain() {
            w.abort();
        }
    }
}

fn jobs(config: &Config) -> Result<&Arc<crate::jobs::Jobs>, (ErrorCode, String)> {
    config.jobs.as_ref().ok_or((ErrorCode::Unexpected, "this server takes no jobs (started without a jobs directory)".to_string()))
}

async fn request(
    config: &Config,
    log: Log,
    rid: u64,
    body: Body,
    sessions: &mut HashMap<u64, OpenSession>,
    watches: &mut HashMap<u64, tokio::task::JoinHandle<()>>,
    out: &mpsc::Sender<Outgoing>,
) -> Option<Envelope> {
    // Interactive work: a job waits for it to go quiet before its next frame.
    let _busy = matches!(
        body,
        Body::SetRig(_)
            | Body::LightDelta(_)
            | Body::AddLight(_)
            | Body::RemoveLight(_)
            | Body::FrameRequest(_)
            | Body::PlaceHighlight(_)
            | Body::PlaceShadow(_)
            | Body::Pick(_)
    )
    .then(|| config.activity.begin());
    let r = serve(config, log, rid, body, sessions, watches, out).await;
    match r {
        Ok(Some(body)) => Some(Envelope { request_id: rid, body: Some(body) }),
        Ok(None) => None,
        Err((code, m)) => Some(error(rid, code, m)),
    }
}

async fn serve(
    config: &Config,
    log: Log,
    rid: u64,
    body: Body,
    sessions: &mut HashMap<u64, OpenSession>,
    watches: &mut HashMap<u64, tokio::task::JoinHandle<()>>,
    out: &mpsc::Sender<Outgoing>,
) -> Result<Option<Body>, (ErrorCode, String)> {
    let acked = Ok(Some(Body::Ack(pb::Ack {})));
    match body {
        Body::OpenSession(o) => {
            let path = resolve(&config.root, &o.cache).map_err(|m| (ErrorCode::Path, m))?;
            let (mapping, shadow_geometry, no_shadows) = (o.mapping.clone(), o.shadow_geometry.clone(), o.no_shadows);
            let root = config.root.clone();
            let opened = tokio::task::spawn_blocking(move || -> Result<_, (ErrorCode, String)> {
                let cache = relit_engine::Cache::read(&path, (!mapping.is_empty()).then_some(mapping.as_str()))
                    .map_err(|e| (ErrorCode::BadInput, e.to_string()))?;
                let data = crate::cache_data(&cache).map_err(|e| (ErrorCode::BadInput, e.to_string()))?;
                let geometry = if no_shadows {
                    None
                } else {
                    let stand_in = if shadow_geometry.is_empty() || shadow_geometry == "demo" {
                        (!shadow_geometry.is_empty()).then(|| shadow_geometry.clone())
                    } else {
                        Some(resolve(&root, &shadow_geometry).map_err(|m| (ErrorCode::Path, m))?.display().to_string())
                    };
                    crate::shadows::load_geometry(&cache, stand_in.as_deref(), Some(&root))
                        .map_err(|e| (ErrorCode::BadInput, e.to_string()))?
                        .map(Arc::new)
                };
                Ok((cache, data, geometry))
            })
            .await
            .map_err(|e| (ErrorCode::Internal, format!("opening the session failed: {e}")))??;
            let (cache, data, geometry) = opened;
            let session = SESSIONS.fetch_add(1, Ordering::Relaxed);
            let (w, h) = (data.width, data.height);
            let scene_hash = cache.scene_hash();
            let data = Arc::new(data);
            let slog = log.session(session);
            let shadows = if geometry.is_some() { "on" } else { "off" };
            let render = RenderThread::spawn(config.ctx.clone(), data.clone(), Arc::new(cache), geometry, slog);
            sessions.insert(session, OpenSession { render, data, lights: Vec::new(), rigged: false, forwarder: None });
            slog.info("session opened", &[("cache", &o.cache), ("size", &format!("{w}x{h}")), ("shadows", shadows)]);
            Ok(Some(Body::SessionOpened(pb::SessionOpened { session, width: w, height: h, camera: String::new(), scene_hash })))
        }
        Body::SetRig(r) => {
            let s = get(sessions, r.session)?;
            let rig = parse_rig(&r.rig_json, "SetRig", &*super::image_loader(config.root.clone())).map_err(|e| (ErrorCode::BadRig, e.to_string()))?;
            let lights = rig.lights.clone();
            let n = lights.len();
            ask(s, |tx| Command::SetRig(rig, tx)).await?;
            s.lights = lights;
            s.rigged = true;
            log.session(r.session).info("rig set", &[("lights", &n.to_string())]);
            acked
        }
        Body::LightDelta(d) => {
            let s = rigged(sessions, d.session)?;
            let i = light_index(s, &d.light)?;
            let light = delta::apply(&s.lights[i], &d.fields, &*super::image_loader(config.root.clone())).map_err(|m| (ErrorCode::BadRig, m))?;
            queue_edit(s, i, light, d.edit_id);
            // Deltas stream: acknowledged only when the client asks (request id != 0).
            if rid != 0 {
                acked
            } else {
                Ok(None)
            }
        }
        Body::AddLight(a) => {
            let s = rigged(sessions, a.session)?;
            let light = delta::parse_light(&a.light_json, &*super::image_loader(config.root.clone())).map_err(|m| (ErrorCode::BadRig, m))?;
            if s.lights.iter().any(|l| l.name == light.name) {
                return Err((ErrorCode::BadRig, format!("light \"{}\": the rig already has a light of that name", light.name)));
            }
            let name = light.name.clone();
            ask(s, |tx| Command::AddLight(light.clone(), a.edit_id, tx)).await?;
            s.lights.push(light);
            log.session(a.session).info("light added", &[("light", &name)]);
            acked
        }
        Body::RemoveLight(r) => {
            let s = rigged(sessions, r.session)?;
            let i = light_index(s, &r.light)?;
            ask(s, |tx| Command::RemoveLight(i, r.edit_id, tx)).await?;
            s.lights.remove(i);
            log.session(r.session).info("light removed", &[("light", &r.light)]);
            acked
        }
        Body::FrameRequest(f) => {
            let s = rigged(sessions, f.session)?;
            let frame = ask(s, |tx| Command::Frame(f, tx)).await?;
            Ok(Some(Body::Frame(frame)))
        }
        Body::Subscribe(sub) => {
            let s = rigged(sessions, sub.session)?;
            if let Some(f) = s.forwarder.take() {
                f.abort();
            }
            if !sub.enabled {
                let _ = s.render.tx.send(Command::Subscribe(None));
                log.session(sub.session).info("unsubscribed", &[]);
                return acked;
            }
            let mut request = sub.request.unwrap_or_default();
            request.session = sub.session;
            check_request(&request, s.data.width, s.data.height)?;
            let (tx, mut rx) = mpsc::channel::<pb::Frame>(1);
            let (out, wake) = (out.clone(), s.render.tx.clone());
            // The Ack goes out before the subscription starts, so pushed frames follow it.
            out.send(ack(rid).into()).await.map_err(|_| (ErrorCode::Internal, "the peer went away".to_string()))?;
            let fps = if sub.max_fps == 0 { 120 } else { sub.max_fps.min(1000) };
            let interval = std::time::Duration::from_secs_f64(1.0 / fps as f64);
            let _ = s.render.tx.send(Command::Subscribe(Some(Subscription { request, frames: tx, interval })));
            s.forwarder = Some(tokio::spawn(async move {
                while let Some(frame) = rx.recv().await {
                    // Written (into the socket) before the next is rendered: a slow reader holds up
                    // only its own frames, and gets the newest state when it catches up.
                    let (done, written) = oneshot::channel();
                    let env = Envelope { request_id: 0, body: Some(Body::Frame(frame)) };
                    if out.send(Outgoing { env, written: Some(done) }).await.is_err() || written.await.is_err() {
                        return;
                    }
                    let _ = wake.send(Command::Wake);
                }
            }));
            log.session(sub.session).info("subscribed", &[]);
            Ok(None)
        }
        Body::CloseSession(c) => {
            sessions.remove(&c.session).ok_or_else(|| (ErrorCode::NoSession, format!("no session {} on this connection", c.session)))?;
            log.session(c.session).info("session closed", &[]);
            acked
        }
        Body::Hello(_) => Err((ErrorCode::Unexpected, "Hello was already exchanged".into())),
        Body::PlaceHighlight(h) => {
            let s = rigged(sessions, h.session)?;
            let i = light_index(s, &h.light)?;
            let light = crate::manipulate::place_highlight(&s.data, &s.lights[i], h.x, h.y).map_err(|m| (ErrorCode::BadInput, m))?;
            queue_edit(s, i, light, h.edit_id);
            acked
        }
        Body::PlaceShadow(p) => {
            let s = rigged(sessions, p.session)?;
            let i = light_index(s, &p.light)?;
            let light = crate::manipulate::place_shadow(&s.data, &s.lights[i], (p.from_x, p.from_y), (p.to_x, p.to_y))
                .map_err(|m| (ErrorCode::BadInput, m))?;
            queue_edit(s, i, light, p.edit_id);
            acked
        }
        Body::Pick(p) => {
            let s = rigged(sessions, p.session)?;
            let picked = ask(s, |tx| Command::Pick(p.x, p.y, tx)).await?;
            Ok(Some(Body::PickResult(picked)))
        }
        Body::SubmitJob(j) => {
            let runner = jobs(config)?.clone();
            let spec = j.spec.ok_or((ErrorCode::BadInput, "SubmitJob without a spec".to_string()))?;
            // Submission reads the rig and checks every frame's files: off the async threads.
            let info = tokio::task::spawn_blocking(move || runner.submit(spec))
                .await
                .map_err(|e| (ErrorCode::Internal, format!("submitting the job failed: {e}")))??;
            log.info("job submitted", &[("job", &info.job.to_string())]);
            Ok(Some(Body::JobInfo(info)))
        }
        Body::CancelJob(c) => {
            jobs(config)?.cancel(c.job)?;
            log.info("job cancel asked", &[("job", &c.job.to_string())]);
            acked
        }
        Body::ListJobs(_) => Ok(Some(Body::JobList(pb::JobList { jobs: jobs(config)?.list() }))),
        Body::WatchJob(w) => {
            let jobs = jobs(config)?;
            let Some(now) = jobs.get(w.job) else { return Err((ErrorCode::BadInput, format!("no job {}", w.job))) };
            if let Some(old) = watches.remove(&w.job) {
                old.abort();
            }
            if !w.enabled {
                return acked;
            }
            // Subscribed before the current state is read, so no change falls between.
            let mut updates = jobs.updates();
            let now = jobs.get(w.job).unwrap_or(now);
            out.send(ack(rid).into()).await.map_err(|_| (ErrorCode::Internal, "the peer went away".to_string()))?;
            let out = out.clone();
            let job = w.job;
            watches.insert(
                job,
                tokio::spawn(async move {
                    let mut info = now;
                    loop {
                        let end = crate::jobs::ended(info.state);
                        if out.send(Envelope { request_id: 0, body: Some(Body::JobInfo(info)) }.into()).await.is_err() || end {
                            return;
                        }
                        info = loop {
                            match updates.recv().await {
                                Ok(i) if i.job == job => break i,
                                Ok(_) => continue,
                                // Missed updates: the newest state is what matters.
                                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                                Err(tokio::sync::broadcast::error::RecvError::Closed) => return,
                            }
                        };
                    }
                }),
            );
            Ok(None)
        }
        Body::HelloReply(_)
        | Body::SessionOpened(_)
        | Body::Frame(_)
        | Body::PickResult(_)
        | Body::Error(_)
        | Body::Ack(_)
        | Body::JobInfo(_)
        | Body::JobList(_) => {
            Err((ErrorCode::Unexpected, "not a request (a message only servers send)".into()))
        }
    }
}
