//! The server's root directory as a sandbox. Everything a client or a job names (caches, rigs,
//! images, scenes, outputs) is a path relative to the root, and nothing outside it is read or
//! written: not through `..`, not through an absolute path, not through a symlink that leads out.
use std::path::{Component, Path, PathBuf};

/// An existing file or folder `rel` under `root` (canonical, so symlinks are followed and
/// checked), refusing anything that leaves it. `root` must be canonical.
pub fn resolve(root: &Path, rel: &str) -> Result<PathBuf, String> {
    if rel.is_empty() {
        return Err("empty path".into());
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
}
