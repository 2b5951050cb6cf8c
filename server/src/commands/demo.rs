//! `relit demo`: the main job on the built-in demo scene: bake the demo, write its cache and
//! previews of its channels, relight it with the demo rig (examples/rigs/demo.json) on the GPU,
//! drag the key light through a scripted edit session timing each edit to the frame, and say
//! where everything went. (The service issue turns the edit session into a remote one.)
use std::path::{Path, PathBuf};
use std::time::Instant;

use relit_compute::frame::PixelFormat;
use relit_compute::scheduler::Scheduler;
use relit_compute::Context;
use relit_engine::BakeOptions;

use crate::image_out::write_png_rgba8;

/// The demo rig, built into the binary so the demo needs no files.
const DEMO_RIG: &str = include_str!("../../../examples/rigs/demo.json");

use crate::exit::{CliError, CliResult};
use crate::image_out::parse_resolution;

#[derive(clap::Args)]
pub struct Args {
    /// Where the cache and previews go (created if missing).
    #[arg(long, default_value = "out")]
    pub out_dir: PathBuf,
    /// Resolution as WIDTHxHEIGHT (720x301 is the Lpics paper's).
    #[arg(long, default_value = "720x301", value_parser = parse_resolution)]
    pub res: (u32, u32),
    /// Samples per pixel.
    #[arg(long, default_value_t = 4)]
    pub spp: u32,
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: Args) -> CliResult {
    std::fs::create_dir_all(&args.out_dir).map_err(|e| CliError::input(format!("--out-dir {}: {e}", args.out_dir.display())))?;
    let cache_path = args.out_dir.join("demo.exr");
    // 64 AO rays per pixel (16 per sample at 4 spp) keep the ao preview from looking like noise.
    let options = BakeOptions { width: args.res.0, height: args.res.1, spp: args.spp, ao_samples: 64, ..Default::default() };
    let cache = super::bake::bake_to("demo", &options, &cache_path, args.quiet)?;
    let mut written = vec![cache_path.clone()];
    for (channel, file) in [("Kd", "demo_diffuse.png"), ("N", "demo_normals.png"), ("ao", "demo_ao.png")] {
        let path = args.out_dir.join(file);
        let device = super::preview::write_preview(&cache, channel, &path)?;
        if channel == "Kd" && !args.quiet {
            eprintln!("relit: display kernel ran on {device}");
        }
        written.push(path);
    }

    // Relight: the whole rig once, then a drag of the key light, one edit per frame.
    let rig = relit_compute::light::rig::parse_rig(DEMO_RIG, "examples/rigs/demo.json", &relit_server::images::Files::as_given())
        .map_err(|e| CliError::failure(format!("built-in demo rig: {e}")))?;
    let data = crate::scene_data::cache_data(&cache)?;
    let ctx = Context::from_env()?;
    let t = Instant::now();
    let mut scheduler = Scheduler::new(&ctx, &data, &rig)?;
    let setup = t.elapsed().as_secs_f64();
    // Ray-traced shadows from the demo geometry for every shadowed light.
    let geometry = relit_server::shadows::load_geometry(&cache, None, None)?
        .ok_or_else(|| CliError::failure("the demo cache does not name its scene"))?;
    let (masks, shadow_secs) = relit_server::shadows::masks(&geometry, &cache, &rig)?;
    for (i, m) in masks.iter().enumerate() {
        if let Some(m) = m {
            scheduler.set_shadow_mask(&ctx, i, Some(m))?;
        }
    }
    scheduler.settle(&ctx)?;
    let (w, h) = (scheduler.width(), scheduler.height());
    let srgb = PixelFormat::SRGB8;
    let (rgba, _) = scheduler.read_pixels(&ctx, 0.0, PixelFormat::PNG8)?;
    let lit = args.out_dir.join("demo_lit.png");
    write_png_rgba8(&lit, w, h, &rgba)?;
    written.push(lit);

    let key = scheduler.find("key").ok_or_else(|| CliError::failure("the demo rig has no light named key"))?;
    let start = scheduler.lights().nth(key).cloned().unwrap();
    let mut latencies = Vec::new();
    const EDITS: usize = 40;
    for k in 0..EDITS {
        // Swing the key around the set: 40 edits over 0.8 rad.
        let mut light = start.clone();
        let a = 0.02 * k as f32;
        let (dx, dz) = (light.position[0] - light.aim[0], light.position[2] - light.aim[2]);
        light.position[0] = light.aim[0] + dx * a.cos() - dz * a.sin();
        light.position[2] = light.aim[2] + dx * a.sin() + dz * a.cos();
        let t = Instant::now();
        scheduler.set_light(&ctx, key, light)?;
        let _frame = scheduler.render_pixels(&ctx, 0.0, srgb)?;
        latencies.push(t.elapsed().as_secs_f64() * 1e3);
    }
    // The drag showed the key's last shadow; the settled frame gets the shadow for where it is now.
    let t_shadow = Instant::now();
    let key_light = scheduler.lights().nth(key).cloned().unwrap();
    let moved = relit_compute::light::Rig { light_groups: Vec::new(), lights: vec![key_light] };
    let (key_mask, _) = relit_server::shadows::masks(&geometry, &cache, &moved)?;
    if let Some(m) = &key_mask[0] {
        scheduler.set_shadow_mask(&ctx, key, Some(m))?;
    }
    let (rgba, _) = scheduler.settle_pixels(&ctx, 0.0, PixelFormat::PNG8)?;
    let reshadow = t_shadow.elapsed().as_secs_f64();
    let dragged = args.out_dir.join("demo_lit_key_moved.png");
    write_png_rgba8(&dragged, w, h, &rgba)?;
    written.push(dragged);
    latencies.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let pick = |p: f64| latencies[((latencies.len() - 1) as f64 * p).round() as usize];
    println!(
        "relit {} lights at {w}x{h} on {}: setup and pipeline warm-up {:.2} s, ray-traced shadows {:.2} s; \
         dragging the key, edit -> RGBA8 frame in host memory: median {:.2} ms, p95 {:.2} ms over {EDITS} edits \
         (the key keeps its last shadow while dragged; re-shadowed and settled in {:.3} s)",
        rig.lights.len(),
        ctx.device_name(),
        setup,
        shadow_secs,
        pick(0.5),
        pick(0.95),
        reshadow
    );

    let abs = |p: &PathBuf| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
    let names = ["cache", "diffuse preview", "normals preview", "ao preview", "relit frame", "after the key drag"];
    println!("wrote:");
    for (name, path) in names.iter().zip(&written) {
        println!("  {name:<20} {}", abs(path).display());
    }
    let exe = std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_else(|_| "relit".into());
    println!("inspect the cache with: {exe} info {}", abs(&written[0]).display());
    let cache = abs(&written[0]);
    let (folder, file) = (cache.parent().unwrap_or(Path::new(".")), cache.file_name().map(|f| f.to_string_lossy()).unwrap_or_default());
    println!(
        "light it in a browser: {exe} serve --http 127.0.0.1:8080 --root {}  then open http://127.0.0.1:8080/#cache={file}",
        folder.display()
    );
    Ok(())
}
