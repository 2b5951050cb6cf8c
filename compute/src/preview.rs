//! The frame budget (issue 15, Lpics' "disable low-priority work to hold the frame rate"): while a
//! single light is dragged, a frame that would take longer than the budget renders that light at
//! 1/f resolution instead (light.comp, REDUCED) and brings it back to full resolution guided by
//! the cache (upsample.comp: joint bilateral upsampling by object id, normal and depth, with the
//! materials multiplied back per pixel so textures stay sharp). The frame says so
//! ([`crate::scheduler::FrameReport::reduced`]); when the light rests the settle renders it at
//! full quality (the reduced preview is never kept as the light's contribution).
//!
//! The factor is chosen per frame from measured costs: the light's last full-resolution kernel
//! time (GPU timestamps, else the frame's wall time), the upsample pass's, and what the frame
//! costs besides (submission, reading the pixels back), each a running mean.
use std::sync::Arc;

use crate::buffer::Buffer;
use crate::kernel::Kernel;
use crate::kernels;
use crate::pipeline::Pipeline;
use crate::pod::Pod;

/// light.comp's REDUCED planes: diffuse RGB and specular RGB as half floats in three words.
pub const LOW_PLANES: usize = 3;

/// Reduction factors tried, in order: the first whose predicted frame fits the budget is used,
/// else the last.
pub const FACTORS: [u32; 5] = [2, 3, 4, 6, 8];

/// The low planes, the cache's N, Kd, Ks, Kr, misc, ids and slot links, the cold sum, the frame,
/// the display pixels, the factor's sample weights and the packed materials.
pub const UPSAMPLE: Kernel = Kernel::new(kernels::UPSAMPLE, 13, size_of::<UpsamplePush>() as u32);

/// upsample.comp's packed materials: four words a pixel.
const MATERIAL_WORDS: usize = 4;

pub const FLAG_FRAGMENTS: u32 = 1;
pub const FLAG_SRGB: u32 = 2;
pub const FLAG_HALF: u32 = 4;
pub const FLAG_STRAIGHT: u32 = 8;

crate::spec_constants! {
    /// upsample.comp's specialization. `kept` = 1: the weights and materials bindings hold
    /// this factor's (kept by an earlier pass): read, not computed. `specular_kr` = 1: the
    /// light's specular term is a reflection weighted by Kr (a dome), not Ks. `display`: 0, the
    /// display encoding is the push constants' flags; else 1 + its `FLAG_SRGB`, `FLAG_HALF`
    /// and `FLAG_STRAIGHT` bits, compiled in. `frame` = 0: the float frame is not written.
    #[derive(Debug, PartialEq, Eq)]
    pub struct UpsampleSpec {
        #[id = 0]
        pub kept: u32,
        #[id = 1]
        pub specular_kr: u32,
        #[id = 2]
        pub display: u32,
        #[id = 3]
        pub frame: u32,
    }
}

/// The display encoding the preview compiles in ([`UpsampleSpec::display`]): sRGB RGBA8,
/// premultiplied ([`crate::frame::PixelFormat::SRGB8`]), what clients draw. A pass in another
/// encoding reads it from the push constants, which costs lavapipe all three encodings (about a
/// fifth of a reading pass at 1920x1080). The passes compiled for it do not write the float
/// frame either (about an eighth): only its display pixels are wanted during a drag, and the
/// scheduler writes the frame when it is read ([`Preview::frame_pipeline`]).
pub const COMPILED_DISPLAY: u32 = FLAG_SRGB;

/// The bits of `flags` that choose the display encoding.
const DISPLAY_BITS: u32 = FLAG_SRGB | FLAG_HALF | FLAG_STRAIGHT;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct UpsamplePush {
    pub width: u32,
    pub height: u32,
    pub slots: u32,
    pub factor: u32,
    pub flags: u32,
    pub scale: f32,
}
// SAFETY: 5 x u32 + f32, no padding.
unsafe impl Pod for UpsamplePush {}

/// The largest frame budget accepted, ms (more is no budget at all).
pub const MAX_BUDGET_MS: f64 = 10_000.0;

/// A frame budget as asked for (a flag, a session option): Some(None) for 0 (off), Some(ms) for
/// a finite number in (0, [`MAX_BUDGET_MS`]], None for anything else (to be refused).
pub fn requested_budget(ms: f64) -> Option<Option<f64>> {
    match ms {
        0.0 => Some(None),
        ms if ms.is_finite() && ms > 0.0 && ms <= MAX_BUDGET_MS => Some(Some(ms)),
        _ => None,
    }
}

/// The upsample pass's invocation rows at factor `f` over `height` rows: one a band of up to
/// `f` rows whose samples lie in the same two rows of the low grid (upsample.comp). The pass is
/// dispatched width x bands.
pub fn bands(height: u32, f: u32) -> u32 {
    if height > f / 2 {
        (height - 1 - f / 2) / f + 2
    } else {
        1
    }
}

