//! Frames to files: PNG (sRGB RGBA8) or OpenEXR (linear, optional per-light layers), always
//! written atomically (a temporary file beside the target, then a rename), so a crash never
//! leaves half an image under the final name. Shared by `relit render`, sequences and the
//! service's jobs.
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use relit_compute::frame::PixelFormat;
use relit_compute::light::model::glob_matches;
use relit_compute::light::{LightGroup, Rig};
use relit_compute::scheduler::Scheduler;
use relit_compute::Context;

use crate::{Error, Result};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    Png,
    Exr,
}

impl OutputKind {
    /// The kind a file name asks for (`.png` or `.exr`, any case).
    pub fn of(path: &Path) -> Option<OutputKind> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("png") => Some(OutputKind::Png),
            Some("exr") => Some(OutputKind::Exr),
            _ => None,
        }
    }
}

/// How a frame is written.
#[derive(Debug, Clone, Copy)]
pub struct OutputOptions {
    pub kind: OutputKind,
    /// Stops.
    pub exposure: f32,
    /// EXR: one layer per active light, named after it.
    pub light_aovs: bool,
    /// EXR: half floats instead of floats.
    pub half: bool,
}

/// The temporary name `write_atomic` uses for `path` (same directory: the rename is atomic).
pub fn temporary_name(path: &Path, tag: &str) -> Result<PathBuf> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| Error::Image(format!("{}: not a file name", path.display())))?;
    Ok(dir.join(format!(".~{}.{tag}.tmp", name.to_string_lossy())))
}

/// Writes `path` through `write` into a temporary file beside it, then renames it into place.
/// On any failure the temporary file is removed and whatever was under `path` before is left
/// as it was.
pub fn write_atomic(
    path: &Path,
    what: &str,
    write: impl FnOnce(File) -> std::result::Result<(), Box<dyn std::error::Error>>,
) -> Result<()> {
    let tmp = temporary_name(path, &std::process::id().to_string())?;
    let result = (|| -> std::result::Result<(), Box<dyn std::error::Error>> {
        write(File::create(&tmp)?)?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Image(format!("{}: cannot write {what}: {e}", path.display()))
    })
}

