//! `relit farm submit` and `relit farm resubmit`: an sbatch array script, one task per chunk,
//! each running `relit render --chunk-of FRAMES --chunk N --task $SLURM_ARRAY_TASK_ID
//! --skip-existing` (a retried or resubmitted task keeps the frames it already wrote).
use std::path::{Path, PathBuf};

use relit_server::sequence::frames::parse_frames;
use relit_server::sequence::padding::FramePath;
use relit_server::sequence::tasks::{format_frames, task_count};

use super::record::Record;
use super::{say, slurm, status};
use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// The frames (farm syntax: 1001-1200, 1-100x2, 1,5,10-20).
    #[arg(long, allow_hyphen_values = true)]
    frames: String,
    /// Frames per array task.
    #[arg(long)]
    chunk: usize,
    /// The cache, `#`/`@` padding for one per frame.
    #[arg(long)]
    cache: PathBuf,
    /// The rig (may be animated).
    #[arg(long)]
    rig: PathBuf,
    /// The outputs, with `#`/`@` padding (.png or .exr).
    #[arg(long)]
    out: PathBuf,
    /// Slurm partition (default: the cluster's default).
    #[arg(long)]
    partition: Option<String>,
    /// GPUs per task (sbatch --gpus-per-task; the cluster needs GPUs as GRES).
    #[arg(long)]
    gpus_per_task: Option<u32>,
    /// CPUs per task (sbatch --cpus-per-task).
    #[arg(long)]
    cpus_per_task: Option<u32>,
    /// Job name (default: the output's file name without its frame field and extension).
    #[arg(long)]
    name: Option<String>,
    /// At most this many tasks at once (the array's `%N` throttle).
    #[arg(long)]
    max_running: Option<u32>,
    /// Submit held (sbatch --hold): nothing starts until `scontrol release JOBID`.
    #[arg(long)]
    hold: bool,
    /// Any other sbatch option, as one argument each (--sbatch-arg=--time=1:00:00).
    #[arg(long, allow_hyphen_values = true)]
    sbatch_arg: Vec<String>,
    /// The relit the tasks run (default: this one; give the path the nodes see).
    #[arg(long)]
    relit: Option<PathBuf>,
    /// Render options given to every task, as `relit render` takes them.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    #[arg(long)]
    half: bool,
    #[arg(long)]
    light_aovs: bool,
    #[arg(long)]
    mapping: Option<String>,
    #[arg(long)]
    shadow_geometry: Option<String>,
    #[arg(long)]
    no_shadows: bool,
}

#[derive(clap::Args)]
pub struct ResubmitArgs {
    /// The job id `relit farm submit` printed.
    job: String,
    /// Submit held (sbatch --hold).
    #[arg(long)]
    hold: bool,
}

pub fn run(dir: &Path, a: Args) -> CliResult {
    let frames = parse_frames(&a.frames).map_err(|e| CliError::usage(format!("--frames {}: {e}", a.frames)))?;
    if a.chunk == 0 {
        return Err(CliError::usage("--chunk 0: a task needs at least 1 frame"));
    }
    let out = absolute(&a.out, "--out")?;
    if frames.len() > 1 && !FramePath::new(&out).is_padded() {
        return Err(CliError::usage(format!(
            "--out {}: {} frames need a frame number in the name (e.g. shot.####.exr)",
            a.out.display(),
            frames.len()
        )));
    }
    crate::commands::render::output_kind(&out)?;
    if a.light_aovs && out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return Err(CliError::usage("--light-aovs writes EXR layers: give an .exr --out"));
    }
    if !a.exposure.is_finite() {
        return Err(CliError::usage(format!("--exposure {}: must be finite", a.exposure)));
    }
    let rig = absolute(&a.rig, "--rig")?;
    if !rig.is_file() {
        return Err(CliError::input(format!("--rig {}: no such file", a.rig.display())));
    }
    let cache = absolute(&a.cache, "--cache")?;
    for &f in &frames {
        let parent = FramePath::new(&out).frame(f).parent().map(Path::to_path_buf).unwrap_or_default();
        if !parent.is_dir() {
            return Err(CliError::usage(format!("--out {}: directory {} (frame {f}) does not exist", a.out.display(), parent.display())));
        }
    }
    // Caches may still be coming (an upstream job); a task whose cache is missing fails at
    // that frame. Say so now, once.
    let cache_path = FramePath::new(&cache);
    let missing: Vec<i64> = frames.iter().copied().filter(|&f| !cache_path.frame(f).is_file()).collect();
    if let Some(&first) = missing.first() {
        say(format!(
            "relit: warning: {} of {} caches do not exist yet (first: {}); their tasks fail unless they appear",
            missing.len(),
            frames.len(),
            cache_path.frame(first).display()
        ));
    }
    let mut render_args = Vec::new();
    if a.exposure != 0.0 {
        render_args.extend(["--exposure".to_string(), a.exposure.to_string()]);
    }
    for (on, flag) in [(a.half, "--half"), (a.light_aovs, "--light-aovs"), (a.no_shadows, "--no-shadows")] {
        if on {
            render_args.push(flag.to_string());
        }
    }
    if let Some(m) = &a.mapping {
        render_args.extend(["--mapping".to_string(), m.clone()]);
    }
    if let Some(g) = &a.shadow_geometry {
        render_args.extend(["--shadow-geometry".to_string(), g.clone()]);
    }
    let mut sbatch_args = Vec::new();
    if let Some(p) = &a.partition {
        sbatch_args.push(format!("--partition={p}"));
    }
    if let Some(g) = a.gpus_per_task {
        sbatch_args.push(format!("--gpus-per-task={g}"));
    }
    if let Some(c) = a.cpus_per_task {
        sbatch_args.push(format!("--cpus-per-task={c}"));
    }
    sbatch_args.extend(a.sbatch_arg);
    let relit = match a.relit {
        Some(r) => absolute(&r, "--relit")?,
        None => std::env::current_exe().map_err(|e| CliError::failure(format!("the path of this relit: {e}")))?,
    };
    let name = match a.name {
        Some(n) if n.trim().is_empty() || n.contains(['\n', '\r']) => {
            return Err(CliError::usage(format!("--name {n:?}: give a job name on one line")))
        }
        Some(n) => n,
        None => default_name(&out),
    };
    let record = Record {
        job: String::new(),
        name,
        frames: a.frames.trim().to_string(),
        chunk: a.chunk,
        cache,
        rig,
        out,
        render_args,
        sbatch_args,
        max_running: a.max_running,
        relit,
        resubmit_of: None,
    };
    submit(dir, record, frames.len(), a.hold)
}

