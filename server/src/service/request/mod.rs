//! Requests (mini-redis's `cmd/`): each message a client may send, parsed once from the wire
//! into a [`Request`] and applied to the connection's [`Handler`]. One file per family; each
//! request reads top to bottom: check, act, reply.
//!
//! - `hello`: the handshake (answered before a Handler exists).
//! - `session`: OpenSession, CloseSession.
//! - `rig`: SetRig, LightDelta, AddLight, RemoveLight, GetRig, LoadShader.
//! - `frame`: FrameRequest, Subscribe.
//! - `manipulate`: PlaceHighlight, PlaceShadow, Pick.
//! - `jobs`: SubmitJob, CancelJob, ListJobs, WatchJob.
//! - `browse`: ListCaches.
mod browse;
mod frame;
pub mod hello;
mod jobs;
mod manipulate;
mod rig;
mod session;

use relit_proto::pb::{self, envelope::Body};

use super::error::{Result, ServiceError};
use super::handler::Handler;

/// Every request a client may send after Hello.
#[derive(Debug)]
pub enum Request {
    OpenSession(pb::OpenSession),
    CloseSession(pb::CloseSession),
    SetRig(pb::SetRig),
    LightDelta(pb::LightDelta),
    AddLight(pb::AddLight),
    RemoveLight(pb::RemoveLight),
    Frame(pb::FrameRequest),
    Subscribe(pb::Subscribe),
    PlaceHighlight(pb::PlaceHighlight),
    PlaceShadow(pb::PlaceShadow),
    Pick(pb::Pick),
    GetRig(pb::GetRig),
    LoadShader(pb::LoadShader),
    ListCaches(pb::ListCaches),
    SubmitJob(pb::SubmitJob),
    CancelJob(pb::CancelJob),
    ListJobs,
    WatchJob(pb::WatchJob),
}

/// What a request answers (one at a time, moved once: its size does not matter).
#[allow(clippy::large_enum_variant)]
pub enum Reply {
    Body(Body),
    Ack,
    /// Nothing (a streamed delta), or the request sent its own reply (a subscription's Ack,
    /// which must go out before the first pushed frame).
    Nothing,
}

impl Request {
    /// The request a message is; messages only a server sends, and a second Hello, are UNEXPECTED.
    pub fn parse(body: Body) -> Result<Request> {
        Ok(match body {
            Body::OpenSession(m) => Request::OpenSession(m),
            Body::CloseSession(m) => Request::CloseSession(m),
            Body::SetRig(m) => Request::SetRig(m),
            Body::LightDelta(m) => Request::LightDelta(m),
            Body::AddLight(m) => Request::AddLight(m),
            Body::RemoveLight(m) => Request::RemoveLight(m),
            Body::FrameRequest(m) => Request::Frame(m),
            Body::Subscribe(m) => Request::Subscribe(m),
            Body::PlaceHighlight(m) => Request::PlaceHighlight(m),
            Body::PlaceShadow(m) => Request::PlaceShadow(m),
            Body::Pick(m) => Request::Pick(m),
            Body::GetRig(m) => Request::GetRig(m),
            Body::LoadShader(m) => Request::LoadShader(m),
            Body::ListCaches(m) => Request::ListCaches(m),
            Body::SubmitJob(m) => Request::SubmitJob(m),
            Body::CancelJob(m) => Request::CancelJob(m),
            Body::ListJobs(_) => Request::ListJobs,
            Body::WatchJob(m) => Request::WatchJob(m),
            Body::Hello(_) => return Err(ServiceError::unexpected("Hello was already exchanged")),
            Body::HelloReply(_)
            | Body::SessionOpened(_)
            | Body::Frame(_)
            | Body::PickResult(_)
            | Body::Error(_)
            | Body::Ack(_)
            | Body::JobInfo(_)
            | Body::JobList(_)
            | Body::Rig(_)
            | Body::CacheList(_)
            | Body::ShaderLoaded(_)
            | Body::LightPlaced(_) => return Err(ServiceError::unexpected("not a request (a message only servers send)")),
        })
    }

    /// Interactive work: a render-farm job waits for it to go quiet before its next frame.
    fn interactive(&self) -> bool {
        matches!(
            self,
            Request::SetRig(_)
                | Request::LightDelta(_)
                | Request::AddLight(_)
                | Request::RemoveLight(_)
                | Request::Frame(_)
                | Request::PlaceHighlight(_)
                | Request::PlaceShadow(_)
                | Request::Pick(_)
                | Request::LoadShader(_)
        )
    }

    /// Serves the request (`rid`: its id, for replies sent before the request ends).
    pub async fn apply(self, h: &mut Handler, rid: u64) -> Result<Reply> {
        let activity = h.config.activity.clone();
        let _busy = self.interactive().then(|| activity.begin());
        match self {
            Request::OpenSession(m) => session::open(h, m).await,
            Request::CloseSession(m) => session::close(h, m).await,
            Request::SetRig(m) => rig::set_rig(h, m).await,
            Request::LightDelta(m) => rig::delta(h, m, rid).await,
            Request::AddLight(m) => rig::add_light(h, m).await,
            Request::RemoveLight(m) => rig::remove_light(h, m).await,
            Request::Frame(m) => frame::frame(h, m).await,
            Request::Subscribe(m) => frame::subscribe(h, m, rid).await,
            Request::PlaceHighlight(m) => manipulate::place_highlight(h, m),
            Request::PlaceShadow(m) => manipulate::place_shadow(h, m),
            Request::Pick(m) => manipulate::pick(h, m).await,
            Request::GetRig(m) => rig::get_rig(h, m),
            Request::LoadShader(m) => rig::load_shader(h, m).await,
            Request::ListCaches(m) => browse::list_caches(h, m).await,
            Request::SubmitJob(m) => jobs::submit(h, m).await,
            Request::CancelJob(m) => jobs::cancel(h, m),
            Request::ListJobs => jobs::list(h),
            Request::WatchJob(m) => jobs::watch(h, m, rid).await,
        }
    }
}

/// Runs `f` on tokio's blocking threads (parsing, validation, file reads: work whose cost
/// depends on what the client sent), so the async workers keep serving everybody else.
pub async fn blocking<T: Send + 'static>(what: &str, f: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T> {
    tokio::task::spawn_blocking(f).await.map_err(|e| ServiceError::internal(format!("{what} failed: {e}")))?
}
