//! Render-farm jobs through the service: submitted, watched, listed, cancelled, and journaled
//! so that a server killed (SIGKILL) in the middle of a job resumes it after a restart and
//! finishes it with every frame written exactly once (frames finished before the kill are not
//! rendered again), each frame equal to `relit render --frames` of the same frame.
mod common;

use std::collections::HashMap;
use std::os::unix::fs::MetadataExt;
use std::time::{Duration, Instant};

use common::client::Client;
use common::{bake_demo, relit_cmd as relit, Server, TempDir};
use relit_proto::pb::{self, envelope::Body, ErrorCode};

/// A root with caches shot.0001..N.exr (one bake, copied: bake has no per-frame camera) and
/// an animated rig.
fn root(tag: &str, frames: u32) -> TempDir {
    let dir = TempDir::new(&format!("jobs-{tag}"));
    std::fs::create_dir_all(dir.join("out")).unwrap();
    let base = dir.join("base.exr");
    bake_demo(&base, "64x27");
    for f in 1..=frames {
        std::fs::copy(&base, dir.join(&format!("shot.{f:04}.exr"))).unwrap();
    }
    std::fs::write(dir.join("rig.json"), RIG).unwrap();
    dir
}

const RIG: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": {"keys": [[1, [1, 3, 2]], [40, [3, 3, 4]]]},
   "intensity": {"keys": [[1, 10], [40, 20]]}},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4}
]}"#;

/// How long a job update may take: a few 64x27 frames render in well under a second each.
const JOB_WAIT: Duration = Duration::from_secs(60);

fn spec(frames: &str) -> pb::JobSpec {
    pb::JobSpec {
        frames: frames.into(),
        cache: "shot.####.exr".into(),
        rig: "rig.json".into(),
        output: "out/shot.####.png".into(),
        no_shadows: true,
        name: "preview".into(),
        ..Default::default()
    }
}

fn error_of(b: Body) -> (i32, String) {
    match b {
        Body::Error(e) => (e.code, e.message),
        other => panic!("expected an error, got {other:?}"),
    }
}