/// Writes the script, submits it and records the job; prints the job id last, alone on its
/// line, for scripts (`JOB=$(relit farm submit ... | tail -1)`).
fn submit(dir: &Path, mut record: Record, frame_count: usize, hold: bool) -> CliResult {
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)
        .map_err(|e| CliError::input(format!("--farm-dir {}: cannot make {}: {e}", dir.display(), logs.display())))?;
    let tasks = task_count(frame_count, record.chunk);
    let script = script(dir, &record, tasks, hold);
    let staged = dir.join(format!(".submit.{}.sbatch", std::process::id()));
    std::fs::write(&staged, &script).map_err(|e| CliError::input(format!("--farm-dir: cannot write {}: {e}", staged.display())))?;
    let job = slurm::sbatch(&staged, &format!("--job-name={}", record.name));
    let job = match job {
        Ok(j) => j,
        Err(e) => {
            let _ = std::fs::remove_file(&staged);
            return Err(e);
        }
    };
    record.job = job.clone();
    let kept = dir.join(format!("{job}.sbatch"));
    let _ = std::fs::rename(&staged, &kept);
    if let Err(e) = record.write(dir) {
        // A job nobody can follow is worse than none: take it back.
        let _ = slurm::scancel(std::slice::from_ref(&job));
        return Err(e);
    }
    say(format!(
        "relit: submitted job {job} \"{}\": {frame_count} frames in {tasks} tasks of {} (script {}, logs {})",
        record.name,
        record.chunk,
        kept.display(),
        logs.join(format!("{job}_*.log")).display()
    ));
    say(&job);
    Ok(())
}

/// The sbatch array script. Slurm sets `SLURM_ARRAY_TASK_ID` for each task; the render reads
/// its chunk from it with `--chunk-of`, and keeps what a retry already wrote with
/// `--skip-existing`.
fn script(dir: &Path, r: &Record, tasks: usize, hold: bool) -> String {
    let mut array = format!("0-{}", tasks.saturating_sub(1));
    // The throttle is part of --array (`0-19%4`).
    if let Some(m) = r.max_running {
        array.push_str(&format!("%{m}"));
    }
    // The job name goes on sbatch's command line (any characters, no #SBATCH quoting rules).
    let mut lines = vec!["#!/bin/bash".to_string()];
    lines.extend(r.sbatch_args.iter().map(|opt| format!("#SBATCH {opt}")));
    lines.push(format!("#SBATCH --array={array}"));
    lines.push("#SBATCH --ntasks=1".into());
    lines.push(format!("#SBATCH --output={}", Record::log_pattern(dir).display()));
    if hold {
        lines.push("#SBATCH --hold".into());
    }
    lines.push(format!("# Generated by relit farm submit: {} frames {} in chunks of {}.", r.name, r.frames, r.chunk));
    lines.push("echo \"relit: job ${SLURM_ARRAY_JOB_ID} task ${SLURM_ARRAY_TASK_ID} on $(hostname)\"".into());
    let summary = Record::summary_for(&r.out, "${SLURM_ARRAY_JOB_ID}", "${SLURM_ARRAY_TASK_ID}");
    let mut cmd = vec![
        quote(&r.relit.to_string_lossy()),
        "render".into(),
        "--chunk-of".into(),
        quote(&r.frames),
        "--chunk".into(),
        r.chunk.to_string(),
        "--task".into(),
        "\"$SLURM_ARRAY_TASK_ID\"".into(),
        "--cache".into(),
        quote(&r.cache.to_string_lossy()),
        "--rig".into(),
        quote(&r.rig.to_string_lossy()),
        "--out".into(),
        quote(&r.out.to_string_lossy()),
        "--skip-existing".into(),
        "--summary".into(),
        // Double quotes: the job and task variables expand, nothing else in a path may.
        format!("\"{}\"", summary.to_string_lossy().replace(['"', '`', '\\'], "_")),
    ];
    cmd.extend(r.render_args.iter().map(|a| quote(a)));
    lines.push(format!("exec {}", cmd.join(" ")));
    lines.join("\n") + "\n"
}

