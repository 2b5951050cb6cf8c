//! `relit serve --farm slurm` on a real single-node Slurm cluster (tests/common/slurm.rs): a job
//! submitted over the protocol becomes an sbatch array job whose frames are bit-identical to
//! `relit render --frames`, ListJobs and WatchJob report its tasks, the journal records its
//! Slurm job id, a killed and restarted server follows the job it had sent without sending it
//! again, CancelJob scancels, a task that fails is reported naming its frame and file, and a
//! job Slurm forgot (its controller restarted without state) is reported lost.
//! Without Slurm the cluster test is skipped (RELIT_REQUIRE_SLURM=1 makes that a failure); the
//! startup refusals run anywhere.
mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::client::Client;
use common::slurm::Cluster;
use common::{bake_demo, relit_cmd, text, Server, TempDir};
use relit_proto::pb::{self, envelope::Body};

const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": {"keys": [[1, [1, 3, 2]], [12, [3, 3, 4]]]},
   "intensity": {"keys": [[1, 10], [12, 20]]}},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4}
]}"#;

/// Frames per job and per task: two array tasks a job.
const FRAMES: i64 = 12;
const CHUNK: &str = "6";

/// How long a job update may take: two tasks of six 64x27 frames take a few seconds; 120 s is a
/// stuck job.
const UPDATE_WAIT: Duration = Duration::from_secs(120);

/// A held job's spec: FRAMES frames of the root's caches into `output`.
fn farm_spec(output: &str) -> pb::JobSpec {
    pb::JobSpec {
        frames: format!("1-{FRAMES}"),
        cache: "shot.####.exr".into(),
        rig: "rig.json".into(),
        output: output.into(),
        no_shadows: true,
        name: "preview".into(),
        ..Default::default()
    }
}

fn state(i: &pb::JobInfo) -> pb::JobState {
    pb::JobState::try_from(i.state).unwrap()
}

/// `relit serve --farm slurm` on `root`, every job submitted held (`--farm-arg=--hold`: the
/// test releases it with scontrol when it is ready to), its log in `log`.
fn serve(cluster: &Cluster, root: &Path, log: &Path) -> Server {
    let mut cmd = relit_cmd();
    cmd.env("SLURM_CONF", &cluster.conf);
    Server::start_cmd(cmd, root, &["--farm", "slurm", "--farm-chunk", CHUNK, "--farm-arg=--hold"], Some(log))
}

/// Slurm's array jobs on the cluster (queued, running or ended recently): `ID NAME` each.
fn slurm_jobs(cluster: &Cluster) -> Vec<String> {
    let o = cluster.client("squeue", &["--noheader", "--states=all", "--format=%F %j"]);
    assert!(o.status.success(), "{}", text(&o));
    let mut jobs: Vec<String> = String::from_utf8_lossy(&o.stdout).lines().map(|l| l.trim().to_string()).collect();
    jobs.sort();
    jobs.dedup();
    jobs
}

fn release(cluster: &Cluster, job: &str) {
    let o = cluster.client("scontrol", &["release", job]);
    assert!(o.status.success(), "scontrol release {job}: {}", text(&o));
}

