//! What rigs point at: cookie and environment images (PNG, sRGB-decoded to linear, or OpenEXR)
//! and light shaders (compiled by [`crate::light_shaders`]), found where the caller allows
//! ([`Files`]).
use std::path::{Path, PathBuf};
use std::sync::Arc;

use relit_compute::display::srgb_decode;
use relit_compute::light::model::Image;
use relit_compute::light::rig::Assets;
use relit_compute::shader::ShaderKernel;

/// Where a rig's files are found: as given (the command line; `load_rig` takes relative paths
/// from the rig file's folder), from a folder, or only under a root ([`crate::sandbox::resolve`]:
/// the service and its jobs).
#[derive(Clone, Debug, Default)]
pub struct Files {
    root: Option<PathBuf>,
    folder: Option<PathBuf>,
}

impl Files {
    /// Paths as given.
    pub fn as_given() -> Files {
        Files::default()
    }

    /// Relative paths from `folder`.
    pub fn beside(folder: PathBuf) -> Files {
        Files { root: None, folder: Some(folder) }
    }

    /// Paths under `root` only.
    pub fn under(root: PathBuf) -> Files {
        Files { root: Some(root), folder: None }
    }

    fn path(&self, p: &Path) -> Result<PathBuf, String> {
        match (&self.root, &self.folder) {
            (Some(root), _) => crate::sandbox::resolve(root, &p.to_string_lossy()),
            (None, Some(folder)) => Ok(folder.join(p)),
            (None, None) => Ok(p.to_path_buf()),
        }
    }
}

impl Assets for Files {
    fn image(&self, p: &Path) -> Result<Image, String> {
        load_image(&self.path(p)?)
    }

    fn shader(&self, p: &Path) -> Result<Arc<ShaderKernel>, String> {
        crate::light_shaders::load(&self.path(p)?, &p.to_string_lossy())
    }
}

/// Loads a cookie or environment image: PNG (8 or 16 bit, sRGB-decoded to linear) or EXR.
pub fn load_image(path: &Path) -> Result<Image, String> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("exr") => {
            let (width, height, rgb) = relit_engine::read_exr_rgb(path).map_err(|e| e.to_string())?;
            Ok(Image { source: path.display().to_string(), width, height, rgb })
        }
        Some("png") => load_png(path),
        _ => Err(format!("{}: expected a .png or .exr image", path.display())),
    }
}

/// Loads rigs' images and light shaders from paths under `root` only
/// ([`crate::sandbox::resolve`]): what the service and its jobs read them with.
pub fn loader_under(root: PathBuf) -> crate::sequence::chunk::ImageLoader {
    Arc::new(Files::under(root))
}

fn load_png(path: &Path) -> Result<Image, String> {
    let what = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(|e| what(&e))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| what(&e))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| what(&e))?;
    let (w, h) = (info.width, info.height);
    let channels = info.color_type.samples();
    let sixteen = info.bit_depth == png::BitDepth::Sixteen;
    let sample = |i: usize| -> f32 {
        if sixteen {
            u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 / 65535.0
        } else {
            buf[i] as f32 / 255.0
        }
    };
    let mut rgb = Vec::with_capacity(w as usize * h as usize * 3);
    for p in 0..(w as usize * h as usize) {
        let base = p * channels;
        let (r, g, b) = if channels >= 3 {
            (sample(base), sample(base + 1), sample(base + 2))
        } else {
            let v = sample(base);
            (v, v, v)
        };
        rgb.extend([srgb_decode(r), srgb_decode(g), srgb_decode(b)]);
    }
    Ok(Image { source: path.display().to_string(), width: w, height: h, rgb })
}
