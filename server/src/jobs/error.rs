//! What the job queue, its journal and its runner refuse or fail with. The service maps each
//! kind to a protocol code (server/src/service/request/jobs.rs); a job that fails while running
//! keeps the message in its `JobInfo.error`.
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The spec itself is wrong (frames, the output's name, exposure); names the field.
    #[error("{0}")]
    BadSpec(String),
    /// A path outside the root, with `..`, missing, or through a symlink that leads out.
    #[error("{0}")]
    Path(String),
    /// The rig does not read, at some frame; names the frame, the light and the field.
    #[error("{0}")]
    Rig(String),
    /// The output would write over a file that may not be written (`frame`: where it was
    /// found, None at submission of a one-frame job).
    #[error("output {output}{}: {reason}", frame.map(|f| format!(" (frame {f})")).unwrap_or_default())]
    Output { output: String, frame: Option<i64>, reason: String },
    #[error("no job {0}")]
    NoJob(u64),
    #[error("job {job} has already ended ({state})")]
    Ended { job: u64, state: String },
    #[error("job {job} belongs to {owner:?}: {by:?} may not cancel it (only its owner or an admin may)")]
    NotOwner { job: u64, owner: String, by: String },
    /// A file of the journal or a frame's file could not be read or written.
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// The journal holds something this server cannot read (a spec without its frames).
    #[error("{0}")]
    Journal(String),
    /// Slurm refused or failed (`--farm slurm`): the command and Slurm's message.
    #[error("{0}")]
    Farm(String),
    /// A frame failed to render or to be written.
    #[error("frame {frame}: {source}")]
    Render {
        frame: i64,
        #[source]
        source: crate::Error,
    },
}

impl JobError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> JobError {
        JobError::Io { what: path.display().to_string(), source }
    }
}

pub type Result<T> = std::result::Result<T, JobError>;
