//! Render-farm jobs run by the service: preview sequences rendered in the background, one job
//! at a time in submission order, journaled on disk ([`journal`]) so that a server killed in
//! the middle of a job resumes it after a restart without redoing or losing a finished frame.
//!
//! Jobs yield to interactive sessions: before each frame the runner waits while edits stream
//! (an interactive request in flight, or one answered in the last [`QUIET`]), for at most
//! [`MAX_YIELD`], so a lighting TD dragging a light keeps the machine, and the job still moves
//! on during a long drag. A job frame already rendering when an edit arrives finishes first
//! (the edit's frame waits for it: one job frame at most).
pub mod journal;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use relit_compute::Context;
use relit_proto::pb::{self, ErrorCode};
use tokio::sync::broadcast;

use self::journal::{End, Journal};
use crate::output::{temporary_name, OutputKind, OutputOptions};
use crate::sequence::animate::AnimatedRig;
use crate::sequence::chunk::{Chunk, ChunkSpec};
use crate::sequence::frames::parse_frames;
use crate::sequence::padding::FramePath;
use tracing::{error, info, warn};
use crate::images::loader_under as image_loader;
use crate::sandbox::resolve;

/// An interactive request this recent makes a job wait before its next frame.
pub const QUIET: Duration = Duration::from_millis(250);
/// The longest a job waits for interactive sessions to go quiet before rendering a frame.
pub const MAX_YIELD: Duration = Duration::from_secs(10);

/// What interactive sessions are doing (edits, frames), for jobs to yield to.
#[derive(Default)]
pub struct Activity {
    /// Milliseconds after `epoch` when the last interactive request ended (0: none yet).
    last_ms: AtomicU64,
    /// Interactive requests being served now.
    in_flight: std::sync::atomic::AtomicUsize,
    epoch: std::sync::OnceLock<Instant>,
}

/// An interactive request being served; it ends (and counts as the latest activity) on drop.
pub struct Busy<'a>(&'a Activity);

impl Drop for Busy<'_> {
    fn drop(&mut self) {
        self.0.touch();
        self.0.in_flight.fetch_sub(1, Ordering::Relaxed);
    }
}

impl Activity {
    fn now_ms(&self) -> u64 {
        self.epoch.get_or_init(Instant::now).elapsed().as_millis() as u64 + 1
    }
    /// An interactive request happened now.
    pub fn touch(&self) {
        let now = self.now_ms();
        self.last_ms.store(now, Ordering::Relaxed);
    }
    /// An interactive request starts; hold the guard until it is answered.
    pub fn begin(&self) -> Busy<'_> {
        self.in_flight.fetch_add(1, Ordering::Relaxed);
        self.touch();
        Busy(self)
    }
    /// Time since interactive sessions last asked for something (zero while a request is
    /// being served), if they ever did.
    pub fn idle_for(&self) -> Option<Duration> {
        if self.in_flight.load(Ordering::Relaxed) > 0 {
            return Some(Duration::ZERO);
        }
        let last = self.last_ms.load(Ordering::Relaxed);
        (last != 0).then(|| Duration::from_millis(self.now_ms().saturating_sub(last)))
    }
}

/// Whether a job that has waited `waited` should keep waiting, interactive sessions having been
/// idle for `idle` (None: never active).
pub fn should_yield(idle: Option<Duration>, waited: Duration) -> bool {
    idle.is_some_and(|i| i < QUIET) && waited < MAX_YIELD
}

struct Job {
    info: pb::JobInfo,
    cancel: Arc<AtomicBool>,
}

struct Table {
    jobs: BTreeMap<u64, Job>,
    stop: bool,
}

struct Inner {
    root: PathBuf,
    journal: Journal,
    table: Mutex<Table>,
    wake: Condvar,
    updates: broadcast::Sender<pb::JobInfo>,
    activity: Arc<Activity>,
}

/// The job queue and its runner thread. Dropping it stops the runner after the frame in hand.
pub struct Jobs {
    inner: Arc<Inner>,
    runner: Option<JoinHandle<()>>,
}

type Refusal = (ErrorCode, String);

