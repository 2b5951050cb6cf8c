//! The on-disk record of render jobs, one directory per job under the jobs directory:
//!
//! ```text
//! jobs/000007/spec.json   the JobSpec, its owner and the files it reads, written once at submission
//! jobs/000007/rig.json    the rig as it was at submission (later edits do not change the job)
//! jobs/000007/journal     one event per line, appended and synced as it happens
//! ```
//!
//! Journal lines: `start`, `done FRAME OUTPUT`, `skipped FRAME OUTPUT`, `cancelled`,
//! `failed MESSAGE` (JSON string), `finished SECONDS`, and `slurm JOBID` (`--farm slurm`: the
//! job was sent to Slurm as that array job; a restarted server follows it, never sends it
//! again). A line is only trusted whole: a crash
//! in the middle of an append leaves a last line without its newline, which is ignored.
//!
//! A frame is committed in three steps (see `runner.rs`): its image is written to a temporary
//! file beside the output, `done` is journaled, then the file is renamed into place. So after
//! any crash a frame is either not done (its temporary file, if any, is deleted and it renders
//! again) or done (its temporary file, if still there, is renamed over the output on recovery:
//! `recover.rs`): every frame is written exactly once, and no finished frame is redone or lost.
//! The `done` lines of every job are also the record of what jobs wrote (an output may replace
//! such a file without `overwrite`).
//!
//! A job is created under a staging name of its own, then renamed to the next free id while
//! the journal's allocation lock is held; a rename that finds the id taken (another server on
//! the same directory) tries the next one. So concurrent submissions never share a directory.
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use relit_proto::pb;

use super::error::{JobError, Result};

/// The owner of a job journaled before jobs had owners: the one identity of a server without
/// tokens (those jobs were submitted when the service had one trusted client).
pub const UNKNOWN_OWNER: &str = "local";

/// What the journal says of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub id: u64,
    pub spec: pb::JobSpec,
    /// The identity that submitted it.
    pub owner: String,
    /// The files it reads (caches, rig, the rig's images, a mapping), relative to the root,
    /// as they resolved at submission.
    pub reads: Vec<String>,
    /// Finished frames: frame -> (output relative to the root, skipped).
    pub done: BTreeMap<i64, (String, bool)>,
    pub end: Option<End>,
    /// Rendering time of the finished run, if it finished.
    pub seconds: f64,
    /// The Slurm array job it was sent as (`--farm slurm`).
    pub slurm: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum End {
    Finished,
    Cancelled,
    Failed(String),
}

pub struct Journal {
    dir: PathBuf,
    /// Held from choosing an id to the rename that takes it.
    allocating: Mutex<()>,
}

/// Staging directories of this process are told apart by this counter.
static STAGING: AtomicU64 = AtomicU64::new(0);

/// The prefix of staging directories (`.new-PID-N`), which never parse as job ids.
const STAGING_PREFIX: &str = ".new-";

fn spec_json(s: &pb::JobSpec, owner: &str, reads: &[String]) -> String {
    serde_json::json!({
        "frames": s.frames, "cache": s.cache, "rig": s.rig, "output": s.output,
        "exposure": s.exposure, "no_shadows": s.no_shadows, "skip_existing": s.skip_existing,
        "name": s.name, "mapping": s.mapping, "overwrite": s.overwrite,
        "owner": owner, "reads": reads,
    })
    .to_string()
}

fn spec_of(text: &str, what: &str) -> Result<(pb::JobSpec, String, Vec<String>)> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| JobError::Journal(format!("{what}: {e}")))?;
    let text =
        |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string).ok_or_else(|| JobError::Journal(format!("{what}: no \"{k}\"")));
    let flag = |k: &str| v.get(k).and_then(|x| x.as_bool()).unwrap_or(false);
    let spec = pb::JobSpec {
        frames: text("frames")?,
        cache: text("cache")?,
        rig: text("rig")?,
        output: text("output")?,
        exposure: v.get("exposure").and_then(|x| x.as_f64()).unwrap_or(0.0),
        no_shadows: flag("no_shadows"),
        skip_existing: flag("skip_existing"),
        name: text("name").unwrap_or_default(),
        mapping: text("mapping").unwrap_or_default(),
        overwrite: flag("overwrite"),
    };
    let owner = text("owner").unwrap_or_else(|_| UNKNOWN_OWNER.to_string());
    let reads = v
        .get("reads")
        .and_then(|r| r.as_array())
        .map(|a| a.iter().filter_map(|x| x.as_str().map(str::to_string)).collect())
        .unwrap_or_default();
    Ok((spec, owner, reads))
}

