//! One connection: handshake, then requests until the peer closes, idles out or breaks the
//! framing. Every reply echoes the request id; log lines carry the connection and request ids.
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use relit_compute::light::model::Image;
use relit_compute::light::rig::parse_rig;
use relit_compute::light::Light;
use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};
use relit_proto::{read_frame, write_frame, FrameError, PROTOCOL_VERSION};
use tokio::net::TcpStream;
use tokio::sync::oneshot;

use super::render::{Command, RenderThread};
use super::{delta, Config};

static SESSIONS: AtomicU64 = AtomicU64::new(1);

struct OpenSession {
    render: RenderThread,
    /// The cache as the kernels see it (direct manipulation reads positions and normals).
    data: Arc<relit_compute::light::CacheData>,
    /// The session's lights as the client has edited them (deltas are validated against it).
    lights: Vec<Light>,
}

fn error(request_id: u64, code: ErrorCode, message: impl Into<String>) -> Envelope {
    Envelope { request_id, body: Some(Body::Error(pb::Error { code: code as i32, message: message.into() })) }
}

pub async fn refuse_busy(mut stream: TcpStream, id: u64, peer: std::net::SocketAddr) {
    eprintln!("relit: conn {id} from {peer}: refused, connection cap reached");
    let _ = write_frame(&mut stream, &error(0, ErrorCode::Busy, "too many connections; try again later")).await;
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

pub async fn handle(stream: TcpStream, config: Arc<Config>, id: u64) {
    let peer = stream.peer_addr().map(|a| a.to_string()).unwrap_or_default();
    let (mut rd, mut wr) = stream.into_split();
    let mut hello = false;
    let mut sessions: HashMap<u64, OpenSession> = HashMap::new();
    loop {
        let next = tokio::time::timeout(config.idle, read_frame(&mut rd, config.max_frame)).await;
        let env = match next {
            Err(_) => {
                eprintln!("relit: conn {id} ({peer}): idle for {:?}, closing", config.idle);
                return;
            }
            Ok(Ok(Some(env))) => env,
            Ok(Ok(None)) => return,
            Ok(Err(e)) => {
                let code = match e {
                    FrameError::TooLarge { .. } => Some(ErrorCode::TooLarge),
                    FrameError::Empty | FrameError::Decode(_) => Some(ErrorCode::BadFrame),
                    FrameError::Truncated { .. } | FrameError::Io(_) => None,
                };
                eprintln!("relit: conn {id} ({peer}): {e}; closing");
                if let Some(code) = code {
                    let _ = write_frame(&mut wr, &error(0, code, e.to_string())).await;
                }
                return;
            }
        };
        let rid = env.request_id;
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
                    eprintln!("relit: conn {id} ({peer}): hello from {:?}", h.client);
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
                    if write_frame(&mut wr, &r).await.is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = write_frame(&mut wr, &e).await;
                    return;
                }
            }
            continue;
        }
        let reply = request(&config, id, rid, body, &mut sessions).await;
        if let Some(reply) = reply {
            if let Some(Body::Error(e)) = &reply.body {
                eprintln!("relit: conn {id} request {rid}: error {}: {}", e.code, e.message);
            }
            if write_frame(&mut wr, &reply).await.is_err() {
                return; // the peer went away; its sessions end with this task
            }
        }
    }
}

/// Records light `i`'s new state for the next frame (the latest state of a light wins).
fn queue_edit(s: &mut OpenSession, i: usize, light: Light, edit_id: u64, rid: u64) -> Envelope {
    s.lights[i] = light.clone();
    let mut q = s.render.pending.lock().unwrap_or_else(|e| e.into_inner());
    q.lights.insert(i, light);
    q.last_edit = q.last_edit.max(edit_id);
    Envelope { request_id: rid, body: Some(Body::Ack(pb::Ack {})) }
}

