//! `relit render --frames`: one process renders a chunk of a sequence (docs/sequences.md).
//!
//! Caches are read ahead on a background thread; the scheduler is kept while the cache stays
//! the same (a static-camera shot: only the lights that changed re-render), and made anew for
//! each new cache. Every frame is settled (the canonical summation order), so a frame of a
//! sequence is bit-identical to a single-frame `relit render` of the rig evaluated there.
//! Outputs are written atomically. The chunk stops at the first failing frame: a farm retries
//! the chunk, and `--skip-existing` resumes it.
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use relit_compute::Context;
use relit_server::output::{OutputKind, OutputOptions};
use relit_server::sequence::animate::AnimatedRig;
use relit_server::sequence::chunk::{Chunk, ChunkSpec, Split};
use relit_server::sequence::padding::FramePath;

use super::args::{output_kind, Args};
use crate::exit::{CliError, CliResult};

pub fn run(args: &Args, frames: Vec<i64>) -> CliResult {
    let out = FramePath::new(&args.out);
    let cache_path = FramePath::new(&args.cache);
    if frames.len() > 1 && !out.is_padded() {
        return Err(CliError::usage(format!("--out {out}: {} frames need a frame number in the name (e.g. shot.####.png)", frames.len())));
    }
    if args.light_aovs && output_kind(&args.out)? == OutputKind::Png {
        return Err(CliError::usage("--light-aovs writes EXR layers: give an .exr --out"));
    }
    if !args.exposure.is_finite() {
        return Err(CliError::usage(format!("--exposure {}: must be finite", args.exposure)));
    }
    let opts = OutputOptions { kind: output_kind(&args.out)?, exposure: args.exposure, light_aovs: args.light_aovs, half: args.half };
    for &f in &frames {
        let path = out.frame(f);
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            if !parent.is_dir() {
                return Err(CliError::usage(format!("--out {out}: directory {} (frame {f}) does not exist", parent.display())));
            }
        }
    }
    let summary_path = summary_path(args, &out, &frames);
    if let Some(parent) = summary_path.as_deref().and_then(Path::parent).filter(|p| !p.as_os_str().is_empty()) {
        if !parent.is_dir() {
            return Err(CliError::usage(format!("--summary: directory {} does not exist", parent.display())));
        }
    }
    let rig_file = args.rig.display().to_string();
    let text = std::fs::read_to_string(&args.rig).map_err(|e| CliError::input(format!("--rig {rig_file}: {e}")))?;
    let animated = AnimatedRig::parse(&text).map_err(|e| CliError::input(format!("{rig_file}: {e}")))?;

    let total = frames.len();
    let t0 = Instant::now();
    let mut summary = Summary { total, started: unix_now(), frames: frames.clone(), ..Default::default() };
    let mut todo = Vec::new();
    let mut skipped = 0;
    for (k, &f) in frames.iter().enumerate() {
        let path = out.frame(f);
        if args.skip_existing && path.is_file() {
            skipped += 1;
            summary.skipped_frames.push(f);
            say(format!("relit: frame {f} ({}/{total}) skipped: {} exists", k + 1, path.display()));
            say(progress(skipped, total));
        } else {
            todo.push((k, f));
        }
    }

    summary.skipped = skipped;
    if todo.is_empty() {
        summary.print(t0, None);
        return summary.write(summary_path.as_deref(), t0);
    }
    let ctx = match Context::from_env() {
        Ok(ctx) => ctx,
        Err(e) => {
            let e = CliError::from(e);
            say(format!("ERROR : {}", e.message));
            summary.failure = Some((todo[0].1, e.message.clone(), e.code as i32));
            summary.write_or_say(summary_path.as_deref(), t0);
            return Err(e);
        }
    };
    summary.device = ctx.device_name().to_string();
    // Images in the rig resolve beside the rig file, as for a single frame, or under
    // --assets-root as in a service's job.
    let images: relit_server::sequence::chunk::ImageLoader = match &args.assets_root {
        Some(root) => {
            let root = root.canonicalize().map_err(|e| CliError::input(format!("--assets-root {}: {e}", root.display())))?;
            relit_server::images::loader_under(root)
        }
        None => Arc::new(relit_server::images::Files::beside(args.rig.parent().unwrap_or(Path::new("")).to_path_buf())),
    };
    let mut chunk = Chunk::new(ChunkSpec {
        cache: cache_path,
        mapping: args.mapping.clone(),
        rig_name: rig_file,
        rig: animated,
        images,
        shadows: !args.no_shadows,
        shadow_geometry: args.shadow_geometry.clone(),
        shadow_root: None,
        frames: todo.iter().map(|&(_, f)| f).collect(),
        background: false,
        light_aovs: args.light_aovs,
    });
    for &(k, f) in &todo {
        let t_frame = Instant::now();
        let result = chunk.render(&ctx, f).and_then(|mut split| {
            split.output = chunk.write(&ctx, &out.frame(f), &opts)?;
            Ok(split)
        });
        match result {
            Ok(split) => {
                summary.rendered += 1;
                summary.rendered_frames.push(f);
                summary.add(split);
                say(format!(
                    "relit: frame {f} ({}/{total}) done in {:.3} s (cache {:.3} s, lighting {:.3} s, output {:.3} s)",
                    k + 1,
                    t_frame.elapsed().as_secs_f64(),
                    split.cache,
                    split.lighting,
                    split.output
                ));
                say(progress(summary.rendered + skipped, total));
            }
            Err(e) => {
                let e = CliError::from(e);
                summary.failed += 1;
                summary.take(&chunk);
                say(format!("ERROR : frame {f} ({}/{total}): {}", k + 1, e.message));
                summary.print(t0, Some(&ctx));
                summary.failure = Some((f, e.message.clone(), e.code as i32));
                summary.write_or_say(summary_path.as_deref(), t0);
                return Err(CliError {
                    code: e.code,
                    message: format!("frame {f} failed; the chunk stopped there (rerun with --skip-existing to resume)"),
                });
            }
        }
    }
    summary.take(&chunk);
    summary.print(t0, Some(&ctx));
    summary.write(summary_path.as_deref(), t0)
}

