//! The runner thread: the oldest job that has not ended, one frame at a time. Each frame is
//! committed in three steps (journal.rs says why): the image goes to a temporary file beside
//! the output and is synced, `done` is journaled, then the file is renamed into place. Right
//! before that write the output's folder is made under the root (never through a symlink that
//! leads out) and the output is checked again against what a job may write (`outputs`): files
//! change while a job waits in the queue.
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use relit_compute::Context;
use relit_proto::pb;
use tracing::{error, info, warn};

use super::error::{JobError, Result};
use super::journal::End;
use super::outputs::Rules;
use super::{should_yield, Inner};
use crate::images::loader_under as image_loader;
use crate::output::{temporary_name, OutputKind, OutputOptions};
use crate::sandbox;
use crate::sequence::animate::AnimatedRig;
use crate::sequence::chunk::{Chunk, ChunkSpec};
use crate::sequence::frames::parse_frames;
use crate::sequence::padding::FramePath;

/// Runs jobs until told to stop.
pub fn run(inner: &Inner, ctx: &Context) {
    loop {
        let next = {
            let mut t = inner.table();
            loop {
                if t.stop {
                    return;
                }
                // A job sent to Slurm is Slurm's to run (a server with --farm slurm follows it).
                let pick = t
                    .jobs
                    .iter()
                    .find(|(_, j)| !super::ended(j.info.state) && j.info.slurm_job.is_empty())
                    .map(|(&id, j)| (id, j.cancel.clone()));
                if let Some(p) = pick {
                    break p;
                }
                t = inner.wake.wait(t).unwrap_or_else(|e| e.into_inner());
            }
        };
        let (id, cancel) = next;
        let ran = run_job(inner, ctx, id, &cancel);
        // The job's scheduler, caches and frames are dropped by now.
        crate::heap::give_back();
        let end = match ran {
            Ok(Outcome::Ended(end)) => end,
            Ok(Outcome::Stopped) => {
                info!(job = id, "job interrupted by the server stopping; it resumes at the next start");
                return;
            }
            Err(e) => End::Failed(e.to_string()),
        };
        let (written, state, error) = match &end {
            End::Finished => {
                info!(job = id, "job done");
                (Ok(()), pb::JobState::JobDone, String::new())
            }
            End::Cancelled => {
                info!(job = id, "job cancelled");
                (inner.journal.append(id, "cancelled"), pb::JobState::JobCancelled, String::new())
            }
            End::Failed(m) => {
                warn!(job = id, error = %m, "job failed");
                (inner.journal.failed(id, m), pb::JobState::JobFailed, m.clone())
            }
        };
        if let Err(e) = written {
            error!(job = id, error = %e, "job journal write failed; the job runs again at the next start");
        }
        // The job's inputs are no longer in use once it has ended.
        let mut t = inner.table();
        if let Some(j) = t.jobs.get_mut(&id) {
            j.info.state = state as i32;
            j.info.error = error;
            j.reading = None;
            let _ = inner.updates.send(j.info.clone());
        }
        // A stop asked for during the job: leave the rest to the next start (it resumes).
        if t.stop {
            return;
        }
    }
}

/// A job's finished frames as the protocol lists them.
pub fn outputs(done: &BTreeMap<i64, (String, bool)>) -> Vec<pb::JobFrame> {
    done.iter().map(|(&frame, (output, skipped))| pb::JobFrame { frame, output: output.clone(), skipped: *skipped }).collect()
}

fn stopping(inner: &Inner) -> bool {
    inner.table().stop
}

/// How a run of a job ended: with the job (journaled), or with the server stopping under it
/// (nothing journaled: the next start resumes it).
enum Outcome {
    Ended(End),
    Stopped,
}

