//! `relit serve --farm slurm`: jobs sent to Slurm instead of the runner thread. A submitted
//! job, once checked as any job is (`Jobs::submit`), becomes an sbatch array job written and
//! submitted as `relit farm submit` does it (`crate::farm`: one task per chunk, each `relit
//! render --chunk-of`), with its record in the farm folder; the journal gets `slurm JOBID`.
//!
//! A follower thread then asks about every job that has not ended, once a [`POLL`]: the tasks'
//! states and frames done as `relit farm status` derives them (squeue while Slurm remembers
//! the job, then the outputs, chunk summaries and logs the tasks left: `crate::farm::tasks`).
//! Frames whose outputs appeared are journaled `done` (the record of what jobs wrote, as for
//! the runner's frames), and the job ends, journaled, when no task is queued or running: done
//! when every output is there, failed when a task failed (its frame and file named) or Slurm
//! lost tasks (they ended without their frames), cancelled when its tasks were.
//!
//! A restarted server reads `slurm JOBID` back and goes on following the job: it is never sent
//! twice. A job journaled without it (a server stopped before sbatch answered, or a job of a
//! server that ran jobs itself) is sent when the follower first sees it.
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use relit_proto::pb;
use tracing::{error, info, warn};

use super::error::{JobError, Result};
use super::journal::End;
use super::{ended, Inner};
use crate::farm::tasks::{collect, task_seconds, TaskStatus};
use crate::farm::{self, slurm};
use crate::sandbox;
use crate::sequence::frames::parse_frames;
use crate::sequence::padding::FramePath;
use crate::sequence::tasks::format_frames;

/// How often the follower asks Slurm about the jobs it follows.
pub const POLL: Duration = Duration::from_secs(1);

/// Where and how jobs go to Slurm (`relit serve --farm slurm` and its `--farm-*` options).
#[derive(Debug, Clone)]
pub struct SlurmFarm {
    /// Job records, scripts and task logs, on storage the nodes share.
    pub dir: PathBuf,
    /// Frames per array task.
    pub chunk: usize,
    /// sbatch options every job gets (`--partition=P`, `--farm-arg`s).
    pub sbatch_args: Vec<String>,
    /// The relit the tasks run, as the nodes see it.
    pub relit: PathBuf,
}

/// Sends checked job `id` to Slurm and journals its Slurm job id, which it returns. With
/// `skip_existing`, outputs there now are journaled skipped first (as the runner does at a
/// job's start); without it the tasks render over them, and only files written after now
/// count as done.
pub(super) fn send(inner: &Inner, farm: &SlurmFarm, id: u64, spec: &pb::JobSpec) -> Result<String> {
    let root = &inner.root;
    let bad = |m: String| JobError::BadSpec(m);
    let frames = parse_frames(&spec.frames).map_err(|e| bad(format!("frames {:?}: {e}", spec.frames)))?;
    let out_rel = FramePath::new(Path::new(&spec.output));
    let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    if spec.skip_existing {
        let done = inner.journal.load(id)?.done;
        for &f in frames.iter().filter(|f| !done.contains_key(f)) {
            let rel = out_rel.frame(f).to_string_lossy().into_owned();
            if root.join(&rel).is_file() {
                inner.journal.done(id, f, &rel, true)?;
            }
        }
    }
    let mut render_args = vec!["--assets-root".to_string(), root.to_string_lossy().into_owned()];
    if spec.exposure != 0.0 {
        render_args.extend(["--exposure".to_string(), (spec.exposure as f32).to_string()]);
    }
    if spec.no_shadows {
        render_args.push("--no-shadows".into());
    }
    // EXR frames of jobs are half floats (runner.rs), as `relit render --half` writes them.
    if Path::new(&spec.output).extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
        render_args.push("--half".into());
    }
    if let Some(m) = sandbox::mapping(root, &spec.mapping).map_err(JobError::Path)? {
        render_args.extend(["--mapping".to_string(), m]);
    }
    let name = spec.name.trim();
    let name = if name.is_empty() || name.contains(['\n', '\r']) { format!("relit-job{id}") } else { format!("relit-job{id} {name}") };
    let mut record = farm::Record {
        job: String::new(),
        name,
        frames: spec.frames.trim().to_string(),
        chunk: farm.chunk,
        cache: root.join(&spec.cache),
        // The snapshot taken at submission: later edits to the rig file do not change the job.
        rig: std::path::absolute(inner.journal.rig_path(id)).map_err(|e| JobError::io(&inner.journal.rig_path(id), e))?,
        out: root.join(&spec.output),
        render_args,
        sbatch_args: farm.sbatch_args.clone(),
        max_running: None,
        relit: farm.relit.clone(),
        resubmit_of: None,
        skip_existing: spec.skip_existing,
        fresh_after: (!spec.skip_existing).then_some(now),
    };
    let sent = farm::submit::submit(&farm.dir, &mut record, frames.len(), false).map_err(|e| JobError::Farm(e.to_string()))?;
    if let Some(old) = &sent.set_aside {
        warn!(job = id, slurm_job = %sent.job, set_aside = %old.display(), "Slurm gave a job id again (its controller lost its state?); the older job's record is set aside");
    }
    if let Err(e) = inner.journal.slurm(id, &sent.job) {
        // A job the journal does not tie to Slurm would be sent again at the next start.
        let _ = slurm::scancel(std::slice::from_ref(&sent.job));
        return Err(e);
    }
    info!(job = id, slurm_job = %sent.job, tasks = sent.tasks, chunk = farm.chunk, "job sent to Slurm");
    Ok(sent.job)
}