async fn request(config: &Config, conn: u64, rid: u64, body: Body, sessions: &mut HashMap<u64, OpenSession>) -> Option<Envelope> {
    let err = |code, m: String| Some(error(rid, code, m));
    match body {
        Body::OpenSession(o) => {
            let path = match resolve(&config.root, &o.cache) {
                Ok(p) => p,
                Err(m) => return err(ErrorCode::Path, m),
            };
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
                    crate::shadows::load_geometry(&cache, stand_in.as_deref())
                        .map_err(|e| (ErrorCode::BadInput, e.to_string()))?
                        .map(Arc::new)
                };
                Ok((cache, data, geometry))
            })
            .await;
            let (cache, data, geometry) = match opened {
                Ok(Ok(x)) => x,
                Ok(Err((code, m))) => return err(code, m),
                Err(e) => return err(ErrorCode::Internal, format!("opening the session failed: {e}")),
            };
            let session = SESSIONS.fetch_add(1, Ordering::Relaxed);
            let (w, h) = (data.width, data.height);
            let header = (cache.scene_hash(), String::new());
            let data = Arc::new(data);
            let render = RenderThread::spawn(config.ctx.clone(), data.clone(), Arc::new(cache), geometry, session);
            sessions.insert(session, OpenSession { render, data, lights: Vec::new() });
            eprintln!("relit: conn {conn} request {rid}: session {session} opened on {}", o.cache);
            Some(Envelope {
                request_id: rid,
                body: Some(Body::SessionOpened(pb::SessionOpened { session, width: w, height: h, camera: header.1, scene_hash: header.0 })),
            })
        }
        Body::SetRig(r) => {
            let Some(s) = sessions.get_mut(&r.session) else { return err(ErrorCode::NoSession, format!("no session {}", r.session)) };
            let root = config.root.clone();
            let loader = move |p: &Path| -> Result<Image, String> {
                let path = resolve(&root, &p.to_string_lossy())?;
                crate::images::load_image(&path)
            };
            let rig = match parse_rig(&r.rig_json, "SetRig", &loader) {
                Ok(rig) => rig,
                Err(e) => return err(ErrorCode::BadRig, e.to_string()),
            };
            let (tx, rx) = oneshot::channel();
            s.lights = rig.lights.clone();
            if s.render.tx.send(Command::SetRig(rig, tx)).is_err() {
                return err(ErrorCode::Internal, "the session's render thread has stopped".into());
            }
            match rx.await {
                Ok(Ok(())) => Some(Envelope { request_id: rid, body: Some(Body::Ack(pb::Ack {})) }),
                Ok(Err((code, m))) => err(code, m),
                Err(_) => err(ErrorCode::Internal, "the session's render thread has stopped".into()),
            }
        }
        Body::LightDelta(d) => {
            let Some(s) = sessions.get_mut(&d.session) else { return err(ErrorCode::NoSession, format!("no session {}", d.session)) };
            let Some(i) = s.lights.iter().position(|l| l.name == d.light) else {
                return err(ErrorCode::BadRig, format!("light \"{}\": no light of that name in the session's rig", d.light));
            };
            let root = config.root.clone();
            let loader = move |p: &Path| -> Result<Image, String> {
                let path = resolve(&root, &p.to_string_lossy())?;
                crate::images::load_image(&path)
            };
            match delta::apply(&s.lights[i], &d.fields, &loader) {
                // Deltas stream: acknowledged only when the client asks (request id != 0).
                Ok(light) => {
                    let ack = queue_edit(s, i, light, d.edit_id, rid);
                    (rid != 0).then_some(ack)
                }
                Err(m) => err(ErrorCode::BadRig, m),
            }
        }
        Body::FrameRequest(f) => {
            let Some(s) = sessions.get(&f.session) else { return err(ErrorCode::NoSession, format!("no session {}", f.session)) };
            let (tx, rx) = oneshot::channel();
            if s.render.tx.send(Command::Frame(f, tx)).is_err() {
                return err(ErrorCode::Internal, "the session's render thread has stopped".into());
            }
            match rx.await {
                Ok(Ok(frame)) => Some(Envelope { request_id: rid, body: Some(Body::Frame(frame)) }),
                Ok(Err((code, m))) => err(code, m),
                Err(_) => err(ErrorCode::Internal, "the session's render thread has stopped".into()),
            }
        }
        Body::CloseSession(c) => match sessions.remove(&c.session) {
            Some(_) => Some(Envelope { request_id: rid, body: Some(Body::Ack(pb::Ack {})) }),
            None => err(ErrorCode::NoSession, format!("no session {}", c.session)),
        },
        Body::Hello(_) => err(ErrorCode::Unexpected, "Hello was already exchanged".into()),
        Body::PlaceHighlight(h) => {
            let Some(s) = sessions.get_mut(&h.session) else { return err(ErrorCode::NoSession, format!("no session {}", h.session)) };
            let Some(i) = s.lights.iter().position(|l| l.name == h.light) else {
                return err(ErrorCode::BadRig, format!("light \"{}\": no light of that name in the session's rig", h.light));
            };
            match crate::manipulate::place_highlight(&s.data, &s.lights[i], h.x, h.y) {
                Ok(light) => Some(queue_edit(s, i, light, h.edit_id, rid)),
                Err(m) => err(ErrorCode::BadInput, m),
            }
        }
        Body::PlaceShadow(p) => {
            let Some(s) = sessions.get_mut(&p.session) else { return err(ErrorCode::NoSession, format!("no session {}", p.session)) };
            let Some(i) = s.lights.iter().position(|l| l.name == p.light) else {
                return err(ErrorCode::BadRig, format!("light \"{}\": no light of that name in the session's rig", p.light));
            };
            match crate::manipulate::place_shadow(&s.data, &s.lights[i], (p.from_x, p.from_y), (p.to_x, p.to_y)) {
                Ok(light) => Some(queue_edit(s, i, light, p.edit_id, rid)),
                Err(m) => err(ErrorCode::BadInput, m),
            }
        }
        Body::AddLight(_) | Body::RemoveLight(_) | Body::Subscribe(_) | Body::Pick(_) => {
            err(ErrorCode::Unexpected, "this request is part of protocol v1 but not served yet".into())
        }
        _ => err(ErrorCode::Unexpected, "not a request".into()),
    }
}