/// Whether a job in `state` has ended (done, failed or cancelled).
pub fn ended(state: i32) -> bool {
    matches!(pb::JobState::try_from(state), Ok(pb::JobState::JobDone | pb::JobState::JobFailed | pb::JobState::JobCancelled))
}

/// `rel` under `root` (it need not exist yet), or a PATH refusal.
fn under_root(root: &Path, rel: &str, what: &str) -> Result<PathBuf, Refusal> {
    crate::sandbox::under_root(root, rel, what).map_err(|m| (ErrorCode::Path, m))
}

impl Jobs {
    /// Opens the journal in `dir`, takes up every job that had not ended (a server killed
    /// mid-job resumes it) and starts the runner.
    pub fn start(ctx: Arc<Context>, root: PathBuf, dir: &Path, activity: Arc<Activity>) -> Result<Jobs, String> {
        let journal = Journal::open(dir)?;
        let mut jobs = BTreeMap::new();
        for id in journal.ids()? {
            let r = match journal.repair(id).and_then(|_| journal.load(id)) {
                Ok(r) => r,
                Err(e) => {
                    error!(job = id, error = %e, "job journal unreadable; job skipped");
                    continue;
                }
            };
            let total = parse_frames(&r.spec.frames).map_or(0, |f| f.len() as u32);
            let state = match &r.end {
                None => pb::JobState::JobQueued,
                Some(End::Finished) => pb::JobState::JobDone,
                Some(End::Cancelled) => pb::JobState::JobCancelled,
                Some(End::Failed(_)) => pb::JobState::JobFailed,
            };
            let info = pb::JobInfo {
                job: id,
                spec: Some(r.spec.clone()),
                state: state as i32,
                frames_total: total,
                frames_done: r.done.len() as u32,
                outputs: outputs(&r.done),
                error: match &r.end {
                    Some(End::Failed(m)) => m.clone(),
                    _ => String::new(),
                },
                seconds: r.seconds,
            };
            jobs.insert(id, Job { info, cancel: Arc::new(AtomicBool::new(false)) });
        }
        let resumed = jobs.values().filter(|j| !ended(j.info.state)).count();
        if resumed > 0 {
            info!(jobs = resumed, dir = %dir.display(), "jobs taken up from the journal");
        }
        let (updates, _) = broadcast::channel(256);
        let inner = Arc::new(Inner { root, journal, table: Mutex::new(Table { jobs, stop: false }), wake: Condvar::new(), updates, activity });
        let i = inner.clone();
        let runner = std::thread::Builder::new()
            .name("relit-jobs".into())
            .spawn(move || run(&i, &ctx))
            .map_err(|e| format!("job runner thread: {e}"))?;
        Ok(Jobs { inner, runner: Some(runner) })
    }

