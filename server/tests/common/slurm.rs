//! A single-node Slurm cluster of a test's own (scripts/slurm.sh starts munged, slurmctld and
//! slurmd in a temporary folder; dropping the cluster stops them). Where Slurm cannot start
//! (not installed, not root) [`Cluster::start`] says so and gives None, and the test is skipped,
//! unless RELIT_REQUIRE_SLURM=1 (CI, which installs Slurm) makes that a failure.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use super::{text, TempDir};

pub struct Cluster {
    pub dir: TempDir,
    /// SLURM_CONF for the clients.
    pub conf: PathBuf,
}

fn slurm_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm.sh")
}

impl Cluster {
    /// None (with the reason printed) where Slurm is not installed or cannot run as this user.
    pub fn start(tag: &str) -> Option<Cluster> {
        let dir = TempDir::new(tag);
        let o = Command::new("bash").arg(slurm_script()).arg("start").arg(&dir.0).output().expect("run bash");
        match o.status.code() {
            Some(0) => Some(Cluster { conf: dir.join("slurm.conf"), dir }),
            Some(3) if std::env::var("RELIT_REQUIRE_SLURM").as_deref() != Ok("1") => {
                println!("SKIPPED: no Slurm cluster can start here: {}", text(&o).trim());
                eprintln!("SKIPPED {tag} cluster test: {}", text(&o).trim());
                None
            }
            _ => panic!("scripts/slurm.sh start failed:\n{}", text(&o)),
        }
    }

    /// Stops the daemons and starts a fresh cluster in the same folder (same SLURM_CONF, new
    /// ports): the controller forgets every job, as one restarted without its state does.
    pub fn restart_forgetting(&self) {
        let script = slurm_script();
        let o = Command::new("bash").arg(&script).arg("stop").arg(&self.dir.0).output().expect("run bash");
        assert!(o.status.success(), "scripts/slurm.sh stop: {}", text(&o));
        // slurmctld recovers its jobs from StateSaveLocation: without it they are gone.
        std::fs::remove_dir_all(self.dir.join("state")).unwrap();
        let o = Command::new("bash").arg(&script).arg("start").arg(&self.dir.0).output().expect("run bash");
        assert!(o.status.success(), "scripts/slurm.sh start again: {}", text(&o));
    }

    /// A Slurm client (`squeue`, `scontrol`, ...) against this cluster.
    pub fn client(&self, program: &str, args: &[&str]) -> Output {
        Command::new(program).env("SLURM_CONF", &self.conf).args(args).output().unwrap_or_else(|e| panic!("{program}: {e}"))
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash").arg(slurm_script()).arg("stop").arg(&self.dir.0).output();
    }
}
