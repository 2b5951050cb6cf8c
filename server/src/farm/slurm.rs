//! Slurm's own clients as subprocesses (`sbatch`, `squeue`, `scancel`): their errors come back
//! with the command and Slurm's message, never a panic.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

use super::{FarmError, Result};

fn run(program: &str, args: &[&str]) -> Result<Output> {
    Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            FarmError::Failure(format!("{program} is not on PATH: farming out to Slurm needs its clients (Debian: slurm-client)"))
        } else {
            FarmError::Failure(format!("{program}: {e}"))
        }
    })
}

/// Slurm's message from a failed client (its stderr, without the program's prefix).
fn message(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr);
    let text = if err.trim().is_empty() { String::from_utf8_lossy(&o.stdout).into_owned() } else { err.into_owned() };
    text.trim().lines().collect::<Vec<_>>().join("; ")
}

/// `sbatch --parsable OPTION SCRIPT`: the job id.
pub fn sbatch(script: &Path, option: &str) -> Result<String> {
    let path = script.to_string_lossy();
    let o = run("sbatch", &["--parsable", option, &path])?;
    if !o.status.success() {
        return Err(FarmError::Failure(format!("sbatch {path}: {}", message(&o))));
    }
    // "ID" or "ID;CLUSTER".
    let out = String::from_utf8_lossy(&o.stdout);
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(FarmError::Failure(format!("sbatch {path}: expected a job id, got {:?}", out.trim())));
    }
    Ok(id)
}

/// A task as squeue reports it: its state and, for pending ones, why.
#[derive(Debug, Clone)]
pub struct TaskState {
    pub state: String,
    pub reason: String,
}

/// The array tasks Slurm still knows (queued, running, or ended less than `MinJobAge` ago), by
/// task index. A job Slurm has forgotten gives an empty map.
pub fn squeue(job: &str) -> Result<BTreeMap<usize, TaskState>> {
    let o = run("squeue", &["--noheader", "--array", "--states=all", "--jobs", job, "--format=%K|%T|%r"])?;
    let mut tasks = BTreeMap::new();
    if !o.status.success() {
        let m = message(&o);
        if m.contains("Invalid job id") {
            return Ok(tasks);
        }
        return Err(FarmError::Failure(format!("squeue --jobs {job}: {m}")));
    }
    for line in String::from_utf8_lossy(&o.stdout).lines() {
        let mut parts = line.trim().splitn(3, '|');
        let (Some(index), Some(state), reason) = (parts.next(), parts.next(), parts.next()) else { continue };
        // A job that is not an array (or its pending remainder "[2-3]" without --array) has no
        // single index: skip it; --array lists every task on its own line.
        if let Ok(k) = index.trim().parse::<usize>() {
            tasks.insert(k, TaskState { state: state.trim().to_string(), reason: reason.unwrap_or("").trim().to_string() });
        }
    }
    Ok(tasks)
}

/// `scancel JOB` or `scancel JOB_K ...`. Ok: scancel's warning for tasks that had already
/// ended ("" when none).
pub fn scancel(targets: &[String]) -> Result<String> {
    let args: Vec<&str> = targets.iter().map(String::as_str).collect();
    let o = run("scancel", &args)?;
    if !o.status.success() {
        return Err(FarmError::Failure(format!("scancel {}: {}", targets.join(" "), message(&o))));
    }
    // scancel exits 0 but warns on stderr for tasks that already ended.
    Ok(message(&o))
}

/// Whether Slurm's clients are here and its controller answers (`squeue` of no job), for a
/// server to refuse to start rather than fail every job: Slurm's message when it does not.
pub fn check() -> Result {
    for program in ["sbatch", "scancel"] {
        // `--version` answers without the controller; NotFound is the missing client.
        run(program, &["--version"])?;
    }
    let o = run("squeue", &["--noheader", "--format=%i", "--jobs=1", "--states=all"])?;
    let m = message(&o);
    if !o.status.success() && !m.contains("Invalid job id") {
        return Err(FarmError::Failure(format!("Slurm's controller does not answer (squeue: {m})")));
    }
    Ok(())
}

/// Whether `partition` exists (`sinfo`), so a typo is a startup error, not every job's.
pub fn partition_exists(partition: &str) -> Result<bool> {
    let o = run("sinfo", &["--noheader", "--format=%R", "--partition", partition])?;
    if !o.status.success() {
        return Err(FarmError::Failure(format!("sinfo --partition {partition}: {}", message(&o))));
    }
    Ok(String::from_utf8_lossy(&o.stdout).lines().any(|l| l.trim() == partition))
}

/// Whether squeue's state is one a task leaves by itself (it is waiting or working).
pub fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED" | "REQUEUED" | "RESIZING" | "SIGNALING" | "STAGE_OUT"
    )
}