/// Where the chunk's summary goes: `--summary`, nowhere for `--summary off`, else beside the
/// outputs with the chunk's first and last frame in place of the frame field
/// (`out/shot.####.exr` rendering 1001..1010: `out/shot.1001-1010.relit.json`).
fn summary_path(args: &Args, out: &FramePath, frames: &[i64]) -> Option<PathBuf> {
    match &args.summary {
        Some(p) if p.as_os_str() == "off" => None,
        Some(p) => Some(p.clone()),
        None => {
            let (first, last) = (frames.first().copied().unwrap_or(0), frames.last().copied().unwrap_or(0));
            let field = if first == last { first.to_string() } else { format!("{first}-{last}") };
            let mut path = out.with_field(&field);
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            path.set_file_name(format!("{stem}.relit.json"));
            Some(path)
        }
    }
}

/// A line for the log, flushed at once (farm managers read it as it comes).
fn say(line: String) {
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{line}");
    let _ = o.flush();
}

/// Tractor's progress line (`TR_PROGRESS 042%`), which Tractor reads without configuration and
/// other managers match with a regular expression (docs/sequences.md).
fn progress(done: usize, total: usize) -> String {
    format!("TR_PROGRESS {:03}%", done * 100 / total.max(1))
}

#[derive(Default)]
struct Summary {
    /// The chunk's frames, in order, and which were rendered or skipped.
    frames: Vec<i64>,
    rendered_frames: Vec<i64>,
    skipped_frames: Vec<i64>,
    /// The frame that stopped the chunk, the message and the exit code.
    failure: Option<(i64, String, i32)>,
    /// Unix seconds.
    started: f64,
    device: String,
    total: usize,
    rendered: usize,
    skipped: usize,
    failed: usize,
    split: Split,
    /// Seconds the loader thread spent reading caches (overlapping the renders).
    cache_read: f64,
    schedulers: usize,
    lights_updated: usize,
    shadows_traced: usize,
}