/// Values of the low grid at factor `f` over a `width` x `height` image, per plane.
pub fn low_pixels(width: u32, height: u32, f: u32) -> usize {
    width.div_ceil(f) as usize * height.div_ceil(f) as usize
}

/// A buffer big enough for the low planes at any factor in [`FACTORS`].
pub fn low_buffer(ctx: &crate::Context, width: u32, height: u32) -> crate::Result<Buffer> {
    Buffer::zeroed::<f32>(ctx, LOW_PLANES * low_pixels(width, height, FACTORS[0]))
}

/// What the preview keeps: the low planes, the upsample pipelines, per factor the upsample's
/// sample weights, and the pixels' packed materials. The weights depend on the cache and the
/// factor only (the guides' normals, depths and ids) and the materials on the cache only, so the
/// first pass at a factor computes both and later passes read them (upsample.comp: 20 values a
/// pixel instead of 63).
pub struct Preview {
    pub low: Buffer,
    /// By [`UpsampleSpec`] with the display from the push constants, writing the frame:
    /// `[kept * 2 + specular_kr]`, all compiled with the budget.
    pipelines: [Arc<Pipeline>; 4],
    /// The reading pipelines with [`COMPILED_DISPLAY`] compiled in, not writing the frame, by
    /// `specular_kr`.
    compiled: [Arc<Pipeline>; 2],
    pub materials: Buffer,
    /// Per factor of [`FACTORS`]: its weights buffer (made at its first pass) and whether it
    /// holds the current cache's weights.
    weights: [Option<(Buffer, bool)>; FACTORS.len()],
    /// The image's pixels: a weights buffer's words.
    pixels: usize,
}

impl Preview {
    pub fn new(ctx: &crate::Context, width: u32, height: u32) -> crate::Result<Self> {
        let pixels = width as usize * height as usize;
        let materials = Buffer::zeroed::<u32>(ctx, MATERIAL_WORDS * pixels)?;
        let pipeline = |kept, specular_kr, display, frame| ctx.pipeline(&UPSAMPLE, &UpsampleSpec { kept, specular_kr, display, frame });
        let pipelines = [pipeline(0, 0, 0, 1)?, pipeline(0, 1, 0, 1)?, pipeline(1, 0, 0, 1)?, pipeline(1, 1, 0, 1)?];
        let compiled = [pipeline(1, 0, 1 + COMPILED_DISPLAY, 0)?, pipeline(1, 1, 1 + COMPILED_DISPLAY, 0)?];
        Ok(Preview { low: low_buffer(ctx, width, height)?, pipelines, compiled, materials, weights: Default::default(), pixels })
    }

    /// The upsample pipeline for a drag frame that reads the factor's kept weights (`kept`) or
    /// computes them, for a light whose specular weighs Kr (`specular_kr`: a dome) or Ks,
    /// displaying as `flags` says (push constants' `FLAG_*`): compiled in for
    /// [`COMPILED_DISPLAY`] when reading. With it, whether it writes the float frame (not when
    /// compiled in).
    pub fn pipeline(&self, kept: bool, specular_kr: bool, flags: u32) -> (&Pipeline, bool) {
        if kept && flags & DISPLAY_BITS == COMPILED_DISPLAY {
            return (&self.compiled[usize::from(specular_kr)], false);
        }
        (&self.pipelines[usize::from(kept) * 2 + usize::from(specular_kr)], true)
    }

    /// The reading pipeline that writes the float frame: what a drag frame's pass without it
    /// would have written, when the frame is read.
    pub fn frame_pipeline(&self, specular_kr: bool) -> &Pipeline {
        &self.pipelines[2 + usize::from(specular_kr)]
    }

    /// Every pipeline, for paying lavapipe's JIT when the budget is set.
    pub fn all_pipelines(&self) -> impl Iterator<Item = &Pipeline> {
        self.pipelines.iter().chain(&self.compiled).map(|p| p.as_ref())
    }

    fn slot(factor: u32) -> usize {
        FACTORS.iter().position(|&f| f == factor).expect("a preview factor is one of FACTORS")
    }

    /// Makes factor `factor`'s weights buffer the first time (one word a pixel) and says whether
    /// it already holds the weights; until [`Preview::computed`] says so the pass computes and
    /// writes them.
    pub fn prepare(&mut self, ctx: &crate::Context, factor: u32) -> crate::Result<bool> {
        let w = &mut self.weights[Self::slot(factor)];
        if w.is_none() {
            *w = Some((Buffer::zeroed::<u32>(ctx, self.pixels)?, false));
        }
        Ok(w.as_ref().is_some_and(|(_, ready)| *ready))
    }

    /// Whether factor `factor` (one of [`FACTORS`]) holds the current cache's weights.
    pub fn ready(&self, factor: u32) -> bool {
        FACTORS.contains(&factor) && self.weights[Self::slot(factor)].as_ref().is_some_and(|(_, ready)| *ready)
    }

