//! Render-farm jobs run by the service: preview sequences rendered in the background, one job
//! at a time in submission order, journaled on disk ([`journal`]) so that a server killed in
//! the middle of a job resumes it after a restart without redoing or losing a finished frame.
//!
//! Jobs yield to interactive sessions: before each frame the runner waits while edits stream
//! (an interactive request in flight, or one answered in the last [`QUIET`]), for at most
//! [`MAX_YIELD`], so a lighting TD dragging a light keeps the machine, and the job still moves
//! on during a long drag. A job frame already rendering when an edit arrives finishes first
//! (the edit's frame waits for it: one job frame at most).
//!
//! Many clients share the queue: a job belongs to the identity that submitted it (only it or
//! an admin may cancel it: [`Principal`]); its outputs never write over a file that a session
//! or a job reads, nor over an existing file no job wrote unless its spec says `overwrite`
//! (`outputs`); its paths resolve under the root before anything is created (`crate::sandbox`).
//! `jobs` knows nothing of the service: the service hands it who asks ([`Principal`]) and
//! fills the registry of files in use ([`Jobs::files_in_use`]).
//!
//! With a [`SlurmFarm`] (`relit serve --farm slurm`) jobs are not rendered here: each is sent
//! to Slurm as an array job once checked, and a follower thread reports its tasks' progress
//! (`farm`).
pub mod error;
mod farm;
pub mod journal;
mod outputs;
mod recover;
mod runner;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use relit_compute::Context;
use relit_proto::pb;
use tokio::sync::broadcast;
use tracing::{error, info};

pub use self::error::JobError;
use self::error::Result;
pub use self::farm::SlurmFarm;
use self::journal::{End, Journal, Record};
use self::outputs::{Rules, Written};
use crate::images::loader_under as image_loader;
use crate::in_use::{FilesInUse, Hold};
use crate::numbers::readable;
use crate::output::OutputKind;
use crate::sandbox::{self, resolve};
use crate::sequence::animate::AnimatedRig;
use crate::sequence::frames::parse_frames;
use crate::sequence::padding::FramePath;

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

/// Who submits or cancels a job (the service's client identity). A job records its owner's
/// name; `may_manage` says whether this principal may act on a job of `owner`.
pub trait Principal {
    fn name(&self) -> &str;
    fn may_manage(&self, owner: &str) -> bool;
}

struct Job {
    info: pb::JobInfo,
    cancel: Arc<AtomicBool>,
    /// The files it reads, in use until it ends.
    reading: Option<Hold>,
}

struct Table {
    jobs: BTreeMap<u64, Job>,
    stop: bool,
    /// What jobs wrote (this run and every journaled one).
    written: Written,
}

struct Inner {
    root: PathBuf,
    journal: Journal,
    /// The journal's directory, canonical (outputs may not go there).
    jobs_dir: PathBuf,
    table: Mutex<Table>,
    wake: Condvar,
    updates: broadcast::Sender<pb::JobInfo>,
    activity: Arc<Activity>,
    in_use: Arc<FilesInUse>,
    /// One submission at a time from the check of its outputs to its inputs' registration,
    /// so two jobs submitted at once cannot each write what the other reads.
    submitting: Mutex<()>,
    /// Jobs go to Slurm, not to the runner thread.
    farm: Option<SlurmFarm>,
}

impl Inner {
    fn table(&self) -> std::sync::MutexGuard<'_, Table> {
        self.table.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Updates job `id`'s info and tells the watchers (the runner's and the Slurm follower's).
    fn update(&self, id: u64, f: impl FnOnce(&mut pb::JobInfo)) {
        let mut t = self.table();
        if let Some(j) = t.jobs.get_mut(&id) {
            f(&mut j.info);
            let _ = self.updates.send(j.info.clone());
        }
    }
}

/// The job queue and its runner thread. Dropping it stops the runner after the frame in hand.
pub struct Jobs {
    inner: Arc<Inner>,
    runner: Option<JoinHandle<()>>,
}

