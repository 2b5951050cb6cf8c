//! Each task of a job, as Slurm and the task's files tell.
//!
//! A task's state is squeue's while Slurm remembers the job (`MinJobAge` after it ended; there
//! is no accounting to ask later). Afterwards it is read from what the task left: every output
//! there is COMPLETED; a chunk summary naming a failed frame, or an `ERROR : ` line in its log,
//! is FAILED; Slurm's cancel notice in its log, or `relit farm cancel`'s note (a task cancelled
//! while pending vanishes from Slurm without a word), is CANCELLED; anything else with frames
//! missing is INCOMPLETE (it never ran, or ended without a word: Slurm lost it). Frames done
//! are the outputs on disk.
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::record::Record;
use super::{slurm, Result};
use crate::sequence::tasks::format_frames;

pub struct TaskStatus {
    pub index: usize,
    pub frames: Vec<i64>,
    /// Frames whose output is not on disk.
    pub missing: Vec<i64>,
    pub state: String,
    /// Why a pending task waits (squeue's reason).
    pub reason: String,
    /// A failed task's error: the frame and message from its summary or log.
    pub error: Option<String>,
    pub log: PathBuf,
}

impl TaskStatus {
    pub fn active(&self) -> bool {
        slurm::is_active(&self.state)
    }

    pub fn failed(&self) -> bool {
        matches!(
            self.state.as_str(),
            "FAILED" | "TIMEOUT" | "NODE_FAIL" | "OUT_OF_MEMORY" | "BOOT_FAIL" | "DEADLINE" | "PREEMPTED" | "INCOMPLETE"
        )
    }

    pub fn done(&self) -> usize {
        self.frames.len() - self.missing.len()
    }

    /// `task 2 (frames 21-30) FAILED: frame 25: ...; log PATH`: a failed task as `relit farm
    /// status` and the service report it.
    pub fn error_line(&self) -> String {
        format!(
            "task {} (frames {}) {}: {}; log {}",
            self.index,
            format_frames(&self.frames),
            self.state,
            self.error.as_deref().unwrap_or("no error recorded (see the log)"),
            self.log.display()
        )
    }
}

/// Every task of the job, as Slurm and the task's files tell.
pub fn collect(dir: &Path, record: &Record) -> Result<Vec<TaskStatus>> {
    let queue = slurm::squeue(&record.job)?;
    let mut out = Vec::new();
    for (index, frames) in record.tasks()?.into_iter().enumerate() {
        let missing: Vec<i64> = frames.iter().copied().filter(|&f| !record.has_output(f)).collect();
        let log = record.log(dir, index);
        let log_text = std::fs::read_to_string(&log).unwrap_or_default();
        let summary_error = summary_failure(&record.summary(index));
        let log_error = log_text.lines().rev().find_map(|l| l.strip_prefix("ERROR : ")).map(str::to_string);
        let error = summary_error.or(log_error);
        let (state, reason) = match queue.get(&index) {
            Some(q) => (q.state.clone(), q.reason.clone()),
            None if missing.is_empty() => ("COMPLETED".to_string(), String::new()),
            None if error.is_some() => ("FAILED".to_string(), String::new()),
            None if log_text.contains("CANCELLED") || record.was_cancelled(dir, index) => ("CANCELLED".to_string(), String::new()),
            None => ("INCOMPLETE".to_string(), String::new()),
        };
        out.push(TaskStatus { index, frames, missing, state, reason, error, log });
    }
    Ok(out)
}

/// "frame F: message" from a chunk summary that names a failed frame.
fn summary_failure(path: &Path) -> Option<String> {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let failed = v.get("failed")?;
    Some(format!("frame {}: {}", failed.get("frame")?, failed.get("error")?.as_str()?))
}

/// The `seconds` of every task's chunk summary, added up (the tasks that have written one).
pub fn task_seconds(record: &Record, tasks: usize) -> f64 {
    (0..tasks)
        .filter_map(|k| {
            let v: Value = serde_json::from_str(&std::fs::read_to_string(record.summary(k)).ok()?).ok()?;
            v.get("seconds")?.as_f64()
        })
        .sum()
}