    /// Checks a job and queues it: the frames parse, every path stays under the root, each
    /// frame's cache exists, the rig reads (it is snapshotted: later edits to the file do not
    /// change the job).
    pub fn submit(&self, spec: pb::JobSpec) -> Result<pb::JobInfo, Refusal> {
        let bad = |m: String| (ErrorCode::BadInput, m);
        let frames = parse_frames(&spec.frames).map_err(|e| bad(format!("frames {:?}: {e}", spec.frames)))?;
        let root = &self.inner.root;
        let out = under_root(root, &spec.output, "output")?;
        if OutputKind::of(&out).is_none() {
            return Err(bad(format!("output {:?}: expected a .png or .exr file", spec.output)));
        }
        if spec.output.contains(char::is_whitespace) {
            return Err(bad(format!("output {:?}: white space in output names is not served", spec.output)));
        }
        if frames.len() > 1 && !FramePath::new(Path::new(&spec.output)).is_padded() {
            return Err(bad(format!("output {:?}: {} frames need a frame number in the name (e.g. shot.####.png)", spec.output, frames.len())));
        }
        if !spec.exposure.is_finite() || spec.exposure.abs() > 64.0 {
            return Err(bad(format!("exposure {}: expected a finite number of stops within +-64", spec.exposure)));
        }
        under_root(root, &spec.cache, "cache")?;
        let cache = FramePath::new(Path::new(&spec.cache));
        for &f in &frames {
            // Each frame's file exists, and resolves (symlinks too) under the root.
            resolve(root, &cache.frame(f).to_string_lossy()).map_err(|m| (ErrorCode::Path, format!("frame {f}: cache {m}")))?;
            if !cache.is_padded() {
                break;
            }
        }
        under_root(root, &spec.rig, "rig")?;
        let rig_path = resolve(root, &spec.rig).map_err(|m| (ErrorCode::Path, format!("rig {m}")))?;
        let text = std::fs::read_to_string(&rig_path).map_err(|e| bad(format!("rig {}: {e}", spec.rig)))?;
        let rig = AnimatedRig::parse(&text).map_err(|e| (ErrorCode::BadRig, format!("rig {}: {e}", spec.rig)))?;
        // Every frame's rig must read: a job refused now beats one failing at frame 90.
        let images = image_loader(root.clone());
        for &f in &frames {
            let source = format!("rig {} at frame {f}", spec.rig);
            relit_compute::light::rig::parse_rig(&rig.json_at(f as f64), &source, &|p: &Path| images(p))
                .map_err(|e| (ErrorCode::BadRig, e.to_string()))?;
            if !rig.is_animated() {
                break;
            }
        }
        // The rig travels with the job (a snapshot in its journal directory).
        let id = self.inner.journal.create(&spec, &text).map_err(|m| (ErrorCode::Internal, m))?;
        let info = pb::JobInfo { job: id, spec: Some(spec), state: pb::JobState::JobQueued as i32, frames_total: frames.len() as u32, ..Default::default() };
        let mut t = self.inner.table.lock().unwrap_or_else(|e| e.into_inner());
        t.jobs.insert(id, Job { info: info.clone(), cancel: Arc::new(AtomicBool::new(false)) });
        self.inner.wake.notify_all();
        drop(t);
        info!(job = id, frames = frames.len(), "job queued");
        let _ = self.inner.updates.send(info.clone());
        Ok(info)
    }

    /// Cancels a job: a queued one never starts, a running one stops after the frame in hand.
    /// Its finished frames stay.
    pub fn cancel(&self, id: u64) -> Result<(), Refusal> {
        let mut t = self.inner.table.lock().unwrap_or_else(|e| e.into_inner());
        let job = t.jobs.get_mut(&id).ok_or((ErrorCode::BadInput, format!("no job {id}")))?;
        if ended(job.info.state) {
            return Err((ErrorCode::BadInput, format!("job {id} has already ended ({:?})", pb::JobState::try_from(job.info.state).unwrap_or_default())));
        }
        job.cancel.store(true, Ordering::Relaxed);
        if job.info.state == pb::JobState::JobQueued as i32 {
            self.inner.journal.append(id, "cancelled").map_err(|m| (ErrorCode::Internal, m))?;
            job.info.state = pb::JobState::JobCancelled as i32;
            let _ = self.inner.updates.send(job.info.clone());
        }
        Ok(())
    }

    /// Every job, oldest first, with its outputs.
    pub fn list(&self) -> Vec<pb::JobInfo> {
        let t = self.inner.table.lock().unwrap_or_else(|e| e.into_inner());
        t.jobs.values().map(|j| j.info.clone()).collect()
    }

    pub fn get(&self, id: u64) -> Option<pb::JobInfo> {
        let t = self.inner.table.lock().unwrap_or_else(|e| e.into_inner());
        t.jobs.get(&id).map(|j| j.info.clone())
    }

    /// Every job's state after each change (frames, states).
    pub fn updates(&self) -> broadcast::Receiver<pb::JobInfo> {
        self.inner.updates.subscribe()
    }
}

impl Drop for Jobs {
    fn drop(&mut self) {
        self.inner.table.lock().unwrap_or_else(|e| e.into_inner()).stop = true;
        self.inner.wake.notify_all();
        if let Some(r) = self.runner.take() {
            let _ = r.join();
        }
    }
}