    /// Factor `factor`'s weights buffer, made by [`Preview::prepare`].
    pub fn weights(&self, factor: u32) -> &Buffer {
        &self.weights[Self::slot(factor)].as_ref().expect("prepare makes the weights buffer").0
    }

    /// A pass at `factor` that computed its weights (not [`UpsampleSpec::kept`]) ran to the end:
    /// its weights are there.
    pub fn computed(&mut self, factor: u32) {
        if let Some((_, ready)) = &mut self.weights[Self::slot(factor)] {
            *ready = true;
        }
    }

    /// Another cache: every factor's weights are to be computed again.
    pub fn forget_weights(&mut self) {
        for (_, ready) in self.weights.iter_mut().flatten() {
            *ready = false;
        }
    }
}

/// Running means of what a dragged frame costs, in ms.
#[derive(Clone, Debug)]
pub struct Costs {
    /// The full-resolution upsample pass (cold + upsampled light + display).
    pub pass_ms: Option<f64>,
    /// A frame's wall time besides its GPU work: submission, fence, reading the pixels.
    pub overhead_ms: f64,
}

impl Default for Costs {
    fn default() -> Self {
        Costs { pass_ms: None, overhead_ms: 0.0 }
    }
}

/// Half the old mean, half the new value: follows a cost that changes during a drag (a cone
/// widening) within a few frames, and damps one slow frame on a shared machine.
pub fn mean(old: Option<f64>, new: f64) -> f64 {
    match old {
        Some(o) => 0.5 * o + 0.5 * new,
        None => new,
    }
}

/// The reduction factor for a frame: 1 when the light at full resolution (`light_ms`, its
/// kernel with the cold sum and the display fused) fits `budget_ms` with the overhead, else the
/// first of [`FACTORS`] whose light kernel (about 1/f^2 of the full one) plus the upsample pass
/// fits; when none fits, whichever of all (1 included) is predicted fastest: a preview whose
/// upsample pass alone costs more than the whole light is no preview. Without a measured pass
/// the pass is taken to cost a quarter of the light.
pub fn choose_factor(budget_ms: f64, light_ms: f64, costs: &Costs) -> u32 {
    let full = light_ms + costs.overhead_ms;
    if full <= budget_ms {
        return 1;
    }
    let pass = costs.pass_ms.unwrap_or(light_ms / 4.0);
    let predict = |f: u32| light_ms / (f * f) as f64 + pass + costs.overhead_ms;
    if let Some(f) = FACTORS.into_iter().find(|&f| predict(f) <= budget_ms) {
        return f;
    }
    let last = *FACTORS.last().unwrap();
    if predict(last) < full {
        last
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_light_within_the_budget_is_not_reduced() {
        let c = Costs { pass_ms: Some(5.0), overhead_ms: 3.0 };
        assert_eq!(choose_factor(33.0, 30.0, &c), 1);
        assert_eq!(choose_factor(33.0, 30.1, &c), 2);
    }

    #[test]
    fn the_smallest_factor_that_fits_is_chosen() {
        // 120 ms at full size, a 10 ms pass and 3 ms overhead: f = 2 predicts 43 ms, f = 3 26.3 ms.
        let c = Costs { pass_ms: Some(10.0), overhead_ms: 3.0 };
        assert_eq!(choose_factor(33.0, 120.0, &c), 3);
        // Nothing fits: the largest factor, the fastest.
        assert_eq!(choose_factor(5.0, 120.0, &c), 8);
    }

    #[test]
    fn a_preview_slower_than_the_whole_light_is_not_taken() {
        // The pass alone (40 ms) costs more than the light at full size (30 ms).
        let c = Costs { pass_ms: Some(40.0), overhead_ms: 1.0 };
        assert_eq!(choose_factor(10.0, 30.0, &c), 1);
    }

    #[test]
    fn bands_cover_every_row_once() {
        for f in FACTORS {
            for h in 1..40 {
                // Band b: rows [(b - 1) f + f/2, b f + f/2) within the image, as upsample.comp.
                let rows = |b: u32| {
                    let lo = (b * f + f / 2).saturating_sub(f);
                    lo.min(h)..(b * f + f / 2).min(h)
                };
                let covered: Vec<u32> = (0..bands(h, f)).flat_map(rows).collect();
                assert_eq!(covered, (0..h).collect::<Vec<_>>(), "f {f}, height {h}");
                assert!(!rows(bands(h, f) - 1).is_empty(), "f {f}, height {h}: no empty last band");
            }
        }
        assert_eq!(bands(1080, 8), 136);
    }

    #[test]
    fn low_grids_round_up() {
        assert_eq!(low_pixels(720, 301, 2), 360 * 151);
        assert_eq!(low_pixels(1, 1, 8), 1);
        assert_eq!(low_pixels(1920, 1080, 3), 640 * 360);
    }

    #[test]
    fn means_follow_new_values() {
        assert_eq!(mean(None, 4.0), 4.0);
        assert_eq!(mean(Some(4.0), 8.0), 6.0);
    }
}