/// Writes `text` to a new file `path` and syncs it.
fn write_synced(path: &Path, text: &str) -> Result<()> {
    let io = |e| JobError::io(path, e);
    let mut f = File::create(path).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)
}

impl Journal {
    /// The journal in `dir` (created if missing). Staging directories left by a crash in the
    /// middle of a submission (never answered, so no client knows of them) are removed.
    pub fn open(dir: &Path) -> Result<Journal> {
        std::fs::create_dir_all(dir).map_err(|e| JobError::io(dir, e))?;
        for e in std::fs::read_dir(dir).map_err(|e| JobError::io(dir, e))?.flatten() {
            if e.file_name().to_string_lossy().starts_with(STAGING_PREFIX) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        Ok(Journal { dir: dir.to_path_buf(), allocating: Mutex::new(()) })
    }

    /// The journal's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn job_dir(&self, id: u64) -> PathBuf {
        self.dir.join(format!("{id:06}"))
    }

    /// Records a new job of `owner` that reads `reads`; returns its id (one more than any job
    /// on disk). Safe to call from many threads at once: each gets its own id and directory.
    pub fn create(&self, spec: &pb::JobSpec, owner: &str, rig: &str, reads: &[String]) -> Result<u64> {
        // Written whole under a name no other submission uses, then renamed: a job directory
        // always has its spec, and never another job's.
        let staging = self.dir.join(format!("{STAGING_PREFIX}{}-{}", std::process::id(), STAGING.fetch_add(1, Ordering::Relaxed)));
        let staged = (|| {
            std::fs::create_dir(&staging).map_err(|e| JobError::io(&staging, e))?;
            write_synced(&staging.join("spec.json"), &spec_json(spec, owner, reads))?;
            write_synced(&staging.join("rig.json"), rig)?;
            write_synced(&staging.join("journal"), "")
        })();
        if let Err(e) = staged {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
        let _lock = self.allocating.lock().unwrap_or_else(|e| e.into_inner());
        let mut id = self.ids()?.last().map_or(1, |l| l + 1);
        loop {
            match std::fs::rename(&staging, self.job_dir(id)) {
                Ok(()) => break,
                // Taken by another process on this directory since it was listed.
                Err(e) if matches!(e.kind(), ErrorKind::AlreadyExists | ErrorKind::DirectoryNotEmpty) => id += 1,
                Err(e) => {
                    let _ = std::fs::remove_dir_all(&staging);
                    return Err(JobError::io(&self.job_dir(id), e));
                }
            }
        }
        sync_dir(&self.dir);
        Ok(id)
    }

    /// The file of job `id`'s rig snapshot (what its Slurm tasks read).
    pub fn rig_path(&self, id: u64) -> PathBuf {
        self.job_dir(id).join("rig.json")
    }

    /// The rig job `id` renders (its snapshot).
    pub fn rig_text(&self, id: u64) -> Result<String> {
        let path = self.job_dir(id).join("rig.json");
        std::fs::read_to_string(&path).map_err(|e| JobError::io(&path, e))
    }

    /// Every job id on disk, ascending.
    pub fn ids(&self) -> Result<Vec<u64>> {
        let mut ids: Vec<u64> = std::fs::read_dir(&self.dir)
            .map_err(|e| JobError::io(&self.dir, e))?
            .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
            .collect();
        ids.sort_unstable();
        Ok(ids)
    }

    /// Appends one event to job `id`'s journal and syncs it to disk.
    pub fn append(&self, id: u64, line: &str) -> Result<()> {
        debug_assert!(!line.contains('\n'));
        let path = self.job_dir(id).join("journal");
        let io = |e| JobError::io(&path, e);
        let mut f = OpenOptions::new().append(true).open(&path).map_err(io)?;
        let before = f.metadata().map_err(io)?.len();
        let written = f.write_all(format!("{line}\n").as_bytes()).and_then(|_| f.sync_data());
        if let Err(e) = written {
            // A part of the line may be on disk: cut it, so the next append starts a line.
            let _ = f.set_len(before);
            return Err(io(e));
        }
        Ok(())
    }

    /// Drops a last line cut by a crash (one without its newline), so appends after a restart
    /// cannot run into it. Run once per job before its journal is appended to again.
    pub fn repair(&self, id: u64) -> Result<()> {
        let path = self.job_dir(id).join("journal");
        let io = |e| JobError::io(&path, e);
        let text = std::fs::read(&path).map_err(io)?;
        if text.last().is_some_and(|&b| b != b'\n') {
            let keep = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            OpenOptions::new().write(true).open(&path).and_then(|f| f.set_len(keep as u64)).map_err(io)?;
        }
        Ok(())
    }

    pub fn done(&self, id: u64, frame: i64, output: &str, skipped: bool) -> Result<()> {
        if output.contains(char::is_whitespace) {
            // Outputs are checked at submission; a space would make the line ambiguous.
            return Err(JobError::Journal(format!("job {id}: output {output:?} contains white space")));
        }
        self.append(id, &format!("{} {frame} {output}", if skipped { "skipped" } else { "done" }))
    }

    /// Job `id` was sent to Slurm as `job`.
    pub fn slurm(&self, id: u64, job: &str) -> Result<()> {
        if job.is_empty() || job.contains(char::is_whitespace) {
            return Err(JobError::Journal(format!("job {id}: Slurm job id {job:?}")));
        }
        self.append(id, &format!("slurm {job}"))
    }

    /// Removes job `id` whole: a submission refused after its directory was made (Slurm said
    /// no), which no client was told of.
    pub fn discard(&self, id: u64) -> Result<()> {
        let dir = self.job_dir(id);
        std::fs::remove_dir_all(&dir).map_err(|e| JobError::io(&dir, e))?;
        sync_dir(&self.dir);
        Ok(())
    }

    pub fn failed(&self, id: u64, message: &str) -> Result<()> {
        self.append(id, &format!("failed {}", serde_json::Value::String(message.into())))
    }

    /// Reads job `id` back.
    pub fn load(&self, id: u64) -> Result<Record> {
        let dir = self.job_dir(id);
        let spec_path = dir.join("spec.json");
        let text = std::fs::read_to_string(&spec_path).map_err(|e| JobError::io(&spec_path, e))?;
        let (spec, owner, reads) = spec_of(&text, &spec_path.display().to_string())?;
        let journal = std::fs::read_to_string(dir.join("journal")).unwrap_or_default();
        let mut r = Record { id, spec, owner, reads, done: BTreeMap::new(), end: None, seconds: 0.0, slurm: None };
        // Only whole lines: the last one without a newline was cut by a crash.
        let whole = journal.rfind('\n').map_or("", |i| &journal[..i]);
        for line in whole.lines() {
            let (word, rest) = line.split_once(' ').unwrap_or((line, ""));
            match word {
                "done" | "skipped" => {
                    if let Some((f, out)) = rest.split_once(' ') {
                        if let Ok(f) = f.parse() {
                            r.done.insert(f, (out.to_string(), word == "skipped"));
                        }
                    }
                }
                "start" => r.end = None,
                "slurm" if !rest.is_empty() => r.slurm = Some(rest.to_string()),
                "cancelled" => r.end = Some(End::Cancelled),
                "failed" => r.end = Some(End::Failed(serde_json::from_str(rest).unwrap_or_else(|_| rest.to_string()))),
                "finished" => {
                    r.end = Some(End::Finished);
                    r.seconds = rest.parse().unwrap_or(0.0);
                }
                _ => {} // a newer server's event: ignored, never fatal
            }
        }
        Ok(r)
    }
}

/// Makes a rename in `dir` durable (best effort: not every file system can sync a directory).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> pb::JobSpec {
        pb::JobSpec {
            frames: "1-3".into(),
            cache: "shot.####.exr".into(),
            rig: "rig.json".into(),
            output: "out/shot.####.png".into(),
            exposure: 0.5,
            name: "preview".into(),
            ..Default::default()
        }
    }

    const RIG: &str = r#"{"relit_rig": 1, "lights": []}"#;

    fn temp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("relit-journal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn jobs_round_trip_and_ids_grow() {
        let dir = temp("roundtrip");
        let j = Journal::open(&dir).unwrap();
        let a = j.create(&spec(), "alice", RIG, &["shot.0001.exr".into(), "rig.json".into()]).unwrap();
        let b = j.create(&spec(), "alice", RIG, &[]).unwrap();
        assert_eq!((a, b), (1, 2));
        j.append(a, "start").unwrap();
        j.done(a, 1, "out/shot.0001.png", false).unwrap();
        j.done(a, 2, "out/shot.0002.png", true).unwrap();
        j.append(a, "finished 1.5").unwrap();
        j.failed(b, "frame 3: shot.0003.exr: no such file\nsecond line").unwrap();
        j.slurm(b, "4711").unwrap();
        let ra = j.load(a).unwrap();
        assert_eq!(ra.spec, spec());
        assert_eq!((ra.owner.as_str(), ra.reads.as_slice()), ("alice", ["shot.0001.exr".to_string(), "rig.json".to_string()].as_slice()));
        assert_eq!(j.rig_text(a).unwrap(), RIG);
        assert_eq!(ra.done.get(&2), Some(&("out/shot.0002.png".to_string(), true)));
        assert_eq!((ra.end.clone(), ra.seconds), (Some(End::Finished), 1.5));
        assert_eq!(j.load(b).unwrap().end, Some(End::Failed("frame 3: shot.0003.exr: no such file\nsecond line".into())));
        assert_eq!((ra.slurm, j.load(b).unwrap().slurm.as_deref()), (None, Some("4711")));
        assert!(j.slurm(b, "47 11").is_err());
        // A new journal over the same directory continues the numbering; a discarded job's
        // directory is gone.
        assert_eq!(Journal::open(&dir).unwrap().create(&spec(), "alice", RIG, &[]).unwrap(), 3);
        j.discard(3).unwrap();
        assert_eq!(j.ids().unwrap(), vec![1, 2]);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_line_cut_by_a_crash_is_ignored_and_unknown_events_are_skipped() {
        let dir = temp("torn");
        let j = Journal::open(&dir).unwrap();
        let id = j.create(&spec(), "alice", RIG, &[]).unwrap();
        j.done(id, 1, "a.png", false).unwrap();
        j.append(id, "rested 4").unwrap();
        let path = dir.join(format!("{id:06}")).join("journal");
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"done 2 b.pn").unwrap(); // no newline: the crash came mid-append
        let r = j.load(id).unwrap();
        assert_eq!(r.done.keys().copied().collect::<Vec<_>>(), vec![1]);
        assert_eq!(r.end, None);
        // The next start repairs the journal: the cut line is dropped, not run into.
        j.repair(id).unwrap();
        j.done(id, 2, "b.png", false).unwrap();
        let r = j.load(id).unwrap();
        assert_eq!(r.done.get(&2), Some(&("b.png".to_string(), false)));
        assert_eq!(r.done.len(), 2);
        assert!(j.done(id, 3, "with space.png", false).unwrap_err().to_string().contains("white space"));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn concurrent_submissions_get_their_own_ids_and_directories() {
        let dir = temp("concurrent");
        let j = Journal::open(&dir).unwrap();
        // 16 threads on two cores: enough that allocations overlap (8 clients lost 7 jobs).
        let ids: Vec<(u64, usize)> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..16)
                .map(|i| {
                    let j = &j;
                    s.spawn(move || {
                        let spec = pb::JobSpec { name: format!("client {i}"), ..spec() };
                        (
                            j.create(&spec, &format!("user{i}"), &format!("{{\"relit_rig\": 1, \"lights\": [], \"n\": {i}}}"), &[])
                                .unwrap(),
                            i,
                        )
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let mut seen: Vec<u64> = ids.iter().map(|(id, _)| *id).collect();
        seen.sort_unstable();
        assert_eq!(seen, (1..=16).collect::<Vec<_>>());
        for (id, i) in ids {
            let r = j.load(id).unwrap();
            assert_eq!((r.spec.name, r.owner), (format!("client {i}"), format!("user{i}")), "job {id}");
            assert!(j.rig_text(id).unwrap().contains(&format!("\"n\": {i}}}")), "job {id}: another client's rig");
        }
        // No staging directory is left behind.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 16);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_spec_from_before_owners_belongs_to_local() {
        let dir = temp("old");
        let j = Journal::open(&dir).unwrap();
        std::fs::create_dir_all(dir.join("000004")).unwrap();
        std::fs::write(dir.join("000004/spec.json"), r#"{"frames": "1", "cache": "a.exr", "rig": "r.json", "output": "o.png"}"#).unwrap();
        std::fs::create_dir_all(dir.join(".new-1-0")).unwrap();
        let r = j.load(4).unwrap();
        assert_eq!((r.owner.as_str(), r.reads.len(), r.spec.overwrite), (UNKNOWN_OWNER, 0, false));
        // A staging directory a crash left is gone at the next open.
        Journal::open(&dir).unwrap();
        assert!(!dir.join(".new-1-0").exists());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