/// Whether a job in `state` has ended (done, failed or cancelled).
pub fn ended(state: i32) -> bool {
    matches!(pb::JobState::try_from(state), Ok(pb::JobState::JobDone | pb::JobState::JobFailed | pb::JobState::JobCancelled))
}

fn state_name(state: i32) -> String {
    pb::JobState::try_from(state).map_or_else(|_| format!("state {state}"), |s| format!("{s:?}"))
}

/// `rel` under `root` (it need not exist yet), or a PATH refusal.
fn under_root(root: &Path, rel: &str, what: &str) -> Result<PathBuf> {
    sandbox::under_root(root, rel, what).map_err(JobError::Path)
}

/// The files a job reads that its spec names: each frame's cache and the rig (canonical, those
/// that exist). Its rig's images are found by reading the rig ([`Jobs::submit`]).
fn named_inputs(root: &Path, spec: &pb::JobSpec, frames: &[i64]) -> HashMap<PathBuf, &'static str> {
    let mut reads = HashMap::new();
    let cache = FramePath::new(Path::new(&spec.cache));
    for &f in frames {
        if let Ok(p) = resolve(root, &cache.frame(f).to_string_lossy()) {
            reads.insert(p, "cache");
        }
        if !cache.is_padded() {
            break;
        }
    }
    if let Ok(p) = resolve(root, &spec.rig) {
        reads.insert(p, "rig");
    }
    reads
}

/// Registers job `id`'s inputs as in use, until the returned hold is dropped.
fn hold_inputs(in_use: &FilesInUse, id: u64, reads: &HashMap<PathBuf, &'static str>) -> Hold {
    in_use.hold(reads.iter().map(|(p, what)| (p.as_path(), *what)), &format!("job {id}"))
}

/// A resumed job's inputs: as journaled at submission, or (journals from before that was
/// recorded) what its spec names.
fn journaled_inputs(root: &Path, r: &Record) -> HashMap<PathBuf, &'static str> {
    if r.reads.is_empty() {
        let frames = parse_frames(&r.spec.frames).unwrap_or_default();
        return named_inputs(root, &r.spec, &frames);
    }
    r.reads.iter().map(|rel| (root.join(rel), "input")).collect()
}

