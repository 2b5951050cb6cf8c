//! The server's root directory as a sandbox. Everything a client or a job names (caches, rigs,
//! images, scenes, outputs) is a path relative to the root, and nothing outside it is read or
//! written: not through `..`, not through an absolute path, not through a symlink that leads out.
use std::path::{Component, Path, PathBuf};

/// An existing file or folder `rel` under `root` (canonical, so symlinks are followed and
/// checked), refusing anything that leaves it. `root` must be canonical.
///
/// An absolute path or one with `..` is refused before the file system is asked anything, so
/// the answer never says whether something outside the root exists.
pub fn resolve(root: &Path, rel: &str) -> Result<PathBuf, String> {
    if rel.is_empty() {
        return Err("empty path".into());
    }
    let lexical = Path::new(rel);
    if lexical.is_absolute() || lexical.components().any(|c| matches!(c, Component::ParentDir | Component::RootDir | Component::Prefix(_)))
    {
        return Err(format!("{rel}: outside the server's root directory (paths are relative to it, without ..)"));
    }
    let p = root.join(rel);
    let canon = p.canonicalize().map_err(|e| format!("{rel}: {e}"))?;
    if !canon.starts_with(root) {
        return Err(format!("{rel}: outside the server's root directory"));
    }
    Ok(canon)
}

/// `rel` joined to `root`, refusing absolute paths and `..` (the file need not exist yet);
/// `what` names the path in the message ("output", "cache").
pub fn under_root(root: &Path, rel: &str, what: &str) -> Result<PathBuf, String> {
    let p = Path::new(rel);
    if rel.is_empty() || p.is_absolute() || p.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir)) {
        return Err(format!("{what} {rel:?}: must be a relative path under the server's root, without .."));
    }
    Ok(root.join(p))
}

/// A path under `root` that need not exist yet (an output, its folder), resolved without
/// creating anything: its deepest existing ancestor is made canonical (symlinks followed) and
/// must lie under the root, and the missing rest is appended as it is. A symlink anywhere in
/// the existing part that leads out, a dangling symlink, or a file where a folder is needed is
/// refused, naming `what` and `rel`. `root` must be canonical.
pub fn resolve_new(root: &Path, rel: &str, what: &str) -> Result<PathBuf, String> {
    under_root(root, rel, what)?;
    // `.` components dropped, so that parents and names below are the path's real ones.
    let full = root.join(Path::new(rel).components().filter(|c| !matches!(c, Component::CurDir)).collect::<PathBuf>());
    let mut existing = full.as_path();
    let mut missing = Vec::new();
    loop {
        match existing.symlink_metadata() {
            Ok(_) => break,
            // Not there, or below a file: the part that exists is further up.
            Err(e) if matches!(e.kind(), std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory) => {
                missing.push(existing.file_name().ok_or_else(|| format!("{what} {rel:?}: no existing folder under the root"))?);
                existing = existing.parent().ok_or_else(|| format!("{what} {rel:?}: no existing folder under the root"))?;
            }
            Err(e) => return Err(format!("{what} {rel:?}: {}: {e}", existing.display())),
        }
    }
    // A symlink that points nowhere would be created through, wherever it points.
    let canon = existing.canonicalize().map_err(|e| format!("{what} {rel:?}: {}: {e} (a dangling symlink?)", existing.display()))?;
    if !canon.starts_with(root) {
        return Err(format!("{what} {rel:?}: {} leads outside the server's root directory", existing.display()));
    }
    if !missing.is_empty() && !canon.is_dir() {
        return Err(format!("{what} {rel:?}: {} is not a folder", existing.display()));
    }
    Ok(missing.iter().rev().fold(canon, |p, c| p.join(c)))
}

/// An output file `rel` under `root` as it will be written: its folder resolved as
/// [`resolve_new`] does (nothing is created), then its own name. The name itself is not
/// followed: outputs are renamed into place, which replaces a symlink there rather than
/// writing through it. An existing folder of that name is refused.
pub fn output_path(root: &Path, rel: &str, what: &str) -> Result<PathBuf, String> {
    under_root(root, rel, what)?;
    let p = Path::new(rel);
    let name = p.file_name().ok_or_else(|| format!("{what} {rel:?}: not a file name"))?;
    let dir = match p.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => resolve_new(root, &d.to_string_lossy(), what)?,
        None => root.to_path_buf(),
    };
    let out = dir.join(name);
    if out.symlink_metadata().is_ok_and(|m| m.is_dir()) {
        return Err(format!("{what} {rel:?}: is a folder"));
    }
    Ok(out)
}

