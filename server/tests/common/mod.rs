//! What the integration tests share: the real `relit` binary, temporary folders, a baked demo
//! cache, and a real `relit serve` on a free port. (Each test file is its own crate and uses a
//! part of this, hence the allow.)
#![allow(dead_code)]
pub mod client;
pub mod slurm;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// `relit render --no-shadows` of `root`/demo.exr with `rig` (written to `root`/cmp.json, so the
/// rig's relative paths are under `root`) into `out` (its format by extension): the process's
/// output, whatever it did.
pub fn render_demo(root: &Path, rig: &str, out: &Path) -> Output {
    std::fs::write(root.join("cmp.json"), rig).unwrap();
    relit_cmd()
        .args(["render", "--no-shadows", "--cache"])
        .arg(root.join("demo.exr"))
        .arg("--rig")
        .arg(root.join("cmp.json"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The frame of `rig` rendered by [`render_demo`] (PNG -> RGBA8), for comparisons.
pub fn rendered_demo(root: &Path, rig: &str) -> Vec<u8> {
    let out = root.join("cmp.png");
    let o = render_demo(root, rig, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut reader = png::Decoder::new(std::fs::File::open(&out).unwrap()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    reader.next_frame(&mut buf).unwrap();
    buf
}

/// The binary under test.
pub fn relit_cmd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_relit"))
}

/// Runs the binary to completion.
pub fn relit(args: &[&str]) -> Output {
    relit_cmd().args(args).output().expect("run relit")
}

/// stdout then stderr, for messages.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A fresh folder under the system's temporary directory, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("relit-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
    pub fn join(&self, p: &str) -> PathBuf {
        self.0.join(p)
    }
    /// `join` as a string, for command lines.
    pub fn path(&self, p: &str) -> String {
        self.0.join(p).to_str().unwrap().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Bakes the demo set at `res` (e.g. "64x27") without AO into `out` (a version-2 cache).
pub fn bake_demo(out: &Path, res: &str) {
    bake_demo_with(out, res, &[]);
}

/// [`bake_demo`] as a version-1 (flat, scanline) cache, for tests that rewrite a flat file.
pub fn bake_demo_flat(out: &Path, res: &str) {
    bake_demo_with(out, res, &["--flat"]);
}

fn bake_demo_with(out: &Path, res: &str, extra: &[&str]) {
    let o = relit_cmd()
        .args(["bake", "--quiet", "--scene", "demo", "--res", res, "--ao-samples", "0"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "bake: {}", text(&o));
}

/// A real `relit serve` on a free port, killed when dropped.
pub struct Server {
    pub child: Child,
    /// HOST:PORT (or unix:PATH) from its "listening on" line.
    pub addr: String,
}

impl Server {
    /// `relit serve --root ROOT ARGS...`; with no --listen or --unix in `args`, on 127.0.0.1:0.
    pub fn start(root: &Path, args: &[&str]) -> Server {
        Server::start_cmd(relit_cmd(), root, args, None)
    }

    /// [`Server::start`] with the server's log (stderr) written to `log`.
    pub fn start_logged(root: &Path, args: &[&str], log: &Path) -> Server {
        Server::start_cmd(relit_cmd(), root, args, Some(log))
    }

    /// [`Server::start`] from a prepared command (environment variables).
    pub fn start_cmd(mut cmd: Command, root: &Path, args: &[&str], log: Option<&Path>) -> Server {
        cmd.args(["serve", "--root"]).arg(root);
        if !args.iter().any(|a| *a == "--listen" || *a == "--unix") {
            cmd.args(["--listen", "127.0.0.1:0"]);
        }
        let stderr = match log {
            Some(p) => Stdio::from(std::fs::File::create(p).unwrap()),
            None => Stdio::null(),
        };
        let mut child = cmd.args(args).stdout(Stdio::piped()).stderr(stderr).spawn().unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let addr = line.split_whitespace().nth(3).unwrap_or_else(|| panic!("no listening line: {line:?}")).to_string();
        Server { child, addr }
    }
}

impl Server {
    /// The server's resident memory (VmRSS), in bytes.
    pub fn rss(&self) -> u64 {
        rss_of(self.child.id())
    }

    /// [`file_pages_of`] the server.
    pub fn file_pages(&self) -> u64 {
        file_pages_of(self.child.id())
    }

    /// [`memory_of`] the server.
    pub fn memory(&self) -> String {
        memory_of(self.child.id())
    }
}

/// A process's resident memory (VmRSS), in bytes; 0 once it has gone.
pub fn rss_of(pid: u32) -> u64 {
    status_field(pid, "VmRSS") << 10
}

/// The part of a process's resident memory that is mapped files (its libraries' code, paged in
/// as it is first run and out when the kernel likes), in bytes.
pub fn file_pages_of(pid: u32) -> u64 {
    status_field(pid, "RssFile") << 10
}

/// A number from /proc/PID/status (kB for the memory ones); 0 when absent.
fn status_field(pid: u32, name: &str) -> u64 {
    let Ok(status) = std::fs::read_to_string(format!("/proc/{pid}/status")) else { return 0 };
    let line = status.lines().find(|l| l.split(':').next() == Some(name)).unwrap_or("x: 0");
    line.split_whitespace().nth(1).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0)
}

/// Where a process's resident memory is, for a failure message: the heap and other
/// anonymous memory, mapped files (libraries, caches), shared memory, and its threads.
pub fn memory_of(pid: u32) -> String {
    let mib = |f: &str| status_field(pid, f) >> 10;
    format!(
        "RSS {} MiB (anonymous {}, files {}, shared {}), {} threads",
        mib("VmRSS"),
        mib("RssAnon"),
        mib("RssFile"),
        mib("RssShmem"),
        status_field(pid, "Threads")
    )
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
