//! `relit render`: one frame of a rig over a cache, on the chosen Vulkan device.
use std::time::Instant;

use relit_compute::scheduler::Scheduler;
use relit_compute::Context;
use relit_server::output::{write_frame, OutputKind, OutputOptions};

use super::args::{output_kind, Args};
use crate::exit::{CliError, CliResult};
use crate::scene_data::cache_data;

pub fn run(args: Args) -> CliResult {
    if args.skip_existing {
        return Err(CliError::usage("--skip-existing needs --frames (it resumes a sequence)"));
    }
    let kind = output_kind(&args.out)?;
    if args.light_aovs && kind == OutputKind::Png {
        return Err(CliError::usage("--light-aovs writes EXR layers: give an .exr --out"));
    }
    if !args.exposure.is_finite() {
        return Err(CliError::usage(format!("--exposure {}: must be finite", args.exposure)));
    }
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        if !parent.is_dir() {
            return Err(CliError::usage(format!("--out {}: directory {} does not exist", args.out.display(), parent.display())));
        }
    }
    let t0 = Instant::now();
    let engine_cache = relit_engine::Cache::read(&args.cache, args.mapping.as_deref())?;
    let cache = cache_data(&engine_cache)?;
    let rig = relit_compute::light::rig::load_rig(&args.rig, &relit_server::images::Files::as_given())
        .map_err(|e| CliError::input(e.to_string()))?;
    let ctx = Context::from_env()?;
    let t_setup = Instant::now();
    // One frame, no edits after it: a light's buffer of its own would be read once, so none is
    // kept (the frame's subtrees are summed by the batches that render their lights: one tree
    // batch per up to 128 lights of a kind), unless its AOV is written or a shadow mask is set
    // after the first frame (a light without a buffer would render again with every other).
    let shadowed = !args.no_shadows && rig.lights.iter().any(|l| relit_server::shadows::shadow_request(l, &[]).is_some());
    let mut scheduler =
        if args.light_aovs || shadowed { Scheduler::new(&ctx, &cache, &rig)? } else { Scheduler::with_budget(&ctx, &cache, &rig, 0)? };
    let setup = t_setup.elapsed();
    let mut shadow_note = String::new();
    if shadowed {
        if let Some(geometry) = relit_server::shadows::load_geometry(&engine_cache, args.shadow_geometry.as_deref(), None)? {
            let (masks, secs) = relit_server::shadows::masks(&geometry, &engine_cache, &rig)?;
            let count = masks.iter().filter(|m| m.is_some()).count();
            for (i, mask) in masks.iter().enumerate() {
                if let Some(m) = mask {
                    scheduler.set_shadow_mask(&ctx, i, Some(m))?;
                }
            }
            scheduler.settle(&ctx)?;
            shadow_note = format!("; ray-traced shadows for {count} lights in {secs:.3} s");
        }
    }
    let (w, h) = (scheduler.width(), scheduler.height());
    let opts = OutputOptions { kind, exposure: args.exposure, light_aovs: args.light_aovs, half: args.half };
    write_frame(&ctx, &mut scheduler, &cache.coverage(), &rig, &args.out, &opts, Some(&engine_cache.header()))?;
    println!(
        "rendered {} ({}x{}, {} lights) on {} in {:.3} s (device setup and pipeline warm-up {:.3} s{shadow_note})",
        args.out.display(),
        w,
        h,
        rig.lights.len(),
        ctx.device_name(),
        t0.elapsed().as_secs_f64(),
        setup.as_secs_f64()
    );
    Ok(())
}