fn state(i: &pb::JobInfo) -> pb::JobState {
    pb::JobState::try_from(i.state).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_server_resumes_its_job_and_every_frame_is_written_exactly_once() {
    let frames = 40;
    let root = root("resume", frames);
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let job = match c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(spec(&format!("1-{frames}"))) })).await {
        Body::JobInfo(i) => {
            assert_eq!((i.frames_total, state(&i)), (frames, pb::JobState::JobQueued));
            i.job
        }
        other => panic!("{other:?}"),
    };
    assert!(matches!(c.reply(Body::WatchJob(pb::WatchJob { job, enabled: true })).await, Body::Ack(_)));
    // Kill the server (SIGKILL: no chance to tidy up) once a few frames are done.
    let before = loop {
        let i = c.pushed_job(JOB_WAIT).await;
        assert_ne!(state(&i), pb::JobState::JobDone, "the job finished before the kill: make it longer");
        if i.frames_done >= 5 {
            break i;
        }
    };
    drop(server);
    let done_before: Vec<(i64, String)> = before.outputs.iter().map(|o| (o.frame, o.output.clone())).collect();
    let inodes: HashMap<i64, (u64, i64)> = done_before
        .iter()
        .map(|(f, out)| {
            let m = std::fs::metadata(root.0.join(out)).unwrap_or_else(|e| panic!("frame {f} reported done: {out}: {e}"));
            (*f, (m.ino(), m.mtime_nsec()))
        })
        .collect();

    // Restarted on the same root: the job resumes by itself.
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let listed = c.list_jobs().await;
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0].job, job);
    assert!(listed[0].frames_done < frames, "the job had finished before the kill: make it longer");
    assert!(listed[0].frames_done >= 5, "frames reported done before the kill are still done: {:?}", listed[0]);
    assert!(matches!(c.reply(Body::WatchJob(pb::WatchJob { job, enabled: true })).await, Body::Ack(_)));
    let t0 = Instant::now();
    let last = loop {
        let i = c.pushed_job(JOB_WAIT).await;
        if state(&i) == pb::JobState::JobDone {
            break i;
        }
        assert!(matches!(state(&i), pb::JobState::JobQueued | pb::JobState::JobRunning), "{i:?}");
        assert!(t0.elapsed() < Duration::from_secs(120), "the resumed job did not finish");
    };
    assert_eq!(last.frames_done, frames);
    let mut seen: Vec<i64> = last.outputs.iter().map(|o| o.frame).collect();
    seen.sort_unstable();
    assert_eq!(seen, (1..=frames as i64).collect::<Vec<_>>(), "every frame once in the job's outputs");
    // The journal says each frame was finished exactly once.
    let journal = std::fs::read_to_string(root.0.join(format!(".relit-jobs/{job:06}/journal"))).unwrap();
    for f in 1..=frames {
        let n = journal.lines().filter(|l| l.split(' ').nth(1) == Some(&f.to_string()) && l.starts_with("done ")).count();
        assert_eq!(n, 1, "frame {f} journaled done {n} times:\n{journal}");
    }
    // Frames finished before the kill were not rendered again: the same files.
    for (f, out) in &done_before {
        let m = std::fs::metadata(root.0.join(out)).unwrap();
        assert_eq!((m.ino(), m.mtime_nsec()), inodes[f], "frame {f} was written again after the restart");
    }
    // No temporary file is left, and every frame is whole and equals relit render --frames.
    let names: Vec<String> =
        std::fs::read_dir(root.0.join("out")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.starts_with(".~")), "{names:?}");
    assert_eq!(names.len(), frames as usize);
    let check = root.0.join("check");
    std::fs::create_dir_all(&check).unwrap();
    let o = relit()
        .args(["render", "--no-shadows", "--frames", "3,30", "--cache"])
        .arg(root.0.join("shot.####.exr"))
        .arg("--rig")
        .arg(root.0.join("rig.json"))
        .arg("--out")
        .arg(check.join("f.####.png"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [3, 30] {
        let a = std::fs::read(root.0.join(format!("out/shot.{f:04}.png"))).unwrap();
        let b = std::fs::read(check.join(format!("f.{f:04}.png"))).unwrap();
        assert_eq!(a, b, "frame {f}: the job's file and relit render's differ");
    }
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_are_checked_cancelled_and_listed() {
    let root = root("cancel", 3);
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    // Refusals name what is wrong.
    let cases: [(pb::JobSpec, ErrorCode, &str); 6] = [
        (spec("3-1"), ErrorCode::BadInput, "frames"),
        (pb::JobSpec { cache: "../shot.####.exr".into(), ..spec("1-3") }, ErrorCode::Path, "relative path under the server's root"),
        (spec("1-4"), ErrorCode::Path, "frame 4: cache"),
        (pb::JobSpec { output: "out/shot.png".into(), ..spec("1-3") }, ErrorCode::BadInput, "frame number"),
        (pb::JobSpec { output: "out/shot.####.tif".into(), ..spec("1-3") }, ErrorCode::BadInput, ".png or .exr"),
        (pb::JobSpec { rig: "nope.json".into(), ..spec("1-3") }, ErrorCode::Path, "nope.json"),
    ];
    for (s, code, words) in cases {
        let (got, m) = error_of(c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(s.clone()) })).await);
        assert_eq!(got, code as i32, "{s:?}: {m}");
        assert!(m.contains(words), "{s:?}: {m}");
    }
    std::fs::write(
        root.0.join("bad_rig.json"),
        r#"{"relit_rig": 1, "lights": [{"name": "k", "type": "omni", "position": [0, 1, 0], "intensity": -1}]}"#,
    )
    .unwrap();
    let (got, m) =
        error_of(c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(pb::JobSpec { rig: "bad_rig.json".into(), ..spec("1-3") }) })).await);
    assert_eq!(got, ErrorCode::BadRig as i32);
    assert!(m.contains("intensity"), "{m}");
    // Jobs run one at a time: a job queued behind another can be cancelled before it starts.
    let first = match c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(spec("1-3")) })).await {
        Body::JobInfo(i) => i.job,
        other => panic!("{other:?}"),
    };
    let second = match c
        .reply(Body::SubmitJob(pb::SubmitJob { spec: Some(pb::JobSpec { output: "out/b.####.png".into(), ..spec("1-3") }) }))
        .await
    {
        Body::JobInfo(i) => i.job,
        other => panic!("{other:?}"),
    };
    assert!(second > first);
    // A third job, whose second cache is gone by the time it runs: it fails naming the frame
    // and the file, and keeps the frame it finished.
    for f in 1..=2 {
        std::fs::copy(root.join("shot.0001.exr"), root.join(&format!("lone.{f:04}.exr"))).unwrap();
    }
    let lone = pb::JobSpec { cache: "lone.####.exr".into(), output: "out/c.####.png".into(), ..spec("1-2") };
    let third = match c.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(lone) })).await {
        Body::JobInfo(i) => i.job,
        other => panic!("{other:?}"),
    };
    std::fs::remove_file(root.join("lone.0002.exr")).unwrap();
    let cancelled = c.reply(Body::CancelJob(pb::CancelJob { job: second })).await;
    assert!(matches!(cancelled, Body::Ack(_)), "{cancelled:?}");
    assert!(matches!(c.reply(Body::WatchJob(pb::WatchJob { job: first, enabled: true })).await, Body::Ack(_)));
    loop {
        let i = c.pushed_job(JOB_WAIT).await;
        if state(&i) == pb::JobState::JobDone {
            assert_eq!(i.outputs.len(), 3);
            break;
        }
    }
    assert!(matches!(c.reply(Body::WatchJob(pb::WatchJob { job: third, enabled: true })).await, Body::Ack(_)));
    let failed = loop {
        let i = c.pushed_job(JOB_WAIT).await;
        if i.job == third && state(&i) == pb::JobState::JobFailed {
            break i;
        }
        assert_ne!(state(&i), pb::JobState::JobDone, "{i:?}");
    };
    assert!(failed.error.contains("frame 2") && failed.error.contains("lone.0002.exr"), "{}", failed.error);
    assert_eq!(failed.outputs.iter().map(|o| o.frame).collect::<Vec<_>>(), vec![1]);
    assert!(root.join("out/c.0001.png").is_file() && !root.join("out/c.0002.png").exists());
    let jobs = c.list_jobs().await;
    assert_eq!(jobs.iter().map(|j| j.job).collect::<Vec<_>>(), vec![first, second, third]);
    assert!(jobs.iter().all(|j| j.owner == "local"), "without tokens every client is local: {jobs:?}");
    assert_eq!(state(&jobs[1]), pb::JobState::JobCancelled);
    let (code, m) = error_of(c.reply(Body::CancelJob(pb::CancelJob { job: second })).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    assert!(m.contains("already ended"), "{m}");
    let (code, _) = error_of(c.reply(Body::CancelJob(pb::CancelJob { job: 999 })).await);
    assert_eq!(code, ErrorCode::BadInput as i32);
    drop(server);
}

