//! The reduction (per-light buffers -> frame) and the frame display transform, as dispatches
//! the scheduler submits together with the light kernels (one fence wait per frame).
use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::display::exposure_scale;
use crate::error::Result;
use crate::kernel::Kernel;
use crate::kernels;
use crate::pipeline::Pipeline;
use crate::pod::Pod;

/// Light buffers one reduce dispatch can add (compute/kernels/reduce.comp).
pub const LIGHTS_PER_REDUCE: usize = 24;

/// The light counts reduce pipelines are built for (the COUNT specialization constant); any
/// number of lights is summed as a chain of these, largest first. Few sizes keep warm-up short;
/// a constant count keeps lavapipe from reading all 24 bindings (see reduce.comp).
pub const REDUCE_SIZES: [u32; 10] = [24, 16, 8, 7, 6, 5, 4, 3, 2, 1];

/// 24 light bindings + acc, start, coverage and the display output.
pub const REDUCE: Kernel = Kernel::new(kernels::REDUCE, 4 + LIGHTS_PER_REDUCE as u32, 16);
pub const FRAME_DISPLAY: Kernel = Kernel::new(kernels::FRAME_DISPLAY, 3, 16);

/// Display flags ([`display_flags`]): the frame's display pixels are written, in the format the
/// other bits say.
pub const FLAG_DISPLAY: u32 = 4;
pub const FLAG_SRGB: u32 = 8;
pub const FLAG_HALF: u32 = 16;
/// RGBA8: straight (unassociated) alpha, the colour divided by coverage.
pub const FLAG_STRAIGHT: u32 = 32;

crate::spec_constants! {
    /// The reduce kernel's specialization: how many light buffers it adds, and the display
    /// pixels it writes ([`ReduceSpec::display_of`]).
    #[derive(Debug, PartialEq, Eq)]
    pub struct ReduceSpec {
        #[id = 0]
        pub count: u32,
        #[id = 1]
        pub display: u32,
    }
}

