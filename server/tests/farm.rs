//! `relit farm` on a real single-node Slurm cluster (scripts/slurm.sh starts munged, slurmctld
//! and slurmd in a temporary folder and the test stops them): a 40-frame job in 4 array tasks
//! writes every frame exactly once, bit-identical to one `relit render --frames` run; a
//! cancelled task's frames, and only they, are rendered by `resubmit`; a task whose cache is
//! missing fails with its frame and file named by `status`. Without Slurm installed, or not as
//! root, the cluster test says so and is skipped (RELIT_REQUIRE_SLURM=1 makes that a failure,
//! for CI, which installs Slurm). `--chunk-of` and bad input run anywhere.
mod common;

use std::collections::BTreeSet;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::slurm::Cluster;
use common::{bake_demo, relit_cmd, text, TempDir};

/// Two lights: the key moves and brightens over the 40 frames, the fill changes colour.
const ANIMATED: &str = r#"{"relit_rig": 1, "lights": [
  {"name": "key", "type": "omni", "position": {"keys": [[1, [1, 3, 2]], [40, [3, 3, 4]]]},
   "intensity": {"keys": [[1, 10], [40, 20]]}},
  {"name": "fill", "type": "omni", "position": [-2, 2, 3], "intensity": 4,
   "color": {"keys": [[1, [1, 0.5, 0.25]], [40, [0.25, 0.5, 1]]], "interp": "smooth"}}
]}"#;

/// `relit ARGS` against the cluster, with the job records in `farm`.
fn farm(cluster: &Cluster, farm: &Path, args: &[&str]) -> Output {
    relit_cmd().env("SLURM_CONF", &cluster.conf).env("RELIT_FARM_DIR", farm).args(args).output().expect("run relit")
}

/// The job id: the last line `relit farm submit` prints.
fn job_id(o: &Output) -> String {
    assert!(o.status.success(), "submit failed:\n{}", text(o));
    let out = String::from_utf8_lossy(&o.stdout);
    let id = out.lines().last().unwrap_or("").trim().to_string();
    assert!(!id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()), "no job id in:\n{out}");
    id
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn frames_of(v: &serde_json::Value, key: &str) -> Vec<i64> {
    v[key].as_array().unwrap_or_else(|| panic!("no {key} in {v}")).iter().map(|f| f.as_i64().unwrap()).collect()
}

fn out_file(dir: &TempDir, folder: &str, f: i64) -> PathBuf {
    dir.join(&format!("{folder}/shot.{f:04}.png"))
}

