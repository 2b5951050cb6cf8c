//! The dirty-light scheduler (DESIGN.md, "The scheduler").
//!
//! Each light owns a buffer holding its last contribution and a version. A frame dispatches only
//! the lights whose version (parameters or shadow mask) changed since their buffer was written,
//! then reduces. Lights being edited are "hot"; the sum of all the others ("cold", plus the
//! emission Ke * A) is kept in its own buffer, so an edit costs one light kernel plus one
//! reduction over the hot lights, whether the rig has 10 lights or 1000. The cold sum is rebuilt
//! only when the hot set gains a light (an artist grabs another light) or the set of active
//! lights changes (mute, solo, add, remove).
//!
//! [`Scheduler::settle`] sums every active light in rig order from Ke * A: one canonical
//! summation order, so a settled frame is bit-identical to a batch render of the same rig
//! (`render_batch`), whatever sequence of edits led to it.
use std::sync::Arc;

use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::error::{Error, Result};
use crate::frame::{self, FrameDisplayPush, FramePipelines, PixelFormat, ReducePush};
use crate::light::gpu::{self, GpuCache, GpuLight};
use crate::light::{CacheData, Light, Rig};
use crate::pipeline::Pipeline;

/// What one frame did, for tests, logs and the protocol's timings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameReport {
    /// Light kernels dispatched for this frame.
    pub lights_dispatched: usize,
    /// Light buffers added by the reduction (hot lights only on an interactive frame).
    pub buffers_summed: usize,
    /// Whether the cold sum was rebuilt for this frame.
    pub cold_rebuilt: bool,
    /// Whether this frame used the canonical order (bit-identical to a batch render).
    pub settled: bool,
    /// Whether the display pixels were written by this frame's reduction.
    pub displayed: bool,
    /// GPU time of the light kernels, the reduction and the display transform, in ns, when
    /// the device has timestamps.
    pub gpu_ns_lights: Option<u64>,
    pub gpu_ns_reduce: Option<u64>,
    pub gpu_ns_display: Option<u64>,
}

struct Slot {
    light: Light,
    gpu: GpuLight,
    /// The light's contribution: planar RGB, premultiplied by coverage.
    out: Buffer,
    version: u64,
    /// Version whose contribution `out` holds.
    rendered: Option<u64>,
}

/// What the current frame buffer holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FrameState {
    Stale,
    Interactive,
    Settled,
}

pub struct Scheduler {
    cache: GpuCache,
    camera_position: [f32; 3],
    frame_pipelines: FramePipelines,
    slots: Vec<Slot>,
    /// Indices of lights being edited, ascending.
    hot: Vec<usize>,
    /// Ke * A + every active light not in `hot`, in rig order; valid for `cold_for`.
    cold: Buffer,
    cold_for: Option<Vec<usize>>,
    frame: Buffer,
    state: FrameState,
    /// Display output (RGBA8 or RGBA16F words), sized for the larger format.
    pixels_out: Buffer,
    dummy: Buffer,
    next_version: u64,
}

impl Scheduler {
    /// Uploads the cache and every light, and warms every pipeline the rig needs (lavapipe
    /// compiles shaders at their first dispatch: no edit may pay that).
    pub fn new(ctx: &Context, cache: &CacheData, rig: &Rig) -> Result<Self> {
        let gpu_cache = GpuCache::upload(ctx, cache)?;
        let n = gpu_cache.pixels();
        let frame_pipelines = FramePipelines::new(ctx)?;
        let mut s = Scheduler {
            camera_position: cache.camera_position,
            frame_pipelines,
            slots: Vec::with_capacity(rig.lights.len()),
            hot: Vec::new(),
            cold: Buffer::zeroed::<f32>(ctx, 3 * n)?,
            cold_for: None,
            frame: Buffer::zeroed::<f32>(ctx, 3 * n)?,
            state: FrameState::Stale,
            pixels_out: Buffer::zeroed::<u32>(ctx, 2 * n)?,
            dummy: Buffer::zeroed::<f32>(ctx, 4)?,
            next_version: 1,
            cache: gpu_cache,
        };
        for light in &rig.lights {
            s.push_slot(ctx, light.clone())?;
        }
        gpu::warm(ctx, &rig.lights.iter().collect::<Vec<_>>())?;
        s.frame_pipelines.warm(ctx)?;
        // One settled frame warms the reduce and display pipelines too.
        s.settle(ctx)?;
        Ok(s)
    }

