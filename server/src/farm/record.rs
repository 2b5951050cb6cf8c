//! A submitted job's record, `FARM_DIR/JOBID.json`: what was submitted (so `resubmit` can
//! submit its missing frames again), how the frames were split into tasks, and where each task
//! writes its log and its chunk summary (so `status` and `report` work once Slurm has forgotten
//! the job). Written once, atomically, when sbatch has answered.
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::{FarmError, Result};
use crate::sequence::frames::parse_frames;
use crate::sequence::padding::FramePath;
use crate::sequence::tasks::split;

pub struct Record {
    pub job: String,
    pub name: String,
    /// The job's frames in the --frames syntax, and frames per task.
    pub frames: String,
    pub chunk: usize,
    /// Absolute paths, as the tasks were given them.
    pub cache: PathBuf,
    pub rig: PathBuf,
    pub out: PathBuf,
    /// `relit render` options every task was given besides the chunk and paths.
    pub render_args: Vec<String>,
    /// sbatch options besides the array and the log (partition, GPUs, ...), for resubmits.
    pub sbatch_args: Vec<String>,
    /// At most this many tasks at once (the array's `%N`).
    pub max_running: Option<u32>,
    pub relit: PathBuf,
    /// The job this one submitted again the missing frames of.
    pub resubmit_of: Option<String>,
    /// Tasks keep outputs that exist (`--skip-existing`; `relit farm` always, so a retried task
    /// keeps what it wrote). A service job without `skip_existing` renders over them instead.
    pub skip_existing: bool,
    /// Unix seconds of the submission when outputs that existed before it do not count as
    /// this job's frames (they are rendered again: `skip_existing` off).
    pub fresh_after: Option<f64>,
}

impl Record {
    pub fn path(dir: &Path, job: &str) -> PathBuf {
        dir.join(format!("{job}.json"))
    }

    /// Task K's log (sbatch's `--output`, `%A_%a`).
    pub fn log_pattern(dir: &Path) -> PathBuf {
        dir.join("logs").join("%A_%a.log")
    }

    pub fn log(&self, dir: &Path, task: usize) -> PathBuf {
        dir.join("logs").join(format!("{}_{task}.log", self.job))
    }

    /// Task K's chunk summary, beside the outputs: `out/shot.job12.task3.relit.json`. The
    /// script names it with Slurm's variables (`job_var`, `task_var`).
    pub fn summary_for(out: &Path, job_var: &str, task_var: &str) -> PathBuf {
        let mut p = FramePath::new(out).with_field(&format!("job{job_var}.task{task_var}"));
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        p.set_file_name(format!("{stem}.relit.json"));
        p
    }

    pub fn summary(&self, task: usize) -> PathBuf {
        Record::summary_for(&self.out, &self.job, &task.to_string())
    }

    /// The frames of every task, in order.
    pub fn tasks(&self) -> Result<Vec<Vec<i64>>> {
        let frames = parse_frames(&self.frames).map_err(|e| FarmError::Input(format!("job {}: frames {}: {e}", self.job, self.frames)))?;
        split(&frames, self.chunk).map_err(FarmError::Input)
    }

    pub fn output(&self, frame: i64) -> PathBuf {
        FramePath::new(&self.out).frame(frame)
    }

    /// Whether `frame` is done: its output is on disk (and, with `fresh_after`, was written
    /// since the submission).
    pub fn has_output(&self, frame: i64) -> bool {
        let Ok(meta) = std::fs::metadata(self.output(frame)) else { return false };
        match self.fresh_after {
            None => meta.is_file(),
            Some(t) => {
                let mtime = meta.modified().ok().and_then(|m| m.duration_since(std::time::UNIX_EPOCH).ok());
                meta.is_file() && mtime.is_some_and(|m| m.as_secs_f64() >= t)
            }
        }
    }