impl Jobs {
    /// Opens the journal in `dir`, finishes or removes the temporary files a killed server
    /// left beside outputs (`recover`), takes up every job that had not ended (a server killed
    /// mid-job resumes it) and starts the runner; with `farm`, the follower of the jobs sent
    /// to Slurm instead (a job sent before the restart is followed, not sent again).
    pub fn start(ctx: Arc<Context>, root: PathBuf, dir: &Path, activity: Arc<Activity>, farm: Option<SlurmFarm>) -> Result<Jobs> {
        let journal = Journal::open(dir)?;
        let jobs_dir = dir.canonicalize().map_err(|e| JobError::io(dir, e))?;
        let mut records = Vec::new();
        for id in journal.ids()? {
            match journal.repair(id).and_then(|_| journal.load(id)) {
                Ok(r) => records.push(r),
                Err(e) => error!(job = id, error = %e, "job journal unreadable; job skipped"),
            }
        }
        let done = outputs::written_by(&root, &records);
        let t = Instant::now();
        let swept = recover::sweep(&root, &jobs_dir, &done);
        if swept != recover::Swept::default() {
            info!(
                finished = swept.finished,
                removed = swept.removed,
                seconds = t.elapsed().as_secs_f64(),
                "temporary files of interrupted jobs recovered"
            );
        }
        let mut written = Written::default();
        for p in done.into_values().flatten() {
            written.insert(p);
        }
        let in_use = Arc::new(FilesInUse::default());
        let mut jobs = BTreeMap::new();
        for r in records {
            let total = parse_frames(&r.spec.frames).map_or(0, |f| f.len() as u32);
            let state = match &r.end {
                None => pb::JobState::JobQueued,
                Some(End::Finished) => pb::JobState::JobDone,
                Some(End::Cancelled) => pb::JobState::JobCancelled,
                Some(End::Failed(_)) => pb::JobState::JobFailed,
            };
            let reading = r.end.is_none().then(|| hold_inputs(&in_use, r.id, &journaled_inputs(&root, &r)));
            let slurm_job = r.slurm.clone().unwrap_or_default();
            let error = match &r.end {
                Some(End::Failed(m)) => m.clone(),
                // Not run here, and not followed: say where it is.
                None if farm.is_none() && !slurm_job.is_empty() => format!(
                    "sent to Slurm as job {slurm_job}: a server started with --farm slurm follows it (relit farm status \
                     {slurm_job} --farm-dir DIR tells its tasks; DIR is by default {})",
                    dir.join("slurm").display()
                ),
                _ => String::new(),
            };
            let info = pb::JobInfo {
                job: r.id,
                state: state as i32,
                frames_total: total,
                frames_done: r.done.len() as u32,
                outputs: runner::outputs(&r.done),
                error,
                seconds: r.seconds,
                owner: r.owner,
                spec: Some(r.spec),
                slurm_job,
                tasks: Vec::new(),
            };
            jobs.insert(r.id, Job { info, cancel: Arc::new(AtomicBool::new(false)), reading });
        }
        let resumed = jobs.values().filter(|j| !ended(j.info.state)).count();
        if resumed > 0 {
            info!(jobs = resumed, dir = %dir.display(), "jobs taken up from the journal");
        }
        let (updates, _) = broadcast::channel(256);
        let table = Mutex::new(Table { jobs, stop: false, written });
        let inner = Arc::new(Inner {
            root,
            journal,
            jobs_dir,
            table,
            wake: Condvar::new(),
            updates,
            activity,
            in_use,
            submitting: Mutex::new(()),
            farm,
        });
        let i = inner.clone();
        let runner = std::thread::Builder::new()
            .name("relit-jobs".into())
            .spawn(move || match &i.farm {
                Some(f) => farm::follow(&i, f),
                None => runner::run(&i, &ctx),
            })
            .map_err(|e| JobError::Io { what: "the job runner thread".into(), source: e })?;
        Ok(Jobs { inner, runner: Some(runner) })
    }

    /// The registry of files being read, which no job output may replace. The service adds
    /// what its sessions read (`FilesInUse::add`); jobs add their own inputs.
    pub fn files_in_use(&self) -> &Arc<FilesInUse> {
        &self.inner.in_use
    }

