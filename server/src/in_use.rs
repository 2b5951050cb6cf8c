//! Files that something in the server reads (an open session's cache, a queued job's caches,
//! rig and images), so that a render-farm job never writes over them. The registry belongs to
//! neither side: the service fills it from OpenSession, the job runner from each job it holds,
//! and the runner asks it before it accepts an output and again before each frame's write.
//!
//! An entry lives as long as its holder: an `Arc` the reader keeps anyway (a session's cache
//! data), or a [`Hold`] for readers that have nothing of the kind. Nothing has to be taken out
//! by hand, so a session that ends any way at all (closed, its connection gone, a panic) stops
//! counting. Paths are canonical (`sandbox::resolve`): a file reached through a symlinked folder
//! is the same entry.
use std::any::Any;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, Weak};

struct Reader {
    /// Who reads the file, for refusals ("session 4 (its cache)").
    by: String,
    alive: Weak<dyn Any + Send + Sync>,
}

/// The files being read now (canonical path -> its readers).
#[derive(Default)]
pub struct FilesInUse {
    files: Mutex<HashMap<PathBuf, Vec<Reader>>>,
}

/// Keeps the files it was made for in use until it is dropped.
pub struct Hold {
    _alive: Arc<()>,
}

impl FilesInUse {
    /// `path` (canonical) is read by `by` for as long as `holder` lives.
    pub fn add<T: Send + Sync + 'static>(&self, path: &Path, by: &str, holder: &Arc<T>) {
        let alive: Weak<dyn Any + Send + Sync> = Arc::downgrade(holder) as Weak<dyn Any + Send + Sync>;
        let mut files = self.files.lock().unwrap_or_else(|e| e.into_inner());
        prune(&mut files);
        files.entry(path.to_path_buf()).or_default().push(Reader { by: by.to_string(), alive });
    }

    /// Each of `files` (canonical path, and what it is to the reader: "cache", "rig") is read
    /// by `by` until the returned [`Hold`] is dropped.
    pub fn hold<'a>(&self, files: impl IntoIterator<Item = (&'a Path, &'a str)>, by: &str) -> Hold {
        let alive = Arc::new(());
        let weak: Weak<dyn Any + Send + Sync> = Arc::downgrade(&alive) as Weak<dyn Any + Send + Sync>;
        let mut table = self.files.lock().unwrap_or_else(|e| e.into_inner());
        prune(&mut table);
        for (path, what) in files {
            table.entry(path.to_path_buf()).or_default().push(Reader { by: format!("{by} ({what})"), alive: weak.clone() });
        }
        Hold { _alive: alive }
    }

    /// Who reads `path` (canonical) now, if anyone.
    pub fn reader(&self, path: &Path) -> Option<String> {
        let files = self.files.lock().unwrap_or_else(|e| e.into_inner());
        files.get(path)?.iter().find(|r| r.alive.strong_count() > 0).map(|r| r.by.clone())
    }
}

/// Drops ended readers (once per addition, not per file: a job of 1000 frames adds 1000
/// caches at once), so the table is the size of what is open now.
fn prune(files: &mut HashMap<PathBuf, Vec<Reader>>) {
    files.retain(|_, readers| {
        readers.retain(|r| r.alive.strong_count() > 0);
        !readers.is_empty()
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_in_use_while_its_holder_lives() {
        let registry = FilesInUse::default();
        let (a, b) = (Path::new("/r/a.exr"), Path::new("/r/b.exr"));
        assert_eq!(registry.reader(a), None);
        let session = Arc::new(vec![0u8; 4]);
        registry.add(a, "session 1", &session);
        let job = registry.hold([(a, "cache"), (b, "rig")], "job 2");
        assert_eq!(registry.reader(a).as_deref(), Some("session 1"));
        assert_eq!(registry.reader(b).as_deref(), Some("job 2 (rig)"));
        // A clone kept elsewhere (the render thread's) keeps it in use too.
        let clone = session.clone();
        drop(session);
        assert_eq!(registry.reader(a).as_deref(), Some("session 1"));
        drop(clone);
        assert_eq!(registry.reader(a).as_deref(), Some("job 2 (cache)"));
        drop(job);
        assert_eq!((registry.reader(a), registry.reader(b)), (None, None));
        // Ended readers are dropped from the table as new ones come.
        let later = Arc::new(());
        registry.add(Path::new("/r/c.exr"), "session 3", &later);
        assert_eq!(registry.files.lock().unwrap().len(), 1);
    }
}