    pub fn write(&self, dir: &Path) -> Result {
        let v = json!({
            "relit_farm_job": 1,
            "job": self.job,
            "name": self.name,
            "frames": self.frames,
            "chunk": self.chunk,
            "cache": self.cache,
            "rig": self.rig,
            "out": self.out,
            "render_args": self.render_args,
            "sbatch_args": self.sbatch_args,
            "max_running": self.max_running,
            "relit": self.relit,
            "resubmit_of": self.resubmit_of,
            "skip_existing": self.skip_existing,
            "fresh_after": self.fresh_after,
        });
        let text = serde_json::to_string_pretty(&v).map_err(|e| FarmError::Failure(e.to_string()))? + "\n";
        let path = Record::path(dir, &self.job);
        crate::output::write_atomic(&path, "the job record", |mut f| Ok(std::io::Write::write_all(&mut f, text.as_bytes())?))
            .map_err(|e| FarmError::Failure(format!("job {}: {e}", self.job)))
    }

    pub fn read(dir: &Path, job: &str) -> Result<Record> {
        if job.is_empty() || !job.bytes().all(|b| b.is_ascii_digit()) {
            return Err(FarmError::Usage(format!("{job:?} is not a Slurm job id (a number, as relit farm submit printed it)")));
        }
        let path = Record::path(dir, job);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            FarmError::Input(format!(
                "job {job}: no record at {} ({e}): was it submitted with relit farm submit and this --farm-dir?",
                path.display()
            ))
        })?;
        let bad = |what: &str| FarmError::Input(format!("{}: {what} is missing or has the wrong type", path.display()));
        let v: Value = serde_json::from_str(&text).map_err(|e| FarmError::Input(format!("{}: {e}", path.display())))?;
        let s = |k: &str| v.get(k).and_then(Value::as_str).map(str::to_string).ok_or_else(|| bad(k));
        let list = |k: &str| -> Result<Vec<String>> {
            v.get(k)
                .and_then(Value::as_array)
                .ok_or_else(|| bad(k))?
                .iter()
                .map(|x| x.as_str().map(str::to_string).ok_or_else(|| bad(k)))
                .collect()
        };
        Ok(Record {
            job: s("job")?,
            name: s("name")?,
            frames: s("frames")?,
            chunk: v.get("chunk").and_then(Value::as_u64).filter(|&c| c > 0).ok_or_else(|| bad("chunk"))? as usize,
            cache: s("cache")?.into(),
            rig: s("rig")?.into(),
            out: s("out")?.into(),
            render_args: list("render_args")?,
            sbatch_args: list("sbatch_args")?,
            max_running: v.get("max_running").and_then(Value::as_u64).map(|m| m as u32),
            relit: s("relit")?.into(),
            resubmit_of: v.get("resubmit_of").and_then(Value::as_str).map(str::to_string),
            // Records from before these fields: relit farm's, which always skipped.
            skip_existing: v.get("skip_existing").and_then(Value::as_bool).unwrap_or(true),
            fresh_after: v.get("fresh_after").and_then(Value::as_f64),
        })
    }

    /// Slurm drops a pending array task that is cancelled without a trace (squeue no longer
    /// lists it, and it leaves no log), so `relit farm cancel` notes what it cancelled here:
    /// one line per task index, or `all`.
    fn cancel_path(dir: &Path, job: &str) -> PathBuf {
        dir.join(format!("{job}.cancelled"))
    }

    pub fn note_cancelled(&self, dir: &Path, tasks: &[usize]) -> Result {
        use std::io::Write;
        let lines: String = if tasks.is_empty() { "all\n".into() } else { tasks.iter().map(|k| format!("{k}\n")).collect() };
        let path = Record::cancel_path(dir, &self.job);
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| f.write_all(lines.as_bytes()))
            .map_err(|e| FarmError::Failure(format!("{}: {e}", path.display())))
    }

    /// Whether `relit farm cancel` cancelled task `k` (or the whole job).
    pub fn was_cancelled(&self, dir: &Path, k: usize) -> bool {
        let text = std::fs::read_to_string(Record::cancel_path(dir, &self.job)).unwrap_or_default();
        text.lines().any(|l| l == "all" || l.parse() == Ok(k))
    }

    /// The jobs that resubmitted this one's missing frames (records naming it), in id order.
    pub fn resubmits(&self, dir: &Path) -> Vec<String> {
        let mut ids: Vec<u64> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.strip_suffix(".json")?.parse::<u64>().ok())
            .filter(|id| Record::read(dir, &id.to_string()).is_ok_and(|r| r.resubmit_of.as_deref() == Some(&self.job)))
            .collect();
        ids.sort();
        ids.iter().map(u64::to_string).collect()
    }
}