/// Renders what is left of job `id`.
fn run_job(inner: &Inner, ctx: &Context, id: u64, cancel: &AtomicBool) -> Result<Outcome> {
    let j = &inner.journal;
    let record = j.load(id)?;
    let spec = record.spec.clone();
    let root = &inner.root;
    let frames = parse_frames(&spec.frames).map_err(|e| JobError::BadSpec(format!("frames {:?}: {e}", spec.frames)))?;
    let out_rel = FramePath::new(Path::new(&spec.output));
    let out = FramePath::new(&root.join(&spec.output));
    let tag = format!("job{id}");
    j.append(id, "start")?;
    // Temporary files were finished or removed at start (`recover`); a finished frame whose
    // output has gone since renders again.
    let mut done = record.done.clone();
    for &f in &frames {
        if done.contains_key(&f) && !out.frame(f).exists() {
            warn!(job = id, frame = f, "a finished frame's output is gone; rendering it again");
            done.remove(&f);
        }
    }
    inner.update(id, |info| {
        info.state = pb::JobState::JobRunning as i32;
        info.frames_done = done.len() as u32;
        info.outputs = outputs(&done);
    });
    let mut todo = Vec::new();
    for &f in frames.iter().filter(|f| !done.contains_key(f)) {
        let rel = out_rel.frame(f).to_string_lossy().into_owned();
        if spec.skip_existing && out.frame(f).is_file() {
            j.done(id, f, &rel, true)?;
            inner.update(id, |info| {
                info.frames_done += 1;
                info.outputs.push(pb::JobFrame { frame: f, output: rel, skipped: true });
            });
        } else {
            todo.push(f);
        }
    }
    if todo.is_empty() {
        return finish(inner, id, 0.0);
    }
    let rig_text = j.rig_text(id)?;
    let rig = AnimatedRig::parse(&rig_text).map_err(|e| JobError::Rig(format!("rig {}: {e}", spec.rig)))?;
    let kind =
        OutputKind::of(Path::new(&spec.output)).ok_or_else(|| JobError::BadSpec(format!("output {:?}: not .png or .exr", spec.output)))?;
    let opts = OutputOptions { kind, exposure: spec.exposure as f32, light_aovs: false, half: true };
    // Resolved again: the file may have changed since submission, and must still be under the root.
    let mapping = sandbox::mapping(root, &spec.mapping).map_err(JobError::Path)?;
    let mut chunk = Chunk::new(ChunkSpec {
        cache: FramePath::new(&root.join(&spec.cache)),
        mapping,
        rig_name: format!("rig {}", spec.rig),
        rig,
        images: image_loader(root.clone()),
        shadows: !spec.no_shadows,
        shadow_geometry: None,
        shadow_root: Some(root.clone()),
        frames: todo.clone(),
        background: true,
        light_aovs: false,
    });
    let no_own = Default::default();
    let mut seconds = record.seconds;
    for f in todo {
        // Interactive sessions first: wait while edits stream (bounded).
        let t_wait = Instant::now();
        while should_yield(inner.activity.idle_for(), t_wait.elapsed()) && !cancel.load(Ordering::Relaxed) && !stopping(inner) {
            std::thread::sleep(Duration::from_millis(10));
        }
        if cancel.load(Ordering::Relaxed) {
            return Ok(Outcome::Ended(End::Cancelled));
        }
        if stopping(inner) {
            return Ok(Outcome::Stopped);
        }
        let t = Instant::now();
        let render = |e| JobError::Render { frame: f, source: e };
        chunk.render(ctx, f).map_err(render)?;
        let rel = out_rel.frame(f).to_string_lossy().into_owned();
        if let Some(parent) = Path::new(&rel).parent().filter(|p| !p.as_os_str().is_empty()) {
            sandbox::create_dirs(root, &parent.to_string_lossy(), "output folder")
                .map_err(|m| JobError::Path(format!("frame {f}: {m}")))?;
        }
        let final_path = {
            let t = inner.table();
            let rules = Rules {
                root,
                jobs_dir: &inner.jobs_dir,
                in_use: &inner.in_use,
                written: &t.written,
                own: &no_own,
                overwrite: spec.overwrite,
                skip_existing: false,
            };
            rules.check(&rel, Some(f))?
        };
        let tmp = temporary_name(&final_path, &tag).map_err(render)?;
        chunk.write(ctx, &tmp, &opts).map_err(render)?;
        let committed = std::fs::File::open(&tmp)
            .and_then(|file| file.sync_all())
            .map_err(|e| JobError::io(&tmp, e))
            .and_then(|_| j.done(id, f, &rel, false));
        if let Err(e) = committed {
            // Not journaled: the frame is not done, and its file would be an orphan.
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        std::fs::rename(&tmp, &final_path).map_err(|e| JobError::io(&final_path, e))?;
        seconds += t.elapsed().as_secs_f64();
        let mut t = inner.table();
        t.written.insert(final_path);
        if let Some(job) = t.jobs.get_mut(&id) {
            job.info.frames_done += 1;
            job.info.outputs.push(pb::JobFrame { frame: f, output: rel, skipped: false });
            job.info.seconds = seconds;
            let _ = inner.updates.send(job.info.clone());
        }
    }
    finish(inner, id, seconds)
}

fn finish(inner: &Inner, id: u64, seconds: f64) -> Result<Outcome> {
    inner.journal.append(id, &format!("finished {seconds:.3}"))?;
    inner.update(id, |info| info.seconds = seconds);
    Ok(Outcome::Ended(End::Finished))
}