/// Encodes `width` x `height` RGBA8 pixels as a PNG into `out`, tagged sRGB: the `sRGB` chunk
/// (perceptual intent) with the `gAMA` and `cHRM` values the PNG spec gives as its fallback
/// (11.3.2.5), so viewers that read only those agree. Frames hold straight alpha
/// ([`PixelFormat::PNG8`]).
pub fn encode_png_rgba8<W: std::io::Write>(
    out: W,
    width: u32,
    height: u32,
    rgba: &[u8],
    compression: png::Compression,
) -> std::result::Result<(), png::EncodingError> {
    assert_eq!(rgba.len(), width as usize * height as usize * 4, "RGBA8 buffer size");
    let mut enc = png::Encoder::new(out, width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(compression);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_source_gamma(png::ScaledFloat::from_scaled(45455));
    enc.set_source_chromaticities(png::SourceChromaticities::new((0.3127, 0.3290), (0.64, 0.33), (0.30, 0.60), (0.15, 0.06)));
    let mut writer = enc.write_header()?;
    writer.write_image_data(rgba)?;
    writer.finish()
}

pub fn write_png_rgba8(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    write_atomic(path, "PNG", |file| Ok(encode_png_rgba8(BufWriter::new(file), width, height, rgba, png::Compression::Default)?))
}

/// A frame's AOV layers (`--light-aovs`, the service's EXR frames with `light_aovs`), exposed
/// by `scale`, planar: each active light of the scheduler's as `<light>.R/G/B`; each of
/// `groups` as `<group>.R/G/B`, the sum of its active lights in rig order; and the cache's own
/// emission as `emission.R/G/B`. The beauty frame is the active lights plus the emission, so
/// these layers add up to it (to float rounding: the frame sums in its own order). A light
/// called "emission" would collide with the emission layer: refused, by name.
pub fn aov_layers(ctx: &Context, scheduler: &mut Scheduler, groups: &[LightGroup], scale: f32) -> Result<Vec<(String, Vec<f32>)>> {
    let n = (scheduler.width() * scheduler.height()) as usize;
    let emission_layer = relit_compute::light::rig::EMISSION_LAYER;
    let names: Vec<String> = scheduler.lights().map(|l| l.name.clone()).collect();
    if names.iter().any(|l| l == emission_layer) {
        return Err(Error::Rig(format!(
            "light \"{emission_layer}\": its AOV layer would collide with the emission layer \"{emission_layer}\"; rename the light"
        )));
    }
    let active = scheduler.active_set();
    let mut layers = Vec::new();
    let push = |layers: &mut Vec<(String, Vec<f32>)>, name: &str, v: &[f32]| {
        for (c, chan) in ["R", "G", "B"].iter().enumerate() {
            layers.push((format!("{name}.{chan}"), v[c * n..(c + 1) * n].iter().map(|x| x * scale).collect()));
        }
    };
    let mut contributions: Vec<Option<Vec<f32>>> = vec![None; names.len()];
    for (i, name) in names.iter().enumerate() {
        if active[i] {
            let v = scheduler.light_contribution(ctx, i)?;
            push(&mut layers, name, &v);
            contributions[i] = Some(v);
        }
    }
    for group in groups {
        let mut sum = vec![0.0f32; 3 * n];
        let members = names.iter().enumerate().filter(|(_, name)| group.lights.iter().any(|p| glob_matches(p, name)));
        for (i, _) in members {
            if let Some(v) = &contributions[i] {
                sum.iter_mut().zip(v).for_each(|(s, x)| *s += x);
            }
        }
        push(&mut layers, &group.name, &sum);
    }
    push(&mut layers, emission_layer, &scheduler.emission()?);
    Ok(layers)
}

/// Writes the scheduler's current frame to `path`, atomically. `alpha` is the cache's
/// coverage, the EXR's A channel; `camera` the cache header whose camera an EXR frame records.
pub fn write_frame(
    ctx: &Context,
    scheduler: &mut Scheduler,
    alpha: &[f32],
    rig: &Rig,
    path: &Path,
    opts: &OutputOptions,
    camera: Option<&relit_engine::CacheHeader>,
) -> Result<()> {
    let (w, h) = (scheduler.width(), scheduler.height());
    match opts.kind {
        OutputKind::Png => {
            let (rgba, _) = scheduler.read_pixels(ctx, opts.exposure, PixelFormat::PNG8)?;
            write_png_rgba8(path, w, h, &rgba)?;
        }
        OutputKind::Exr => {
            let scale = relit_compute::display::exposure_scale(opts.exposure);
            let n = (w * h) as usize;
            let expose = |v: Vec<f32>| v.into_iter().map(|x| x * scale).collect::<Vec<f32>>();
            let frame = expose(scheduler.read_frame(ctx)?);
            let mut layers: Vec<(String, Vec<f32>)> = vec![
                ("R".into(), frame[..n].to_vec()),
                ("G".into(), frame[n..2 * n].to_vec()),
                ("B".into(), frame[2 * n..].to_vec()),
                ("A".into(), alpha.to_vec()),
            ];
            if opts.light_aovs {
                layers.extend(aov_layers(ctx, scheduler, &rig.light_groups, scale)?);
            }
            let refs: Vec<(&str, &[f32])> = layers.iter().map(|(n, v)| (n.as_str(), v.as_slice())).collect();
            relit_engine::write_exr_frame(path, w, h, &refs, opts.half, camera)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_final_name_alone_and_no_temporary() {
        use std::io::Write;
        let dir = std::env::temp_dir().join(format!("relit-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.png");
        write_png_rgba8(&path, 1, 1, &[1, 2, 3, 4]).unwrap();
        let before = std::fs::read(&path).unwrap();
        // Fail halfway through the bytes, as a full disk would.
        let err = write_atomic(&path, "PNG", |mut f| {
            f.write_all(b"\x89PNG half")?;
            Err("injected failure".into())
        })
        .unwrap_err();
        assert!(err.to_string().contains("injected failure"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), before, "the previous file is untouched");
        let names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["f.png"], "no temporary file is left");
        // A new file that fails is never created under its final name.
        let fresh = dir.join("g.png");
        assert!(write_atomic(&fresh, "PNG", |_| Err("injected".into())).is_err());
        assert!(!fresh.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