impl Summary {
    /// The chunk's own counts (cache reads, schedulers, light updates).
    fn take(&mut self, chunk: &Chunk) {
        self.cache_read = chunk.cache_read;
        self.schedulers = chunk.schedulers;
        self.lights_updated = chunk.lights_updated;
        self.shadows_traced = chunk.shadows_traced;
    }

    fn add(&mut self, s: Split) {
        self.split.cache += s.cache;
        self.split.lighting += s.lighting;
        self.split.output += s.output;
    }

    /// The summary as JSON (docs/farm.md: the fields), written atomically to `path`: times in
    /// seconds, per-frame figures the mean over rendered frames, `started`/`ended` Unix seconds
    /// (so a farm job's span can be added up across tasks). The Slurm job and task, and the
    /// host, name where the chunk ran.
    fn write(&self, path: Option<&Path>, t0: Instant) -> CliResult {
        let Some(path) = path else { return Ok(()) };
        let secs = t0.elapsed().as_secs_f64();
        let per = |x: f64| if self.rendered == 0 { 0.0 } else { x / self.rendered as f64 };
        let env = |name: &str| std::env::var(name).ok();
        let json = serde_json::json!({
            "relit_summary": 1,
            "frames": self.frames,
            "rendered": self.rendered_frames,
            "skipped": self.skipped_frames,
            "failed": self.failure.as_ref().map(|(f, message, code)| serde_json::json!({"frame": f, "error": message, "exit_code": code})),
            "seconds": secs,
            "frames_per_second": if secs > 0.0 { self.rendered as f64 / secs } else { 0.0 },
            "started": self.started,
            "ended": self.started + secs,
            "device": if self.device.is_empty() { None } else { Some(&self.device) },
            "host": hostname(),
            "slurm_job": env("SLURM_ARRAY_JOB_ID").or_else(|| env("SLURM_JOB_ID")),
            "slurm_task": env("SLURM_ARRAY_TASK_ID"),
            "totals": {
                "cache_wait": self.split.cache,
                "cache_read": self.cache_read,
                "lighting": self.split.lighting,
                "output": self.split.output,
            },
            "per_frame": {
                "cache_wait": per(self.split.cache),
                "cache_read": per(self.cache_read),
                "lighting": per(self.split.lighting),
                "output": per(self.split.output),
            },
            "schedulers": self.schedulers,
            "light_updates": self.lights_updated,
            "shadow_masks_traced": self.shadows_traced,
        });
        let text = serde_json::to_string_pretty(&json).map_err(CliError::failure)? + "\n";
        relit_server::output::write_atomic(path, "the chunk summary", |mut f| Ok(f.write_all(text.as_bytes())?))
            .map_err(|e| CliError::failure(format!("--summary: {}", CliError::from(e).message)))
    }

    /// [`Summary::write`] for a chunk that failed: the frame's error is the one to exit with,
    /// so a summary that cannot be written is only reported.
    fn write_or_say(&self, path: Option<&Path>, t0: Instant) {
        if let Err(e) = self.write(path, t0) {
            say(format!("ERROR : {}", e.message));
        }
    }

    fn print(&self, t0: Instant, ctx: Option<&Context>) {
        let secs = t0.elapsed().as_secs_f64();
        let per = |x: f64| if self.rendered == 0 { 0.0 } else { x / self.rendered as f64 };
        let device = ctx.map_or_else(|| "no device".to_string(), |c| c.device_name().to_string());
        say(format!(
            "relit: sequence: {} of {} frames rendered, {} skipped, {} failed in {secs:.3} s ({:.2} frames/s) on {device}",
            self.rendered,
            self.total,
            self.skipped,
            self.failed,
            if secs > 0.0 { self.rendered as f64 / secs } else { 0.0 }
        ));
        say(format!(
            "relit: per frame: cache wait {:.4} s (reading {:.4} s on the prefetch thread), lighting {:.4} s, output {:.4} s; {} schedulers, {} light updates, {} shadow masks traced",
            per(self.split.cache),
            per(self.cache_read),
            per(self.split.lighting),
            per(self.split.output),
            self.schedulers,
            self.lights_updated,
            self.shadows_traced
        ));
    }
}

/// This machine's name, for the summary (farm logs name the node that ran a chunk).
fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()).unwrap_or_default()
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}
