//! Slurm's own clients as subprocesses (`sbatch`, `squeue`, `scancel`): their errors come back
//! with the command and Slurm's message, never a panic.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

use crate::exit::{CliError, CliResult};

fn run(program: &str, args: &[&str]) -> CliResult<Output> {
    Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            CliError::failure(format!("{program} is not on PATH: relit farm needs Slurm's clients (Debian: slurm-client)"))
        } else {
            CliError::failure(format!("{program}: {e}"))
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
pub fn sbatch(script: &Path, option: &str) -> CliResult<String> {
    let path = script.to_string_lossy();
    let o = run("sbatch", &["--parsable", option, &path])?;
    if !o.status.success() {
        return Err(CliError::failure(format!("sbatch {path}: {}", message(&o))));
    }
    // "ID" or "ID;CLUSTER".
    let out = String::from_utf8_lossy(&o.stdout);
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(CliError::failure(format!("sbatch {path}: expected a job id, got {:?}", out.trim())));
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
pub fn squeue(job: &str) -> CliResult<BTreeMap<usize, TaskState>> {
    let o = run("squeue", &["--noheader", "--array", "--states=all", "--jobs", job, "--format=%K|%T|%r"])?;
    let mut tasks = BTreeMap::new();
    if !o.status.success() {
        let m = message(&o);
        if m.contains("Invalid job id") {
            return Ok(tasks);
        }
        return Err(CliError::failure(format!("squeue --jobs {job}: {m}")));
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

/// `scancel JOB` or `scancel JOB_K ...`.
pub fn scancel(targets: &[String]) -> CliResult {
    let args: Vec<&str> = targets.iter().map(String::as_str).collect();
    let o = run("scancel", &args)?;
    if !o.status.success() {
        return Err(CliError::failure(format!("scancel {}: {}", targets.join(" "), message(&o))));
    }
    // scancel exits 0 but warns on stderr for tasks that already ended.
    let m = message(&o);
    if !m.is_empty() {
        super::say(format!("relit: scancel: {m}"));
    }
    Ok(())
}

/// Whether squeue's state is one a task leaves by itself (it is waiting or working).
pub fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED" | "REQUEUED" | "RESIZING" | "SIGNALING" | "STAGE_OUT"
    )
}
