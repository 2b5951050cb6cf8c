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

/// Light buffers one reduce dispatch adds (compute/kernels/reduce.comp).
pub const LIGHTS_PER_REDUCE: usize = 24;

pub const REDUCE: Kernel = Kernel::new(kernels::REDUCE, 4 + LIGHTS_PER_REDUCE as u32, 16);
pub const FRAME_DISPLAY: Kernel = Kernel::new(kernels::FRAME_DISPLAY, 3, 16);

pub const FLAG_INIT_KE: u32 = 1;
pub const FLAG_COPY: u32 = 2;

#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ReducePush {
    pub width: u32,
    pub height: u32,
    pub count: u32,
    pub flags: u32,
}
// SAFETY: four u32, no padding.
unsafe impl Pod for ReducePush {}

/// Output pixel formats of the frame display kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    /// 8 bits per channel, sRGB-encoded or linear; alpha = coverage.
    Rgba8 { srgb: bool },
    /// Linear half floats (HDR), exposure applied; alpha = coverage.
    Rgba16f,
}

impl PixelFormat {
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
            PixelFormat::Rgba8 { srgb } => srgb as u32,
            PixelFormat::Rgba16f => 2,
        };
        FrameDisplayPush { width, height, scale: exposure_scale(exposure), flags }
    }
}

/// One reduce step: the bindings array (acc, base, ke, misc, lights padded with `dummy`) and
/// its push constants. The caller keeps `bindings` alive while the dispatch exists.
pub fn reduce_bindings<'a>(
    acc: &'a Buffer,
    base: Option<&'a Buffer>,
    ke: &'a Buffer,
    misc: &'a Buffer,
    lights: &[&'a Buffer],
    dummy: &'a Buffer,
) -> Vec<&'a Buffer> {
    assert!(lights.len() <= LIGHTS_PER_REDUCE, "at most {LIGHTS_PER_REDUCE} lights per reduce dispatch");
    let mut b = Vec::with_capacity(4 + LIGHTS_PER_REDUCE);
    b.push(acc);
    b.push(base.unwrap_or(dummy));
    b.push(ke);
    b.push(misc);
    b.extend_from_slice(lights);
    b.resize(4 + LIGHTS_PER_REDUCE, dummy);
    b
}

/// The pipelines a frame needs, created (and JIT-warmed by the caller's first frame) once.
pub struct FramePipelines {
    pub reduce: std::sync::Arc<Pipeline>,
    pub display: std::sync::Arc<Pipeline>,
}

impl FramePipelines {
    pub fn new(ctx: &Context) -> Result<Self> {
        Ok(FramePipelines { reduce: ctx.pipeline(&REDUCE, &())?, display: ctx.pipeline(&FRAME_DISPLAY, &())? })
    }
}

/// Planar-RGB `frame` + coverage (in `misc`) -> packed pixels in `out` (a dispatch to submit).
pub fn display_dispatch<'a>(
    pipelines: &'a FramePipelines,
    bindings: &'a [&'a Buffer; 3],
    push: &'a FrameDisplayPush,
) -> Dispatch<'a> {
    Dispatch::new(&pipelines.display, bindings, push.width, push.height).push(push)
}