/// Follows every job that has not ended until the server stops.
pub(super) fn follow(inner: &Inner, farm: &SlurmFarm) {
    loop {
        let work: Vec<(u64, String, pb::JobSpec)> = {
            let t = inner.table();
            if t.stop {
                return;
            }
            t.jobs
                .iter()
                .filter(|(_, j)| !ended(j.info.state))
                .map(|(&id, j)| (id, j.info.slurm_job.clone(), j.info.spec.clone().unwrap_or_default()))
                .collect()
        };
        for (id, job, spec) in work {
            if job.is_empty() {
                match send(inner, farm, id, &spec) {
                    Ok(job) => inner.update(id, |i| i.slurm_job = job),
                    Err(e) => end(inner, id, End::Failed(format!("sending the job to Slurm: {e}")), 0.0),
                }
                continue;
            }
            follow_one(inner, farm, id, &job, &spec);
        }
        let t = inner.table();
        if t.stop {
            return;
        }
        // Woken early by a stop (or a submission); otherwise once a POLL.
        let _ = inner.wake.wait_timeout(t, POLL);
    }
}

/// Asks Slurm and the files about job `id` (Slurm job `job`) and updates it.
fn follow_one(inner: &Inner, farm: &SlurmFarm, id: u64, job: &str, spec: &pb::JobSpec) {
    let record = match farm::Record::read(&farm.dir, job) {
        Ok(r) => r,
        Err(e) => return end(inner, id, End::Failed(format!("Slurm job {job}: {e}")), 0.0),
    };
    if record.out != inner.root.join(&spec.output) || record.frames != spec.frames.trim() {
        // Slurm numbered a later job with this id (its controller lost its state): ours is gone.
        return end(
            inner,
            id,
            End::Failed(format!(
                "Slurm job {job} is now another job (frames {}, output {}): Slurm lost this one (a controller restarted without its state)",
                record.frames,
                record.out.display()
            )),
            0.0,
        );
    }
    let tasks = match collect(&farm.dir, &record) {
        Ok(t) => t,
        Err(e) => {
            // The controller may be restarting: ask again at the next poll.
            warn!(job = id, slurm_job = job, error = %e, "cannot ask Slurm about the job; asking again");
            return;
        }
    };
    let out_rel = FramePath::new(Path::new(&spec.output));
    let journaled: std::collections::HashSet<i64> =
        inner.table().jobs.get(&id).map(|j| j.info.outputs.iter().map(|o| o.frame).collect()).unwrap_or_default();
    let mut new_frames = Vec::new();
    for t in &tasks {
        for f in t.frames.iter().filter(|f| !t.missing.contains(f) && !journaled.contains(f)) {
            let rel = out_rel.frame(*f).to_string_lossy().into_owned();
            if let Err(e) = inner.journal.done(id, *f, &rel, false) {
                error!(job = id, frame = f, error = %e, "job journal write failed; the frame is journaled at the next poll");
                break;
            }
            new_frames.push((*f, rel));
        }
    }
    let seconds = task_seconds(&record, tasks.len());
    let pb_tasks: Vec<pb::FarmTask> = tasks.iter().map(farm_task).collect();
    {
        let mut t = inner.table();
        for (_, rel) in &new_frames {
            if let Ok(p) = sandbox::output_path(&inner.root, rel, "output") {
                t.written.insert(p);
            }
        }
        if let Some(j) = t.jobs.get_mut(&id).filter(|j| !ended(j.info.state)) {
            let before = j.info.clone();
            let info = &mut j.info;
            for (f, rel) in new_frames {
                info.outputs.push(pb::JobFrame { frame: f, output: rel, skipped: false });
            }
            info.frames_done = info.outputs.len() as u32;
            info.tasks = pb_tasks;
            info.seconds = seconds;
            // Running once a task has left the queue (frames skipped at submission do not count).
            let started = tasks.iter().any(|t| t.state != "PENDING");
            info.state = if started { pb::JobState::JobRunning } else { pb::JobState::JobQueued } as i32;
            if *info != before {
                let _ = inner.updates.send(info.clone());
            }
        }
    }
    if tasks.iter().any(TaskStatus::active) {
        return;
    }
    let failed: Vec<String> = tasks.iter().filter(|t| t.failed() && t.state != "INCOMPLETE").map(TaskStatus::error_line).collect();
    let lost: Vec<&TaskStatus> = tasks.iter().filter(|t| t.state == "INCOMPLETE").collect();
    let outcome = if !failed.is_empty() {
        End::Failed(format!("Slurm job {job}: {}", failed.join("; ")))
    } else if tasks.iter().all(|t| t.missing.is_empty()) {
        End::Finished
    } else if lost.is_empty() {
        End::Cancelled
    } else {
        let frames: Vec<i64> = lost.iter().flat_map(|t| t.missing.iter().copied()).collect();
        End::Failed(format!(
            "Slurm job {job}: tasks {} ended without frames {} (Slurm no longer knows them and they left no error: lost, e.g. a \
             controller restarted without its state)",
            lost.iter().map(|t| t.index.to_string()).collect::<Vec<_>>().join(","),
            format_frames(&frames)
        ))
    };
    end(inner, id, outcome, seconds);
}

