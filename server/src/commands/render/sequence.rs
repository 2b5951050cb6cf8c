//! `relit render --frames`: one process renders a chunk of a sequence (docs/sequences.md).
//!
//! Caches are read ahead on a background thread; the scheduler is kept while the cache stays
//! the same (a static-camera shot: only the lights that changed re-render), and made anew for
//! each new cache. Every frame is settled (the canonical summation order), so a frame of a
//! sequence is bit-identical to a single-frame `relit render` of the rig evaluated there.
//! Outputs are written atomically. The chunk stops at the first failing frame: a farm retries
//! the chunk, and `--skip-existing` resumes it.
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use relit_compute::Context;
use relit_server::output::{OutputKind, OutputOptions};
use relit_server::sequence::animate::AnimatedRig;
use relit_server::sequence::chunk::{Chunk, ChunkSpec, Split};
use relit_server::sequence::frames::parse_frames;
use relit_server::sequence::padding::FramePath;

use super::args::{output_kind, Args};
use crate::exit::{CliError, CliResult};

pub fn run(args: &Args, spec: &str) -> CliResult {
    let frames = parse_frames(spec).map_err(|e| CliError::usage(format!("--frames {spec}: {e}")))?;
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
    let rig_file = args.rig.display().to_string();
    let text = std::fs::read_to_string(&args.rig).map_err(|e| CliError::input(format!("--rig {rig_file}: {e}")))?;
    let animated = AnimatedRig::parse(&text).map_err(|e| CliError::input(format!("{rig_file}: {e}")))?;

    let total = frames.len();
    let t0 = Instant::now();
    let mut todo = Vec::new();
    let mut skipped = 0;
    for (k, &f) in frames.iter().enumerate() {
        let path = out.frame(f);
        if args.skip_existing && path.is_file() {
            skipped += 1;
            say(format!("relit: frame {f} ({}/{total}) skipped: {} exists", k + 1, path.display()));
            say(progress(skipped, total));
        } else {
            todo.push((k, f));
        }
    }

    let mut summary = Summary { total, skipped, ..Default::default() };
    if todo.is_empty() {
        summary.print(t0, None);
        return Ok(());
    }
    let ctx = Context::from_env()?;
    // Images in the rig resolve beside the rig file, as for a single frame.
    let folder = args.rig.parent().unwrap_or(Path::new("")).to_path_buf();
    let mut chunk = Chunk::new(ChunkSpec {
        cache: cache_path,
        mapping: args.mapping.clone(),
        rig_name: rig_file,
        rig: animated,
        images: Arc::new(relit_server::images::Files::beside(folder)),
        shadows: !args.no_shadows,
        shadow_geometry: args.shadow_geometry.clone(),
        shadow_root: None,
        frames: todo.iter().map(|&(_, f)| f).collect(),
        background: false,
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
                return Err(CliError {
                    code: e.code,
                    message: format!("frame {f} failed; the chunk stopped there (rerun with --skip-existing to resume)"),
                });
            }
        }
    }
    summary.take(&chunk);
    summary.print(t0, Some(&ctx));
    Ok(())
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
