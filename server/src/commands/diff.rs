//! `relit diff A B`: compares two images (PNG or OpenEXR) as OpenImageIO's `idiff` does, with
//! idiff's exit codes rather than the tool's (docs/diff.md): 0 pass, 1 warning, 2 failure,
//! 3 size mismatch, 4 file error. Optionally FLIP (`--flip`, `--flip-fail`) and a heat map.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use relit_server::diff::{self, flip, heatmap, metrics, Image, Thresholds, Verdict};

use crate::image_out::write_png_rgba8;

/// idiff's result codes (OpenImageIO src/idiff/idiff.cpp).
const PASS: u8 = 0;
const WARNING: u8 = 1;
const FAILURE: u8 = 2;
const SIZE_MISMATCH: u8 = 3;
const FILE_ERROR: u8 = 4;

#[derive(clap::Args)]
pub struct Args {
    /// The first image, PNG or OpenEXR (FLIP's reference).
    pub a: PathBuf,
    /// The second image, PNG or OpenEXR (FLIP's test image).
    pub b: PathBuf,
    /// A pixel fails when any channel differs by more than this.
    #[arg(long, default_value_t = 1e-6, value_parser = non_negative)]
    pub fail: f64,
    /// The comparison fails when more than this percentage of pixels fail.
    #[arg(long, default_value_t = 0.0, value_parser = percent)]
    pub failpercent: f64,
    /// The comparison fails when any channel of any pixel differs by more than this.
    #[arg(long, default_value_t = f64::INFINITY, value_parser = non_negative)]
    pub hardfail: f64,
    /// A pixel warns when any channel differs by more than this.
    #[arg(long, default_value_t = 1e-6, value_parser = non_negative)]
    pub warn: f64,
    /// The comparison warns when more than this percentage of pixels warn.
    #[arg(long, default_value_t = 0.0, value_parser = percent)]
    pub warnpercent: f64,
    /// The comparison warns when any channel of any pixel differs by more than this.
    #[arg(long, default_value_t = f64::INFINITY, value_parser = non_negative)]
    pub hardwarn: f64,
    /// Also compute FLIP (LDR-FLIP; OpenEXR inputs are tone-mapped first) and report its mean.
    #[arg(long)]
    pub flip: bool,
    /// Fail when the mean FLIP exceeds this (implies --flip).
    #[arg(long, value_name = "MEAN", value_parser = non_negative)]
    pub flip_fail: Option<f64>,
    /// FLIP's observer in pixels per degree [default: 67.02, a 0.7 m wide 3840-pixel monitor at 0.7 m].
    #[arg(long, value_parser = positive)]
    pub ppd: Option<f64>,
    /// Write a heat map PNG: per-pixel largest channel difference (times --scale), or with
    /// --flip the FLIP map, from dark purple (0) to pale yellow (1 or more).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Multiplies the differences in the --out heat map (not the FLIP map).
    #[arg(long, default_value_t = 1.0, value_parser = positive)]
    pub scale: f64,
}

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_nan() {
        return Err(format!("'{s}' is not a number"));
    }
    Ok(v)
}

fn non_negative(s: &str) -> Result<f64, String> {
    number(s).and_then(|v| if v >= 0.0 { Ok(v) } else { Err(format!("{v} is negative")) })
}

fn positive(s: &str) -> Result<f64, String> {
    number(s).and_then(|v| if v > 0.0 && v.is_finite() { Ok(v) } else { Err(format!("{v} must be positive and finite")) })
}

fn percent(s: &str) -> Result<f64, String> {
    number(s).and_then(|v| if (0.0..=100.0).contains(&v) { Ok(v) } else { Err(format!("{v} is not a percentage in 0..100")) })
}

fn file_error(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("relit: error: {message}");
    ExitCode::from(FILE_ERROR)
}

fn value_list(img: &Image, x: u32, y: u32) -> String {
    let nc = img.channels.len();
    let at = (y as usize * img.width as usize + x as usize) * nc;
    img.values[at..at + nc].iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ")
}

fn write_heat_map(path: &Path, img: &Image, values: &[f32], scale: f32) -> Result<(), String> {
    write_png_rgba8(path, img.width, img.height, &heatmap::heat_map_rgba(values, scale)).map_err(|e| e.message)
}

pub fn run(args: Args) -> ExitCode {
    println!("Comparing \"{}\" and \"{}\"", args.a.display(), args.b.display());
    let (a, b) = match (diff::load(&args.a), diff::load(&args.b)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => return file_error(e),
    };
    if let Some(why) = diff::shape_mismatch(&a, &b) {
        println!("  {why}");
        println!("FAILURE");
        return ExitCode::from(SIZE_MISMATCH);
    }
    let t = Thresholds {
        fail: args.fail,
        fail_percent: args.failpercent,
        hard_fail: args.hardfail,
        warn: args.warn,
        warn_percent: args.warnpercent,
        hard_warn: args.hardwarn,
    };
    let stats = diff::compare(&a, &b, &t);
    let show = |v: f64| if v.is_infinite() { "inf".to_string() } else { v.to_string() };
    println!("  Mean error = {}", show(stats.mean));
    println!("  RMS error = {}", show(stats.rms));
    println!("  Peak SNR = {}", show(stats.psnr));
    match stats.max_at {
        Some(m) => println!(
            "  Max error  = {} @ ({}, {}, {})  values are {} vs {}",
            show(stats.max),
            m.x,
            m.y,
            a.channels[m.channel],
            value_list(&a, m.x, m.y),
            value_list(&b, m.x, m.y)
        ),
        None => println!("  Max error  = 0"),
    }
    let share = |n: usize| 100.0 * n as f64 / stats.pixels.max(1) as f64;
    println!("  {} pixels ({:.3}%) over {} (warning threshold)", stats.over_warn, share(stats.over_warn), t.warn);
    println!("  {} pixels ({:.3}%) over {} (failure threshold)", stats.over_fail, share(stats.over_fail), t.fail);
    let mut verdict = stats.verdict(&t);

    let flip_map = (args.flip || args.flip_fail.is_some()).then(|| {
        let ppd = args.ppd.unwrap_or_else(flip::default_pixels_per_degree);
        let map = diff::flip(&a, &b, ppd);
        let s = flip::summarize(&map);
        println!("  FLIP mean = {} (median {}, 95th percentile {}, max {}) at {ppd:.2} pixels per degree", s.mean, s.median, s.p95, s.max);
        if let Some(limit) = args.flip_fail {
            println!("  FLIP mean {} the limit {limit}", if s.mean > limit { "exceeds" } else { "is within" });
            if s.mean > limit {
                verdict = Verdict::Failure;
            }
        }
        map
    });
    if let Some(path) = &args.out {
        let written = match &flip_map {
            Some(map) => write_heat_map(path, &a, map, 1.0),
            None => write_heat_map(path, &a, &metrics::max_channel_difference(&a, &b), args.scale as f32),
        };
        if let Err(e) = written {
            return file_error(e);
        }
        println!("  heat map: {}", path.display());
    }
    let (word, code) = match verdict {
        Verdict::Pass => ("PASS", PASS),
        Verdict::Warning => ("WARNING", WARNING),
        Verdict::Failure => ("FAILURE", FAILURE),
    };
    println!("{word}");
    ExitCode::from(code)
}