/// The runner: the oldest job that has not ended, until told to stop.
fn run(inner: &Inner, ctx: &Context) {
    loop {
        let next = {
            let mut t = inner.table.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if t.stop {
                    return;
                }
                let pick = t.jobs.iter().find(|(_, j)| !ended(j.info.state)).map(|(&id, j)| (id, j.cancel.clone()));
                if let Some(p) = pick {
                    break p;
                }
                t = inner.wake.wait(t).unwrap_or_else(|e| e.into_inner());
            }
        };
        let (id, cancel) = next;
        let end = match run_job(inner, ctx, id, &cancel) {
            Ok(Outcome::Ended(end)) => end,
            Ok(Outcome::Stopped) => {
                info!(job = id, "job interrupted by the server stopping; it resumes at the next start");
                return;
            }
            Err(m) => End::Failed(m),
        };
        // A finished job journaled and announced itself (`finish`); the others are done here.
        let ended = match &end {
            End::Finished => {
                info!(job = id, "job done");
                None
            }
            End::Cancelled => {
                info!(job = id, "job cancelled");
                Some((inner.journal.append(id, "cancelled"), pb::JobState::JobCancelled, String::new()))
            }
            End::Failed(m) => {
                warn!(job = id, error = %m, "job failed");
                Some((inner.journal.failed(id, m), pb::JobState::JobFailed, m.clone()))
            }
        };
        if let Some((written, state, error)) = ended {
            if let Err(e) = written {
                error!(job = id, error = %e, "job journal write failed; the job runs again at the next start");
            }
            update(inner, id, |info| {
                info.state = state as i32;
                info.error = error;
            });
        }
        // A stop asked for during the job: leave the rest to the next start (it resumes).
        if inner.table.lock().unwrap_or_else(|e| e.into_inner()).stop {
            return;
        }
    }
}

/// A job's finished frames as the protocol lists them.
fn outputs(done: &BTreeMap<i64, (String, bool)>) -> Vec<pb::JobFrame> {
    done.iter().map(|(&frame, (output, skipped))| pb::JobFrame { frame, output: output.clone(), skipped: *skipped }).collect()
}

/// Updates job `id`'s info and tells the watchers.
fn update(inner: &Inner, id: u64, f: impl FnOnce(&mut pb::JobInfo)) {
    let mut t = inner.table.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(j) = t.jobs.get_mut(&id) {
        f(&mut j.info);
        let _ = inner.updates.send(j.info.clone());
    }
}

fn stopping(inner: &Inner) -> bool {
    inner.table.lock().unwrap_or_else(|e| e.into_inner()).stop
}

/// How a run of a job ended: with the job (journaled), or with the server stopping under it
/// (nothing journaled: the next start resumes it).
enum Outcome {
    Ended(End),
    Stopped,
}

