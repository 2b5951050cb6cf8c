//! The display transform: an HDR frame (planar float R, G, B, A) to 8-bit RGBA for a client or a
//! file. Kernel: `compute/kernels/display.comp`; [`display_rgba8_cpu`] is its reference.
//!
//! Per channel: multiply R, G, B by 2^exposure; NaN becomes 0; clamp to [0, 1]; optionally
//! encode with the sRGB curve (IEC 61966-2-1:1999); round to nearest as floor(v * 255 + 0.5).
//! Alpha is clamped and rounded only (coverage is neither exposed nor encoded).

use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::error::{Error, Result};
use crate::kernel::Kernel;
use crate::kernels;
use crate::pod::Pod;

/// `display.comp`: bindings 0-3 the R, G, B, A planes (f32 per pixel), 4 the output (one u32 per
/// pixel, R in the low byte), push constants [`DisplayPush`].
pub const KERNEL: Kernel = Kernel::new(kernels::DISPLAY, 5, size_of::<DisplayPush>() as u32);

/// Push-constant block of `display.comp`, field for field.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayPush {
    pub width: u32,
    pub height: u32,
    /// 2^exposure. Computed here on the host, not by the kernel's exp2: Vulkan allows a GPU exp2
    /// an error of 3 + 2|x| ULP, while the host's `f32::exp2` is the reference's own, so GPU and
    /// CPU multiply by the same bits.
    pub scale: f32,
    /// [`FLAG_SRGB`] or 0.
    pub flags: u32,
}

// SAFETY: repr(C), four 4-byte fields, no padding; every bit pattern is a valid value.
unsafe impl Pod for DisplayPush {}

/// Bit 0 of [`DisplayPush::flags`]: sRGB-encode R, G, B.
pub const FLAG_SRGB: u32 = 1;

impl DisplayPush {
    pub fn new(width: u32, height: u32, exposure: f32, srgb: bool) -> Self {
        Self { width, height, scale: exposure_scale(exposure), flags: if srgb { FLAG_SRGB } else { 0 } }
    }
}

/// The multiplier for an exposure in stops.
pub fn exposure_scale(exposure: f32) -> f32 {
    exposure.exp2()
}

/// Transforms planes already on the device into `out` (`width * height` u32 values at least).
/// Returns the kernel's GPU time in nanoseconds when the device has timestamps. The planes must
/// hold `width * height` floats each; larger buffers are fine, pixels past the image are not read.
#[allow(clippy::too_many_arguments)]
pub fn display_buffers(
    ctx: &Context,
    planes: [&Buffer; 4],
    out: &Buffer,
    width: u32,
    height: u32,
    exposure: f32,
    srgb: bool,
) -> Result<Option<u64>> {
    let pixels = width as usize * height as usize;
    for (buffer, what) in planes.iter().zip(["R plane", "G plane", "B plane", "A plane"]) {
        check_len(what, width, height, pixels, buffer.len::<f32>(), false)?;
    }
    check_len("RGBA8 output", width, height, pixels, out.len::<u32>(), false)?;
    let pipeline = ctx.pipeline(&KERNEL, &())?;
    let push = DisplayPush::new(width, height, exposure, srgb);
    let buffers = [planes[0], planes[1], planes[2], planes[3], out];
    ctx.dispatch(&Dispatch::new(&pipeline, &buffers, width, height).push(&push))
}

/// Transforms an HDR image on the GPU: `r`, `g`, `b`, `a` hold `width * height` floats each,
/// row-major, row 0 at the top. Returns `width * height * 4` bytes, R G B A per pixel.
#[allow(clippy::too_many_arguments)]
pub fn display_rgba8(
    ctx: &Context,
    r: &[f32],
    g: &[f32],
    b: &[f32],
    a: &[f32],
    width: u32,
    height: u32,
    exposure: f32,
    srgb: bool,
) -> Result<Vec<u8>> {
    let pixels = check_planes(r, g, b, a, width, height)?;
    if pixels == 0 {
        return Ok(Vec::new()); // Vulkan has no empty buffers; nothing to do anyway.
    }
    let planes = [Buffer::from_slice(ctx, r)?, Buffer::from_slice(ctx, g)?, Buffer::from_slice(ctx, b)?, Buffer::from_slice(ctx, a)?];
    let out = Buffer::zeroed::<u32>(ctx, pixels)?;
    display_buffers(ctx, [&planes[0], &planes[1], &planes[2], &planes[3]], &out, width, height, exposure, srgb)?;
    Ok(unpack(&out.read::<u32>()?))
}

