//! Sequences on a Slurm cluster (docs/farm.md), shared by `relit farm` (the command line) and
//! `relit serve --farm slurm` (the service's jobs, `crate::jobs::slurm`): an sbatch array
//! script, one task per chunk, each `relit render --chunk-of ... --task $SLURM_ARRAY_TASK_ID`
//! (`submit`), the job's record in the farm folder (`record`), Slurm's own clients as
//! subprocesses (`slurm`), and each task's state and frames (`tasks`).
//!
//! Without Slurm's accounting `sacct` knows nothing, and `squeue` forgets a job `MinJobAge`
//! seconds after it ends; so every submission leaves a record in the farm folder: the job's
//! spec and task split, its script and its tasks' logs. A task's state is squeue's while Slurm
//! remembers it, and afterwards what the task left: its outputs, its chunk summary beside them
//! and its log.
pub mod record;
pub mod slurm;
pub mod submit;
pub mod tasks;

use std::path::PathBuf;

pub use record::Record;

/// What farm work refuses or fails with; the command line maps each kind to its exit code
/// (2, 3, 4), the service to a job's error.
#[derive(Debug, thiserror::Error)]
pub enum FarmError {
    /// Bad arguments (a job id that is not a number, a task past the end).
    #[error("{0}")]
    Usage(String),
    /// A missing or unreadable file (the job's record, the farm folder).
    #[error("{0}")]
    Input(String),
    /// Slurm refused or failed (its message), or a file could not be written.
    #[error("{0}")]
    Failure(String),
}

pub type Result<T = ()> = std::result::Result<T, FarmError>;

/// `~/.relit/farm`: where `relit farm` keeps records without `--farm-dir`.
pub fn default_dir() -> PathBuf {
    let home = std::env::var_os("HOME").map_or_else(|| PathBuf::from("."), PathBuf::from);
    home.join(".relit").join("farm")
}
