//! One connection from accept to close: the handshake (within its deadline, holding a
//! pre-handshake slot), then one request at a time, each parsed once into a [`Request`] and
//! applied to the connection's [`Handler`], until the peer closes, idles out, breaks the
//! framing or the server stops. Every reply echoes the request id; log lines carry the
//! connection, request and session ids through spans.
use std::sync::Arc;
use std::time::Duration;

use relit_proto::pb::{envelope::Body, Envelope, ErrorCode};
use relit_proto::{read_frame_timed, FrameError};
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::sync::{watch, OwnedSemaphorePermit};
use tracing::{info, warn, Instrument};

use super::auth::Identity;
use super::error::ServiceError;
use super::handler::Handler;
use super::request::{hello, Reply, Request};
use super::wire::{spawn_reader, spawn_writer, Incoming};
use super::{Config, Slots};

/// Connection ids (log lines carry them), one sequence for every listener.
static CONNECTIONS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// The next connection's id.
pub fn next_id() -> u64 {
    CONNECTIONS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// The largest frame read before Hello: a Hello is a few dozen bytes, so nobody who has not
/// said who they are can make the server buffer megabytes.
const HANDSHAKE_MAX_FRAME: usize = 64 << 10;

/// Requests until the connection ends; returns why it ended.
async fn serve(h: &mut Handler, incoming: &mut Incoming, stop: &mut watch::Receiver<bool>) -> String {
    loop {
        // A request being served finishes; only the wait for the next one is cut short.
        let next = tokio::select! {
            m = incoming.requests.recv() => m,
            _ = stop.changed() => {
                let _ = h.send(ServiceError::busy("the server is shutting down").envelope(0)).await;
                return "server shutting down".into();
            }
        };
        let env = match next {
            None => return "closed by the peer".into(),
            Some(Ok(env)) => env,
            Some(Err(FrameError::UnknownMessage { request_id })) => {
                // The framing is intact: answer and go on (a newer client's message type).
                warn!(req = request_id, "unknown message type");
                let e = ServiceError::unexpected("unknown message type: this server speaks relit protocol v1");
                if h.send(e.envelope(request_id)).await.is_err() {
                    return "the peer went away".into();
                }
                continue;
            }
            Some(Err(e)) => {
                let code = match e {
                    FrameError::TooLarge { .. } => Some(ErrorCode::TooLarge),
                    FrameError::Empty | FrameError::Decode(_) => Some(ErrorCode::BadFrame),
                    _ => None,
                };
                if let Some(code) = code {
                    let _ = h.send(ServiceError::new(code, e.to_string()).envelope(0)).await;
                }
                return e.to_string();
            }
        };
        let rid = env.request_id;
        let body = env.body.expect("read_frame refuses envelopes without a body");
        let span = tracing::info_span!("request", req = rid);
        let work = async {
            let reply = match Request::parse(body) {
                Ok(r) => r.apply(h, rid).await,
                Err(e) => Err(e),
            };
            match reply {
                Ok(Reply::Body(b)) => Some(Envelope { request_id: rid, body: Some(b) }),
                Ok(Reply::Ack) => Some(Envelope { request_id: rid, body: Some(Body::Ack(Default::default())) }),
                Ok(Reply::Nothing) => None,
                Err(e) => {
                    warn!(code = e.code.as_str_name(), error = %e.message, "request refused");
                    Some(e.envelope(rid))
                }
            }
        }
        .instrument(span);
        // A peer that leaves while its request is served does not wait for the answer: its
        // sessions are torn down now (their render threads stop the work in hand).
        let reply = tokio::select! {
            r = work => r,
            _ = incoming.gone() => return "the peer went away while a request was served".into(),
        };
        if let Some(reply) = reply {
            if h.send(reply).await.is_err() {
                return "the peer went away".into();
            }
        }
        tracing::debug!(req = rid, "served");
    }
}

/// Answers a connection over a cap with BUSY and closes it.
pub async fn refuse_busy<S: AsyncWrite + Unpin>(mut stream: S, message: &str) {
    let _ = relit_proto::write_frame(&mut stream, &ServiceError::busy(message).envelope(0)).await;
    let _ = stream.shutdown().await;
}

/// Serves one accepted connection, which holds `pending` (a slot for connections that have not
/// finished their handshake) until it has said Hello.
pub async fn handle<S>(
    stream: S,
    peer: String,
    config: Arc<Config>,
    slots: Arc<Slots>,
    id: u64,
    pending: OwnedSemaphorePermit,
    mut stop: watch::Receiver<bool>,
) where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    // Who the client is joins the span once it has said Hello: every line of the connection
    // names it (a department's log says who did what).
    let span = tracing::info_span!("connection", conn = id, identity = tracing::field::Empty);
    async move {
        let (mut rd, wr) = tokio::io::split(stream);
        let (out, writer) = spawn_writer(wr);
        info!(peer = %peer, "connected");
        let (end, slot) = match handshake(&mut rd, &config, &slots).await {
            Err((reply, reason)) => {
                let _ = out.send(reply.into()).await;
                (reason, None)
            }
            Ok((identity, reply, permit)) => {
                drop(pending);
                tracing::Span::current().record("identity", identity.name.as_str());
                if out.send(reply.into()).await.is_err() {
                    ("the peer went away".to_string(), Some(permit))
                } else {
                    let mut incoming = spawn_reader(rd, config.limits.max_frame, config.limits.idle, config.limits.read_timeout);
                    let mut h = Handler::new(config, id, identity, out.clone(), permit);
                    let end = serve(&mut h, &mut incoming, &mut stop).await;
                    // Sessions end with the connection: each render thread is told to stop the
                    // work in hand, and gives its memory back when it has.
                    let slot = h.take_permit();
                    drop(h);
                    (end, slot)
                }
            }
        };
        drop(out);
        // The writer flushes what is queued (a last error, the shutdown's message). Only then is
        // the connection's slot given back: a server shutting down waits for every slot, and
        // would otherwise exit with that last message unsent.
        let _ = tokio::time::timeout(Duration::from_secs(5), writer).await;
        drop(slot);
        // The connection's buffers (frames in flight, replies) are free now.
        crate::heap::give_back();
        info!(reason = %end, "disconnected");
    }
    .instrument(span)
    .await
}

