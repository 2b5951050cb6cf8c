//! `relit preview`: one cache channel as a PNG, through the GPU display kernel.
use std::path::{Path, PathBuf};

use relit_compute::Context;
use relit_engine::Cache;

use crate::exit::{CliError, CliResult};
use crate::image_out::write_png_rgba8;

#[derive(clap::Args)]
pub struct Args {
    /// The cache (OpenEXR).
    pub cache: PathBuf,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Kd, Ks, Kr, Ke (colours, sRGB over A), N (0.5 + 0.5 N), P or Z (normalised to their
    /// range), rough, ao, A.
    #[arg(long, default_value = "Kd")]
    pub channel: String,
    /// Channel mapping for caches from other renderers.
    #[arg(long)]
    pub mapping: Option<String>,
}

/// Planar R, G, B, A for a preview of `channel`, and whether to sRGB-encode it.
fn planes(cache: &Cache, channel: &str) -> CliResult<([Vec<f32>; 4], bool)> {
    let a = cache.plane("A")?.to_vec();
    let get = |n: &str| cache.plane(n).map(|p| p.to_vec());
    let normalise = |mut v: Vec<f32>| {
        let (lo, hi) =
            v.iter().zip(&a).filter(|(_, &c)| c > 0.0).fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (&x, _)| (lo.min(x), hi.max(x)));
        let span = if hi > lo { hi - lo } else { 1.0 };
        for x in &mut v {
            *x = (*x - lo) / span;
        }
        v
    };
    Ok(match channel {
        "Kd" | "Ks" | "Kr" | "Ke" => {
            ([get(&format!("{channel}.R"))?, get(&format!("{channel}.G"))?, get(&format!("{channel}.B"))?, a], true)
        }
        "N" => {
            let f = |n: &str| get(n).map(|v| v.into_iter().map(|x| 0.5 + 0.5 * x).collect::<Vec<_>>());
            ([f("N.X")?, f("N.Y")?, f("N.Z")?, a], false)
        }
        "P" => ([normalise(get("P.X")?), normalise(get("P.Y")?), normalise(get("P.Z")?), a], false),
        "Z" => {
            let z = normalise(get("Z")?);
            ([z.clone(), z.clone(), z, a], false)
        }
        "rough" | "ao" | "A" => {
            let v = get(channel)?;
            let alpha = if channel == "A" { vec![1.0; v.len()] } else { a };
            ([v.clone(), v.clone(), v, alpha], false)
        }
        other => return Err(CliError::usage(format!("--channel {other}: expected one of Kd, Ks, Kr, Ke, N, P, Z, rough, ao, A"))),
    })
}

/// Writes the preview PNG; returns the name of the Vulkan device that ran the display kernel.
pub fn write_preview(cache: &Cache, channel: &str, out: &Path) -> CliResult<String> {
    let ([r, g, b, a], srgb) = planes(cache, channel)?;
    let ctx = Context::from_env()?;
    let rgba = relit_compute::display::display_rgba8(&ctx, &r, &g, &b, &a, cache.width(), cache.height(), 0.0, srgb)?;
    write_png_rgba8(out, cache.width(), cache.height(), &rgba)?;
    Ok(ctx.device_name().to_string())
}

pub fn run(args: Args) -> CliResult {
    let cache = Cache::read(&args.cache, args.mapping.as_deref())?;
    let device = write_preview(&cache, &args.channel, &args.out)?;
    println!("preview {} ({}, on {device})", args.out.display(), args.channel);
    Ok(())
}
