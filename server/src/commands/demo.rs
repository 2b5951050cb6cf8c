//! `relit demo`: the main job on the built-in demo scene. For now: bake the demo, write its
//! cache and a PNG preview of its diffuse channel, and say where they went. Later issues grow
//! this into a full relighting session.
use std::path::PathBuf;

use relit_engine::BakeOptions;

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
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| CliError::input(format!("--out-dir {}: {e}", args.out_dir.display())))?;
    let cache_path = args.out_dir.join("demo.exr");
    // 64 AO rays per pixel (16 per sample at 4 spp) keep the ao preview from looking like noise.
    let options = BakeOptions { width: args.res.0, height: args.res.1, spp: args.spp, ao_samples: 64, ..Default::default() };
    let cache = super::bake::bake_to("demo", &options, &cache_path, args.quiet)?;
    let mut written = vec![cache_path.clone()];
    for (channel, file) in [("Kd", "demo_diffuse.png"), ("N", "demo_normals.png"), ("ao", "demo_ao.png")] {
        let path = args.out_dir.join(file);
        let device = super::preview::write_preview(&cache, channel, &path)?;
        if channel == "Kd" {
            println!("display kernel ran on: {device}");
        }
        written.push(path);
    }
    let abs = |p: &PathBuf| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
    println!("wrote:");
    println!("  cache            {}", abs(&written[0]).display());
    println!("  diffuse preview  {}", abs(&written[1]).display());
    println!("  normals preview  {}", abs(&written[2]).display());
    println!("  ao preview       {}", abs(&written[3]).display());
    println!("inspect it with: relit info {}", written[0].display());
    Ok(())
}