fn farm_task(t: &TaskStatus) -> pb::FarmTask {
    pb::FarmTask {
        task: t.index as u32,
        frames: format_frames(&t.frames),
        state: t.state.clone(),
        reason: if t.state == "PENDING" && t.reason != "None" { t.reason.clone() } else { String::new() },
        frames_total: t.frames.len() as u32,
        frames_done: t.done() as u32,
        error: t.error.clone().unwrap_or_default(),
        log: t.log.to_string_lossy().into_owned(),
    }
}

/// Journals job `id`'s end and tells the watchers; its inputs are no longer in use. A job
/// that ended meanwhile (a CancelJob) is left as it is.
fn end(inner: &Inner, id: u64, outcome: End, seconds: f64) {
    // Under the table's lock, as `Jobs::cancel` journals: one end per job.
    let mut t = inner.table();
    let Some(j) = t.jobs.get_mut(&id).filter(|j| !ended(j.info.state)) else { return };
    let (written, state, message) = match &outcome {
        End::Finished => (inner.journal.append(id, &format!("finished {seconds:.3}")), pb::JobState::JobDone, String::new()),
        End::Cancelled => (inner.journal.append(id, "cancelled"), pb::JobState::JobCancelled, String::new()),
        End::Failed(m) => (inner.journal.failed(id, m), pb::JobState::JobFailed, m.clone()),
    };
    match &outcome {
        End::Failed(m) => warn!(job = id, error = %m, "job failed"),
        _ => info!(job = id, state = ?state, "job ended"),
    }
    if let Err(e) = written {
        error!(job = id, error = %e, "job journal write failed; the job is followed again at the next start");
    }
    j.info.state = state as i32;
    j.info.error = message;
    j.info.seconds = seconds;
    j.reading = None;
    let _ = inner.updates.send(j.info.clone());
}

/// Cancels job `id`'s Slurm job: `scancel`, and the note `relit farm cancel` keeps (a pending
/// task cancelled vanishes from Slurm without a trace).
pub(super) fn cancel(farm: &SlurmFarm, job: &str) -> Result<()> {
    let fail = |e: farm::FarmError| JobError::Farm(format!("Slurm job {job}: {e}"));
    let record = farm::Record::read(&farm.dir, job).map_err(fail)?;
    slurm::scancel(&[job.to_string()]).map_err(fail)?;
    record.note_cancelled(&farm.dir, &[]).map_err(fail)
}
