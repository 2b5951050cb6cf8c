//! The relit binary loads librelit_engine.so from ../lib beside itself once CMake has copied it
//! to build/bin, and from the build tree's library directory when run from cargo's target dir.
//! It also records the git revision the binary is built from (`relit --version`).
fn main() {
    git_revision();
    println!("cargo:rustc-link-arg-bins=-Wl,-rpath,$ORIGIN/../lib");
    if let Ok(dir) = std::env::var("DEP_RELIT_ENGINE_LIB_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}

/// `RELIT_GIT_REV`: the checkout's commit (12 hex digits; uncommitted changes are not marked,
/// so that staging a file does not rebuild the binary), or "unknown" outside a git checkout (a
/// source tarball) or without git.
fn git_revision() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let rev = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=RELIT_GIT_REV={rev}");
    // A new commit or checkout moves HEAD or the ref it names.
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        let dir = std::path::Path::new(&dir);
        let dir = if dir.is_absolute() { dir.to_path_buf() } else { std::path::Path::new("..").join(dir) };
        println!("cargo:rerun-if-changed={}", dir.join("HEAD").display());
        if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={}", dir.join(head).display());
        }
    }
}
