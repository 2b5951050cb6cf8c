//! The relighting service (docs/architecture.md, proto/README.md), in mini-redis's shape:
//! listeners that count every client before it authenticates and back off on accept errors
//! (`listener`), a [`handler::Handler`] per connection that owns what the connection holds,
//! requests parsed once into [`request::Request`] and applied to it (one file per family under
//! `request/`), and per session a render thread that owns its GPU state (`render`).
//!
//! Every shared resource has an owner that can say no: connection and handshake caps and a
//! handshake deadline ([`Limits`]), per-connection and server-wide session caps and one memory
//! budget for all sessions (`budget`), a light-count limit, size limits on what a request
//! carries. Refusals are typed ([`error::ServiceError`]) and name the limit and the figure; one
//! client's error is logged and never reaches another.
pub mod auth;
pub mod budget;
mod connection;
mod delta;
pub mod error;
mod geometry;
mod handler;
mod http;
mod listener;
mod pixels;
mod render;
mod request;
mod wire;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use relit_compute::Context;
use tokio::sync::Semaphore;

pub use self::auth::{Identity, Tokens};
pub use self::listener::{run, Listener};

/// The limits a server holds its clients to (`relit serve --help` names each flag).
#[derive(Debug, Clone)]
pub struct Limits {
    /// Connections past their handshake.
    pub max_connections: usize,
    /// Connections that have not said Hello yet (counted apart, and fewer, so that sockets that
    /// never authenticate cannot take the slots of those that do).
    pub max_pending: usize,
    /// Hello must arrive within this long of the connection.
    pub handshake: Duration,
    pub max_frame: usize,
    /// A connection with no frame for this long is closed.
    pub idle: Duration,
    /// A frame must arrive whole within this long of its first byte.
    pub read_timeout: Duration,
    /// On shutdown, how long open connections get to finish the request in hand.
    pub grace: Duration,
    pub max_sessions: usize,
    pub max_sessions_per_connection: usize,
    /// Lights in one session's rig.
    pub max_lights: usize,
    /// The longest rig text SetRig takes.
    pub max_rig_bytes: usize,
    /// Fields in one light delta (a light has about 55).
    pub max_delta_fields: usize,
    /// Bytes of memory all sessions together may reserve.
    pub memory: u64,
    /// Sessions' frame budget in ms unless they ask otherwise (None: off).
    pub frame_budget_ms: Option<f64>,
    /// RELIT_PREVIEW_FACTOR: every previewed frame at this factor instead of the one the
    /// budget's measurements choose (tests and benchmarks need a known one).
    pub preview_factor: Option<u32>,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_connections: 64,
            max_pending: 16,
            handshake: Duration::from_secs(10),
            max_frame: relit_proto::DEFAULT_MAX_FRAME,
            idle: Duration::from_secs(600),
            read_timeout: Duration::from_secs(30),
            grace: Duration::from_secs(10),
            max_sessions: 32,
            max_sessions_per_connection: 8,
            max_lights: 1000,
            max_rig_bytes: 16 << 20,
            max_delta_fields: 128,
            memory: 8 << 30,
            frame_budget_ms: None,
            preview_factor: None,
        }
    }
}

pub struct Config {
    /// Caches, rigs' images and scenes are resolved under this directory (canonical).
    pub root: PathBuf,
    /// Who may connect (none: every local client, as `local`).
    pub tokens: Tokens,
    pub limits: Limits,
    pub ctx: Arc<Context>,
    /// Render-farm jobs (None: this server takes none).
    pub jobs: Option<Arc<crate::jobs::Jobs>>,
    /// Interactive requests mark it; jobs yield to them.
    pub activity: Arc<crate::jobs::Activity>,
    /// Sessions and memory, shared by all connections.
    pub budget: Arc<budget::Budget>,
    geometries: geometry::Geometries,
}

impl Config {
    pub fn new(
        root: PathBuf,
        tokens: Tokens,
        limits: Limits,
        ctx: Arc<Context>,
        jobs: Option<Arc<crate::jobs::Jobs>>,
        activity: Arc<crate::jobs::Activity>,
    ) -> Config {
        let budget = budget::Budget::new(limits.max_sessions, limits.memory);
        Config { root, tokens, limits, ctx, jobs, activity, budget, geometries: Default::default() }
    }
}

/// The connection slots: before and after the handshake.
pub struct Slots {
    pending: Arc<Semaphore>,
    connections: Arc<Semaphore>,
}
