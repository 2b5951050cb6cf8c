//! Recovery at start: the temporary files a killed server left beside job outputs are finished
//! or removed, before any job runs. A job's frame goes to `.~NAME.jobN.tmp` (output.rs
//! `temporary_name`, tag `jobN`), itself written through `.~.~NAME.jobN.tmp.PID.tmp`
//! (`write_atomic`, and the engine's EXR writer). Journal order makes the rule simple: `done`
//! is journaled only once the frame's temporary file is whole and synced, so
//!
//! - a temporary file of a frame its job journaled done is that frame's newest image: it is
//!   renamed over the output (whatever is there is older: a previous job's, or nothing);
//! - any other (a frame not journaled, a job that ended, a job whose journal is gone, a
//!   partial file) is removed; a job that had not ended renders that frame again.
//!
//! Temporary files are found by walking the whole root (not through symlinks, not into the
//! jobs directory), so that one whose journal is gone is found too. Other programs' temporary
//! files (`relit render`'s `.~NAME.PID.tmp`) are not a job's and are left alone.
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use tracing::warn;

/// What the sweep did.
#[derive(Debug, Default, PartialEq)]
pub struct Swept {
    /// Frames journaled done whose rename the crash cut: renamed into place.
    pub finished: usize,
    pub removed: usize,
}

/// A job's temporary file, by its name.
#[derive(Debug, PartialEq)]
enum Temporary<'a> {
    /// A whole frame of job `job`, to be renamed to `output` in the same folder.
    Frame { job: u64, output: &'a str },
    /// A frame's file being written (the writer's own temporary file of a job's).
    Partial,
}

fn digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

fn classify(name: &str) -> Option<Temporary<'_>> {
    let rest = name.strip_prefix(".~")?.strip_suffix(".tmp")?;
    if let Some((head, pid)) = rest.rsplit_once('.') {
        if digits(pid) && matches!(classify(head), Some(Temporary::Frame { .. })) {
            return Some(Temporary::Partial);
        }
    }
    let (output, job) = rest.rsplit_once(".job")?;
    if !digits(job) || output.is_empty() {
        return None;
    }
    Some(Temporary::Frame { job: job.parse().ok()?, output })
}

/// Finishes or removes every job temporary file under `root` (canonical), skipping
/// `jobs_dir`; `done` holds each journaled job's frames journaled done, as
/// [`super::outputs::written_by`] resolves them. Never fails: a folder that cannot be read is
/// logged and left.
pub fn sweep(root: &Path, jobs_dir: &Path, done: &HashMap<u64, HashSet<PathBuf>>) -> Swept {
    let mut swept = Swept::default();
    let mut folders = vec![root.to_path_buf()];
    while let Some(dir) = folders.pop() {
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) => {
                warn!(folder = %dir.display(), error = %e, "recovery cannot read a folder; temporary files there are left");
                continue;
            }
        };
        for entry in entries.flatten() {
            let path = entry.path();
            // `file_type` does not follow symlinks: a link is never walked through or touched.
            let Ok(kind) = entry.file_type() else { continue };
            if kind.is_dir() {
                if path != jobs_dir {
                    folders.push(path);
                }
                continue;
            }
            let name = entry.file_name();
            let Some(temporary) = name.to_str().and_then(classify).filter(|_| kind.is_file()) else { continue };
            let finish = match temporary {
                Temporary::Frame { job, output } => Some(dir.join(output)).filter(|out| done.get(&job).is_some_and(|d| d.contains(out))),
                Temporary::Partial => None,
            };
            let result = match &finish {
                Some(out) => std::fs::rename(&path, out),
                None => std::fs::remove_file(&path),
            };
            match (result, finish) {
                (Ok(()), Some(_)) => swept.finished += 1,
                (Ok(()), None) => swept.removed += 1,
                (Err(e), _) => warn!(file = %path.display(), error = %e, "recovery cannot finish or remove a temporary file"),
            }
        }
    }
    swept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_temporary_files_are_told_from_other_files() {
        assert_eq!(classify(".~shot.0001.png.job3.tmp"), Some(Temporary::Frame { job: 3, output: "shot.0001.png" }));
        assert_eq!(classify(".~my.jobs.exr.job12.tmp"), Some(Temporary::Frame { job: 12, output: "my.jobs.exr" }));
        assert_eq!(classify(".~.~shot.0001.png.job3.tmp.4711.tmp"), Some(Temporary::Partial));
        // relit render's own temporary files, and files that only look alike, are not a job's.
        for other in [
            ".~shot.0001.png.4711.tmp",
            "shot.0001.png.job3.tmp",
            ".~shot.png.jobx.tmp",
            ".~.job3.tmp",
            ".~shot.png.job+3.tmp",
            ".~a.png.job3",
        ] {
            assert_eq!(classify(other), None, "{other}");
        }
    }
}