fn same_frames(root: &Path, folder: &str, frames: impl Iterator<Item = i64>) {
    for f in frames {
        let a = std::fs::read(root.join(format!("{folder}/shot.{f:04}.png"))).unwrap_or_else(|e| panic!("{folder} frame {f}: {e}"));
        let r = std::fs::read(root.join(format!("ref/shot.{f:04}.png"))).unwrap();
        // Bit for bit: the tasks run the same chunk code with the same rig (docs/sequences.md).
        assert!(a == r, "{folder}: frame {f} differs from relit render --frames");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_go_to_slurm_and_a_restarted_server_follows_them() {
    let Some(cluster) = Cluster::start("serve-slurm") else { return };
    let dir = TempDir::new("serve-farm");
    let root = dir.0.canonicalize().unwrap();
    let base = root.join("base.exr");
    bake_demo(&base, "64x27");
    for f in 1..=FRAMES {
        std::fs::copy(&base, root.join(format!("shot.{f:04}.exr"))).unwrap();
    }
    std::fs::write(root.join("rig.json"), RIG).unwrap();
    for folder in ["ref", "a", "b", "c", "d", "e", "f"] {
        std::fs::create_dir_all(root.join(folder)).unwrap();
    }
    let o = relit_cmd()
        .args(["render", "--no-shadows", "--frames", &format!("1-{FRAMES}"), "--cache"])
        .arg(root.join("shot.####.exr"))
        .arg("--rig")
        .arg(root.join("rig.json"))
        .arg("--out")
        .arg(root.join("ref/shot.####.png"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let log = root.join("serve.log");
    let server_log = || std::fs::read_to_string(&log).unwrap_or_default();

    // A job over the protocol becomes a Slurm array job of two tasks.
    let server = serve(&cluster, &root, &log);
    let mut c = Client::hello(&server.addr).await;
    let a = c.accepted_job(farm_spec("a/shot.####.png")).await;
    assert!(!a.slurm_job.is_empty() && a.slurm_job.bytes().all(|b| b.is_ascii_digit()), "no Slurm job id: {a:?}");
    assert_eq!((state(&a), a.frames_total), (pb::JobState::JobQueued, FRAMES as u32));
    let journal = |job: u64| std::fs::read_to_string(root.join(format!(".relit-jobs/{job:06}/journal"))).unwrap();
    assert!(journal(a.job).lines().any(|l| l == format!("slurm {}", a.slurm_job)), "the journal has the Slurm job id:\n{}", journal(a.job));
    let farm_dir = root.join(".relit-jobs/slurm");
    let script = std::fs::read_to_string(farm_dir.join(format!("{}.sbatch", a.slurm_job))).unwrap();
    assert!(script.contains("#SBATCH --array=0-1") && script.contains("--chunk 6"), "{script}");
    // Held: ListJobs shows both tasks pending, with Slurm's reason.
    let t0 = Instant::now();
    let listed = loop {
        let l = c.list_jobs().await;
        if l[0].tasks.len() == 2 {
            break l;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "no tasks listed: {l:?}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    for (k, t) in listed[0].tasks.iter().enumerate() {
        assert_eq!((t.task, t.state.as_str(), t.frames_total), (k as u32, "PENDING", 6), "{t:?}");
        assert!(t.reason.contains("Held"), "a held task says why it waits: {t:?}");
    }
    assert_eq!(listed[0].tasks[1].frames, "7-12");
    // Task 0 alone runs: the job is RUNNING with its six frames done and task 1 still held.
    release(&cluster, &format!("{}_0", a.slurm_job));
    let seen =
        c.watch_job_until(a.job, UPDATE_WAIT, |i| i.frames_done == 6 && i.tasks.first().is_some_and(|t| t.state == "COMPLETED")).await;
    let half = seen.last().unwrap();
    assert_eq!(state(half), pb::JobState::JobRunning, "{half:?}\n{}", server_log());
    assert_eq!((half.tasks[0].frames_done, half.tasks[1].state.as_str(), half.tasks[1].frames_done), (6, "PENDING", 0), "{:?}", half.tasks);
    let mut frames: Vec<i64> = half.outputs.iter().map(|o| o.frame).collect();
    frames.sort_unstable();
    assert_eq!(frames, (1..=6).collect::<Vec<_>>());
    let listed = c.list_jobs().await;
    assert_eq!((state(&listed[0]), listed[0].frames_done), (pb::JobState::JobRunning, 6), "ListJobs reports the progress too");
    release(&cluster, &format!("{}_1", a.slurm_job));
    let seen = c.watch_job_until(a.job, UPDATE_WAIT, |_| false).await;
    let last = seen.last().unwrap();
    assert_eq!(state(last), pb::JobState::JobDone, "{last:?}\n{}", server_log());
    assert_eq!(last.frames_done, FRAMES as u32);
    let mut frames: Vec<i64> = last.outputs.iter().map(|o| o.frame).collect();
    frames.sort_unstable();
    assert_eq!(frames, (1..=FRAMES).collect::<Vec<_>>(), "every frame once in the job's outputs");
    assert!(last.tasks.iter().all(|t| t.state == "COMPLETED" && t.frames_done == 6), "{:?}", last.tasks);
    // frames_done never went back.
    assert!(seen.windows(2).all(|w| w[0].frames_done <= w[1].frames_done), "{:?}", seen.iter().map(|i| i.frames_done).collect::<Vec<_>>());
    same_frames(&root, "a", 1..=FRAMES);
    let listed = c.list_jobs().await;
    assert_eq!((state(&listed[0]), listed[0].frames_done, listed[0].tasks.len()), (pb::JobState::JobDone, FRAMES as u32, 2));
    // The service's farm folder is relit farm's: its commands read the service's jobs.
    let o =
        relit_cmd().env("SLURM_CONF", &cluster.conf).args(["farm", "status", &a.slurm_job, "--farm-dir"]).arg(&farm_dir).output().unwrap();
    assert!(o.status.success() && text(&o).contains("12 of 12 frames done (100%) in 2 tasks of 6"), "{}", text(&o));
    let j = journal(a.job);
    for f in 1..=FRAMES {
        assert_eq!(j.lines().filter(|l| *l == format!("done {f} a/shot.{f:04}.png")).count(), 1, "frame {f} journaled once:\n{j}");
    }
    assert!(j.lines().last().unwrap().starts_with("finished "), "{j}");

    // A second job, sent held; the server is killed (SIGKILL) and Slurm runs the job while it
    // is down. The restarted server follows the same Slurm job and sends nothing again.
    let b = c.accepted_job(farm_spec("b/shot.####.png")).await;
    drop(c);
    drop(server);
    let before = slurm_jobs(&cluster);
    assert_eq!(before.iter().filter(|l| l.starts_with(&format!("{} ", b.slurm_job))).count(), 1, "{before:?}");
    // A server that renders its jobs itself leaves a job sent to Slurm alone (it would render
    // it a second time), says where it is, and will not cancel it.
    let local = Server::start_logged(&root, &[], &root.join("local.log"));
    let mut c = Client::hello(&local.addr).await;
    let listed = c.list_jobs().await;
    assert_eq!(state(&listed[1]), pb::JobState::JobQueued, "{:?}", listed[1]);
    assert!(listed[1].error.contains(&format!("sent to Slurm as job {}", b.slurm_job)), "{:?}", listed[1]);
    match c.reply(Body::CancelJob(pb::CancelJob { job: b.job })).await {
        Body::Error(e) => assert!(e.message.contains("relit farm cancel"), "{e:?}"),
        other => panic!("a local server cancelled a Slurm job: {other:?}"),
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_eq!(std::fs::read_dir(root.join("b")).unwrap().count(), 0, "the local server rendered the Slurm job");
    drop(c);
    drop(local);
    release(&cluster, &b.slurm_job);
    let server = serve(&cluster, &root, &log);
    let mut c = Client::hello(&server.addr).await;
    let listed = c.list_jobs().await;
    assert_eq!(
        listed.iter().map(|i| (i.job, i.slurm_job.as_str())).collect::<Vec<_>>(),
        vec![(a.job, a.slurm_job.as_str()), (b.job, b.slurm_job.as_str())]
    );
    assert_eq!(state(&listed[0]), pb::JobState::JobDone);
    let seen = c.watch_job_until(b.job, UPDATE_WAIT, |_| false).await;
    let last = seen.last().unwrap();
    assert_eq!((state(last), last.frames_done), (pb::JobState::JobDone, FRAMES as u32), "{last:?}\n{}", server_log());
    same_frames(&root, "b", 1..=FRAMES);
    let after = slurm_jobs(&cluster);
    assert_eq!(after, before, "the restarted server sent a job to Slurm again");
    let records =
        std::fs::read_dir(&farm_dir).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".json")).count();
    assert_eq!(records, 2, "one sbatch per job");
    assert_eq!(journal(b.job).lines().filter(|l| l.starts_with("slurm ")).count(), 1, "{}", journal(b.job));

    // A task whose cache went missing after submission fails, naming the frame and the file;
    // the other task's frames are done.
    let cjob = c.accepted_job(farm_spec("c/shot.####.png")).await;
    std::fs::rename(root.join("shot.0009.exr"), root.join("shot.0009.away")).unwrap();
    release(&cluster, &cjob.slurm_job);
    let seen = c.watch_job_until(cjob.job, UPDATE_WAIT, |_| false).await;
    let last = seen.last().unwrap();
    std::fs::rename(root.join("shot.0009.away"), root.join("shot.0009.exr")).unwrap();
    assert_eq!(state(last), pb::JobState::JobFailed, "{last:?}");
    assert!(last.error.contains("task 1 (frames 7-12) FAILED: frame 9: ") && last.error.contains("shot.0009.exr"), "{}", last.error);
    assert_eq!(last.frames_done, 8, "frames 1-6 and 7-8: {last:?}");
    assert_eq!((last.tasks[0].state.as_str(), last.tasks[1].state.as_str()), ("COMPLETED", "FAILED"), "{:?}", last.tasks);
    assert!(journal(cjob.job).lines().last().unwrap().starts_with("failed "), "{}", journal(cjob.job));

    // CancelJob scancels the Slurm job: its tasks never run.
    let d = c.accepted_job(farm_spec("d/shot.####.png")).await;
    assert!(matches!(c.reply(Body::CancelJob(pb::CancelJob { job: d.job })).await, Body::Ack(_)));
    let listed = c.list_jobs().await;
    assert_eq!(state(&listed[3]), pb::JobState::JobCancelled, "{:?}", listed[3]);
    let o = cluster.client("squeue", &["--noheader", "--jobs", &d.slurm_job, "--format=%T"]);
    let states = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(states.lines().all(|s| s.trim() == "CANCELLED"), "scancel: {states}");
    assert_eq!(std::fs::read_dir(root.join("d")).unwrap().count(), 0, "a cancelled held job rendered");

    // A job Slurm loses: the controller restarts without its state while the job is queued.
    // Its tasks left no log, no output and no error; the job fails saying so, naming the frames.
    let e = c.accepted_job(farm_spec("e/shot.####.png")).await;
    cluster.restart_forgetting();
    let seen = c.watch_job_until(e.job, UPDATE_WAIT, |_| false).await;
    let last = seen.last().unwrap();
    assert_eq!(state(last), pb::JobState::JobFailed, "{last:?}");
    assert!(last.error.contains("tasks 0,1 ended without frames 1-12") && last.error.contains("lost"), "{}", last.error);
    assert!(last.tasks.iter().all(|t| t.state == "INCOMPLETE"), "{:?}", last.tasks);
    // The fresh controller numbers jobs from 1 again: a new job gets the first job's id, whose
    // record and logs are set aside rather than written over.
    let f = c.accepted_job(farm_spec("f/shot.####.png")).await;
    assert_eq!(f.slurm_job, a.slurm_job, "a controller without state numbers jobs again from its first id");
    let aside: Vec<_> = std::fs::read_dir(farm_dir.join("replaced")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(aside.len(), 1, "{aside:?}");
    let old = std::fs::read_to_string(aside[0].join(format!("{}.json", a.slurm_job))).unwrap();
    assert!(old.contains("/a/shot.####.png"), "{old}");
    assert!(aside[0].join(format!("logs/{}_0.log", a.slurm_job)).is_file());
    let new = std::fs::read_to_string(farm_dir.join(format!("{}.json", f.slurm_job))).unwrap();
    assert!(new.contains("/f/shot.####.png"), "{new}");
    assert!(matches!(c.reply(Body::CancelJob(pb::CancelJob { job: f.job })).await, Body::Ack(_)));
    assert_eq!(state(&c.list_jobs().await[0]), pb::JobState::JobDone, "an ended job stays as it ended");
    drop(c);
    drop(server);

    // Slurm refusing a job refuses the SubmitJob with Slurm's message, and leaves no job.
    let mut cmd = relit_cmd();
    cmd.env("SLURM_CONF", &cluster.conf);
    let server = Server::start_cmd(cmd, &root, &["--farm", "slurm", "--farm-arg=--gpus-per-task=1"], Some(&log));
    let mut c = Client::hello(&server.addr).await;
    let spec = pb::JobSpec {
        frames: "1-2".into(),
        cache: "shot.####.exr".into(),
        rig: "rig.json".into(),
        output: "e/r.####.png".into(),
        ..Default::default()
    };
    match c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(spec) })).await {
        Body::Error(e) => assert!(e.message.starts_with("sbatch ") && e.message.to_lowercase().contains("gres"), "{e:?}"),
        other => panic!("a job Slurm refuses was accepted: {other:?}"),
    }
    assert_eq!(c.list_jobs().await.len(), 6, "the refused job is not listed");
    drop(server);
    // A partition the cluster lacks is a startup error.
    let o = relit_cmd()
        .env("SLURM_CONF", &cluster.conf)
        .args(["serve", "--root"])
        .arg(&root)
        .args(["--listen", "127.0.0.1:0", "--farm", "slurm", "--farm-partition", "nosuch"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--farm-partition nosuch: Slurm has no such partition"), "{}", text(&o));
}

#[test]
fn bad_farm_options_are_refused_at_start() {
    let dir = TempDir::new("serve-farm-bad");
    let serve = |args: &[&str], path: &str| {
        let mut cmd = relit_cmd();
        cmd.env("PATH", path).args(["serve", "--root"]).arg(&dir.0).args(["--listen", "127.0.0.1:0"]).args(args);
        cmd.output().unwrap()
    };
    let path = std::env::var("PATH").unwrap_or_default();
    for (args, want) in [
        (&["--farm", "pbs"][..], "invalid value 'pbs' for '--farm <FARM>'"),
        (&["--farm-chunk", "5"][..], "--farm-chunk goes with --farm slurm"),
        (&["--farm", "slurm", "--farm-chunk", "0"][..], "--farm-chunk 0: a task needs at least 1 frame"),
        (&["--farm", "slurm", "--farm-arg", "time=1"][..], "--farm-arg \"time=1\": expected one sbatch option"),
    ] {
        let o = serve(args, &path);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: no {want:?} in {}", text(&o));
    }
    // No Slurm clients on PATH: the server says so and does not start.
    let empty = dir.join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let o = serve(&["--farm", "slurm"], empty.to_str().unwrap());
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("--farm slurm: sbatch is not on PATH"), "{}", text(&o));
}
