//! Frames: one on request (FrameRequest), or pushed after every change (Subscribe) at most
//! `max_fps` a second, the next rendered only once the last is in the socket.
use relit_proto::pb::{self, envelope::Body, Envelope};
use tokio::sync::{mpsc, oneshot};
use tracing::info;

use super::Reply;
use crate::service::error::{Result, ServiceError};
use crate::service::handler::Handler;
use crate::service::render::{check_request, Command, Subscription};
use crate::service::wire::Outgoing;

/// Pushed frames a second when the client does not say, and the most it may ask for.
const DEFAULT_FPS: u32 = 120;
const MAX_FPS: u32 = 1000;

pub async fn frame(h: &mut Handler, f: pb::FrameRequest) -> Result<Reply> {
    let s = h.rigged(f.session)?;
    let frame = s.ask(|tx| Command::Frame(f, tx)).await?;
    Ok(Reply::Body(Body::Frame(frame)))
}

pub async fn subscribe(h: &mut Handler, sub: pb::Subscribe, rid: u64) -> Result<Reply> {
    let out = h.out.clone();
    let s = h.rigged(sub.session)?;
    if let Some(f) = s.forwarder.take() {
        // Waited for, not only aborted: a forwarder running on another worker thread could
        // otherwise still queue a frame after this request's reply, and a client is promised
        // that no pushed frame follows the reply to its unsubscribe.
        f.abort();
        let _ = f.await;
    }
    if !sub.enabled {
        let _ = s.render.tx.send(Command::Subscribe(None));
        info!(session = sub.session, "unsubscribed");
        return Ok(Reply::Ack);
    }
    let mut request = sub.request.unwrap_or_default();
    request.session = sub.session;
    check_request(&request, s.data.width, s.data.height)?;
    let (tx, mut rx) = mpsc::channel::<pb::Frame>(1);
    let wake = s.render.tx.clone();
    // The Ack goes out before the subscription starts, so pushed frames follow it.
    let ack = Envelope { request_id: rid, body: Some(Body::Ack(pb::Ack {})) };
    out.send(ack.into()).await.map_err(|_| ServiceError::internal("the peer went away"))?;
    let fps = if sub.max_fps == 0 { DEFAULT_FPS } else { sub.max_fps.min(MAX_FPS) };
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
    info!(session = sub.session, fps, "subscribed");
    Ok(Reply::Nothing)
}