    /// Checks a job and queues it as `by`'s: the frames parse, every path stays under the root
    /// (symlinks included), each frame's cache exists, the rig reads at every frame (it is
    /// snapshotted: later edits to the file do not change the job), and no frame's output is a
    /// file the job may not write (`outputs`).
    pub fn submit(&self, spec: pb::JobSpec, by: &dyn Principal) -> Result<pb::JobInfo> {
        let bad = JobError::BadSpec;
        let frames = parse_frames(&spec.frames).map_err(|e| bad(format!("frames {:?}: {e}", spec.frames)))?;
        let root = &self.inner.root;
        let out = under_root(root, &spec.output, "output")?;
        if OutputKind::of(&out).is_none() {
            return Err(bad(format!("output {:?}: expected a .png or .exr file", spec.output)));
        }
        if spec.output.contains(char::is_whitespace) {
            return Err(bad(format!("output {:?}: white space in output names is not served", spec.output)));
        }
        let out_pattern = FramePath::new(Path::new(&spec.output));
        if frames.len() > 1 && !out_pattern.is_padded() {
            return Err(bad(format!(
                "output {:?}: {} frames need a frame number in the name (e.g. shot.####.png)",
                spec.output,
                frames.len()
            )));
        }
        if !spec.exposure.is_finite() || spec.exposure.abs() > 64.0 {
            return Err(bad(format!("exposure {}: expected a finite number of stops within +-64", readable(spec.exposure))));
        }
        // The output's existing folders resolve under the root (a symlink that leads out is
        // refused here, before anything is created).
        sandbox::output_path(root, &spec.output, "output").map_err(JobError::Path)?;
        let mapping = sandbox::mapping(root, &spec.mapping).map_err(JobError::Path)?;
        under_root(root, &spec.cache, "cache")?;
        let cache = FramePath::new(Path::new(&spec.cache));
        for &f in &frames {
            // Each frame's file exists, and resolves (symlinks too) under the root.
            resolve(root, &cache.frame(f).to_string_lossy()).map_err(|m| JobError::Path(format!("frame {f}: cache {m}")))?;
            if !cache.is_padded() {
                break;
            }
        }
        under_root(root, &spec.rig, "rig")?;
        let rig_path = resolve(root, &spec.rig).map_err(|m| JobError::Path(format!("rig {m}")))?;
        let text = std::fs::read_to_string(&rig_path).map_err(|e| bad(format!("rig {}: {e}", spec.rig)))?;
        let rig = AnimatedRig::parse(&text).map_err(|e| JobError::Rig(format!("rig {}: {e}", spec.rig)))?;
        // Every frame's rig must read: a job refused now beats one failing at frame 90. The
        // images it loads are inputs too.
        let load = Recorded { root, files: image_loader(root.clone()), loaded: Mutex::new(BTreeSet::new()) };
        for &f in &frames {
            let source = format!("rig {} at frame {f}", spec.rig);
            relit_compute::light::rig::parse_rig(&rig.json_at(f as f64), &source, &load).map_err(|e| JobError::Rig(e.to_string()))?;
            if !rig.is_animated() {
                break;
            }
        }
        let mut reads = named_inputs(root, &spec, &frames);
        for (file, what) in load.loaded.into_inner().unwrap_or_else(|e| e.into_inner()) {
            reads.entry(file).or_insert(what);
        }
        if let Some(m) = mapping.filter(|m| Path::new(m).is_absolute()) {
            reads.insert(PathBuf::from(m), "mapping");
        }

        let _one = self.inner.submitting.lock().unwrap_or_else(|e| e.into_inner());
        {
            let t = self.inner.table();
            let rules = Rules {
                root,
                jobs_dir: &self.inner.jobs_dir,
                in_use: &self.inner.in_use,
                written: &t.written,
                own: &reads,
                overwrite: spec.overwrite,
                skip_existing: spec.skip_existing,
            };
            for &f in &frames {
                rules.check(&out_pattern.frame(f).to_string_lossy(), (frames.len() > 1).then_some(f))?;
                if !out_pattern.is_padded() {
                    break;
                }
            }
        }
        // The rig travels with the job (a snapshot in its journal directory).
        let mut journaled: Vec<String> =
            reads.keys().filter_map(|p| Some(p.strip_prefix(root).ok()?.to_string_lossy().into_owned())).collect();
        journaled.sort_unstable();
        let id = self.inner.journal.create(&spec, by.name(), &text, &journaled)?;
        let reading = hold_inputs(&self.inner.in_use, id, &reads);
        let mut info = pb::JobInfo {
            job: id,
            spec: Some(spec),
            state: pb::JobState::JobQueued as i32,
            frames_total: frames.len() as u32,
            owner: by.name().to_string(),
            ..Default::default()
        };
        if let Some(farm) = &self.inner.farm {
            // Slurm refusing it (a bad partition, GPUs it has not) refuses the submission: the
            // job's directory goes, no client knows of it.
            let spec = info.spec.clone().unwrap_or_default();
            match farm::send(&self.inner, farm, id, &spec) {
                Ok(job) => info.slurm_job = job,
                Err(e) => {
                    drop(reading);
                    if let Err(d) = self.inner.journal.discard(id) {
                        error!(job = id, error = %d, "a job Slurm refused is left in the journal");
                    }
                    return Err(e);
                }
            }
            let done = self.inner.journal.load(id)?.done;
            info.outputs = runner::outputs(&done);
            info.frames_done = done.len() as u32;
        }
        let mut t = self.inner.table();
        t.jobs.insert(id, Job { info: info.clone(), cancel: Arc::new(AtomicBool::new(false)), reading: Some(reading) });
        self.inner.wake.notify_all();
        drop(t);
        info!(job = id, owner = by.name(), frames = frames.len(), "job queued");
        let _ = self.inner.updates.send(info.clone());
        Ok(info)
    }

