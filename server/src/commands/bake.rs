//! `relit bake`: scene -> lighting cache (and optionally a PNG preview of one channel).
use std::path::{Path, PathBuf};

use relit_engine::{BakeOptions, Cache, Scene};

use crate::exit::{CliError, CliResult};
use crate::image_out::parse_resolution;
use crate::progress::ProgressBar;

#[derive(clap::Args)]
pub struct Args {
    /// `demo` (built in) or a glTF 2.0 file (.gltf / .glb).
    #[arg(long)]
    pub scene: String,
    /// Resolution as WIDTHxHEIGHT.
    #[arg(long, default_value = "720x301", value_parser = parse_resolution)]
    pub res: (u32, u32),
    /// Output cache (OpenEXR).
    #[arg(long)]
    pub out: PathBuf,
    /// Camera name (default: the scene's first camera).
    #[arg(long)]
    pub camera: Option<String>,
    /// Samples per pixel; those that see the same surface merge into one fragment (docs/baking.md).
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    /// Most fragments a pixel keeps (1-64); over it the closest in depth merge.
    #[arg(long, default_value_t = 8)]
    pub max_fragments: u32,
    /// Write a version-1 (flat) cache: one surface per pixel, the samples averaged.
    #[arg(long)]
    pub flat: bool,
    /// Keep every sample its own fragment, none merged (needs --max-fragments >= --spp): a
    /// reference to compare the merged cache with.
    #[arg(long)]
    pub keep_samples: bool,
    /// Ambient-occlusion rays per pixel (0: ao = 1).
    #[arg(long, default_value_t = 16)]
    pub ao_samples: u32,
    /// Ambient-occlusion ray length in world units (default: 10% of the scene's size).
    #[arg(long)]
    pub ao_distance: Option<f32>,
    /// Also write a PNG of the diffuse channel (Kd over A) here.
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Also write the scene's lights (glTF KHR_lights_punctual) as a rig here (docs/gltf-lights.md).
    #[arg(long)]
    pub rig_out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Loads, bakes and writes; prints a summary line. Shared with `relit demo`.
pub fn bake_to(scene_spec: &str, options: &BakeOptions, out: &Path, quiet: bool) -> CliResult<Cache> {
    check_out_dir(out)?;
    bake_scene(&Scene::load(scene_spec)?, scene_spec, options, out, quiet)
}

fn check_out_dir(out: &Path) -> CliResult {
    match out.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(parent) if !parent.is_dir() => {
            Err(CliError::usage(format!("--out {}: directory {} does not exist", out.display(), parent.display())))
        }
        _ => Ok(()),
    }
}

/// Bakes a loaded scene and writes the cache; prints a summary line.
fn bake_scene(scene: &Scene, scene_spec: &str, options: &BakeOptions, out: &Path, quiet: bool) -> CliResult<Cache> {
    let info = scene.info();
    if !quiet {
        eprintln!(
            "relit: scene {scene_spec}: {} triangles, {} meshes, {} materials, cameras: {}",
            info.triangles,
            info.meshes,
            info.materials,
            scene.camera_names().join(", ")
        );
    }
    let mut bar = ProgressBar::new("baking", quiet);
    let mut progress = |d: u64, t: u64| bar.update(d, t);
    let (cache, stats) = scene.bake(options, Some(&mut progress))?;
    cache.write(out)?;
    let mrays = (stats.primary_rays as f64) / stats.trace_seconds.max(1e-9) / 1e6;
    let fragments = if stats.fragments == 0 {
        "flat".to_string()
    } else {
        let pixels = options.width as f64 * options.height as f64;
        format!("{} fragments, {:.2} a pixel, at most {}", stats.fragments, stats.fragments as f64 / pixels, stats.most_fragments)
    };
    println!(
        "baked {} ({}x{}, {} spp, {fragments}) in {:.2} s: BVH {:.2} s, tracing {:.2} s, {:.1} M primary rays/s",
        out.display(),
        options.width,
        options.height,
        options.spp,
        stats.total_seconds,
        stats.bvh_seconds,
        stats.trace_seconds,
        mrays
    );
    Ok(cache)
}

pub fn options_from(args: &Args) -> BakeOptions {
    BakeOptions {
        width: args.res.0,
        height: args.res.1,
        camera: args.camera.clone(),
        spp: args.spp,
        ao_samples: args.ao_samples,
        ao_distance: args.ao_distance.unwrap_or(0.0),
        max_fragments: args.max_fragments,
        flat: args.flat,
        keep_samples: args.keep_samples,
    }
}

pub fn run(args: Args) -> CliResult {
    if let Some(d) = args.ao_distance {
        if !(d.is_finite() && d > 0.0) {
            return Err(CliError::usage(format!("--ao-distance {d}: must be a positive number")));
        }
    }
    check_out_dir(&args.out)?;
    let scene = Scene::load(&args.scene)?;
    let cache = bake_scene(&scene, &args.scene, &options_from(&args), &args.out, args.quiet)?;
    if let Some(rig) = &args.rig_out {
        let count = super::rig::write_rig_of(&scene, rig)?;
        println!("rig {} ({count} lights from the scene)", rig.display());
    }
    if let Some(png) = &args.preview {
        let device = super::preview::write_preview(&cache, "Kd", png)?;
        println!("preview {} (Kd, on {device})", png.display());
    }
    Ok(())
}