/// Creates folder `rel` under `root` and its missing parents, resolving first: a path whose
/// existing part leads out of the root is refused before anything is created; each folder made
/// is checked to be a real folder (not a symlink raced in) before the next is made inside it.
/// Returns the folder's canonical path.
pub fn create_dirs(root: &Path, rel: &str, what: &str) -> Result<PathBuf, String> {
    let target = resolve_new(root, rel, what)?;
    // The canonical ancestor that exists, then each missing folder below it in turn.
    let mut have = target.as_path();
    let mut missing = Vec::new();
    while have.symlink_metadata().is_err() {
        missing.push(have.file_name().unwrap_or_default());
        have = have.parent().unwrap_or(root);
    }
    let mut p = have.to_path_buf();
    for c in missing.iter().rev() {
        p.push(c);
        match std::fs::create_dir(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(format!("{what} {rel:?}: {}: {e}", p.display())),
        }
        let m = p.symlink_metadata().map_err(|e| format!("{what} {rel:?}: {}: {e}", p.display()))?;
        if !m.is_dir() {
            return Err(format!("{what} {rel:?}: {} is not a folder (a symlink or file appeared there)", p.display()));
        }
    }
    Ok(p)
}

/// A channel mapping as a client names it: a preset (a bare name such as `cycles`, passed on
/// as it is) or a `.map` file, which must resolve under `root` (the absolute path is returned).
/// The test for "a file" is the engine's (a `/` or the `.map` extension), so a name is never
/// read as a path in one place and as a preset in the other.
pub fn mapping(root: &Path, m: &str) -> Result<Option<String>, String> {
    if m.is_empty() {
        return Ok(None);
    }
    let is_file = m.contains('/') || Path::new(m).extension().is_some_and(|e| e == "map");
    if !is_file {
        return Ok(Some(m.to_string()));
    }
    let p = resolve(root, m).map_err(|e| format!("mapping {e}"))?;
    Ok(Some(p.to_string_lossy().into_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_stay_under_the_root() {
        let root = Path::new("/srv/relit");
        assert_eq!(under_root(root, "shots/a.####.exr", "cache").unwrap(), root.join("shots/a.####.exr"));
        for bad in ["../x.exr", "/etc/passwd", "a/../../x", ""] {
            let m = under_root(root, bad, "cache").unwrap_err();
            assert!(m.contains("relative path under the server's root"), "{bad}: {m}");
        }
    }

    #[test]
    fn resolving_follows_symlinks_and_refuses_those_that_leave() {
        let base = std::env::temp_dir().join(format!("relit-sandbox-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let (root, outside) = (base.join("root"), base.join("outside"));
        std::fs::create_dir_all(&root).unwrap();
        std::fs::create_dir_all(&outside).unwrap();
        std::fs::write(root.join("in.txt"), "x").unwrap();
        std::fs::write(outside.join("secret.txt"), "x").unwrap();
        std::os::unix::fs::symlink(&outside, root.join("link")).unwrap();
        let root = root.canonicalize().unwrap();
        assert_eq!(resolve(&root, "in.txt").unwrap(), root.join("in.txt"));
        for bad in ["link/secret.txt", "../outside/secret.txt", "/etc/hostname"] {
            let m = resolve(&root, bad).unwrap_err();
            assert!(m.contains("outside the server's root"), "{bad}: {m}");
        }
        assert!(resolve(&root, "missing.txt").is_err());
        // Outside the root, a file that exists and one that does not get the same answer.
        let (there, absent) = (outside.join("secret.txt"), outside.join("absent.txt"));
        let msg = |p: &Path| resolve(&root, &p.to_string_lossy()).unwrap_err().replace(&*p.to_string_lossy(), "P");
        assert_eq!(msg(&there), msg(&absent));
        assert_eq!(
            resolve(&root, "../outside/secret.txt").unwrap_err().replace("secret", "absent"),
            resolve(&root, "../outside/absent.txt").unwrap_err()
        );
        // Mappings: presets pass through, files resolve under the root like caches.
        std::fs::write(root.join("mine.map"), "Kd albedo\n").unwrap();
        assert_eq!(mapping(&root, "cycles").unwrap().as_deref(), Some("cycles"));
        assert_eq!(mapping(&root, "").unwrap(), None);
        assert_eq!(mapping(&root, "mine.map").unwrap(), Some(root.join("mine.map").to_string_lossy().into_owned()));
        for bad in ["/etc/passwd", "/dev/zero", "../outside/secret.txt", "link/secret.txt"] {
            let m = mapping(&root, bad).unwrap_err();
            assert!(m.starts_with("mapping ") && m.contains("outside the server's root"), "{bad}: {m}");
        }
        std::fs::remove_dir_all(&base).unwrap();
    }

    /// A root with a folder `inside`, a symlink `out` to a folder outside it, a symlink `in`
    /// to `inside`, a dangling symlink and a file.
    fn tree(tag: &str) -> (PathBuf, PathBuf, PathBuf) {
        let base = std::env::temp_dir().join(format!("relit-sandbox-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let (root, outside) = (base.join("root"), base.join("outside"));
        std::fs::create_dir_all(root.join("inside")).unwrap();
        std::fs::create_dir_all(&outside).unwrap();
        std::os::unix::fs::symlink(&outside, root.join("out")).unwrap();
        std::os::unix::fs::symlink(root.join("inside"), root.join("in")).unwrap();
        std::os::unix::fs::symlink(base.join("nowhere"), root.join("dangling")).unwrap();
        std::fs::write(root.join("file.txt"), "x").unwrap();
        let root = root.canonicalize().unwrap();
        (base, root, outside)
    }

    #[test]
    fn new_paths_resolve_their_existing_part_and_create_nothing() {
        let (base, root, outside) = tree("new");
        assert_eq!(resolve_new(&root, "inside/a/b.png", "output").unwrap(), root.join("inside/a/b.png"));
        assert_eq!(resolve_new(&root, "./in/./a", "output").unwrap(), root.join("inside/a"));
        assert_eq!(resolve_new(&root, "fresh/x", "output").unwrap(), root.join("fresh/x"));
        for (bad, words) in [
            ("out/new/f.png", "leads outside"),
            ("out", "leads outside"),
            ("dangling/new/f.png", "dangling"),
            ("file.txt/f.png", "not a folder"),
            ("../x", "relative path"),
        ] {
            let m = resolve_new(&root, bad, "output").unwrap_err();
            assert!(m.starts_with("output ") && m.contains(words), "{bad}: {m}");
        }
        assert!(!root.join("fresh").exists() && !root.join("inside/a").exists(), "resolving creates nothing");
        assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 0);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn outputs_keep_their_own_name_and_folders_are_made_only_under_the_root() {
        let (base, root, outside) = tree("dirs");
        // The folder is followed (in -> inside); the name is not: a rename replaces a link.
        std::os::unix::fs::symlink(outside.join("target.png"), root.join("inside/link.png")).unwrap();
        assert_eq!(output_path(&root, "in/link.png", "output").unwrap(), root.join("inside/link.png"));
        assert_eq!(output_path(&root, "top.png", "output").unwrap(), root.join("top.png"));
        assert!(output_path(&root, "out/f.png", "output").unwrap_err().contains("leads outside"));
        assert!(output_path(&root, "inside", "output").unwrap_err().contains("is a folder"));

        assert_eq!(create_dirs(&root, "in/a/b/c", "output folder").unwrap(), root.join("inside/a/b/c"));
        assert!(root.join("inside/a/b/c").is_dir());
        assert_eq!(create_dirs(&root, "inside/a", "output folder").unwrap(), root.join("inside/a"), "existing folders are fine");
        for bad in ["out/new/deeper", "dangling/new"] {
            let m = create_dirs(&root, bad, "output folder").unwrap_err();
            assert!(m.starts_with("output folder "), "{bad}: {m}");
        }
        assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 0, "nothing was made outside the root");
        assert!(!base.join("nowhere").exists(), "nothing was made through the dangling link");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
