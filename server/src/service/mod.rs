//! The relighting service (DESIGN.md, "The service"; proto/README.md): a TCP listener that caps
//! connections, one task per connection that waits on the next frame or the idle timeout, and
//! per session a render thread that owns its GPU state. One client's bad input is answered
//! with a typed error (or a closed connection, for a broken frame) and never reaches another.
mod delta;
mod handler;
mod render;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use relit_compute::Context;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

pub struct Config {
    /// Caches, rigs' images and scenes are resolved under this directory (canonical).
    pub root: PathBuf,
    /// Required in Hello when set (it must be set on a non-loopback listener).
    pub token: Option<String>,
    pub max_connections: usize,
    pub max_frame: usize,
    /// A connection with no frame for this long is closed.
    pub idle: Duration,
    pub ctx: Arc<Context>,
}

static CONNECTIONS: AtomicU64 = AtomicU64::new(1);

/// Serves until `shutdown` completes, then stops accepting (open connections end on their own).
pub async fn run(listener: TcpListener, config: Arc<Config>, shutdown: impl std::future::Future<Output = ()>) {
    let permits = Arc::new(Semaphore::new(config.max_connections));
    tokio::pin!(shutdown);
    let mut backoff = Duration::from_millis(10);
    loop {
        let accepted = tokio::select! {
            _ = &mut shutdown => return,
            a = listener.accept() => a,
        };
        let (stream, peer) = match accepted {
            Ok(x) => {
                backoff = Duration::from_millis(10);
                x
            }
            Err(e) => {
                // Out of file descriptors and the like: back off instead of spinning.
                eprintln!("relit: accept failed: {e}; retrying in {backoff:?}");
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(1));
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let id = CONNECTIONS.fetch_add(1, Ordering::Relaxed);
        let config = config.clone();
        match permits.clone().try_acquire_owned() {
            Ok(permit) => {
                tokio::spawn(async move {
                    handler::handle(stream, config, id).await;
                    drop(permit);
                });
            }
            Err(_) => {
                tokio::spawn(handler::refuse_busy(stream, id, peer));
            }
        }
    }
}