#[test]
fn farm_jobs_on_a_real_slurm_cluster() {
    let Some(cluster) = Cluster::start("slurm") else { return };
    let dir = TempDir::new("farm");
    let records = dir.join("records");
    let base = dir.join("base.exr");
    bake_demo(&base, "64x27");
    for f in 1..=40 {
        std::fs::copy(&base, dir.join(&format!("shot.{f:04}.exr"))).unwrap();
    }
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    let cache = dir.path("shot.####.exr");
    for folder in ["ref", "a", "b", "c"] {
        std::fs::create_dir_all(dir.join(folder)).unwrap();
    }

    // The reference: one process renders the 40 frames.
    let o = relit_cmd()
        .args(["render", "--frames", "1-40", "--cache", &cache, "--rig", &rig, "--out", &dir.path("ref/shot.####.png")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));

    // 40 frames in 4 tasks of 10.
    let submit = |folder: &str, extra: &[&str]| {
        let out = dir.path(&format!("{folder}/shot.####.png"));
        let mut args = vec!["farm", "submit", "--frames", "1-40", "--chunk", "10", "--cache", &cache, "--rig", &rig, "--out", &out];
        args.extend_from_slice(extra);
        job_id(&farm(&cluster, &records, &args))
    };
    let job = submit("a", &["--name", "forty"]);
    let o = farm(&cluster, &records, &["farm", "status", &job, "--wait", "--timeout", "300"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains(&format!("relit: job {job} \"forty\": 40 of 40 frames done (100%) in 4 tasks of 10")), "{t}");
    for k in 0..4 {
        assert!(t.contains(&format!("relit: task {k} (frames {}-{}): COMPLETED 10/10 frames", k * 10 + 1, k * 10 + 10)), "{t}");
    }
    assert!(t.contains("TR_PROGRESS 100%"), "{t}");
    let o = Command::new("scontrol").env("SLURM_CONF", &cluster.conf).args(["show", "job", &job]).output().unwrap();
    assert!(text(&o).contains("JobName=forty"), "Slurm has the job's name: {}", text(&o));
    // Every frame exactly once: the tasks' summaries together render 1..40, none twice, none
    // skipped; and each equals the single process's frame, byte for byte (PNG encoding is
    // deterministic, and every frame is settled in the canonical order: docs/sequences.md).
    let mut rendered = Vec::new();
    for k in 0..4 {
        let s = summary(&dir.join(&format!("a/shot.job{job}.task{k}.relit.json")));
        assert_eq!(frames_of(&s, "skipped"), Vec::<i64>::new(), "{s}");
        assert!(s["failed"].is_null(), "{s}");
        assert_eq!(s["slurm_task"], k.to_string(), "{s}");
        rendered.extend(frames_of(&s, "rendered"));
    }
    rendered.sort();
    assert_eq!(rendered, (1..=40).collect::<Vec<i64>>());
    for f in 1..=40 {
        let (a, r) = (std::fs::read(out_file(&dir, "a", f)).unwrap(), std::fs::read(out_file(&dir, "ref", f)).unwrap());
        assert!(a == r, "frame {f} differs from the single-process render");
    }
    let o = farm(&cluster, &records, &["farm", "report", &job]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("40 frames rendered, 0 skipped, 0 tasks failed; 4 of 4 tasks reported"), "{t}");
    assert!(t.contains("frames/s") && t.contains("per frame: cache wait"), "{t}");

    // Cancel task 3 before it starts (held), let the others run, then resubmit: only frames
    // 31..40 render, and frames 1..30 are not written again.
    let job = submit("b", &["--hold"]);
    let o = farm(&cluster, &records, &["farm", "cancel", &job, "--task", "3"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = Command::new("scontrol").env("SLURM_CONF", &cluster.conf).args(["release", &job]).output().unwrap();
    assert!(o.status.success(), "scontrol release: {}", text(&o));
    let o = farm(&cluster, &records, &["farm", "status", &job, "--wait", "--timeout", "300"]);
    let t = text(&o);
    assert!(o.status.success(), "a cancelled task is not a failure: {t}");
    assert!(t.contains("30 of 40 frames done (75%)"), "{t}");
    assert!(t.contains("relit: task 3 (frames 31-40): CANCELLED 0/10 frames, missing 31-40"), "{t}");
    let before: Vec<(u64, i64)> = (1..=30)
        .map(|f| {
            let m = std::fs::metadata(out_file(&dir, "b", f)).unwrap();
            (m.ino(), m.mtime_nsec())
        })
        .collect();
    let o = farm(&cluster, &records, &["farm", "resubmit", &job]);
    let t = text(&o);
    assert!(t.contains("resubmitting 10 missing frames: 31-40"), "{t}");
    let again = job_id(&o);
    assert_ne!(again, job);
    let o = farm(&cluster, &records, &["farm", "status", &again, "--wait", "--timeout", "300"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("10 of 10 frames done (100%) in 1 tasks of 10"), "{t}");
    let s = summary(&dir.join(&format!("b/shot.job{again}.task0.relit.json")));
    assert_eq!(frames_of(&s, "rendered"), (31..=40).collect::<Vec<i64>>(), "{s}");
    for f in 1..=30 {
        let m = std::fs::metadata(out_file(&dir, "b", f)).unwrap();
        assert_eq!((m.ino(), m.mtime_nsec()), before[f as usize - 1], "frame {f} was written again");
    }
    for f in 1..=40 {
        assert!(std::fs::read(out_file(&dir, "b", f)).unwrap() == std::fs::read(out_file(&dir, "ref", f)).unwrap(), "frame {f}");
    }
    let o = farm(&cluster, &records, &["farm", "status", &job]);
    let t = text(&o);
    assert!(t.contains("40 of 40 frames done (100%)") && t.contains(&format!("resubmitted as job {again}")), "{t}");
    let o = farm(&cluster, &records, &["farm", "resubmit", &job]);
    assert!(o.status.success() && text(&o).contains("nothing to resubmit"), "{}", text(&o));

    // A missing cache: task 2 renders 21..24 and fails at 25, naming the frame and the file.
    std::fs::remove_file(dir.join("shot.0025.exr")).unwrap();
    let job = submit("c", &[]);
    let o = farm(&cluster, &records, &["farm", "status", &job, "--wait", "--timeout", "300"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(4), "a failed task exits 4: {t}");
    assert!(t.contains("relit: task 2 (frames 21-30): FAILED 4/10 frames, missing 25-30"), "{t}");
    let error = t.lines().find(|l| l.starts_with("ERROR : task 2 (frames 21-30) FAILED: frame 25: ")).unwrap_or_else(|| panic!("{t}"));
    assert!(error.contains("shot.0025.exr"), "the error names the missing cache: {error}");
    let log = records.join(format!("logs/{job}_2.log"));
    assert!(error.ends_with(&format!("log {}", log.display())), "{error}");
    assert!(std::fs::read_to_string(&log).unwrap().contains("ERROR : frame 25 (5/10):"));
    assert!(t.contains("1 of 4 tasks failed"), "{t}");
    let done: BTreeSet<i64> = (1..=40).filter(|&f| out_file(&dir, "c", f).is_file()).collect();
    assert_eq!(done, (1..=24).chain(31..=40).collect::<BTreeSet<i64>>());
    let o = farm(&cluster, &records, &["farm", "status", &job, "--json"]);
    let v: serde_json::Value = serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap()).unwrap();
    assert_eq!(v["done_frames"], 34, "{v}");
    assert_eq!(v["tasks"][2]["state"], "FAILED", "{v}");
    assert_eq!(v["tasks"][2]["missing"], serde_json::json!([25, 26, 27, 28, 29, 30]), "{v}");
}

#[test]
fn chunk_of_renders_one_tasks_frames_and_bad_input_is_named() {
    let dir = TempDir::new("chunkof");
    let base = dir.join("base.exr");
    bake_demo(&base, "64x27");
    let rig = dir.path("anim.json");
    std::fs::write(&rig, ANIMATED).unwrap();
    let out = dir.path("f.####.png");
    let render = |args: &[&str]| {
        let mut all = vec!["render", "--cache", base.to_str().unwrap(), "--rig", &rig, "--out", &out];
        all.extend_from_slice(args);
        relit_cmd().args(all).output().unwrap()
    };
    // Task 1 of 1-10x2 (1, 3, 5, 7, 9) in chunks of 2 is frames 5 and 7.
    let o = render(&["--chunk-of", "1-10x2", "--chunk", "2", "--task", "1"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("relit: frame 5 (1/2) done") && t.contains("relit: frame 7 (2/2) done"), "{t}");
    let made: BTreeSet<String> =
        std::fs::read_dir(&dir.0).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(made.contains("f.0005.png") && made.contains("f.0007.png") && !made.contains("f.0003.png"), "{made:?}");
    // Its summary, beside the outputs, named after the chunk's first and last frame.
    let s = summary(&dir.join("f.5-7.relit.json"));
    assert_eq!(frames_of(&s, "frames"), vec![5, 7]);
    assert_eq!(frames_of(&s, "rendered"), vec![5, 7]);
    assert!(s["device"].as_str().is_some_and(|d| !d.is_empty()), "{s}");
    for key in ["cache_wait", "lighting", "output"] {
        assert!(s["per_frame"][key].as_f64().is_some_and(|v| v >= 0.0), "{key}: {s}");
    }
    assert!(s["seconds"].as_f64().unwrap() > 0.0 && s["ended"].as_f64() >= s["started"].as_f64(), "{s}");

    for (args, want) in [
        (&["--chunk-of", "1-10", "--chunk", "5", "--task", "2"][..], "--task 2: 1-10 in chunks of 5 is 2 tasks, numbered 0 to 1"),
        (&["--chunk-of", "1-10", "--chunk", "0", "--task", "0"][..], "--chunk 0: a chunk needs at least 1 frame"),
        (&["--chunk-of", "10-1", "--chunk", "5", "--task", "0"][..], "--chunk-of 10-1: \"10-1\" is reversed"),
        (&["--chunk-of", "1-10"][..], "--chunk-of 1-10: needs --chunk N (frames per task) and --task K"),
        (&["--chunk-of", "1-10", "--frames", "1-10", "--chunk", "5", "--task", "0"][..], "--frames and --chunk-of: give one"),
        (&["--frames", "1-10", "--chunk", "5"][..], "--chunk and --task go with --chunk-of"),
    ] {
        let o = render(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: no '{want}' in {}", text(&o));
    }

    // relit farm's own bad input, before Slurm is asked.
    let records = dir.join("records");
    let farm = |args: &[&str]| relit_cmd().env("RELIT_FARM_DIR", &records).args(args).output().unwrap();
    let submit = |extra: &[&str]| {
        let mut all = vec!["farm", "submit", "--cache", base.to_str().unwrap(), "--rig", &rig, "--out", &out];
        all.extend_from_slice(extra);
        farm(&all)
    };
    for (args, code, want) in [
        (&["--frames", "1-10", "--chunk", "0"][..], 2, "--chunk 0: a task needs at least 1 frame"),
        (&["--frames", "1-x", "--chunk", "2"][..], 2, "--frames 1-x: \"x\" is not a frame number"),
    ] {
        let o = submit(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", text(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("ERROR : {want}")), "{args:?}: {}", text(&o));
    }
    let o = farm(&["farm", "submit", "--frames", "1-3", "--chunk", "2", "--cache", "c.exr", "--rig", "nope.json", "--out", &out]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("--rig nope.json: no such file"), "{}", text(&o));
    let o = farm(&["farm", "status", "4242"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("ERROR : job 4242: no record at"), "{}", text(&o));
    let o = farm(&["farm", "report", "x1"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("\"x1\" is not a Slurm job id"), "{}", text(&o));
}