    fn bump(&mut self) -> u64 {
        let v = self.next_version;
        self.next_version += 1;
        v
    }

    fn push_slot(&mut self, ctx: &Context, light: Light) -> Result<()> {
        let gpu = GpuLight::new(ctx, &light, self.camera_position)?;
        let out = Buffer::zeroed::<f32>(ctx, 3 * self.cache.pixels())?;
        let version = self.bump();
        self.slots.push(Slot { light, gpu, out, version, rendered: None });
        Ok(())
    }

    pub fn width(&self) -> u32 {
        self.cache.width()
    }

    pub fn height(&self) -> u32 {
        self.cache.height()
    }

    pub fn lights(&self) -> impl Iterator<Item = &Light> {
        self.slots.iter().map(|s| &s.light)
    }

    pub fn light_count(&self) -> usize {
        self.slots.len()
    }

    /// Index of the light called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.slots.iter().position(|s| s.light.name == name)
    }

    fn active_set(&self) -> Vec<bool> {
        let any_solo = self.slots.iter().any(|s| s.light.solo);
        self.slots.iter().map(|s| !s.light.mute && (!any_solo || s.light.solo)).collect()
    }

    fn check_index(&self, index: usize) -> Result<()> {
        if index >= self.slots.len() {
            return Err(Error::InvalidLight(format!("no light {index}: the rig has {} lights", self.slots.len())));
        }
        Ok(())
    }

    /// Replaces light `index`. It becomes hot; a change of mute or solo invalidates the cold sum.
    pub fn set_light(&mut self, ctx: &Context, index: usize, light: Light) -> Result<()> {
        self.check_index(index)?;
        let before = self.active_set();
        gpu::warm(ctx, &[&light])?;
        self.slots[index].gpu.update(ctx, &light)?;
        self.slots[index].light = light;
        let v = self.bump();
        self.slots[index].version = v;
        if self.active_set() != before {
            self.cold_for = None;
        }
        if let Err(pos) = self.hot.binary_search(&index) {
            self.hot.insert(pos, index);
        }
        self.state = FrameState::Stale;
        Ok(())
    }

    /// Sets (or clears) light `index`'s shadow mask: one value per pixel, 1 = lit.
    pub fn set_shadow_mask(&mut self, ctx: &Context, index: usize, mask: Option<&[f32]>) -> Result<()> {
        self.check_index(index)?;
        self.slots[index].gpu.set_shadow_mask(ctx, mask)?;
        let v = self.bump();
        self.slots[index].version = v;
        if let Err(pos) = self.hot.binary_search(&index) {
            self.hot.insert(pos, index);
        }
        self.state = FrameState::Stale;
        Ok(())
    }

    /// Appends a light (it joins the canonical order at the end).
    pub fn add_light(&mut self, ctx: &Context, light: Light) -> Result<usize> {
        gpu::warm(ctx, &[&light])?;
        self.push_slot(ctx, light)?;
        self.cold_for = None;
        self.state = FrameState::Stale;
        Ok(self.slots.len() - 1)
    }

    /// Removes light `index`; later lights move down one place.
    pub fn remove_light(&mut self, index: usize) -> Result<Light> {
        self.check_index(index)?;
        let slot = self.slots.remove(index);
        self.hot.retain(|&h| h != index);
        for h in &mut self.hot {
            if *h > index {
                *h -= 1;
            }
        }
        self.cold_for = None;
        self.state = FrameState::Stale;
        Ok(slot.light)
    }

    /// Marks every light dirty and drops the cold sum: the next frame re-renders everything
    /// (benchmarks; a cache reload).
    pub fn invalidate(&mut self) {
        for s in &mut self.slots {
            s.rendered = None;
        }
        self.hot.clear();
        self.cold_for = None;
        self.state = FrameState::Stale;
    }

    /// Renders the frame for the current rig as fast as possible: dirty lights, then cold +
    /// hot. With no hot light this is [`Scheduler::settle`].
    pub fn render(&mut self, ctx: &Context) -> Result<FrameReport> {
        self.render_with(ctx, None)
    }

    /// [`Scheduler::render`], then the display pixels, with the display transform fused into
    /// the frame's last reduction step (one submission, one fence wait). Returns
    /// width*height*4 bytes (RGBA8) or *8 (RGBA16F, little-endian halves).
    pub fn render_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        let report = self.render_with(ctx, Some(frame::display_flags(exposure, format)))?;
        self.pixels_after(ctx, report, exposure, format)
    }

    /// [`Scheduler::settle`] with the display pixels, as [`Scheduler::render_pixels`].
    pub fn settle_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        let report = self.settle_with(ctx, Some(frame::display_flags(exposure, format)))?;
        self.pixels_after(ctx, report, exposure, format)
    }

    fn pixels_after(&mut self, ctx: &Context, report: FrameReport, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, FrameReport)> {
        if report.displayed {
            let mut bytes = vec![0u8; self.cache.pixels() * format.bytes_per_pixel()];
            self.pixels_out.read_into(0, &mut bytes)?;
            return Ok((bytes, report));
        }
        // The frame was already up to date: display it on its own.
        let (bytes, t) = self.read_pixels(ctx, exposure, format)?;
        Ok((bytes, FrameReport { gpu_ns_display: t, ..report }))
    }

    fn render_with(&mut self, ctx: &Context, display: Option<(u32, f32)>) -> Result<FrameReport> {
        if self.hot.is_empty() {
            return self.settle_with(ctx, display);
        }
        if self.state == FrameState::Interactive {
            return Ok(FrameReport { settled: false, ..Default::default() });
        }
        let active = self.active_set();
        let dirty = self.dirty(&active);
        let hot: Vec<usize> = self.hot.iter().copied().filter(|&i| active[i]).collect();
        let rebuild = self.cold_for.as_ref() != Some(&self.hot);
        let cold: Vec<usize> = if rebuild {
            (0..self.slots.len()).filter(|&i| active[i] && self.hot.binary_search(&i).is_err()).collect()
        } else {
            Vec::new()
        };
        // The edit path of one light being dragged: its kernel adds the cold sum and writes the
        // display pixels itself (light.comp, FUSE), one dispatch for the whole frame.
        if let (Some((flags, scale)), false, [h], [d]) = (display, rebuild, hot.as_slice(), dirty.as_slice()) {
            if h == d {
                let report = self.run_fused(ctx, *h, flags, scale)?;
                self.state = FrameState::Interactive;
                return Ok(report);
            }
        }
        let report = self.run(ctx, &dirty, rebuild.then_some(cold.as_slice()), true, &hot, display)?;
        if rebuild {
            self.cold_for = Some(self.hot.clone());
        }
        self.state = FrameState::Interactive;
        Ok(FrameReport { cold_rebuilt: rebuild, ..report })
    }

    /// Renders the frame in the canonical order (Ke * A, then every active light in rig order)
    /// and ends the edit: no light is hot afterwards. Bit-identical to [`render_batch`].
    pub fn settle(&mut self, ctx: &Context) -> Result<FrameReport> {
        self.settle_with(ctx, None)
    }

    fn settle_with(&mut self, ctx: &Context, display: Option<(u32, f32)>) -> Result<FrameReport> {
        if self.state == FrameState::Settled {
            return Ok(FrameReport { settled: true, ..Default::default() });
        }
        let active = self.active_set();
        let dirty = self.dirty(&active);
        let all: Vec<usize> = (0..self.slots.len()).filter(|&i| active[i]).collect();
        let report = self.run(ctx, &dirty, None, false, &all, display)?;
        self.hot.clear();
        self.cold_for = None;
        self.state = FrameState::Settled;
        Ok(FrameReport { settled: true, ..report })
    }

    fn dirty(&self, active: &[bool]) -> Vec<usize> {
        (0..self.slots.len()).filter(|&i| active[i] && self.slots[i].rendered != Some(self.slots[i].version)).collect()
    }

    /// One submission: the light kernels of `dirty`; if `cold` is given, the cold sum rebuilt
    /// from Ke * A and those lights; then the frame = (the cold sum if `from_cold`, else Ke * A)
    /// + `lights`, in the order given.
    fn run(
        &mut self,
        ctx: &Context,
        dirty: &[usize],
        cold: Option<&[usize]>,
        from_cold: bool,
        lights: &[usize],
        display: Option<(u32, f32)>,
    ) -> Result<FrameReport> {
        // Pipelines, bindings and push constants first, so the dispatches can borrow them.
        let pipelines: Vec<Arc<Pipeline>> =
            dirty.iter().map(|&i| self.slots[i].gpu.pipeline(ctx)).collect::<Result<_>>()?;
        let light_bindings: Vec<_> =
            dirty.iter().map(|&i| self.slots[i].gpu.bindings(&self.cache, &self.slots[i].out)).collect();
        let light_push: Vec<_> = dirty.iter().map(|&i| self.slots[i].gpu.push(&self.cache)).collect();

        let (w, h) = (self.cache.width(), self.cache.height());
        let outs: Vec<&Buffer> = self.slots.iter().map(|s| &s.out).collect();
        let mut steps: Vec<(Vec<&Buffer>, ReducePush, usize)> = Vec::new();
        if let Some(list) = cold {
            self.reduce_steps(&self.cold, None, list, &outs, None, &mut steps);
        }
        self.reduce_steps(&self.frame, from_cold.then_some(&self.cold), lights, &outs, display, &mut steps);

        let mut dispatches: Vec<Dispatch> = Vec::with_capacity(dirty.len() + steps.len());
        for k in 0..dirty.len() {
            dispatches.push(Dispatch::new(&pipelines[k], &light_bindings[k], w, h).push(&light_push[k]));
        }
        for (bindings, push, count) in &steps {
            dispatches.push(Dispatch::new(self.frame_pipelines.reduce(*count), bindings, w, h).push(push));
        }
        let times = ctx.submit(&dispatches)?;
        drop(dispatches);

        let summed = lights.len() + cold.map_or(0, |c| c.len());
        let mut report = FrameReport {
            lights_dispatched: dirty.len(),
            buffers_summed: summed,
            displayed: display.is_some(),
            ..Default::default()
        };
        if let Some(t) = times {
            report.gpu_ns_lights = Some(t[..dirty.len()].iter().sum());
            report.gpu_ns_reduce = Some(t[dirty.len()..].iter().sum());
        }
        drop(steps);
        for &i in dirty {
            self.slots[i].rendered = Some(self.slots[i].version);
        }
        Ok(report)
    }

    /// One dispatch: light `index`'s kernel, fused with frame = cold + it and the display.
    fn run_fused(&mut self, ctx: &Context, index: usize, display_flags: u32, scale: f32) -> Result<FrameReport> {
        let slot = &self.slots[index];
        let pipeline = slot.gpu.fused_pipeline(ctx)?;
        let bindings = slot.gpu.fused_bindings(&self.cache, &slot.out, &self.cold, &self.frame, &self.pixels_out);
        let mut push = slot.gpu.push(&self.cache);
        // The reduce kernel's display flags, in the light kernel's encoding (light.comp).
        if display_flags & frame::FLAG_SRGB != 0 {
            push.flags |= gpu::FLAG_FUSE_SRGB;
        }
        if display_flags & frame::FLAG_HALF != 0 {
            push.flags |= gpu::FLAG_FUSE_HALF;
        }
        push.display_scale = scale;
        let times = ctx.submit(&[Dispatch::new(&pipeline, &bindings, self.cache.width(), self.cache.height()).push(&push)])?;
        self.slots[index].rendered = Some(self.slots[index].version);
        Ok(FrameReport {
            lights_dispatched: 1,
            buffers_summed: 1,
            displayed: true,
            gpu_ns_lights: times.map(|t| t[0]),
            ..Default::default()
        })
    }

    /// Reduce dispatches that leave `start` (or Ke * A) + `list` in `acc`, in chunks of the
    /// built reduce sizes; with `display`, the last one also writes the display pixels.
    fn reduce_steps<'a>(
        &'a self,
        acc: &'a Buffer,
        start: Option<&'a Buffer>,
        list: &[usize],
        outs: &[&'a Buffer],
        display: Option<(u32, f32)>,
        steps: &mut Vec<(Vec<&'a Buffer>, ReducePush, usize)>,
    ) {
        let (w, h) = (self.cache.width(), self.cache.height());
        let mut sizes = frame::reduce_chunks(list.len());
        if sizes.is_empty() {
            sizes.push(0); // no lights: the step still sets the start value
        }
        let last = sizes.len() - 1;
        let mut at = 0;
        for (k, size) in sizes.into_iter().enumerate() {
            let bufs: Vec<&Buffer> = list[at..at + size].iter().map(|&i| outs[i]).collect();
            at += size;
            let mut flags = match (k, start) {
                (0, Some(_)) => frame::FLAG_COPY,
                (0, None) => frame::FLAG_INIT_KE,
                _ => 0,
            };
            let mut scale = 1.0;
            if let (true, Some((f, s))) = (k == last, display) {
                flags |= f;
                scale = s;
            }
            let base = if k == 0 { start } else { None };
            let bindings =
                frame::reduce_bindings(acc, base, self.cache.ke(), self.cache.misc(), &bufs, &self.pixels_out, &self.dummy);
            steps.push((bindings, ReducePush { width: w, height: h, flags, scale }, size));
        }
    }

    /// The HDR frame: planar RGB (premultiplied by coverage), width*height floats per plane.
    pub fn frame_buffer(&self) -> &Buffer {
        &self.frame
    }

    /// Light `index`'s last contribution (planar RGB), e.g. for light-group AOVs.
    pub fn light_buffer(&self, index: usize) -> Result<&Buffer> {
        self.check_index(index)?;
        Ok(&self.slots[index].out)
    }

    /// Runs the display transform on the current frame and reads the pixels back:
    /// width*height*4 bytes (RGBA8) or *8 (RGBA16F, little-endian halves).
    pub fn read_pixels(&mut self, ctx: &Context, exposure: f32, format: PixelFormat) -> Result<(Vec<u8>, Option<u64>)> {
        let push = FrameDisplayPush::new(self.width(), self.height(), exposure, format);
        let bindings = [&self.frame, self.cache.misc(), &self.pixels_out];
        let t = ctx.dispatch(&frame::display_dispatch(&self.frame_pipelines, &bindings, &push))?;
        let n = self.cache.pixels() * format.bytes_per_pixel();
        let mut bytes = vec![0u8; n];
        self.pixels_out.read_into(0, &mut bytes)?;
        Ok((bytes, t))
    }

    /// The HDR frame read back: planar RGB floats.
    pub fn read_frame(&self) -> Result<Vec<f32>> {
        self.frame.read::<f32>()
    }
}

/// Renders a rig from scratch in the canonical order: the reference a settled interactive
/// frame must equal bit for bit. Returns planar RGB floats.
pub fn render_batch(ctx: &Context, cache: &CacheData, rig: &Rig) -> Result<Vec<f32>> {
    let s = Scheduler::new(ctx, cache, rig)?;
    s.read_frame()
}