impl ReduceSpec {
    /// reduce.comp's DISPLAY for display flags ([`display_flags`]; None or no FLAG_DISPLAY: 0,
    /// no display pixels).
    pub fn display_of(flags: Option<u32>) -> u32 {
        match flags {
            Some(f) if f & FLAG_DISPLAY != 0 => 1 + display_bits(f, [1, 2, 4]),
            _ => 0,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ReducePush {
    pub width: u32,
    pub height: u32,
    /// Display exposure factor (2^exposure), used by a step that writes the display pixels.
    pub scale: f32,
    pub unused: u32,
}
// SAFETY: 2 x u32 + f32 + u32, no padding.
unsafe impl Pod for ReducePush {}

/// Reduce flags that make the step also write display pixels in `format` at `exposure`.
pub fn display_flags(exposure: f32, format: PixelFormat) -> (u32, f32) {
    let f = match format {
        PixelFormat::Rgba8 { srgb, straight } => FLAG_DISPLAY | if srgb { FLAG_SRGB } else { 0 } | if straight { FLAG_STRAIGHT } else { 0 },
        PixelFormat::Rgba16f => FLAG_DISPLAY | FLAG_HALF,
    };
    (f, exposure_scale(exposure))
}

/// The display part of reduce flags `display` (sRGB, half, straight) in another kernel's
/// encoding, given that kernel's bits for the three (`[srgb, half, straight]`): the fused light
/// kernel and the preview's upsample write the same display pixels as the reduce step.
pub fn display_bits(display: u32, [srgb, half, straight]: [u32; 3]) -> u32 {
    [(FLAG_SRGB, srgb), (FLAG_HALF, half), (FLAG_STRAIGHT, straight)]
        .into_iter()
        .filter(|(reduce, _)| display & reduce != 0)
        .fold(0, |bits, (_, theirs)| bits | theirs)
}

/// Splits `n` light buffers into reduce steps of the built sizes, largest first.
pub fn reduce_chunks(n: usize) -> Vec<usize> {
    let mut left = n;
    let mut out = Vec::new();
    for &size in &REDUCE_SIZES {
        while left >= size as usize {
            out.push(size as usize);
            left -= size as usize;
        }
    }
    out
}

/// Output pixel formats of the frame display kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    /// 8 bits per channel, sRGB-encoded or linear; alpha = coverage. The colour is premultiplied
    /// by coverage, or with `straight` divided by it (unassociated, as PNG stores it).
    Rgba8 { srgb: bool, straight: bool },
    /// Linear half floats (HDR), exposure applied; alpha = coverage.
    Rgba16f,
}

impl PixelFormat {
    /// sRGB RGBA8, premultiplied: what clients draw and the service filters.
    pub const SRGB8: PixelFormat = PixelFormat::Rgba8 { srgb: true, straight: false };
    /// sRGB RGBA8 with straight alpha: what PNG files hold.
    pub const PNG8: PixelFormat = PixelFormat::Rgba8 { srgb: true, straight: true };
    /// Every format.
    pub const ALL: [PixelFormat; 5] = [
        PixelFormat::SRGB8,
        PixelFormat::PNG8,
        PixelFormat::Rgba8 { srgb: false, straight: false },
        PixelFormat::Rgba8 { srgb: false, straight: true },
        PixelFormat::Rgba16f,
    ];

    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Rgba8 { .. } => 4,
            PixelFormat::Rgba16f => 8,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FrameDisplayPush {
    pub width: u32,
    pub height: u32,
    pub scale: f32,
    pub flags: u32,
}
// SAFETY: 3 x u32 + f32, no padding.
unsafe impl Pod for FrameDisplayPush {}

impl FrameDisplayPush {
    pub fn new(width: u32, height: u32, exposure: f32, format: PixelFormat) -> Self {
        let flags = match format {
            PixelFormat::Rgba8 { srgb, straight } => srgb as u32 | if straight { 4 } else { 0 },
            PixelFormat::Rgba16f => 2,
        };
        FrameDisplayPush { width, height, scale: exposure_scale(exposure), flags }
    }
}

/// One reduce step's bindings: acc, what the sum starts from (the emission, GpuCache::ke; another
/// sum; or `acc` itself to go on from its content), the coverage (GpuCache::coverage), the
/// lights padded with `dummy` (never read: the pipeline's COUNT is `lights.len()`), and the
/// display output. The caller keeps the vector alive while the dispatch exists.
pub fn reduce_bindings<'a>(
    acc: &'a Buffer,
    start: &'a Buffer,
    coverage: &'a Buffer,
    lights: &[&'a Buffer],
    out: &'a Buffer,
    dummy: &'a Buffer,
) -> Vec<&'a Buffer> {
    assert!(lights.len() <= LIGHTS_PER_REDUCE, "at most {LIGHTS_PER_REDUCE} lights per reduce dispatch");
    let mut b = Vec::with_capacity(4 + LIGHTS_PER_REDUCE);
    b.push(acc);
    b.push(start);
    b.push(coverage);
    b.extend_from_slice(lights);
    b.resize(3 + LIGHTS_PER_REDUCE, dummy);
    b.push(out);
    b
}

/// The pipelines a frame needs: a reduce pipeline per size in [`REDUCE_SIZES`] (plus 0, for a
/// frame of emission only), each without display pixels and with the sRGB RGBA8 ones (what
/// clients draw), and the display transform. Reduce steps that display another format get their
/// pipelines from the context's cache, compiled at their first use.
pub struct FramePipelines {
    reduce: Vec<(ReduceSpec, std::sync::Arc<Pipeline>)>,
    pub display: std::sync::Arc<Pipeline>,
}

impl FramePipelines {
    pub fn new(ctx: &Context) -> Result<Self> {
        let mut reduce = Vec::new();
        let srgb8 = ReduceSpec::display_of(Some(display_flags(0.0, PixelFormat::SRGB8).0));
        for display in [0, srgb8] {
            for count in REDUCE_SIZES.iter().copied().chain([0]) {
                let spec = ReduceSpec { count, display };
                let pipeline = ctx.pipeline(&REDUCE, &spec)?;
                reduce.push((spec, pipeline));
            }
        }
        Ok(FramePipelines { reduce, display: ctx.pipeline(&FRAME_DISPLAY, &())? })
    }

    /// The reduce pipeline adding `count` lights (a size from [`REDUCE_SIZES`], or 0) and
    /// writing the display pixels of `display` ([`ReduceSpec::display_of`]).
    pub fn reduce(&self, ctx: &Context, count: usize, display: u32) -> Result<std::sync::Arc<Pipeline>> {
        let spec = ReduceSpec { count: count as u32, display };
        match self.reduce.iter().find(|(s, _)| *s == spec) {
            Some((_, p)) => Ok(p.clone()),
            None => ctx.pipeline(&REDUCE, &spec),
        }
    }

    /// Runs every pipeline once on a 1x1 grid over tiny buffers: lavapipe compiles a shader at
    /// its first dispatch, and no frame should pay that.
    pub fn warm(&self, ctx: &Context) -> Result<()> {
        let tiny = Buffer::zeroed::<f32>(ctx, 4)?;
        let bindings_reduce: Vec<&Buffer> = vec![&tiny; 4 + LIGHTS_PER_REDUCE];
        let push = ReducePush { width: 1, height: 1, scale: 1.0, unused: 0 };
        let display_bindings = [&tiny, &tiny, &tiny];
        let display_push = FrameDisplayPush { width: 1, height: 1, scale: 1.0, flags: 0 };
        let mut d: Vec<Dispatch> = self.reduce.iter().map(|(_, p)| Dispatch::new(p, &bindings_reduce, 1, 1).push(&push)).collect();
        d.push(Dispatch::new(&self.display, &display_bindings, 1, 1).push(&display_push));
        ctx.submit(&d)?;
        Ok(())
    }
}

/// Planar-RGB `frame` + coverage (GpuCache::coverage) -> packed pixels in `out` (a dispatch to submit).
pub fn display_dispatch<'a>(pipelines: &'a FramePipelines, bindings: &'a [&'a Buffer; 3], push: &'a FrameDisplayPush) -> Dispatch<'a> {
    Dispatch::new(&pipelines.display, bindings, push.width, push.height).push(push)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each display flag maps to the other kernel's bit for it, and nothing else does.
    #[test]
    fn display_bits_translate_each_display_flag() {
        let theirs = [0x10, 0x20, 0x40];
        let (srgb8, _) = display_flags(0.0, PixelFormat::Rgba8 { srgb: true, straight: false });
        let (straight8, _) = display_flags(0.0, PixelFormat::Rgba8 { srgb: false, straight: true });
        let (half, _) = display_flags(0.0, PixelFormat::Rgba16f);
        assert_eq!(display_bits(srgb8, theirs), 0x10);
        assert_eq!(display_bits(half, theirs), 0x20);
        assert_eq!(display_bits(straight8, theirs), 0x40);
        assert_eq!(display_bits(srgb8 | straight8, theirs), 0x50);
        assert_eq!(display_bits(FLAG_DISPLAY, theirs), 0);
    }

    /// A reduce step displays only with FLAG_DISPLAY, and each format gets its own DISPLAY.
    #[test]
    fn reduce_display_is_one_constant_per_format() {
        assert_eq!(ReduceSpec::display_of(None), 0);
        assert_eq!(ReduceSpec::display_of(Some(FLAG_SRGB)), 0);
        let formats = PixelFormat::ALL;
        let mut seen: Vec<u32> = formats.iter().map(|&f| ReduceSpec::display_of(Some(display_flags(0.0, f).0))).collect();
        assert!(seen.iter().all(|&d| d != 0));
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), formats.len());
    }
}
