//! What a job may write. An output may not be a file that something reads (the job's own
//! caches, rig and the images its rig loads; another job's; an open session's cache), nor a
//! file in the jobs directory, nor an existing file that no relit job wrote unless the spec
//! says `overwrite` (or `skip_existing`, which keeps such a file rather than writing it).
//! Checked at submission for every frame, and again right before each frame is written.
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::error::{JobError, Result};
use super::journal::Record;
use crate::in_use::FilesInUse;
use crate::sandbox;

/// Files relit jobs wrote (the journals' `done` lines), as [`sandbox::output_path`] resolves
/// them: a file reached through a symlinked folder is one entry.
#[derive(Default)]
pub struct Written(HashSet<PathBuf>);

impl Written {
    pub fn insert(&mut self, resolved: PathBuf) {
        self.0.insert(resolved);
    }
    pub fn contains(&self, resolved: &Path) -> bool {
        self.0.contains(resolved)
    }
}

/// Each job's written frames (not the skipped ones), resolved. Outputs whose folder has gone
/// are left out: there is nothing there to protect or to finish.
pub fn written_by(root: &Path, records: &[Record]) -> HashMap<u64, HashSet<PathBuf>> {
    // Frames of a job share a folder or a few: resolve each folder once.
    let mut folders: HashMap<PathBuf, Option<PathBuf>> = HashMap::new();
    let mut out = HashMap::new();
    for r in records {
        let mut files = HashSet::new();
        for (rel, _) in r.done.values().filter(|(_, skipped)| !skipped) {
            let rel = Path::new(rel);
            let (Some(dir), Some(name)) = (rel.parent(), rel.file_name()) else { continue };
            let resolved = folders.entry(dir.to_path_buf()).or_insert_with(|| match dir.as_os_str().is_empty() {
                true => Some(root.to_path_buf()),
                false => sandbox::resolve_new(root, &dir.to_string_lossy(), "output").ok(),
            });
            if let Some(d) = resolved {
                files.insert(d.join(name));
            }
        }
        out.insert(r.id, files);
    }
    out
}

/// The rules one job's outputs are held to.
pub struct Rules<'a> {
    pub root: &'a Path,
    /// The jobs directory (canonical): journals are never outputs.
    pub jobs_dir: &'a Path,
    pub in_use: &'a FilesInUse,
    pub written: &'a Written,
    /// The job's own inputs while they are not registered yet (at submission): path -> what.
    pub own: &'a HashMap<PathBuf, &'static str>,
    pub overwrite: bool,
    pub skip_existing: bool,
}

impl Rules<'_> {
    /// Where output `rel` (of `frame`, for messages) is written, if this job may write it.
    pub fn check(&self, rel: &str, frame: Option<i64>) -> Result<PathBuf> {
        let refuse = |reason: String| JobError::Output { output: rel.to_string(), frame, reason };
        let path = sandbox::output_path(self.root, rel, "output").map_err(JobError::Path)?;
        if path.starts_with(self.jobs_dir) {
            return Err(refuse("inside the server's jobs directory".into()));
        }
        if let Some(what) = self.own.get(&path) {
            return Err(refuse(format!("the job reads it (its {what}): a job never writes over its inputs")));
        }
        if let Some(by) = self.in_use.reader(&path) {
            return Err(refuse(format!("{by} reads it: a job never writes over a file in use")));
        }
        let exists = path.symlink_metadata().is_ok();
        if exists && !self.overwrite && !self.skip_existing && !self.written.contains(&path) {
            return Err(refuse("exists and no relit job wrote it (the spec's overwrite replaces it)".into()));
        }
        Ok(path)
    }
}