/// `out/shot.####.exr` -> `shot`: the output's file name without its frame field and extension.
fn default_name(out: &Path) -> String {
    let stem = out.file_stem().map(|s| FramePath::new(Path::new(s)).with_field("")).unwrap_or_default();
    let stem = stem.to_string_lossy();
    let stem = stem.trim_matches(['.', '_', '-']);
    if stem.is_empty() {
        "relit".into()
    } else {
        stem.to_string()
    }
}

/// A shell word in single quotes.
fn quote(s: &str) -> String {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"-_./,=:+%@".contains(&b)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn absolute(p: &Path, what: &str) -> CliResult<PathBuf> {
    std::path::absolute(p).map_err(|e| CliError::usage(format!("{what} {}: {e}", p.display())))
}

/// Submits again the frames of ended tasks whose outputs are missing, in a new job with the
/// same chunk size, options and outputs; frames of tasks still queued or running are left to
/// them.
pub fn resubmit(dir: &Path, a: ResubmitArgs) -> CliResult {
    let old = Record::read(dir, &a.job)?;
    let tasks = status::collect(dir, &old)?;
    let mut missing = Vec::new();
    let mut active = Vec::new();
    for t in &tasks {
        if t.active() {
            active.push(t.index);
        } else {
            missing.extend(t.missing.iter().copied());
        }
    }
    if !active.is_empty() {
        say(format!(
            "relit: job {}: tasks {} are still queued or running; their frames are left to them",
            old.job,
            active.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
        ));
    }
    if missing.is_empty() {
        say(format!("relit: job {}: no ended task lacks a frame; nothing to resubmit", old.job));
        return Ok(());
    }
    let frames = format_frames(&missing);
    say(format!("relit: job {}: resubmitting {} missing frames: {frames}", old.job, missing.len()));
    let record = Record { job: String::new(), frames, resubmit_of: Some(old.job.clone()), ..old };
    submit(dir, record, missing.len(), a.hold)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> Record {
        Record {
            job: String::new(),
            name: "shot".into(),
            frames: "1001-1040".into(),
            chunk: 10,
            cache: "/show/it's here/shot.####.exr".into(),
            rig: "/show/anim.json".into(),
            out: "/show/out/shot.####.exr".into(),
            render_args: vec!["--exposure".into(), "-1".into()],
            sbatch_args: vec!["--partition=gpu".into()],
            max_running: Some(2),
            relit: "/opt/relit/bin/relit".into(),
            resubmit_of: None,
        }
    }

    #[test]
    fn the_script_runs_each_tasks_chunk_and_keeps_what_a_retry_wrote() {
        let s = script(Path::new("/farm"), &record(), 4, true);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "#!/bin/bash");
        for want in [
            "#SBATCH --partition=gpu",
            "#SBATCH --array=0-3%2",
            "#SBATCH --ntasks=1",
            "#SBATCH --output=/farm/logs/%A_%a.log",
            "#SBATCH --hold",
        ] {
            assert!(lines.contains(&want), "no {want:?} in\n{s}");
        }
        let exec = lines.last().unwrap();
        assert_eq!(
            *exec,
            "exec /opt/relit/bin/relit render --chunk-of 1001-1040 --chunk 10 --task \"$SLURM_ARRAY_TASK_ID\" \
             --cache '/show/it'\\''s here/shot.####.exr' --rig /show/anim.json --out '/show/out/shot.####.exr' --skip-existing \
             --summary \"/show/out/shot.job${SLURM_ARRAY_JOB_ID}.task${SLURM_ARRAY_TASK_ID}.relit.json\" --exposure -1"
        );
        assert!(!script(Path::new("/farm"), &record(), 4, false).contains("--hold"));
    }

    #[test]
    fn default_names_drop_the_frame_field() {
        assert_eq!(default_name(Path::new("out/shot.####.exr")), "shot");
        assert_eq!(default_name(Path::new("out/####.png")), "relit");
        assert_eq!(default_name(Path::new("out/sq010_sh020_v##.@@@@.png")), "sq010_sh020_v");
        assert_eq!(quote("plain/path-1.exr"), "plain/path-1.exr");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("a b"), "'a b'");
    }
}
