//! Image comparison, as a library for `relit diff` and the golden-image tests: loading PNG and
//! OpenEXR images as stored values, idiff's numeric metrics and pass/warn/fail rule
//! (`metrics`), the FLIP perceptual difference (`flip`, with its colour spaces in `colour`) and
//! heat maps of either (`heatmap`). docs/diff.md describes the metrics and choices.
pub mod colour;
pub mod flip;
pub mod heatmap;
pub mod metrics;

use std::io::{Read, Seek};
use std::path::Path;

pub use metrics::{compare, shape_mismatch, Location, Stats, Thresholds, Verdict};

use crate::{Error, Result};

/// How stored values relate to light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// PNG: sRGB-encoded display values in [0, 1].
    Srgb,
    /// OpenEXR: scene-linear values, possibly above 1.
    Linear,
}

/// An image as stored, which is what idiff compares: PNG samples divided by 255 (65535 for
/// 16-bit), OpenEXR values as read (R, G, B through the engine's reader).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// Channel names in storage order: Y, YA, RGB or RGBA.
    pub channels: Vec<&'static str>,
    /// `width * height * channels.len()` values, interleaved, rows from the top.
    pub values: Vec<f32>,
    pub encoding: Encoding,
}

impl Image {
    /// Colour as FLIP sees it, display-linear RGB in [0, 1] per pixel: PNG values sRGB-decoded,
    /// OpenEXR values through the fixed ACES tone map (`colour::tone_map_aces`). Grey is
    /// replicated to RGB; alpha is ignored.
    pub fn display_linear_rgb(&self) -> Vec<[f32; 3]> {
        let nc = self.channels.len();
        let to_display = |v: f32| match self.encoding {
            Encoding::Srgb => colour::srgb_to_linear(v.clamp(0.0, 1.0)),
            Encoding::Linear => colour::tone_map_aces(if v.is_nan() { 0.0 } else { v }),
        };
        self.values.chunks_exact(nc).map(|p| if nc >= 3 { [p[0], p[1], p[2]] } else { [p[0]; 3] }.map(to_display)).collect()
    }
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Loads a PNG or OpenEXR image, told apart by their first bytes (not the file name). Errors
/// name the file.
pub fn load(path: &Path) -> Result<Image> {
    let fail = |what: &dyn std::fmt::Display| Error::Image(format!("{}: {what}", path.display()));
    let mut head = [0u8; 8];
    let mut file = std::fs::File::open(path).map_err(|e| fail(&e))?;
    let n = file.read(&mut head).map_err(|e| fail(&e))?;
    if n >= 8 && head == PNG_SIGNATURE {
        load_png(file).map_err(|e| fail(&e))
    } else if n >= 4 && head[..4] == EXR_MAGIC {
        drop(file);
        let (width, height, values) = relit_engine::read_exr_rgb(path)?;
        Ok(Image { width, height, channels: vec!["R", "G", "B"], values, encoding: Encoding::Linear })
    } else {
        Err(fail(&"not a PNG or OpenEXR image"))
    }
}

fn load_png(mut file: std::fs::File) -> std::result::Result<Image, Box<dyn std::error::Error>> {
    file.rewind()?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    // Palettes become RGB, tRNS becomes alpha, low bit depths become 8 bits.
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info()?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf)?;
    buf.truncate(info.buffer_size());
    let channels = match info.color_type {
        png::ColorType::Grayscale => vec!["Y"],
        png::ColorType::GrayscaleAlpha => vec!["Y", "A"],
        png::ColorType::Rgb => vec!["R", "G", "B"],
        png::ColorType::Rgba => vec!["R", "G", "B", "A"],
        other => return Err(format!("unexpected PNG colour type {other:?} after expansion").into()),
    };
    let values = match info.bit_depth {
        png::BitDepth::Sixteen => buf.chunks_exact(2).map(|s| u16::from_be_bytes([s[0], s[1]]) as f32 / 65535.0).collect(),
        png::BitDepth::Eight => buf.iter().map(|&s| s as f32 / 255.0).collect(),
        other => return Err(format!("unexpected PNG bit depth {other:?} after expansion").into()),
    };
    Ok(Image { width: info.width, height: info.height, channels, values, encoding: Encoding::Srgb })
}

/// The FLIP map of `test` against `reference` (same width and height) at `ppd` pixels per degree.
pub fn flip(reference: &Image, test: &Image, ppd: f64) -> Vec<f32> {
    assert_eq!((reference.width, reference.height), (test.width, test.height), "flip: sizes differ");
    flip::flip_map(&reference.display_linear_rgb(), &test.display_linear_rgb(), reference.width as usize, reference.height as usize, ppd)
}
