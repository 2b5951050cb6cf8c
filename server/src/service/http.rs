//! `relit serve --http ADDR`: the browser client (clients/web, built into the binary by
//! build.rs from cmake/web.cmake's output) and the protocol over WebSockets at `/ws`, one
//! Envelope per binary message (proto/README.md).
//!
//! Each WebSocket is bridged into the connection handler a TCP connection gets
//! (`connection::handle`) through an in-memory pipe carrying the protocol's length-prefixed
//! frames, so everything a TCP client is held to holds for a browser too, by the same code: the
//! handshake deadline and pre-handshake slots, the token rule, the frame size limit (also set on
//! the WebSocket, so an oversize message is refused before it is buffered), idle and read
//! timeouts, the connection cap and the typed errors. What is WebSocket's own: a text message is
//! refused (BAD_FRAME: the protocol is binary) and closes the socket, as a broken frame does.
use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{ConnectInfo, State};
use axum::http::{header, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use futures_util::{SinkExt, StreamExt};
use relit_proto::pb::ErrorCode;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;
use tokio::sync::{mpsc, watch};
use tracing::{info, warn};

use super::connection;
use super::error::ServiceError;
use super::{Config, Slots};

mod assets {
    include!(concat!(env!("OUT_DIR"), "/web_assets.rs"));
}

/// The pipe between a WebSocket and its handler: room for a few frames in flight.
const PIPE_BYTES: usize = 1 << 20;

#[derive(Clone)]
struct Shared {
    config: Arc<Config>,
    slots: Arc<Slots>,
    stop: watch::Receiver<bool>,
}

/// Serves the page and `/ws` on `listener` until `stop` turns true.
pub async fn serve(listener: TcpListener, config: Arc<Config>, slots: Arc<Slots>, stop: watch::Receiver<bool>) {
    let mut until = stop.clone();
    let app = Router::new().route("/ws", get(web_socket)).fallback(get(page)).with_state(Shared { config, slots, stop });
    // No Nagle delay: a frame's last partial segment would otherwise wait for the browser's
    // delayed ACK of the one before (up to 40 ms on Linux), as the TCP listener also avoids.
    use axum::serve::ListenerExt;
    let listener = listener.tap_io(|tcp| {
        let _ = tcp.set_nodelay(true);
    });
    let served = axum::serve(listener, app.into_make_service_with_connect_info::<SocketAddr>())
        .with_graceful_shutdown(async move {
            let _ = until.wait_for(|s| *s).await;
        })
        .await;
    if let Err(e) = served {
        warn!(error = %e, "the HTTP listener stopped");
    }
}

/// A file of the page (`/` is index.html); 404 otherwise.
async fn page(uri: Uri) -> Response {
    let path = if uri.path() == "/" { "/index.html" } else { uri.path() };
    match assets::ASSETS.iter().find(|(p, _, _)| *p == path) {
        Some((_, mime, bytes)) => ([(header::CONTENT_TYPE, *mime), (header::CACHE_CONTROL, "no-cache")], *bytes).into_response(),
        None => (StatusCode::NOT_FOUND, format!("relit: no {path} here (the page is at /)\n")).into_response(),
    }
}

async fn web_socket(ws: WebSocketUpgrade, ConnectInfo(peer): ConnectInfo<SocketAddr>, State(s): State<Shared>) -> Response {
    let max = s.config.limits.max_frame;
    // The protocol's limit on the WebSocket itself: an oversize message is refused as it
    // arrives, never buffered whole (the limit counts the payload, as --max-frame-mb does).
    ws.max_message_size(max).max_frame_size(max).on_upgrade(move |socket| accepted(socket, peer, s))
}

async fn accepted(socket: WebSocket, peer: SocketAddr, s: Shared) {
    let id = connection::next_id();
    let peer = format!("ws:{peer}");
    let (server_end, bridge_end) = tokio::io::duplex(PIPE_BYTES);
    match s.slots.pending.clone().try_acquire_owned() {
        Ok(pending) => {
            let (config, slots, stop) = (s.config.clone(), s.slots.clone(), s.stop.clone());
            tokio::spawn(connection::handle(server_end, peer.clone(), config, slots, id, pending, stop));
        }
        Err(_) => {
            warn!(conn = id, peer = %peer, "refused: handshake slots full");
            let m = format!(
                "too many connections waiting for their handshake ({}, --max-pending); try again later",
                s.config.limits.max_pending
            );
            tokio::spawn(async move { connection::refuse_busy(server_end, &m).await });
        }
    }
    bridge(socket, bridge_end, s.config.limits.max_frame).await;
    info!(conn = id, "web socket closed");
}

/// Whether a WebSocket read failed because the message is over the size limit (tungstenite's
/// capacity error, which axum wraps).
fn too_large(e: axum::Error) -> bool {
    use tungstenite::Error as WsError;
    e.into_inner().downcast_ref::<WsError>().is_some_and(|e| matches!(e, WsError::Capacity(_)))
}

/// Moves frames between the WebSocket and the handler's end of the pipe until either closes.
async fn bridge(socket: WebSocket, pipe: tokio::io::DuplexStream, max: usize) {
    let (mut ws_out, mut ws_in) = socket.split();
    let (mut from_server, mut to_server) = tokio::io::split(pipe);
    // Everything the browser receives goes through one queue: the server's frames, and the
    // bridge's own refusals (a text message, an oversize one).
    let (tx, mut rx) = mpsc::channel::<Message>(8);
    let writer = tokio::spawn(async move {
        while let Some(m) = rx.recv().await {
            let close = matches!(m, Message::Close(_));
            if ws_out.send(m).await.is_err() || close {
                break;
            }
        }
        let _ = ws_out.close().await;
    });
    let down_tx = tx.clone();
    let down = tokio::spawn(async move {
        loop {
            let mut prefix = [0u8; 4];
            if from_server.read_exact(&mut prefix).await.is_err() {
                break;
            }
            let len = u32::from_be_bytes(prefix) as usize;
            let mut payload = vec![0u8; len];
            if from_server.read_exact(&mut payload).await.is_err() || down_tx.send(Message::Binary(payload.into())).await.is_err() {
                break;
            }
        }
        let _ = down_tx.send(Message::Close(None)).await;
    });
    // One Envelope per binary message: no length prefix, as the browser sends them.
    let refuse = |code: ErrorCode, message: &str| {
        let env = ServiceError::new(code, message.to_string()).envelope(0);
        Message::Binary(prost::Message::encode_to_vec(&env).into())
    };
    while let Some(m) = ws_in.next().await {
        match m {
            Ok(Message::Binary(b)) => {
                let mut frame = Vec::with_capacity(4 + b.len());
                frame.extend_from_slice(&(b.len() as u32).to_be_bytes());
                frame.extend_from_slice(&b);
                if to_server.write_all(&frame).await.is_err() {
                    break;
                }
            }
            Ok(Message::Text(_)) => {
                let _ = tx
                    .send(refuse(ErrorCode::BadFrame, "a text message: the relit protocol is binary, one Envelope per binary message"))
                    .await;
                // The refusal is the last message: the socket closes after it.
                let _ = tx.send(Message::Close(None)).await;
                break;
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {} // ping and pong: answered by the WebSocket layer
            Err(e) => {
                if too_large(e) {
                    let _ = tx.send(refuse(ErrorCode::TooLarge, &format!("a message over the maximum of {max} bytes"))).await;
                    let _ = tx.send(Message::Close(None)).await;
                }
                break;
            }
        }
    }
    // The browser is done: the handler sees the end of its stream, as after a TCP close.
    let _ = to_server.shutdown().await;
    drop(to_server);
    let _ = down.await;
    drop(tx);
    let _ = writer.await;
}
