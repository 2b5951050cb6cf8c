//! `relit farm submit` and `relit farm resubmit`: an sbatch array script, one task per chunk,
//! each running `relit render --chunk-of FRAMES --chunk N --task $SLURM_ARRAY_TASK_ID
//! --skip-existing` (a retried or resubmitted task keeps the frames it already wrote). The
//! script and its submission are relit_server::farm::submit's (the service's too).
use std::path::{Path, PathBuf};

use relit_server::farm::submit::default_name;
use relit_server::farm::tasks::collect;
use relit_server::farm::Record;
use relit_server::sequence::frames::parse_frames;
use relit_server::sequence::padding::FramePath;
use relit_server::sequence::tasks::format_frames;

use super::say;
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
        skip_existing: true,
        fresh_after: None,
    };
    submit(dir, record, frames.len(), a.hold)
}

/// Submits the job; prints a line about it, then the job id last, alone on its line, for
/// scripts (`JOB=$(relit farm submit ... | tail -1)`).
fn submit(dir: &Path, mut record: Record, frame_count: usize, hold: bool) -> CliResult {
    let done = relit_server::farm::submit::submit(dir, &mut record, frame_count, hold)?;
    let job = done.job;
    if let Some(old) = &done.set_aside {
        say(format!(
            "relit: warning: Slurm gave job id {job} again (its controller lost its state?); the older job's record and logs are in {}",
            old.display()
        ));
    }
    say(format!(
        "relit: submitted job {job} \"{}\": {frame_count} frames in {} tasks of {} (script {}, logs {})",
        record.name,
        done.tasks,
        record.chunk,
        done.script.display(),
        dir.join("logs").join(format!("{job}_*.log")).display()
    ));
    say(&job);
    Ok(())
}

fn absolute(p: &Path, what: &str) -> CliResult<PathBuf> {
    std::path::absolute(p).map_err(|e| CliError::usage(format!("{what} {}: {e}", p.display())))
}

/// Submits again the frames of ended tasks whose outputs are missing, in a new job with the
/// same chunk size, options and outputs; frames of tasks still queued or running are left to
/// them.
pub fn resubmit(dir: &Path, a: ResubmitArgs) -> CliResult {
    let old = Record::read(dir, &a.job)?;
    let tasks = collect(dir, &old)?;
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