/// CPU reference of [`display_rgba8`] (tests, and a fallback without a device). The same f32
/// operations in the same order as `display.comp`.
#[allow(clippy::too_many_arguments)]
pub fn display_rgba8_cpu(
    r: &[f32],
    g: &[f32],
    b: &[f32],
    a: &[f32],
    width: u32,
    height: u32,
    exposure: f32,
    srgb: bool,
) -> Result<Vec<u8>> {
    let pixels = check_planes(r, g, b, a, width, height)?;
    let scale = exposure_scale(exposure);
    let mut out = Vec::with_capacity(pixels * 4);
    for i in 0..pixels {
        for c in [r[i], g[i], b[i]] {
            let mut v = saturate_finite(c * scale);
            if srgb {
                v = srgb_encode(v);
            }
            out.push(to_unorm8(v));
        }
        out.push(to_unorm8(saturate_finite(a[i])));
    }
    Ok(out)
}

/// NaN -> 0, then clamp to [0, 1] (+inf -> 1, -inf -> 0).
fn saturate_finite(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// IEC 61966-2-1:1999 sRGB encoding, the exact piecewise curve: 12.92 v below 0.0031308, else
/// 1.055 v^(1/2.4) - 0.055.
pub fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// IEC 61966-2-1:1999 sRGB decoding (the inverse of [`srgb_encode`]): v / 12.92 up to 0.04045,
/// else ((v + 0.055) / 1.055)^2.4.
pub fn srgb_decode(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Round to nearest for v in [0, 1]: floor(v * 255 + 0.5). Two separate roundings (no FMA),
/// as the kernel's `precise` forces.
fn to_unorm8(v: f32) -> u8 {
    (v * 255.0 + 0.5).floor() as u8
}

/// The kernel's packed pixels (R in the low byte) as bytes R, G, B, A whatever the host's
/// endianness.
fn unpack(packed: &[u32]) -> Vec<u8> {
    packed.iter().flat_map(|p| p.to_le_bytes()).collect()
}

fn check_planes(r: &[f32], g: &[f32], b: &[f32], a: &[f32], width: u32, height: u32) -> Result<usize> {
    let pixels = width as usize * height as usize;
    for (plane, what) in [(r, "R plane"), (g, "G plane"), (b, "B plane"), (a, "A plane")] {
        check_len(what, width, height, pixels, plane.len(), true)?;
    }
    Ok(pixels)
}

/// `exact`: host slices must match the image; device buffers may be larger.
fn check_len(what: &'static str, width: u32, height: u32, expected: usize, got: usize, exact: bool) -> Result<()> {
    if got < expected || (exact && got != expected) {
        return Err(Error::ImageSize { what, width, height, expected, got });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_matches_iec_61966_2_1_values() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        // Linear segment and the join at 0.0031308 (both pieces give ~0.040449936).
        assert!((srgb_encode(0.002) - 0.02584).abs() < 1e-6);
        assert!((srgb_encode(0.003_130_8) - 0.040_449_936).abs() < 1e-6);
        assert!((srgb_encode(0.003_130_9) - 0.040_450_7).abs() < 1e-5);
        // Mid grey 0.18 encodes to ~0.4614 (118 of 255).
        assert_eq!(to_unorm8(srgb_encode(0.18)), 118);
        // Decoding: 0.5 is 0.214041 linear; the round trip returns the value (1e-5: f32 powf).
        assert!((srgb_decode(0.5) - 0.214_041).abs() < 1e-6);
        assert_eq!(srgb_decode(0.0), 0.0);
        for k in 0..=20 {
            let v = k as f32 / 20.0;
            assert!((srgb_encode(srgb_decode(v)) - v).abs() < 1e-5, "{v}");
        }
    }

    #[test]
    fn cpu_reference_rounds_clamps_and_maps_nan_to_zero() {
        let r = [0.5 / 255.0, -1.0, f32::NAN, f32::INFINITY];
        let g = [1.0, 2.0, 0.25, f32::NEG_INFINITY];
        let b = [0.0; 4];
        let a = [0.5, f32::NAN, 1.5, -0.5];
        let out = display_rgba8_cpu(&r, &g, &b, &a, 4, 1, 0.0, false).unwrap();
        assert_eq!(&out[0..4], &[1, 255, 0, 128], "0.5/255 rounds up; 0.5 alpha -> 128");
        assert_eq!(&out[4..8], &[0, 255, 0, 0], "negative -> 0, >1 -> 1, NaN alpha -> 0");
        assert_eq!(&out[8..12], &[0, 64, 0, 255], "NaN -> 0; 0.25 -> 64");
        assert_eq!(&out[12..16], &[255, 0, 0, 0], "+inf -> 255, -inf -> 0");
        // One stop up doubles: 0.25 -> 0.5 -> 128.
        let up = display_rgba8_cpu(&[0.25], &[0.0], &[0.0], &[1.0], 1, 1, 1.0, false).unwrap();
        assert_eq!(up, vec![128, 0, 0, 255]);
    }

    #[test]
    fn plane_sizes_are_checked() {
        let err = display_rgba8_cpu(&[0.0; 3], &[0.0; 4], &[0.0; 4], &[0.0; 4], 2, 2, 0.0, false);
        assert!(matches!(err, Err(Error::ImageSize { what: "R plane", expected: 4, got: 3, .. })));
    }
}
