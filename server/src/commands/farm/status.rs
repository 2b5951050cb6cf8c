//! `relit farm status JOBID`: each task's state, frames done, the error and log of failed
//! tasks, and the job's progress (where each task's state comes from: relit_server::farm::tasks).
use std::path::Path;
use std::time::{Duration, Instant};

use relit_server::farm::tasks::{collect, TaskStatus};
use relit_server::farm::Record;
use relit_server::sequence::tasks::format_frames;
use serde_json::{json, Value};

use super::say;
use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// The job id `relit farm submit` printed.
    job: String,
    /// Wait until no task is queued or running, then report.
    #[arg(long)]
    wait: bool,
    /// With --wait: give up after this many seconds (exit 4, the job goes on).
    #[arg(long)]
    timeout: Option<f64>,
    /// One JSON object instead of lines (docs/farm.md: the fields).
    #[arg(long)]
    json: bool,
}

pub fn run(dir: &Path, a: Args) -> CliResult {
    let record = Record::read(dir, &a.job)?;
    let t0 = Instant::now();
    let mut tasks = collect(dir, &record)?;
    while a.wait && tasks.iter().any(TaskStatus::active) {
        if let Some(limit) = a.timeout.filter(|&l| t0.elapsed().as_secs_f64() > l) {
            let active = tasks.iter().filter(|t| t.active()).count();
            return Err(CliError::failure(format!("job {}: {active} tasks still queued or running after {limit} s", record.job)));
        }
        // squeue asks the controller; once a second is what a wrangler's watch does.
        std::thread::sleep(Duration::from_secs(1));
        tasks = collect(dir, &record)?;
    }
    let total: usize = tasks.iter().map(|t| t.frames.len()).sum();
    let done: usize = tasks.iter().map(TaskStatus::done).sum();
    let failed: Vec<&TaskStatus> = tasks.iter().filter(|t| t.failed()).collect();
    let resubmits = record.resubmits(dir);
    if a.json {
        say(serde_json::to_string(&as_json(&record, &tasks, &resubmits, total, done)).map_err(CliError::failure)?);
    } else {
        let mut counts: Vec<(String, usize)> = Vec::new();
        for t in &tasks {
            match counts.iter_mut().find(|(s, _)| *s == t.state) {
                Some((_, n)) => *n += 1,
                None => counts.push((t.state.clone(), 1)),
            }
        }
        let counts = counts.iter().map(|(s, n)| format!("{n} {}", s.to_lowercase())).collect::<Vec<_>>().join(", ");
        say(format!(
            "relit: job {} \"{}\": {done} of {total} frames done ({}%) in {} tasks of {} ({counts})",
            record.job,
            record.name,
            done * 100 / total.max(1),
            tasks.len(),
            record.chunk
        ));
        for t in &tasks {
            let mut line = format!(
                "relit: task {} (frames {}): {} {}/{} frames",
                t.index,
                format_frames(&t.frames),
                t.state,
                t.done(),
                t.frames.len()
            );
            if t.state == "PENDING" && !t.reason.is_empty() && t.reason != "None" {
                line.push_str(&format!(" ({})", t.reason));
            }
            if !t.missing.is_empty() && !t.active() {
                line.push_str(&format!(", missing {}", format_frames(&t.missing)));
            }
            if t.log.is_file() {
                line.push_str(&format!("; log {}", t.log.display()));
            }
            say(line);
        }
        for t in &failed {
            say(format!("ERROR : {}", t.error_line()));
        }
        if !resubmits.is_empty() {
            say(format!("relit: missing frames resubmitted as job {}", resubmits.join(", ")));
        }
        say(format!("TR_PROGRESS {:03}%", done * 100 / total.max(1)));
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::failure(format!(
            "job {}: {} of {} tasks failed (relit farm resubmit {} renders their missing frames)",
            record.job,
            failed.len(),
            tasks.len(),
            record.job
        )))
    }
}

fn as_json(record: &Record, tasks: &[TaskStatus], resubmits: &[String], total: usize, done: usize) -> Value {
    json!({
        "job": record.job,
        "name": record.name,
        "frames": record.frames,
        "chunk": record.chunk,
        "total_frames": total,
        "done_frames": done,
        "progress": done as f64 / total.max(1) as f64,
        "resubmitted_as": resubmits,
        "tasks": tasks.iter().map(|t| json!({
            "task": t.index,
            "state": t.state,
            "reason": t.reason,
            "frames": t.frames,
            "missing": t.missing,
            "failed": t.failed(),
            "error": t.error,
            "log": t.log,
        })).collect::<Vec<_>>(),
    })
}