/// A job of 40 frames on the root's shot: it holds the runner (one job at a time) while a test
/// changes files under jobs queued behind it, and is cancelled after. At 64x27 it runs for
/// seconds on lavapipe; the changes take milliseconds.
fn blocker() -> pb::JobSpec {
    pb::JobSpec { output: "out/blocker.####.png".into(), name: "blocker".into(), ..spec("1-40") }
}

/// Cancels the blocker, which must still be running (else the test did not test the case).
async fn unblock(c: &mut Client, job: u64) {
    let r = c.reply(Body::CancelJob(pb::CancelJob { job })).await;
    assert!(matches!(r, Body::Ack(_)), "the blocker had ended before the files changed: make it longer ({r:?})");
}

fn refused(b: Body, code: ErrorCode, words: &[&str]) -> String {
    let (got, m) = error_of(b);
    assert_eq!(got, code as i32, "{m}");
    for w in words {
        assert!(m.contains(w), "{w:?} not in {m:?}");
    }
    m
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn outputs_never_overwrite_what_sessions_and_jobs_read_nor_files_no_job_wrote() {
    let root = root("inputs", 40);
    let cookie = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/rigs/cookie.png");
    std::fs::copy(&cookie, root.join("cookie.png")).unwrap();
    std::fs::write(
        root.join("cookie_rig.json"),
        r#"{"relit_rig": 1, "lights": [{"name": "key", "type": "spot", "position": [2, 3, 3], "aim": [0, 0.8, -1], "intensity": 20, "cookie": "cookie.png"}]}"#,
    )
    .unwrap();
    let cache_before = std::fs::read(root.join("shot.0002.exr")).unwrap();
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;

    // The job's own inputs, even with overwrite: its caches, the images its rig loads.
    let own_cache = pb::JobSpec { output: "shot.####.exr".into(), overwrite: true, ..spec("1-3") };
    refused(c.submit_job(own_cache).await, ErrorCode::BadInput, &["shot.0001.exr", "cache"]);
    let own_cookie = pb::JobSpec { rig: "cookie_rig.json".into(), output: "cookie.png".into(), overwrite: true, ..spec("1") };
    refused(c.submit_job(own_cookie).await, ErrorCode::BadInput, &["cookie.png", "image"]);

    // A cache an open session reads, until the session has gone.
    let opened = c.reply(Body::OpenSession(pb::OpenSession { cache: "base.exr".into(), no_shadows: true, ..Default::default() })).await;
    let Body::SessionOpened(session) = opened else { panic!("{opened:?}") };
    let over_session = pb::JobSpec { cache: "shot.0001.exr".into(), output: "base.exr".into(), overwrite: true, ..spec("1") };
    refused(c.submit_job(over_session.clone()).await, ErrorCode::BadInput, &["base.exr", &format!("session {}", session.session)]);
    assert!(matches!(c.reply(Body::CloseSession(pb::CloseSession { session: session.session })).await, Body::Ack(_)));
    // The session's render thread lets go of the cache as it winds down (not within the Ack).
    let t0 = Instant::now();
    let replaced = loop {
        match c.submit_job(over_session.clone()).await {
            Body::JobInfo(i) => break i,
            Body::Error(e) if e.message.contains("session") && t0.elapsed() < Duration::from_secs(30) => {
                tokio::time::sleep(Duration::from_millis(50)).await
            }
            other => panic!("a closed session's cache still refused: {other:?}"),
        }
    };
    assert_eq!(state(&c.ended_job(replaced.job, JOB_WAIT).await), pb::JobState::JobDone);

    // Another job's inputs: the blocker reads shot.0001..40.exr while it has not ended.
    let blocker = c.accepted_job(blocker()).await.job;
    let over_job = pb::JobSpec { cache: "base.exr".into(), output: "shot.####.exr".into(), overwrite: true, ..spec("2-3") };
    refused(c.submit_job(over_job).await, ErrorCode::BadInput, &["shot.0002.exr", &format!("job {blocker}")]);

    // An existing file no job wrote: refused, naming it, unless the spec says overwrite.
    std::fs::write(root.join("out/keep.0002.png"), b"not a job's").unwrap();
    let keep = pb::JobSpec { output: "out/keep.####.png".into(), ..spec("1-3") };
    refused(c.submit_job(keep.clone()).await, ErrorCode::BadInput, &["out/keep.0002.png", "frame 2", "no relit job wrote it"]);
    // The same file appearing while the job waits in the queue: refused before the write.
    let late = c.accepted_job(pb::JobSpec { output: "out/late.####.png".into(), ..spec("1-2") }).await.job;
    std::fs::write(root.join("out/late.0002.png"), b"a TD's file").unwrap();
    let kept = c.accepted_job(pb::JobSpec { overwrite: true, ..keep.clone() }).await.job;
    unblock(&mut c, blocker).await;
    let failed = c.ended_job(late, JOB_WAIT).await;
    assert_eq!(state(&failed), pb::JobState::JobFailed, "{failed:?}");
    assert!(failed.error.contains("out/late.0002.png") && failed.error.contains("no relit job wrote it"), "{}", failed.error);
    assert_eq!(std::fs::read(root.join("out/late.0002.png")).unwrap(), b"a TD's file");
    assert_eq!(state(&c.ended_job(kept, JOB_WAIT).await), pb::JobState::JobDone);
    assert_ne!(std::fs::read(root.join("out/keep.0002.png")).unwrap(), b"not a job's", "overwrite replaced it");
    // Files a job wrote may be written again without overwrite.
    let again = c.accepted_job(keep).await.job;
    assert_eq!(state(&c.ended_job(again, JOB_WAIT).await), pb::JobState::JobDone);
    assert!(std::fs::read(root.join("shot.0002.exr")).unwrap() == cache_before, "a cache was written over");
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_submissions_are_all_accepted_each_with_its_own_journal() {
    let root = root("concurrent", 2);
    let server = Server::start(&root.0, &[]);
    // More clients than cores, each with its own rig, all submitting at once (8 lost 7 jobs).
    let clients = 12;
    let rigs: Vec<String> = (0..clients).map(|i| RIG.replace("\"intensity\": 4", &format!("\"intensity\": {}", i + 1))).collect();
    for (i, r) in rigs.iter().enumerate() {
        std::fs::write(root.join(&format!("rig{i}.json")), r).unwrap();
    }
    let mut connected = Vec::new();
    for _ in 0..clients {
        connected.push(Client::hello(&server.addr).await);
    }
    let start = std::sync::Arc::new(tokio::sync::Barrier::new(clients));
    let tasks: Vec<_> = connected
        .into_iter()
        .enumerate()
        .map(|(i, mut c)| {
            let start = start.clone();
            tokio::spawn(async move {
                let s = pb::JobSpec {
                    rig: format!("rig{i}.json"),
                    output: format!("out/c{i}.####.png"),
                    name: format!("client {i}"),
                    ..spec("1-2")
                };
                start.wait().await;
                (i, c.submit_job(s).await)
            })
        })
        .collect();
    let mut ids = Vec::new();
    for t in tasks {
        let (i, reply) = t.await.unwrap();
        let Body::JobInfo(info) = reply else { panic!("client {i}'s job refused: {reply:?}") };
        let dir = root.join(&format!(".relit-jobs/{:06}", info.job));
        let spec: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("spec.json")).unwrap()).unwrap();
        assert_eq!(
            (spec["name"].as_str(), spec["output"].as_str()),
            (Some(format!("client {i}").as_str()), Some(format!("out/c{i}.####.png").as_str())),
            "job {}",
            info.job
        );
        assert_eq!(std::fs::read_to_string(dir.join("rig.json")).unwrap(), rigs[i], "job {} holds another client's rig", info.job);
        ids.push(info.job);
    }
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), clients, "job ids are distinct: {ids:?}");
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn recovery_finishes_or_removes_every_temporary_file_a_kill_left() {
    let root = root("recover", 3);
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let a = c.accepted_job(pb::JobSpec { output: "out/a.####.png".into(), ..spec("1-3") }).await.job;
    let d = c.accepted_job(pb::JobSpec { output: "out/d.####.png".into(), ..spec("1") }).await.job;
    assert_eq!(state(&c.ended_job(a, JOB_WAIT).await), pb::JobState::JobDone);
    assert_eq!(state(&c.ended_job(d, JOB_WAIT).await), pb::JobState::JobDone);
    drop(server);

    // What a SIGKILL leaves, made by hand (a kill cannot be aimed between two syscalls): job a
    // journaled frame 3 done but was killed before the rename, over an older frame 3 there;
    // its frame 2 was being written and not journaled; job d had ended; job 77's journal is
    // gone; `relit render` is writing a file of its own.
    let out = |n: &str| root.join(&format!("out/{n}"));
    let journal = root.join(&format!(".relit-jobs/{a:06}/journal"));
    let lines: Vec<String> = std::fs::read_to_string(&journal)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("done 2 ") && !l.starts_with("finished"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&journal, lines.concat()).unwrap();
    let fresh = std::fs::read(out("a.0003.png")).unwrap();
    std::fs::rename(out("a.0003.png"), out(&format!(".~a.0003.png.job{a}.tmp"))).unwrap();
    std::fs::copy(out("a.0001.png"), out("a.0003.png")).unwrap(); // the stale frame
    std::fs::rename(out("a.0002.png"), out(&format!(".~a.0002.png.job{a}.tmp"))).unwrap();
    std::fs::write(out(&format!(".~.~a.0002.png.job{a}.tmp.999999.tmp")), b"half a PNG").unwrap();
    std::fs::write(out(&format!(".~d.0005.png.job{d}.tmp")), b"ended").unwrap();
    std::fs::create_dir_all(out("sub")).unwrap();
    std::fs::write(out("sub/.~x.0001.png.job77.tmp"), b"no journal").unwrap();
    std::fs::write(out(".~cli.0001.png.4242.tmp"), b"relit render's").unwrap();

    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let last = c.ended_job(a, JOB_WAIT).await;
    assert_eq!((state(&last), last.frames_done), (pb::JobState::JobDone, 3), "{last:?}");
    assert!(std::fs::read(out("a.0003.png")).unwrap() == fresh, "frame 3 kept the stale image");
    assert!(out("a.0002.png").is_file(), "frame 2 rendered again");
    let mut left: Vec<String> = Vec::new();
    for dir in [out(""), out("sub")] {
        left.extend(
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with(".~")),
        );
    }
    assert_eq!(left, vec![".~cli.0001.png.4242.tmp".to_string()], "job temporary files left");
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_symlinked_output_folder_is_refused_before_anything_is_created() {
    let root = root("symlink", 40);
    let outside = TempDir::new("jobs-symlink-outside");
    std::os::unix::fs::symlink(&outside.0, root.join("link")).unwrap();
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    let out_link = pb::JobSpec { output: "link/new/f.####.png".into(), ..spec("1-2") };
    refused(c.submit_job(out_link).await, ErrorCode::Path, &["link", "outside the server's root"]);
    // A folder that becomes a symlink out while its job waits: checked again before the write.
    let blocker = c.accepted_job(blocker()).await.job;
    let later = c.accepted_job(pb::JobSpec { output: "later/deep/f.####.png".into(), ..spec("1-2") }).await.job;
    std::os::unix::fs::symlink(&outside.0, root.join("later")).unwrap();
    unblock(&mut c, blocker).await;
    let failed = c.ended_job(later, JOB_WAIT).await;
    assert_eq!(state(&failed), pb::JobState::JobFailed, "{failed:?}");
    assert!(failed.error.contains("later") && failed.error.contains("outside the server's root"), "{}", failed.error);
    let made: Vec<_> = std::fs::read_dir(&outside.0).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(made.is_empty(), "created outside the root: {made:?}");
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_a_jobs_owner_or_an_admin_cancels_it() {
    let root = root("owner", 40);
    let tokens = root.join("tokens");
    std::fs::write(&tokens, "alice tok-alice\nbob tok-bob\nfarm tok-farm admin\n").unwrap();
    let server = Server::start(&root.0, &["--token-file", tokens.to_str().unwrap()]);
    let mut alice = Client::hello_with(&server.addr, "tok-alice").await;
    let mut bob = Client::hello_with(&server.addr, "tok-bob").await;
    let mut farm = Client::hello_with(&server.addr, "tok-farm").await;
    let first = alice.accepted_job(blocker()).await;
    let second = alice.accepted_job(pb::JobSpec { output: "out/second.####.png".into(), ..spec("1-2") }).await;
    assert_eq!((first.owner.as_str(), second.owner.as_str()), ("alice", "alice"));
    let spec_file = std::fs::read_to_string(root.join(&format!(".relit-jobs/{:06}/spec.json", first.job))).unwrap();
    assert_eq!(serde_json::from_str::<serde_json::Value>(&spec_file).unwrap()["owner"], "alice", "the journal records the owner");
    assert!(bob.list_jobs().await.iter().all(|j| j.owner == "alice"), "everyone sees who owns what");
    for job in [first.job, second.job] {
        refused(bob.reply(Body::CancelJob(pb::CancelJob { job })).await, ErrorCode::Auth, &[&format!("job {job}"), "alice", "bob"]);
    }
    assert!(matches!(farm.reply(Body::CancelJob(pb::CancelJob { job: second.job })).await, Body::Ack(_)), "an admin cancels anyone's job");
    unblock(&mut alice, first.job).await;
    drop(server);
    // The owner survives a restart (it is in the journal).
    let server = Server::start(&root.0, &["--token-file", tokens.to_str().unwrap()]);
    let mut bob = Client::hello_with(&server.addr, "tok-bob").await;
    assert_eq!(bob.list_jobs().await.iter().map(|j| j.owner.as_str()).collect::<Vec<_>>(), vec!["alice", "alice"]);
    drop(server);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_jobs_mapping_resolves_under_the_root_and_refusals_print_readable_numbers() {
    let root = root("mapping", 1);
    let outside = TempDir::new("jobs-mapping-outside");
    std::fs::write(outside.join("secret.map"), "Kd albedo\n").unwrap();
    std::os::unix::fs::symlink(&outside.0, root.join("link")).unwrap();
    let server = Server::start(&root.0, &[]);
    let mut c = Client::hello(&server.addr).await;
    for m in ["/etc/passwd", "../secret.map", "link/secret.map", "missing.map"] {
        refused(c.submit_job(pb::JobSpec { mapping: m.into(), ..spec("1") }).await, ErrorCode::Path, &["mapping", m]);
    }
    let m = refused(c.submit_job(pb::JobSpec { exposure: 1e308, ..spec("1") }).await, ErrorCode::BadInput, &["exposure 1e308"]);
    assert!(!m.contains("0000000000"), "{m}");
    // A preset is a name, not a file: accepted as before.
    let preset = c.accepted_job(pb::JobSpec { mapping: "generic".into(), ..spec("1") }).await;
    assert_eq!(preset.spec.unwrap().mapping, "generic");
    drop(server);
}
