//! Render-farm jobs through the service: SubmitJob, CancelJob, ListJobs, WatchJob
//! (docs/sequences.md). The job runner itself is `crate::jobs`; a job belongs to the
//! connection's identity, and only it or an admin may cancel it (a server without tokens has
//! one identity, `local`, so there every client may cancel every job).
use std::sync::Arc;

use relit_proto::pb::{self, envelope::Body, Envelope, ErrorCode};
use tracing::info;

use super::{blocking, Reply};
use crate::jobs::{JobError, Jobs, Principal};
use crate::service::auth::Identity;
use crate::service::error::{Result, ServiceError};
use crate::service::handler::Handler;

impl Principal for Identity {
    fn name(&self) -> &str {
        &self.name
    }
    fn may_manage(&self, owner: &str) -> bool {
        Identity::may_manage(self, owner)
    }
}

impl From<JobError> for ServiceError {
    fn from(e: JobError) -> ServiceError {
        let code = match &e {
            JobError::BadSpec(_) | JobError::Output { .. } | JobError::NoJob(_) | JobError::Ended { .. } => ErrorCode::BadInput,
            JobError::Path(_) => ErrorCode::Path,
            JobError::Rig(_) => ErrorCode::BadRig,
            JobError::NotOwner { .. } => ErrorCode::Auth,
            JobError::Io { .. } | JobError::Journal(_) | JobError::Render { .. } | JobError::Farm(_) => ErrorCode::Internal,
        };
        ServiceError::new(code, e.to_string())
    }
}

fn runner(h: &Handler) -> Result<Arc<Jobs>> {
    h.config.jobs.clone().ok_or_else(|| ServiceError::unexpected("this server takes no jobs (started without a jobs directory)"))
}

pub async fn submit(h: &mut Handler, j: pb::SubmitJob) -> Result<Reply> {
    let jobs = runner(h)?;
    let spec = j.spec.ok_or_else(|| ServiceError::bad_input("SubmitJob without a spec"))?;
    let by = h.identity.clone();
    // Submission reads the rig and checks every frame's files: off the async threads.
    let info = blocking("submitting the job", move || Ok(jobs.submit(spec, &by)?)).await?;
    info!(job = info.job, owner = %info.owner, "job submitted");
    Ok(Reply::Body(Body::JobInfo(info)))
}

pub fn cancel(h: &mut Handler, c: pb::CancelJob) -> Result<Reply> {
    runner(h)?.cancel(c.job, &h.identity)?;
    Ok(Reply::Ack)
}

pub fn list(h: &mut Handler) -> Result<Reply> {
    Ok(Reply::Body(Body::JobList(pb::JobList { jobs: runner(h)?.list() })))
}

pub async fn watch(h: &mut Handler, w: pb::WatchJob, rid: u64) -> Result<Reply> {
    let jobs = runner(h)?;
    let Some(now) = jobs.get(w.job) else { return Err(ServiceError::bad_input(format!("no job {}", w.job))) };
    if let Some(old) = h.watches.0.remove(&w.job) {
        old.abort();
    }
    if !w.enabled {
        return Ok(Reply::Ack);
    }
    // Subscribed before the current state is read, so no change falls between.
    let mut updates = jobs.updates();
    let now = jobs.get(w.job).unwrap_or(now);
    h.send(Envelope { request_id: rid, body: Some(Body::Ack(pb::Ack {})) }).await?;
    let out = h.out.clone();
    let job = w.job;
    let task = tokio::spawn(async move {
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
    });
    h.watches.0.insert(job, task);
    Ok(Reply::Nothing)
}