    /// Cancels a job, if `by` may (its owner or an admin): a queued one never starts, a running
    /// one stops after the frame in hand (a Slurm job's tasks are scancelled). Its finished
    /// frames stay.
    pub fn cancel(&self, id: u64, by: &dyn Principal) -> Result<()> {
        let mut t = self.inner.table();
        let job = t.jobs.get_mut(&id).ok_or(JobError::NoJob(id))?;
        if !by.may_manage(&job.info.owner) {
            return Err(JobError::NotOwner { job: id, owner: job.info.owner.clone(), by: by.name().to_string() });
        }
        if ended(job.info.state) {
            return Err(JobError::Ended { job: id, state: state_name(job.info.state) });
        }
        if self.inner.farm.is_none() && !job.info.slurm_job.is_empty() {
            return Err(JobError::Farm(format!(
                "job {id} was sent to Slurm as job {}: cancel it through a server started with --farm slurm, or with relit farm cancel {}",
                job.info.slurm_job, job.info.slurm_job
            )));
        }
        job.cancel.store(true, Ordering::Relaxed);
        if let Some(farm) = self.inner.farm.as_ref().filter(|_| !job.info.slurm_job.is_empty()) {
            // Slurm stops its tasks; finished frames stay (their outputs are atomic).
            farm::cancel(farm, &job.info.slurm_job)?;
            self.inner.journal.append(id, "cancelled")?;
            job.info.state = pb::JobState::JobCancelled as i32;
            job.reading = None;
            let _ = self.inner.updates.send(job.info.clone());
        } else if job.info.state == pb::JobState::JobQueued as i32 && job.info.slurm_job.is_empty() {
            self.inner.journal.append(id, "cancelled")?;
            job.info.state = pb::JobState::JobCancelled as i32;
            job.reading = None;
            let _ = self.inner.updates.send(job.info.clone());
        }
        info!(job = id, by = by.name(), "job cancel asked");
        Ok(())
    }

    /// Every job, oldest first, with its outputs.
    pub fn list(&self) -> Vec<pb::JobInfo> {
        self.inner.table().jobs.values().map(|j| j.info.clone()).collect()
    }

    pub fn get(&self, id: u64) -> Option<pb::JobInfo> {
        self.inner.table().jobs.get(&id).map(|j| j.info.clone())
    }

    /// Every job's state after each change (frames, states).
    pub fn updates(&self) -> broadcast::Receiver<pb::JobInfo> {
        self.inner.updates.subscribe()
    }
}

impl Drop for Jobs {
    fn drop(&mut self) {
        self.inner.table().stop = true;
        self.inner.wake.notify_all();
        if let Some(r) = self.runner.take() {
            let _ = r.join();
        }
    }
}

/// The rig's files under the root, each loaded file recorded (a job's inputs).
struct Recorded<'a> {
    root: &'a Path,
    files: crate::sequence::chunk::ImageLoader,
    loaded: Mutex<BTreeSet<(PathBuf, &'static str)>>,
}

impl Recorded<'_> {
    fn record(&self, p: &Path, what: &'static str) {
        if let Ok(c) = resolve(self.root, &p.to_string_lossy()) {
            self.loaded.lock().unwrap_or_else(|e| e.into_inner()).insert((c, what));
        }
    }
}

impl relit_compute::light::rig::Assets for Recorded<'_> {
    fn image(&self, p: &Path) -> std::result::Result<relit_compute::light::model::Image, String> {
        self.record(p, "rig's image");
        self.files.image(p)
    }

    fn shader(&self, p: &Path) -> std::result::Result<std::sync::Arc<relit_compute::shader::ShaderKernel>, String> {
        self.record(p, "rig's light shader");
        self.files.shader(p)
    }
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
