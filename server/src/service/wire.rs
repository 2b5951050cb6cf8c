//! A connection's two halves as tasks. The writer sends replies and pushed frames in order from
//! a short queue; the reader reads requests ahead into a short queue and says at once when the
//! peer has gone (end of stream, a broken socket or broken framing), so a long request of a
//! client that has left is dropped instead of finished.
//!
//! Backpressure: a peer that stops reading fills the writer's queue, the handler then waits to
//! send, the reader's queue fills, and this connection (and only this one) stops reading
//! requests until the peer catches up.
use relit_proto::pb::Envelope;
use relit_proto::{read_frame_timed, write_frame, FrameError};
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

/// Replies and pushed frames waiting to be written.
const OUTGOING: usize = 16;
/// Requests read ahead of the one being served.
const INCOMING: usize = 4;

/// A frame to write, and for a pushed frame who to tell once it is written.
pub struct Outgoing {
    pub env: Envelope,
    pub written: Option<oneshot::Sender<()>>,
}

impl From<Envelope> for Outgoing {
    fn from(env: Envelope) -> Outgoing {
        Outgoing { env, written: None }
    }
}

pub fn spawn_writer<W: AsyncWrite + Unpin + Send + 'static>(mut wr: W) -> (mpsc::Sender<Outgoing>, JoinHandle<()>) {
    let (tx, mut rx) = mpsc::channel::<Outgoing>(OUTGOING);
    let task = tokio::spawn(async move {
        while let Some(o) = rx.recv().await {
            if write_frame(&mut wr, &o.env).await.is_err() {
                return; // the peer went away; the reader notices
            }
            if let Some(w) = o.written {
                let _ = w.send(());
            }
        }
        let _ = wr.shutdown().await;
    });
    (tx, task)
}

/// The requests of a connection as they arrive.
pub struct Incoming {
    pub requests: mpsc::Receiver<Result<Envelope, FrameError>>,
    gone: watch::Receiver<bool>,
    task: JoinHandle<()>,
}

impl Incoming {
    /// Completes once the peer has gone (or the reader stopped for a framing error).
    pub async fn gone(&mut self) {
        let _ = self.gone.wait_for(|g| *g).await;
    }
}

impl Drop for Incoming {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Reads frames (at most `max` bytes, `idle` to begin one, `read` to finish it) until the
/// stream ends or breaks. An unknown message type keeps the framing intact: reading goes on.
pub fn spawn_reader<R: AsyncRead + Unpin + Send + 'static>(
    mut rd: R,
    max: usize,
    idle: std::time::Duration,
    read: std::time::Duration,
) -> Incoming {
    let (tx, rx) = mpsc::channel(INCOMING);
    let (gone_tx, gone) = watch::channel(false);
    let task = tokio::spawn(async move {
        loop {
            let r = read_frame_timed(&mut rd, max, idle, read).await;
            let go_on = matches!(r, Ok(Some(_)) | Err(FrameError::UnknownMessage { .. }));
            let end = match r {
                Ok(Some(env)) => Some(Ok(env)),
                Ok(None) => None,
                Err(e) => Some(Err(e)),
            };
            if !go_on {
                // Said before the last message is queued: a handler waiting on a request of
                // this peer drops it even when the queue is full.
                let _ = gone_tx.send(true);
            }
            match end {
                Some(m) => {
                    if tx.send(m).await.is_err() {
                        return;
                    }
                }
                None => return,
            }
            if !go_on {
                return;
            }
        }
    });
    Incoming { requests: rx, gone, task }
}
