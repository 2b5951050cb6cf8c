//! What a connection holds (mini-redis's `Handler`): its identity, its sessions, its job
//! watches and the queue of outgoing frames. Requests (`request/`) are applied to it; the
//! connection's task (`connection`) owns it from the handshake to the end.
use std::collections::HashMap;
use std::sync::Arc;

use relit_compute::light::{CacheData, Light};
use relit_proto::pb::Envelope;
use tokio::sync::{mpsc, oneshot, OwnedSemaphorePermit};

use super::auth::Identity;
use super::error::{Result, ServiceError};
use super::render::{Command, RenderThread};
use super::wire::Outgoing;
use super::Config;

/// A session of this connection.
pub struct OpenSession {
    pub render: RenderThread,
    /// The cache as the kernels see it (direct manipulation reads positions and normals).
    pub data: Arc<CacheData>,
    /// The session's lights as the client has edited them (deltas are validated against it).
    pub lights: Vec<Light>,
    /// The rig's light groups (SetRig's), for GetRig.
    pub light_groups: Vec<relit_compute::light::LightGroup>,
    /// Has a rig (SetRig answered Ack).
    pub rigged: bool,
    /// The task forwarding this session's pushed frames, while subscribed.
    pub forwarder: Option<tokio::task::JoinHandle<()>>,
}

impl Drop for OpenSession {
    fn drop(&mut self) {
        if let Some(f) = self.forwarder.take() {
            f.abort();
        }
    }
}

impl OpenSession {
    /// The index of light `name`.
    pub fn light_index(&self, name: &str) -> Result<usize> {
        self.lights
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| ServiceError::bad_rig(format!("light \"{name}\": no light of that name in the session's rig")))
    }

    /// Sends `cmd` to the render thread and waits for its answer.
    pub async fn ask<T>(&self, cmd: impl FnOnce(oneshot::Sender<Result<T>>) -> Command) -> Result<T> {
        let (tx, rx) = oneshot::channel();
        self.render.tx.send(cmd(tx)).map_err(|_| ServiceError::render_stopped())?;
        rx.await.map_err(|_| ServiceError::render_stopped())?
    }

    /// Records light `i`'s new state for the next frame (the latest state of a light wins).
    pub fn queue_edit(&mut self, i: usize, light: Light, edit_id: u64) {
        self.lights[i] = light.clone();
        {
            let mut q = self.render.pending.lock().unwrap_or_else(|e| e.into_inner());
            q.lights.insert(i, light);
            q.last_edit = q.last_edit.max(edit_id);
        }
        let _ = self.render.tx.send(Command::Wake);
    }
}

/// The connection's job watchers (job id -> the task pushing its JobInfo), ended with it.
#[derive(Default)]
pub struct Watches(pub HashMap<u64, tokio::task::JoinHandle<()>>);

impl Drop for Watches {
    fn drop(&mut self) {
        for (_, w) in self.0.drain() {
            w.abort();
        }
    }
}

pub struct Handler {
    pub config: Arc<Config>,
    /// The connection's id (log lines of its sessions carry it).
    pub conn: u64,
    /// Who the client is (its token's identity): jobs belong to it.
    pub identity: Identity,
    pub sessions: HashMap<u64, OpenSession>,
    pub watches: Watches,
    pub out: mpsc::Sender<Outgoing>,
    /// This connection's slot under the connection cap.
    /// The connection's slot (taken by the connection when it ends: see connection.rs).
    permit: Option<OwnedSemaphorePermit>,
}

impl Handler {
    /// The connection's slot, for the connection to hold until its last message is flushed.
    pub fn take_permit(&mut self) -> Option<OwnedSemaphorePermit> {
        self.permit.take()
    }

    pub fn new(config: Arc<Config>, conn: u64, identity: Identity, out: mpsc::Sender<Outgoing>, permit: OwnedSemaphorePermit) -> Handler {
        Handler { config, conn, identity, sessions: HashMap::new(), watches: Watches::default(), out, permit: Some(permit) }
    }

    /// Queues a frame for the peer; `Err` when the peer has gone.
    pub async fn send(&self, env: Envelope) -> Result<()> {
        self.out.send(env.into()).await.map_err(|_| ServiceError::internal("the peer went away"))
    }

    pub fn session(&mut self, id: u64) -> Result<&mut OpenSession> {
        self.sessions.get_mut(&id).ok_or_else(|| ServiceError::no_session(id))
    }

    /// A session that has a rig.
    pub fn rigged(&mut self, id: u64) -> Result<&mut OpenSession> {
        let s = self.session(id)?;
        if !s.rigged {
            return Err(ServiceError::unexpected(format!("session {id} has no rig yet: send SetRig first")));
        }
        Ok(s)
    }
}