/// Renders what is left of job `id`. Each frame: the image goes to a temporary file beside the
/// output, `done` is journaled, then the file is renamed into place (journal.rs says why).
fn run_job(inner: &Inner, ctx: &Context, id: u64, cancel: &AtomicBool) -> Result<Outcome, String> {
    let j = &inner.journal;
    let record = j.load(id)?;
    let spec = record.spec.clone();
    let root = &inner.root;
    let frames = parse_frames(&spec.frames).map_err(|e| format!("frames {:?}: {e}", spec.frames))?;
    let out_rel = FramePath::new(Path::new(&spec.output));
    let out = FramePath::new(&root.join(&spec.output));
    let tag = format!("job{id}");
    j.append(id, "start")?;
    // Recovery: a frame journaled done whose rename did not happen gets it now; a temporary
    // file of a frame not journaled is dropped (the frame renders again).
    let mut done = record.done.clone();
    for &f in &frames {
        let final_path = out.frame(f);
        let tmp = temporary_name(&final_path, &tag).map_err(|e| e.to_string())?;
        if done.contains_key(&f) {
            if !final_path.exists() && tmp.exists() {
                std::fs::rename(&tmp, &final_path).map_err(|e| format!("frame {f}: finishing {}: {e}", final_path.display()))?;
            } else if !final_path.exists() {
                warn!(job = id, frame = f, "a finished frame's output is gone; rendering it again");
                done.remove(&f);
            }
        } else if tmp.exists() {
            let _ = std::fs::remove_file(&tmp);
        }
    }
    update(inner, id, |info| {
        info.state = pb::JobState::JobRunning as i32;
        info.frames_done = done.len() as u32;
        info.outputs = outputs(&done);
    });
    let mut todo = Vec::new();
    for &f in frames.iter().filter(|f| !done.contains_key(f)) {
        let rel = out_rel.frame(f).to_string_lossy().into_owned();
        if spec.skip_existing && out.frame(f).is_file() {
            j.done(id, f, &rel, true)?;
            update(inner, id, |info| {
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
    let rig = AnimatedRig::parse(&rig_text).map_err(|e| format!("rig {}: {e}", spec.rig))?;
    let kind = OutputKind::of(Path::new(&spec.output)).ok_or_else(|| format!("output {:?}: not .png or .exr", spec.output))?;
    let opts = OutputOptions { kind, exposure: spec.exposure as f32, light_aovs: false, half: true };
    let mut chunk = Chunk::new(ChunkSpec {
        cache: FramePath::new(&root.join(&spec.cache)),
        mapping: (!spec.mapping.is_empty()).then(|| spec.mapping.clone()),
        rig_name: format!("rig {}", spec.rig),
        rig,
        images: image_loader(root.clone()),
        shadows: !spec.no_shadows,
        shadow_geometry: None,
        shadow_root: Some(root.clone()),
        frames: todo.clone(),
        background: true,
    });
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
        let final_path = out.frame(f);
        if let Some(parent) = final_path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("frame {f}: {}: {e}", parent.display()))?;
            resolve(root, &parent.to_string_lossy()).map_err(|m| format!("frame {f}: output directory {m}"))?;
        }
        let tmp = temporary_name(&final_path, &tag).map_err(|e| e.to_string())?;
        chunk.render(ctx, f).map_err(|e| format!("frame {f}: {e}"))?;
        chunk.write(ctx, &tmp, &opts).map_err(|e| format!("frame {f}: {e}"))?;
        std::fs::File::open(&tmp).and_then(|file| file.sync_all()).map_err(|e| format!("frame {f}: {}: {e}", tmp.display()))?;
        let rel = out_rel.frame(f).to_string_lossy().into_owned();
        j.done(id, f, &rel, false)?;
        std::fs::rename(&tmp, &final_path).map_err(|e| format!("frame {f}: {}: {e}", final_path.display()))?;
        seconds += t.elapsed().as_secs_f64();
        update(inner, id, |info| {
            info.frames_done += 1;
            info.outputs.push(pb::JobFrame { frame: f, output: rel, skipped: false });
            info.seconds = seconds;
        });
    }
    finish(inner, id, seconds)
}

fn finish(inner: &Inner, id: u64, seconds: f64) -> Result<Outcome, String> {
    inner.journal.append(id, &format!("finished {seconds:.3}"))?;
    update(inner, id, |info| {
        info.state = pb::JobState::JobDone as i32;
        info.seconds = seconds;
    });
    Ok(Outcome::Ended(End::Finished))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_wait_while_edits_stream_but_not_forever() {
        let ms = Duration::from_millis;
        assert!(!should_yield(None, ms(0)), "no interactive session yet: no wait");
        assert!(should_yield(Some(ms(10)), ms(0)), "an edit 10 ms ago: wait");
        assert!(!should_yield(Some(ms(300)), ms(0)), "quiet for longer than QUIET: go");
        assert!(!should_yield(Some(ms(10)), MAX_YIELD), "waited the longest: go anyway");
    }

    #[test]
    fn activity_tells_the_time_since_the_last_interactive_request() {
        let a = Activity::default();
        assert_eq!(a.idle_for(), None);
        a.touch();
        std::thread::sleep(Duration::from_millis(30));
        let idle = a.idle_for().unwrap();
        // Millisecond clock: 30 ms of sleep reads as 29..=80 ms (a busy machine oversleeps).
        assert!(idle >= Duration::from_millis(29) && idle < Duration::from_millis(80), "{idle:?}");
        // A request being served counts as no idle time at all, however long it takes.
        let busy = a.begin();
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(a.idle_for(), Some(Duration::ZERO));
        drop(busy);
        assert!(a.idle_for().unwrap() < Duration::from_millis(5));
    }
}