/// Reads Hello within the handshake deadline and takes a slot under the connection cap.
async fn handshake<R: AsyncRead + Unpin>(
    rd: &mut R,
    config: &Config,
    slots: &Arc<Slots>,
) -> std::result::Result<(Identity, Envelope, OwnedSemaphorePermit), (Envelope, String)> {
    let deadline = config.limits.handshake;
    let first = match tokio::time::timeout(deadline, read_frame_timed(rd, HANDSHAKE_MAX_FRAME, deadline, deadline)).await {
        Err(_) | Ok(Err(FrameError::Idle(_) | FrameError::Stalled(_))) => {
            let m = format!("no Hello within the handshake deadline of {deadline:?} (--handshake-timeout)");
            warn!("{m}");
            return Err((ServiceError::unexpected(m.clone()).envelope(0), m));
        }
        Ok(Ok(None)) => return Err((ServiceError::unexpected("closed before Hello").envelope(0), "closed before Hello".into())),
        Ok(Ok(Some(env))) => env,
        Ok(Err(e)) => {
            let code = match e {
                FrameError::TooLarge { .. } => ErrorCode::TooLarge,
                FrameError::UnknownMessage { .. } => ErrorCode::Unexpected,
                _ => ErrorCode::BadFrame,
            };
            return Err((ServiceError::new(code, format!("before Hello: {e}")).envelope(0), e.to_string()));
        }
    };
    let rid = first.request_id;
    let refused = |e: ServiceError| {
        warn!(req = rid, code = e.code.as_str_name(), error = %e.message, "handshake refused");
        (e.envelope(rid), "handshake refused".to_string())
    };
    let (identity, reply) = match first.body {
        Some(Body::Hello(h)) => hello::hello(config, h).map_err(refused)?,
        _ => return Err(refused(ServiceError::unexpected("the first message must be Hello"))),
    };
    let permit = slots.connections.clone().try_acquire_owned().map_err(|_| {
        refused(ServiceError::busy(format!("too many connections ({}, --max-connections); try again later", config.limits.max_connections)))
    })?;
    info!(req = rid, identity = %identity.name, "hello");
    Ok((identity, Envelope { request_id: rid, body: Some(reply) }, permit))
}
