//! The GPU side of lights: the cache and light buffers, and the uberlight kernel
//! (`compute/kernels/light.comp`) specialized per (light type, component mask).
//!
//! - [`GpuCache`]: a lighting cache uploaded once, as the kernel's bindings 0-6 and 17 (one value
//!   per slot: a fragment cache's fragments too), plus the per-pixel emission and coverage for
//!   the reduction and the display.
//! - [`GpuLight`]: one light's parameters, blockers, link ids, shadow mask, cookie and
//!   environment (bindings 7-12), rewritten in place by [`GpuLight::update`] when the light is
//!   edited.
//! - [`LightDispatch`]: one light's dispatch into a caller-provided output buffer (binding 13),
//!   checked; a scheduler builds many and submits them with one `ctx.submit(&[...])`.
//!   [`render_light`] is the one-light convenience.
//! - [`LightBatch`]: up to [`BATCH_CAPACITY`] lights of one specialization in one dispatch
//!   (light.comp MULTI), each into its own output with the bits of its own dispatch.
//! - [`warm`]: creates every pipeline a rig needs and pays lavapipe's lazy JIT (TOOLCHAIN.md:
//!   shaders compile at their first dispatch, 25-45 ms cold) before any edit needs them.
//!
//! Performance notes (lavapipe, Mesa 22.3, 2 cores, 720x301; figures in `light.comp`): 8x8
//! workgroups beat 64x1 by 3-5% on lights with edges; the per-pixel-hot light fields travel in
//! push constants because lavapipe loads storage buffers lane by lane (a simple light became
//! about 2x faster); small branches are flattened, so a kernel costs about the sum of every path
//! its specialization keeps, which is why specialization by component matters so much there.

use std::collections::BTreeSet;
use std::sync::Arc;

use super::cache::CacheData;
use super::model::{Components, Image, Light, LightShader, LightType};
use super::params::{
    allowed_components, link_ids, validate, BlockerParams, LightParams, LightPush, FLAG_FRAGMENTS, FLAG_RUN_END, FLAG_RUN_START,
    FLAG_SHADOW_MASK, FLAG_TREE_START, TREE_ADDS_SHIFT,
};
use super::sh::{self, Sh9};
use crate::buffer::Buffer;
use crate::context::Context;
use crate::dispatch::Dispatch;
use crate::error::{Error, Result};
use crate::kernel::Kernel;
use crate::kernels;
use crate::pipeline::Pipeline;
use crate::shader::ShaderKernel;

/// Storage buffers the light kernel binds (light.comp bindings 0-31: lavapipe's limit is 32).
pub const STORAGE_BINDINGS: usize = 32;
/// Every buffer a light dispatch binds: the storage buffers and the Batch uniform buffer
/// (binding 32, read only by a MULTI batch).
pub const BINDINGS: usize = STORAGE_BINDINGS + 1;
/// Most lights a [`LightBatch`] renders in one dispatch (light.comp MULTI_CAPACITY: bound by the
/// 32 storage buffers, an output and a shadow mask each).
pub const BATCH_CAPACITY: usize = 8;
/// Most lights a tree batch ([`LightBatch::tree`]) sums in one dispatch (light.comp
/// TREE_CAPACITY: the Batch uniform buffer's entries, 16 KiB, the range every device offers).
pub const TREE_CAPACITY: usize = 128;
/// Most values a tree batch's stack holds (light.comp TREE_STACK).
pub const TREE_STACK: usize = 8;

/// `light.comp`: bindings as [`GpuLight::bindings`] lists them, push constants
/// [`LightPush`], specialization [`LightSpec`].
pub const KERNEL: Kernel = Kernel::new(kernels::LIGHT, STORAGE_BINDINGS as u32, size_of::<LightPush>() as u32).with_uniform_buffers(1);

crate::spec_constants! {
    /// The light kernel's specialization constants: a pipeline per (type, components).
    #[derive(Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
    pub struct LightSpec {
        #[id = 0]
        /// [`LightType::code`].
        pub light_type: u32,
        #[id = 1]
        /// [`Components`] bits.
        pub components: u32,
        #[id = 2]
        /// 1: the dispatch also adds the cold sum and writes the frame and display pixels
        /// (a single hot light; see light.comp).
        pub fuse: u32,
        #[id = 3]
        /// 1: the frame-budget preview, a 1/f-resolution grid of unit-material irradiance
        /// ([`crate::preview`], light.comp REDUCED).
        pub reduced: u32,
        #[id = 4]
        /// 1: the type's general kernel: `components` is every component the type allows and
        /// the light's own set comes in the push constants (light.comp, GENERAL).
        pub general: u32,
        #[id = 5]
        /// A batch of lights of this specialization in one dispatch ([`LightBatch`],
        /// light.comp MULTI): a [`BatchKind`] code, 0 for one light.
        pub multi: u32,
        #[id = 6]
        /// 1: the light renders over a fragment cache, every slot of each pixel
        /// (light_main.glsl FRAGMENTS); 0: front slots only.
        pub fragments: u32,
    }
}

impl LightSpec {
    /// The specialization a light runs with: its components that its type has (for a valid
    /// light, all of [`Light::components`]).
    pub fn of(light: &Light) -> Self {
        LightSpec {
            light_type: light.kind.code(),
            components: light.components() & allowed_components(light.kind),
            fuse: 0,
            reduced: 0,
            general: 0,
            multi: 0,
            fragments: 0,
        }
    }

    /// The general kernel of `kind`: renders any light of that type.
    pub fn general(kind: LightType) -> Self {
        LightSpec { light_type: kind.code(), components: allowed_components(kind), fuse: 0, reduced: 0, general: 1, multi: 0, fragments: 0 }
    }

    /// The three variants a live edit may need: plain, fused and reduced.
    fn variants(self) -> [LightSpec; 3] {
        [self, LightSpec { fuse: 1, ..self }, LightSpec { reduced: 1, ..self }]
    }

    /// The pipelines a light of this specialization renders with: plain and fused (over a cache
    /// with `fragments`, their FRAGMENTS variants), and reduced with `reduced` (never for a
    /// shader light: it has no reduced variant; the reduced kernel reads a flag for fragments).
    fn pipelines(self, fragments: bool, reduced: bool, shader: bool) -> Vec<LightSpec> {
        let [plain, fused, low] = self.variants();
        let mut specs: Vec<LightSpec> = [plain, fused].into_iter().map(|s| LightSpec { fragments: u32::from(fragments), ..s }).collect();
        if reduced && !shader {
            specs.push(low);
        }
        specs
    }
}

/// The light kernel this process renders with: [`KERNEL`] (the build's SPIR-V) unless
/// [`use_light_kernel`] chose another module.
pub fn light_kernel() -> &'static Kernel {
    LIGHT_KERNEL.get().unwrap_or(&KERNEL)
}

static LIGHT_KERNEL: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();

/// Makes every light in this process render with `spirv` instead of the build's `light.comp`
/// (the same interface: bindings, push constants, specialization): the uberlight compiled from
/// its source at run time (`relit` with `RELIT_LIGHT_KERNEL=source`, the path light shaders
/// take). Once per process, before the first light pipeline; [`Error::KernelChosen`] if another
/// module was chosen already.
pub fn use_light_kernel(spirv: crate::Spirv) -> Result<()> {
    let kernel = Kernel { spirv, ..KERNEL };
    let chosen = LIGHT_KERNEL.get_or_init(|| kernel);
    if chosen.spirv != spirv {
        return Err(Error::KernelChosen { kernel: chosen.spirv.name });
    }
    Ok(())
}

/// The cached pipeline of the light kernel for `spec` (created, not yet JIT-compiled by lavapipe,
/// on first use: see [`warm`]).
pub fn light_pipeline(ctx: &Context, spec: LightSpec) -> Result<Arc<Pipeline>> {
    ctx.pipeline(light_kernel(), &spec)
}

/// A lighting cache on the device, laid out for the light kernel: planar f32 with one value per
/// slot (plane stride = slots: the pixels' front surfaces, then a fragment cache's further
/// fragments), XYZ or RGB as three consecutive planes, and the slot links; plus per pixel the
/// emission and the coverage, which is what the reductions and the display read.
pub struct GpuCache {
    width: u32,
    height: u32,
    slots: usize,
    camera_position: [f32; 3],
    p: Buffer,
    n: Buffer,
    kd: Buffer,
    ks: Buffer,
    kr: Buffer,
    /// rough, ao, A (the slot's weight), Z planes.
    misc: Buffer,
    ids: Buffer,
    /// Slot links, or a 1-value dummy when every pixel has one slot.
    next: Buffer,
    /// Per pixel: [`CacheData::emission`], three planes.
    ke: Buffer,
    /// Per pixel: [`CacheData::coverage`].
    coverage: Buffer,
}

impl GpuCache {
    /// Bytes of device memory its buffers hold.
    pub fn buffer_bytes(&self) -> u64 {
        [&self.p, &self.n, &self.kd, &self.ks, &self.kr, &self.misc, &self.ids, &self.next, &self.ke, &self.coverage]
            .iter()
            .map(|b| b.size())
            .sum()
    }

    /// Uploads `cache`. Fails with [`Error::ImageSize`] naming the first channel whose length is
    /// not one per slot (or slot links that [`CacheData::check`] refuses), [`Error::EmptyBuffer`]
    /// for an empty image, and [`Error::BufferTooLarge`] before allocating anything when the
    /// largest buffer (misc: 4 floats per slot) would exceed the device's
    /// `maxStorageBufferRange` (lavapipe: 128 MiB, i.e. at most 8 388 608 slots).
    pub fn upload(ctx: &Context, cache: &CacheData) -> Result<GpuCache> {
        check_cache(cache)?;
        let pixels = cache.pixels();
        let slots = cache.slots();
        if pixels == 0 {
            return Err(Error::EmptyBuffer);
        }
        let max = ctx.max_storage_buffer_range();
        let largest = (slots as u64).saturating_mul(4 * 4);
        if largest > max {
            return Err(Error::BufferTooLarge { size: largest, max });
        }
        let planes3 = |planes: &[Vec<f32>; 3]| -> Result<Buffer> {
            let len = planes[0].len();
            let mut b = Buffer::zeroed::<f32>(ctx, 3 * len)?;
            for (k, plane) in planes.iter().enumerate() {
                b.write_at((k * len * 4) as u64, plane)?;
            }
            Ok(b)
        };
        let mut misc = Buffer::zeroed::<f32>(ctx, 4 * slots)?;
        for (k, plane) in [&cache.rough, &cache.ao, &cache.a, &cache.z].into_iter().enumerate() {
            misc.write_at((k * slots * 4) as u64, plane)?;
        }
        let next = if cache.has_fragments() { Buffer::from_slice(ctx, &cache.next)? } else { Buffer::zeroed::<u32>(ctx, 1)? };
        Ok(GpuCache {
            width: cache.width,
            height: cache.height,
            slots,
            camera_position: cache.camera_position,
            p: planes3(&cache.p)?,
            n: planes3(&cache.n)?,
            kd: planes3(&cache.kd)?,
            ks: planes3(&cache.ks)?,
            kr: planes3(&cache.kr)?,
            misc,
            ids: Buffer::from_slice(ctx, &cache.ids)?,
            next,
            ke: planes3(&cache.emission())?,
            coverage: Buffer::from_slice(ctx, &cache.coverage())?,
        })
    }

    /// Device bytes per slot: P, N, Kd, Ks, Kr (3 floats each), rough/ao/A/Z, the id and its
    /// link.
    pub fn bytes_per_slot() -> u64 {
        4 * (5 * 3 + 4 + 2)
    }

    /// Device bytes per pixel besides its slots: the emission (3 floats) and the coverage.
    pub fn bytes_per_pixel() -> u64 {
        4 * 4
    }

    /// Device bytes of a cache of `pixels` pixels and `slots` slots.
    pub fn device_bytes(pixels: u64, slots: u64) -> u64 {
        slots * Self::bytes_per_slot() + pixels * Self::bytes_per_pixel()
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Surfaces the light kernel shades: the pixels' front slots plus further fragments.
    pub fn slots(&self) -> usize {
        self.slots
    }

    /// Whether some pixel has more than one slot (the links are real).
    pub fn has_fragments(&self) -> bool {
        self.slots > self.pixels()
    }

    /// World-space camera position of the cache header (V points towards it).
    pub fn camera_position(&self) -> [f32; 3] {
        self.camera_position
    }

    pub fn p(&self) -> &Buffer {
        &self.p
    }

    pub fn n(&self) -> &Buffer {
        &self.n
    }

    pub fn kd(&self) -> &Buffer {
        &self.kd
    }

    pub fn ks(&self) -> &Buffer {
        &self.ks
    }

    pub fn kr(&self) -> &Buffer {
        &self.kr
    }

    /// rough, ao, A (weight), Z: four planes of one value per slot.
    pub fn misc(&self) -> &Buffer {
        &self.misc
    }

    /// Per slot, the next slot of its pixel (a 1-value dummy without fragments).
    pub fn next(&self) -> &Buffer {
        &self.next
    }

    /// Per pixel, the coverage (the display's alpha).
    pub fn coverage(&self) -> &Buffer {
        &self.coverage
    }

    pub fn ids(&self) -> &Buffer {
        &self.ids
    }

    /// Emission per pixel, premultiplied ([`CacheData::emission`]), three planes (not read by
    /// the light kernel: the frame adds it once).
    pub fn ke(&self) -> &Buffer {
        &self.ke
    }
}

/// [`CacheData::check`] as this crate's error, naming the channel (or the slot links).
fn check_cache(cache: &CacheData) -> Result<()> {
    let Err(message) = cache.check() else {
        return Ok(());
    };
    let n = cache.slots();
    let planes: [(&'static str, usize); 23] = [
        ("cache P.X", cache.p[0].len()),
        ("cache P.Y", cache.p[1].len()),
        ("cache P.Z", cache.p[2].len()),
        ("cache N.X", cache.n[0].len()),
        ("cache N.Y", cache.n[1].len()),
        ("cache N.Z", cache.n[2].len()),
        ("cache Kd.R", cache.kd[0].len()),
        ("cache Kd.G", cache.kd[1].len()),
        ("cache Kd.B", cache.kd[2].len()),
        ("cache Ks.R", cache.ks[0].len()),
        ("cache Ks.G", cache.ks[1].len()),
        ("cache Ks.B", cache.ks[2].len()),
        ("cache Kr.R", cache.kr[0].len()),
        ("cache Kr.G", cache.kr[1].len()),
        ("cache Kr.B", cache.kr[2].len()),
        ("cache Ke.R", cache.ke[0].len()),
        ("cache Ke.G", cache.ke[1].len()),
        ("cache Ke.B", cache.ke[2].len()),
        ("cache rough", cache.rough.len()),
        ("cache ao", cache.ao.len()),
        ("cache A", cache.a.len()),
        ("cache Z", cache.z.len()),
        ("cache id", cache.ids.len()),
    ];
    match planes.into_iter().find(|&(_, len)| len != n) {
        Some((what, got)) => Err(Error::ImageSize { what, width: cache.width, height: cache.height, expected: n, got }),
        None => Err(Error::InvalidCache(message)),
    }
}

/// One light's buffers on the device (bindings 7-12 of the light kernel).
pub struct GpuLight {
    spec: LightSpec,
    kind: LightType,
    camera: [f32; 3],
    /// The light's part of the push constants (frame, colour, contribution, falloff).
    push: LightPush,
    /// One [`LightParams`] (the kernel indexes it with `LightPush::light` = 0).
    params: Buffer,
    /// What `params`, `blockers` and `links` hold, for a [`LightBatch`] to gather.
    host: HostParams,
    /// At least one [`BlockerParams`] (a zeroed dummy when there are none).
    blockers: Buffer,
    /// At least one u32.
    links: Buffer,
    /// A shadow mask of `shadow_len` values, or a 1-value dummy.
    shadow: Buffer,
    shadow_len: Option<usize>,
    /// The cookie's texels as RGBA (A unused: one 16-byte load per texel), or a dummy.
    cookie: Buffer,
    cookie_image: Option<Image>,
    /// The environment's texels as RGBA, or a dummy.
    environment: Buffer,
    environment_image: Option<Image>,
    /// The dome's SH9 irradiance of `environment_image`, kept across edits of other parameters.
    sh: Option<Sh9>,
    /// A shader light's shader as last uploaded: its parameter block is `params`, its status
    /// word `cookie` and its textures' texels `environment` (relit_shader.glsl binds them where
    /// light.comp has its batch uniform buffer, cookie and environment).
    shader: Option<LightShader>,
}

impl GpuLight {
    /// Bytes of device memory its buffers hold (parameters, blockers, links, shadow mask,
    /// cookie and environment texels).
    pub fn buffer_bytes(&self) -> u64 {
        [&self.params, &self.blockers, &self.links, &self.shadow, &self.cookie, &self.environment].iter().map(|b| b.size()).sum()
    }

    /// Uploads `light` as seen from `camera_position` (the cache's, world space): its parameters,
    /// blockers, link ids, cookie and environment (with the dome's SH9 irradiance computed on the
    /// host by [`sh::irradiance_coefficients`], as the reference does). No shadow mask yet.
    /// [`Error::InvalidLight`] when [`validate`] refuses the light.
    pub fn new(ctx: &Context, light: &Light, camera_position: [f32; 3]) -> Result<GpuLight> {
        validate(light).map_err(Error::InvalidLight)?;
        let sh = dome_sh(light);
        let host = HostParams::new(light, sh.as_ref());
        let params = match &light.shader {
            Some(s) => Buffer::from_slice(ctx, &s.block().map_err(Error::InvalidLight)?)?,
            None => Buffer::from_slice(ctx, &[host.params])?,
        };
        let cookie = match &light.shader {
            Some(_) => Buffer::zeroed::<u32>(ctx, 1)?,
            None => image_buffer(ctx, light.cookie.as_ref())?,
        };
        let environment = match &light.shader {
            Some(s) => Buffer::from_slice(ctx, &s.texels())?,
            None => image_buffer(ctx, light.environment.as_ref())?,
        };
        Ok(GpuLight {
            spec: LightSpec::of(light),
            kind: light.kind,
            camera: camera_position,
            push: LightPush::for_light(light, camera_position),
            params,
            blockers: Buffer::from_slice(ctx, &host.blockers)?,
            links: Buffer::from_slice(ctx, &host.links)?,
            host,
            shadow: Buffer::zeroed::<f32>(ctx, 1)?,
            shadow_len: None,
            cookie,
            cookie_image: light.cookie.clone(),
            environment,
            environment_image: light.environment.clone(),
            sh,
            shader: light.shader.clone(),
        })
    }

    /// Rewrites the light's buffers for its edited version `light` (any parameter, its type or
    /// its components may have changed). Buffers are written in place; one is reallocated only
    /// when the new data no longer fits (more blockers or link ids, a larger image). The cookie,
    /// the environment and the SH9 projection are redone only when the image changed. An invalid
    /// light is refused before anything is written.
    pub fn update(&mut self, ctx: &Context, light: &Light) -> Result<()> {
        validate(light).map_err(Error::InvalidLight)?;
        let is_dome = light.kind == LightType::Dome;
        if light.environment != self.environment_image || is_dome != self.sh.is_some() {
            self.sh = dome_sh(light);
        }
        let host = HostParams::new(light, self.sh.as_ref());
        if (light.shader.is_some()) != self.shader.is_some() {
            // To or from a shader light: the buffers mean other things; start again.
            *self = GpuLight { shadow_len: self.shadow_len, ..GpuLight::new(ctx, light, self.camera)? };
            return Ok(());
        }
        match &light.shader {
            Some(s) => {
                write_or_grow(ctx, &mut self.params, &s.block().map_err(Error::InvalidLight)?)?;
                if !self.shader.as_ref().is_some_and(|t| t.same_textures(s)) {
                    write_or_grow(ctx, &mut self.environment, &s.texels())?;
                }
                self.shader = Some(s.clone());
            }
            None => self.params.write(&[host.params])?,
        }
        self.push = LightPush::for_light(light, self.camera);
        write_or_grow(ctx, &mut self.blockers, &host.blockers)?;
        write_or_grow(ctx, &mut self.links, &host.links)?;
        self.host = host;
        if light.cookie != self.cookie_image {
            if let Some(c) = &light.cookie {
                write_or_grow(ctx, &mut self.cookie, &rgba(c))?;
            }
            self.cookie_image = light.cookie.clone();
        }
        if light.environment != self.environment_image {
            if let Some(e) = &light.environment {
                write_or_grow(ctx, &mut self.environment, &rgba(e))?;
            }
            self.environment_image = light.environment.clone();
        }
        self.spec = LightSpec::of(light);
        self.kind = light.kind;
        Ok(())
    }

    /// Sets (or with `None` removes) the light's shadow mask: one value per cache slot in [0, 1],
    /// 1 = unoccluded, from the shadow engine. Written in place when it fits. Without a mask a
    /// light with the shadow component renders unoccluded (the shadow is not computed yet).
    /// The length is checked against the cache when the dispatch is built.
    pub fn set_shadow_mask(&mut self, ctx: &Context, mask: Option<&[f32]>) -> Result<()> {
        match mask {
            Some(m) if !m.is_empty() => {
                write_or_grow(ctx, &mut self.shadow, m)?;
                self.shadow_len = Some(m.len());
            }
            _ => self.shadow_len = None,
        }
        Ok(())
    }

    pub fn kind(&self) -> LightType {
        self.kind
    }

    /// The component mask the light's pipeline is specialized with.
    pub fn components(&self) -> u32 {
        self.spec.components
    }

    pub fn spec(&self) -> LightSpec {
        self.spec
    }

    /// A shader light's shader.
    pub fn shader(&self) -> Option<&ShaderKernel> {
        self.shader.as_ref().map(|s| &*s.kernel)
    }

    /// A shader light: [`Error::ShaderLoopLimit`] when its last render's loops ran to the limit
    /// at some pixel (its output is not to be used); clears the status for the next render.
    /// Other lights: Ok.
    pub fn check_status(&mut self) -> Result<()> {
        match &self.shader {
            Some(shader) => shader.kernel.check_status(&mut self.cookie),
            None => Ok(()),
        }
    }

    /// Length of the shadow mask set, if any.
    pub fn shadow_mask_len(&self) -> Option<usize> {
        self.shadow_len
    }

    /// The cached pipeline of `variant` over `cache` (the fused one: see
    /// [`GpuLight::fused_bindings`]; the reduced one: [`crate::preview`]), this light's own or
    /// (`general`) its type's general kernel; over a cache with fragments the FRAGMENTS variant
    /// (light_main.glsl: every slot of each pixel).
    pub fn pipeline_of(&self, ctx: &Context, cache: &GpuCache, variant: Variant, general: bool) -> Result<Arc<Pipeline>> {
        let fragments = u32::from(cache.has_fragments() && variant != Variant::Reduced);
        if let Some(shader) = self.shader() {
            let spec = LightSpec { fragments, ..self.spec };
            return match variant {
                Variant::Plain => shader.pipeline(ctx, spec),
                Variant::Fused => shader.pipeline(ctx, LightSpec { fuse: 1, ..spec }),
                Variant::Reduced => Err(Error::InvalidOption(format!(
                    "{}: a shader light has no reduced-resolution preview (it renders at full resolution)",
                    shader.decl.file
                ))),
            };
        }
        let base = if general { LightSpec::general(self.kind) } else { self.spec };
        let [plain, fused, reduced] = LightSpec { fragments, ..base }.variants();
        light_pipeline(
            ctx,
            match variant {
                Variant::Plain => plain,
                Variant::Fused => fused,
                Variant::Reduced => reduced,
            },
        )
    }

    /// The push constants of the reduced preview at factor `f` (>= 2): the grid is
    /// ceil(width / f) x ceil(height / f), the output's planes that many values apart.
    pub fn reduced_push(&self, cache: &GpuCache, f: u32) -> LightPush {
        let p = self.push(cache);
        let (lw, lh) = (cache.width.div_ceil(f), cache.height.div_ceil(f));
        LightPush { pixels: lw * lh, flags: p.flags | (f << 8), ..p }
    }

    /// Bindings of the fused variant: also reads `cold` (3 * pixels floats) and writes
    /// `frame` = cold + this light and the display `pixels`.
    pub fn fused_bindings<'a>(
        &'a self,
        cache: &'a GpuCache,
        out: &'a Buffer,
        cold: &'a Buffer,
        frame: &'a Buffer,
        pixels: &'a Buffer,
    ) -> [&'a Buffer; BINDINGS] {
        let mut b = self.bindings(cache, out);
        b[14] = cold;
        b[15] = frame;
        b[16] = pixels;
        b
    }

    /// The kernel's bindings for this light over `cache`, writing into `out` (at least 3 *
    /// pixels floats). Unchecked building block: [`LightDispatch::new`] checks the sizes.
    pub fn bindings<'a>(&'a self, cache: &'a GpuCache, out: &'a Buffer) -> [&'a Buffer; BINDINGS] {
        [
            &cache.p,
            &cache.n,
            &cache.kd,
            &cache.ks,
            &cache.kr,
            &cache.misc,
            &cache.ids,
            &self.params,
            &self.blockers,
            &self.links,
            &self.shadow,
            &self.cookie,
            &self.environment,
            out,
            // Unused unless fused (FUSE = 0 compiles the accesses away).
            out,
            out,
            out,
            &cache.next,
            // Unused unless MULTI (a batch's other outputs, shadow masks and Batch uniform
            // buffer; MULTI = 0 compiles the accesses away): bound to buffers that are there.
            out,
            out,
            out,
            out,
            out,
            out,
            out,
            &self.shadow,
            &self.shadow,
            &self.shadow,
            &self.shadow,
            &self.shadow,
            &self.shadow,
            &self.shadow,
            &self.params,
        ]
    }

    /// Whether this light's kernel reads its shadow mask over `cache` (it has the shadow
    /// component and a mask of one value per slot).
    pub fn reads_shadow_mask(&self, cache: &GpuCache) -> bool {
        self.components() & Components::SHADOW != 0 && self.shadow_len == Some(cache.slots())
    }

    /// The push constants for this light over `cache`. The shadow-mask flag is set only when the
    /// mask set has exactly one value per slot of `cache`, so the kernel can never read past it.
    pub fn push(&self, cache: &GpuCache) -> LightPush {
        let mask_fits = self.shadow_len == Some(cache.slots());
        // The light's components ride in the flags' high half: the general kernel reads them
        // there (a light's own pipeline has them as constants and ignores these bits).
        let mut flags = (if mask_fits { FLAG_SHADOW_MASK } else { 0 }) | (self.spec.components << 16);
        if cache.has_fragments() {
            flags |= FLAG_FRAGMENTS;
        }
        LightPush {
            width: cache.width,
            height: cache.height,
            pixels: cache.pixels() as u32,
            slots: cache.slots() as u32,
            light: 0,
            flags,
            ..self.push
        }
    }
}

/// A light's parameters, blockers and link ids as uploaded.
struct HostParams {
    params: LightParams,
    blockers: Vec<BlockerParams>,
    links: Vec<u32>,
}

impl HostParams {
    fn new(light: &Light, sh: Option<&Sh9>) -> Self {
        HostParams { params: LightParams::new(light, sh), blockers: blocker_params(light), links: link_values(light) }
    }
}

/// The dome's SH9 irradiance (None for other types).
fn dome_sh(light: &Light) -> Option<Sh9> {
    match light.kind {
        LightType::Dome => light.environment.as_ref().map(sh::irradiance_coefficients),
        _ => None,
    }
}

fn blocker_params(light: &Light) -> Vec<BlockerParams> {
    if light.blockers.is_empty() {
        return vec![BlockerParams::default()];
    }
    light.blockers.iter().map(BlockerParams::new).collect()
}

fn link_values(light: &Light) -> Vec<u32> {
    let (_, ids) = link_ids(light);
    if ids.is_empty() {
        vec![0]
    } else {
        ids.to_vec()
    }
}

/// An image's texels as RGBA (A = 0), or a one-texel dummy (Vulkan has no empty buffers).
fn image_buffer(ctx: &Context, image: Option<&Image>) -> Result<Buffer> {
    match image {
        Some(im) => Buffer::from_slice(ctx, &rgba(im)),
        None => Buffer::zeroed::<[f32; 4]>(ctx, 1),
    }
}

fn rgba(image: &Image) -> Vec<[f32; 4]> {
    image.rgb.chunks_exact(3).map(|t| [t[0], t[1], t[2], 0.0]).collect()
}

/// Writes `data` at the start of `buffer`, replacing the buffer by a new one when it is too small.
fn write_or_grow<T: crate::Pod>(ctx: &Context, buffer: &mut Buffer, data: &[T]) -> Result<()> {
    if data.is_empty() {
        return Ok(());
    }
    let bytes = std::mem::size_of_val(data) as u64;
    if bytes > buffer.size() {
        *buffer = Buffer::from_slice(ctx, data)?;
        Ok(())
    } else {
        buffer.write(data)
    }
}

/// A new output buffer for one light over `cache`: 3 planes (R, G, B) of `pixels` floats.
pub fn output_buffer(ctx: &Context, cache: &GpuCache) -> Result<Buffer> {
    Buffer::zeroed::<f32>(ctx, 3 * cache.pixels())
}

/// Reads the three planes of a light output (or any planar RGB buffer) of `pixels` pixels.
pub fn read_planes(buffer: &Buffer, pixels: usize) -> Result<[Vec<f32>; 3]> {
    let mut planes = [vec![0.0f32; pixels], vec![0.0f32; pixels], vec![0.0f32; pixels]];
    for (k, plane) in planes.iter_mut().enumerate() {
        buffer.read_into((k * pixels * 4) as u64, plane)?;
    }
    Ok(planes)
}

/// One light's dispatch over a cache into an output buffer, checked and ready to submit. Holds
/// the pipeline and borrows the buffers; [`LightDispatch::dispatch`] gives the [`Dispatch`] for
/// `ctx.submit`, so a scheduler can collect many and submit them in one go:
///
/// ```ignore
/// let parts = lights.iter().zip(&outs)
///     .map(|(l, out)| LightDispatch::new(ctx, &cache, l, out))
///     .collect::<Result<Vec<_>>>()?;
/// let dispatches: Vec<Dispatch> = parts.iter().map(LightDispatch::dispatch).collect();
/// let times = ctx.submit(&dispatches)?;
/// ```
pub struct LightDispatch<'a> {
    pipeline: Arc<Pipeline>,
    buffers: [&'a Buffer; BINDINGS],
    push: LightPush,
    width: u32,
    height: u32,
}

impl<'a> LightDispatch<'a> {
    /// Checks that `out` holds 3 * pixels floats and that a shadow mask, when the light has one
    /// and the shadow component, has one value per slot ([`Error::ImageSize`] otherwise).
    pub fn new(ctx: &Context, cache: &'a GpuCache, light: &'a GpuLight, out: &'a Buffer) -> Result<LightDispatch<'a>> {
        Self::with_kernel(ctx, cache, light, out, false)
    }

    /// [`LightDispatch::new`] with the light type's general kernel instead of the light's own
    /// pipeline when `general` (light.comp, GENERAL): the same contribution, within the bound
    /// compute/tests/general_kernel.rs states.
    pub fn with_kernel(
        ctx: &Context,
        cache: &'a GpuCache,
        light: &'a GpuLight,
        out: &'a Buffer,
        general: bool,
    ) -> Result<LightDispatch<'a>> {
        Self::check(cache, light, out)?;
        Ok(LightDispatch {
            pipeline: light.pipeline_of(ctx, cache, Variant::Plain, general)?,
            buffers: light.bindings(cache, out),
            push: light.push(cache),
            width: cache.width,
            height: cache.height,
        })
    }

    /// `out` holds 3 * pixels floats; a shadow mask, when the light has one and the shadow
    /// component, one value per slot.
    fn check(cache: &GpuCache, light: &GpuLight, out: &Buffer) -> Result<()> {
        let pixels = cache.pixels();
        let size_error = |what, expected, got| Error::ImageSize { what, width: cache.width, height: cache.height, expected, got };
        if out.len::<f32>() < 3 * pixels {
            return Err(size_error("light output (3 planes)", 3 * pixels, out.len::<f32>()));
        }
        if let Some(len) = light.shadow_len {
            if light.components() & Components::SHADOW != 0 && len != cache.slots() {
                return Err(size_error("shadow mask (one value per cache slot)", cache.slots(), len));
            }
        }
        Ok(())
    }

    /// The dispatch, borrowing this value.
    pub fn dispatch(&self) -> Dispatch<'_> {
        Dispatch::new(&self.pipeline, &self.buffers, self.width, self.height).push(&self.push)
    }

    /// Runs it alone; the GPU time in ns when the device has timestamps.
    pub fn run(&self, ctx: &Context) -> Result<Option<u64>> {
        ctx.dispatch(&self.dispatch())
    }
}

/// Whether `light` can be rendered in a [`LightBatch`] over `cache`: light.comp MULTI shades
/// front slots only (no fragment cache) and binds no cookie or environment per light (no cookie
/// component, not a dome).
pub fn batchable(cache: &GpuCache, light: &GpuLight) -> bool {
    !cache.has_fragments() && batchable_spec(light.spec)
}

/// Why `adds` is not a tree batch's program ([`LightBatch::tree`]: one push a light, then its
/// additions, on a stack of at most [`TREE_STACK`] values that starts with one value when
/// `start`, and must end with exactly one), or None when it is one.
pub fn check_tree_program(adds: &[u32], start: bool) -> Option<String> {
    let mut depth = usize::from(start);
    for (k, &a) in adds.iter().enumerate() {
        depth += 1;
        if depth > TREE_STACK {
            return Some(format!("light {k} pushes a value onto a full stack ({TREE_STACK} values at most)"));
        }
        if a as usize >= depth {
            return Some(format!("light {k} adds {a} times with {depth} values on the stack (at most {})", depth - 1));
        }
        depth -= a as usize;
    }
    (depth != 1).then(|| format!("the program leaves {depth} values on the stack (one: the sum)"))
}

/// Whether `light` can be summed by a tree batch ([`LightBatch::tree`]) over `cache`: it binds
/// nothing of its own a batch cannot hold and reads no shadow mask (a tree batch binds none: its
/// lights are read in a loop, and a binding cannot be chosen per light). A tree batch shades
/// every slot of a fragment cache (light_main.glsl FRAGMENTS), so a fragment cache is no
/// obstacle.
pub fn tree_batchable(cache: &GpuCache, light: &GpuLight) -> bool {
    batchable_spec(light.spec) && !light.reads_shadow_mask(cache)
}

/// Whether lights of `spec` bind nothing of their own a batch cannot hold (a cookie, a dome's
/// environment).
fn batchable_spec(spec: LightSpec) -> bool {
    let own_kernel = spec.light_type == LightType::Shader.code();
    !own_kernel && spec.light_type != LightType::Dome.code() && spec.components & Components::COOKIE == 0
}

/// What a [`LightBatch`] writes (light.comp MULTI).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BatchKind {
    /// Each light into its own output ([`LightBatch::new`]).
    Outputs = 1,
    /// Runs of lights, each run's sum into an output ([`LightBatch::summing`]).
    Runs = 2,
    /// A subtree of sums, its root into one output ([`LightBatch::tree`]).
    Tree = 3,
}

impl BatchKind {
    fn is_tree(self) -> bool {
        self == BatchKind::Tree
    }

    /// Most lights a batch of this kind renders.
    pub fn capacity(self) -> usize {
        match self {
            BatchKind::Outputs | BatchKind::Runs => BATCH_CAPACITY,
            BatchKind::Tree => TREE_CAPACITY,
        }
    }
}

/// Several lights of one specialization rendered by one dispatch (light.comp MULTI), each into
/// its own output: the cache's front slot is read once for all of them, and each output has the
/// bits its light's own [`LightDispatch`] would write (compute/tests/multi_light.rs). The batch
/// gathers its lights' push constants into a uniform buffer and their parameters, blockers and
/// link ids into buffers of its own; their shadow masks are bound as they are. Over a fragment
/// cache only a tree batch: it shades every slot, as one light does (light_main.glsl
/// FRAGMENTS).
pub struct LightBatch<'a> {
    cache: &'a GpuCache,
    lights: Vec<&'a GpuLight>,
    outs: Vec<&'a Buffer>,
    pipeline: Arc<Pipeline>,
    frames: Buffer,
    params: Buffer,
    blockers: Buffer,
    links: Buffer,
    push: LightPush,
    kind: BatchKind,
    /// A tree batch's start (binding 14), if it has one.
    start: Option<&'a Buffer>,
}

impl<'a> LightBatch<'a> {
    /// `lights[k]` into `outs[k]`: 1 to [`BATCH_CAPACITY`] lights, every one [`batchable`] over
    /// `cache` and of the same specialization ([`Error::InvalidBatch`] otherwise); each output
    /// must hold 3 planes of pixels and each shadow mask, where the light has one and the shadow
    /// component, one value per slot ([`Error::ImageSize`]), as [`LightDispatch::new`] checks.
    pub fn new(ctx: &Context, cache: &'a GpuCache, lights: &[&'a GpuLight], outs: &[&'a Buffer]) -> Result<LightBatch<'a>> {
        if outs.len() != lights.len() {
            return Err(Error::InvalidBatch(format!("{} lights and {} outputs (as many outputs as lights)", lights.len(), outs.len())));
        }
        Self::build(ctx, cache, lights, outs, BatchKind::Outputs, None)
    }

    /// A summing batch (light.comp MULTI = 2): `lights` in consecutive runs of the given
    /// lengths (together all of them), run r's sum (its first light plus the others in order,
    /// the bits a reduce step adding their buffers gives) into `outs[r]`; no light's own
    /// contribution is written anywhere.
    pub fn summing(
        ctx: &Context,
        cache: &'a GpuCache,
        lights: &[&'a GpuLight],
        runs: &[usize],
        outs: &[&'a Buffer],
    ) -> Result<LightBatch<'a>> {
        if runs.len() != outs.len() || runs.contains(&0) || runs.iter().sum::<usize>() != lights.len() {
            return Err(Error::InvalidBatch(format!(
                "runs {runs:?} with {} outputs over {} lights (a non-empty run per output, covering the lights)",
                outs.len(),
                lights.len()
            )));
        }
        // Each light binds its run's output; only the run's last writes it.
        let mut per_light = Vec::with_capacity(lights.len());
        let mut bits = Vec::with_capacity(lights.len());
        for (&len, &out) in runs.iter().zip(outs) {
            for k in 0..len {
                per_light.push(out);
                bits.push(if k == 0 { FLAG_RUN_START } else { 0 } | if k + 1 == len { FLAG_RUN_END } else { 0 });
            }
        }
        Self::build(ctx, cache, lights, &per_light, BatchKind::Runs, Some(&bits))
    }

    /// A tree batch (light.comp MULTI = 3): the sum of a subtree of sums into `out`, as the
    /// program `lights` in post-order with `adds[k]` additions after light k's value is pushed
    /// (each pops the top two values and pushes their sum, the lower one first), on a stack that
    /// starts empty, or with `start` (3 planes of pixels: the emission). The program must leave
    /// exactly one value and never hold more than [`TREE_STACK`] ([`Error::InvalidBatch`]
    /// otherwise). Nothing else is written.
    pub fn tree(
        ctx: &Context,
        cache: &'a GpuCache,
        lights: &[&'a GpuLight],
        adds: &[u32],
        start: Option<&'a Buffer>,
        out: &'a Buffer,
    ) -> Result<LightBatch<'a>> {
        let invalid = |reason: String| Err(Error::InvalidBatch(reason));
        if adds.len() != lights.len() {
            return invalid(format!("{} lights and {} addition counts (one per light)", lights.len(), adds.len()));
        }
        if let Some(reason) = check_tree_program(adds, start.is_some()).filter(|_| !lights.is_empty()) {
            return invalid(reason);
        }
        if let Some(s) = start {
            if s.len::<f32>() < 3 * cache.pixels() {
                return Err(Error::ImageSize {
                    what: "tree batch start (3 planes)",
                    width: cache.width,
                    height: cache.height,
                    expected: 3 * cache.pixels(),
                    got: s.len::<f32>(),
                });
            }
        }
        let bits: Vec<u32> = adds.iter().map(|&a| a << TREE_ADDS_SHIFT).collect();
        let outs = vec![out; lights.len()];
        let mut batch = Self::build(ctx, cache, lights, &outs, BatchKind::Tree, Some(&bits))?;
        if start.is_some() {
            batch.push.flags |= FLAG_TREE_START;
        }
        batch.start = start;
        Ok(batch)
    }

    fn build(
        ctx: &Context,
        cache: &'a GpuCache,
        lights: &[&'a GpuLight],
        outs: &[&'a Buffer],
        kind: BatchKind,
        bits: Option<&[u32]>,
    ) -> Result<LightBatch<'a>> {
        let invalid = |reason: String| Err(Error::InvalidBatch(reason));
        let capacity = kind.capacity();
        if lights.is_empty() || lights.len() > capacity {
            return invalid(format!("{} lights (1 to {capacity})", lights.len()));
        }
        let spec = lights[0].spec;
        if let Some(k) = lights.iter().position(|l| l.spec != spec) {
            return invalid(format!("light {k} of the batch has another specialization than light 0"));
        }
        let can = |l: &GpuLight| if kind.is_tree() { tree_batchable(cache, l) } else { batchable(cache, l) };
        if let Some(k) = lights.iter().position(|l| !can(l)) {
            return invalid(format!(
                "light {k} of the batch cannot be batched (a cookie, a dome, a fragment cache outside a tree batch, or a shadow mask in one)"
            ));
        }
        let mut frames = Vec::with_capacity(TREE_CAPACITY);
        let (mut params, mut blockers, mut links) = (Vec::new(), Vec::new(), Vec::new());
        for (k, (light, out)) in lights.iter().zip(outs).enumerate() {
            // The same checks as one light's dispatch.
            LightDispatch::check(cache, light, out)?;
            let mut p = light.host.params;
            p.bases = [blockers.len() as u32, links.len() as u32, 0, 0];
            params.push(p);
            blockers.extend_from_slice(&light.host.blockers);
            links.extend_from_slice(&light.host.links);
            let own = light.push(cache);
            let flags = own.flags | bits.map_or(0, |bits| bits[k]);
            frames.push(LightPush { light: k as u32, flags, ..own });
        }
        // The uniform buffer is bound whole: the kernel's array of TREE_CAPACITY, unused
        // entries zero.
        frames.resize(TREE_CAPACITY, LightPush::default());
        let push = LightPush { light: lights.len() as u32, ..lights[0].push(cache) };
        Ok(LightBatch {
            cache,
            lights: lights.to_vec(),
            outs: outs.to_vec(),
            pipeline: light_pipeline(ctx, batch_spec(spec, kind, cache.has_fragments()))?,
            frames: Buffer::from_slice(ctx, &frames)?,
            params: Buffer::from_slice(ctx, &params)?,
            blockers: Buffer::from_slice(ctx, &blockers)?,
            links: Buffer::from_slice(ctx, &links)?,
            push,
            kind,
            start: None,
        })
    }

    /// How many lights the batch renders.
    pub fn len(&self) -> usize {
        self.lights.len()
    }

    pub fn is_empty(&self) -> bool {
        self.lights.is_empty()
    }

    /// The kernel's bindings (light.comp: light k's output at 13 or 17 + k, its mask at 10 or
    /// 24 + k; slots past the batch bound to light 0's, never read).
    pub fn bindings(&self) -> [&Buffer; BINDINGS] {
        let mut b = self.lights[0].bindings(self.cache, self.outs[0]);
        b[7] = &self.params;
        b[8] = &self.blockers;
        b[9] = &self.links;
        if self.kind.is_tree() {
            // One output; the start (unread without RELIT_FLAG_TREE_START) at binding 14.
            b[14] = self.start.unwrap_or(&self.cache.ke);
        } else {
            for (k, (light, out)) in self.lights.iter().zip(&self.outs).enumerate().skip(1) {
                b[17 + k] = out;
                b[24 + k] = &light.shadow;
            }
        }
        b[STORAGE_BINDINGS] = &self.frames;
        b
    }

    /// The dispatch over `bindings` (this batch's [`LightBatch::bindings`]).
    pub fn dispatch<'b>(&'b self, bindings: &'b [&'b Buffer; BINDINGS]) -> Dispatch<'b> {
        Dispatch::new(&self.pipeline, bindings, self.cache.width, self.cache.height).push(&self.push)
    }

    /// Runs it alone; the GPU time in ns when the device has timestamps.
    pub fn run(&self, ctx: &Context) -> Result<Option<u64>> {
        let bindings = self.bindings();
        ctx.dispatch(&self.dispatch(&bindings))
    }
}

/// Renders one light over `cache` into `out` (3 * pixels floats, planar RGB: the light's
/// premultiplied contribution, no Ke). Returns the kernel's GPU time in ns when available.
pub fn render_light(ctx: &Context, cache: &GpuCache, light: &GpuLight, out: &Buffer) -> Result<Option<u64>> {
    LightDispatch::new(ctx, cache, light, out)?.run(ctx)
}

/// Creates the pipeline of every (type, components) that `lights` need and runs one 1x1 dispatch
/// of each pipeline that was not in the context's cache yet (all in one submission), so that
/// lavapipe's JIT compilation (at the first dispatch of a pipeline) is paid here rather than on
/// the first edit. Returns how many pipelines were new. "Not cached yet" stands for "not
/// compiled yet": a light pipeline is otherwise only created right before its first dispatch
/// (by [`LightDispatch::new`] or a scheduler calling [`GpuLight::pipeline_of`]). With
/// `fragments` (the lights render over a cache with fragments) their FRAGMENTS variants instead.
pub fn warm(ctx: &Context, lights: &[&Light], fragments: bool) -> Result<usize> {
    // Both variants of each: the fused one serves the edit path of a single hot light.
    let (shaders, builtin): (Vec<&Light>, Vec<&Light>) = lights.iter().partition(|l| l.shader.is_some());
    let mut new = warm_with(ctx, light_kernel(), &builtin, fragments)?;
    for l in shaders {
        new += warm_with(ctx, kernel_of(l), &[l], fragments)?;
    }
    Ok(new)
}

/// The kernel `light` renders with: its shader's, or the light kernel.
pub fn kernel_of(light: &Light) -> &Kernel {
    match &light.shader {
        Some(s) => s.kernel.kernel(),
        None => light_kernel(),
    }
}

/// The batch pipeline of `spec` of this kind, over a cache with `fragments` or without (only a
/// tree batch has a FRAGMENTS variant: the others never render over a fragment cache,
/// [`batchable`]).
fn batch_spec(spec: LightSpec, kind: BatchKind, fragments: bool) -> LightSpec {
    LightSpec { multi: kind as u32, fragments: u32::from(fragments && kind.is_tree()), ..spec }
}

/// Whether the batch pipeline of `spec` ([`LightBatch`]) of this kind is compiled (its
/// FRAGMENTS variant with `fragments`: for a cache with fragments).
pub fn is_batch_warm(ctx: &Context, spec: LightSpec, kind: BatchKind, fragments: bool) -> bool {
    ctx.has_pipeline(light_kernel(), &batch_spec(spec, kind, fragments))
}

/// Compiles the batch pipeline ([`LightBatch`]) of `kind` of every specialization of `lights`
/// that can be batched (with `fragments`, over a fragment cache: a tree batch's FRAGMENTS
/// variants, no other kind's); returns how many were new.
/// A scheduler batches a specialization's lights at once when it is compiled (otherwise after
/// [`crate::scheduler::BATCH_AFTER`] of them).
pub fn warm_batches(ctx: &Context, lights: &[&Light], kind: BatchKind, fragments: bool) -> Result<usize> {
    if fragments && !kind.is_tree() {
        // No batch of this kind renders over a fragment cache: nothing to compile.
        return Ok(0);
    }
    let specs = lights.iter().map(|l| LightSpec::of(l)).filter(|&s| batchable_spec(s));
    warm_specs(ctx, specs.map(|s| batch_spec(s, kind, fragments)).collect())
}

/// Which kernel renders a light ([`GpuLight::pipeline_of`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Variant {
    /// Into its own buffer.
    #[default]
    Plain,
    /// Fused with the cold sum and the display (light.comp FUSE).
    Fused,
    /// The frame budget's reduced preview (light.comp REDUCED).
    Reduced,
}

/// Whether `light`'s own pipelines for the variants a live edit uses (plain and fused, reduced
/// with `reduced`; with `fragments` the FRAGMENTS variants) were created (and, by [`warm`],
/// compiled) already.
pub fn is_warm(ctx: &Context, light: &Light, fragments: bool, reduced: bool) -> bool {
    LightSpec::of(light).pipelines(fragments, reduced, light.shader.is_some()).iter().all(|s| ctx.has_pipeline(kernel_of(light), s))
}

/// Whether the general kernel of `kind` is compiled for those variants ([`warm_general`]).
/// Never for a shader light: its own kernel is compiled with the shader, it has no general one.
pub fn is_general_warm(ctx: &Context, kind: LightType, fragments: bool, reduced: bool) -> bool {
    kind != LightType::Shader
        && LightSpec::general(kind).pipelines(fragments, reduced, false).iter().all(|s| ctx.has_pipeline(light_kernel(), s))
}

/// Compiles the general kernels of `kinds` (plain and fused, reduced with `reduced`, fragment
/// variants with `fragments`) and pays lavapipe's JIT for them, as [`warm`] does (none for shader
/// lights: they have no general kernel). Returns how many pipelines were new.
pub fn warm_general(ctx: &Context, kinds: &[LightType], fragments: bool, reduced: bool) -> Result<usize> {
    let kinds = kinds.iter().filter(|&&k| k != LightType::Shader);
    warm_specs(ctx, kinds.flat_map(|&k| LightSpec::general(k).pipelines(fragments, reduced, false)).collect())
}

/// [`warm`] for the reduced-resolution preview variant of each light ([`crate::preview`]): a
/// scheduler with a frame budget warms these too, so that the first reduced frame of a drag
/// does not pay lavapipe's JIT.
pub fn warm_reduced(ctx: &Context, lights: &[&Light]) -> Result<usize> {
    warm_specs(ctx, lights.iter().filter(|l| l.shader.is_none()).map(|l| LightSpec { reduced: 1, ..LightSpec::of(l) }).collect())
}

fn warm_specs(ctx: &Context, specs: BTreeSet<LightSpec>) -> Result<usize> {
    warm_pipelines(ctx, light_kernel(), specs)
}

/// [`warm`] for `lights` rendered with `kernel` (a module with the light kernel's interface: the
/// uberlight compiled at run time, for a benchmark); returns how many pipelines were new.
pub fn warm_with(ctx: &Context, kernel: &Kernel, lights: &[&Light], fragments: bool) -> Result<usize> {
    warm_pipelines(ctx, kernel, lights.iter().flat_map(|l| LightSpec::of(l).pipelines(fragments, false, false)).collect())
}

fn warm_pipelines(ctx: &Context, kernel: &Kernel, specs: BTreeSet<LightSpec>) -> Result<usize> {
    let mut new = Vec::new();
    for spec in specs {
        let before = ctx.cached_pipelines();
        let pipeline = ctx.pipeline(kernel, &spec)?;
        // Another thread creating a pipeline at the same time can only make this over-count
        // (an extra tiny dispatch), never miss a new pipeline.
        if ctx.cached_pipelines() > before {
            new.push(pipeline);
        }
    }
    if new.is_empty() {
        return Ok(0);
    }
    let dummy = WarmBuffers::new(ctx)?;
    let buffers = dummy.bindings();
    let push = LightPush { width: 1, height: 1, pixels: 1, slots: 1, ..Default::default() };
    let dispatches: Vec<Dispatch> = new.iter().map(|p| Dispatch::new(p, &buffers, 1, 1).push(&push)).collect();
    ctx.submit(&dispatches)?;
    Ok(new.len())
}

/// A 1x1 empty cache (A = 0: the kernel writes 0 and returns) and zeroed light buffers.
struct WarmBuffers {
    planes3: Buffer,
    misc: Buffer,
    ids: Buffer,
    params: Buffer,
    blockers: Buffer,
    scalar: Buffer,
    out: Buffer,
}

impl WarmBuffers {
    fn new(ctx: &Context) -> Result<Self> {
        Ok(WarmBuffers {
            planes3: Buffer::zeroed::<f32>(ctx, 3)?,
            misc: Buffer::zeroed::<f32>(ctx, 4)?,
            ids: Buffer::zeroed::<u32>(ctx, 1)?,
            params: Buffer::zeroed::<LightParams>(ctx, 1)?,
            blockers: Buffer::zeroed::<BlockerParams>(ctx, 1)?,
            scalar: Buffer::zeroed::<[f32; 4]>(ctx, 1)?,
            out: Buffer::zeroed::<f32>(ctx, 3)?,
        })
    }

    fn bindings(&self) -> [&Buffer; BINDINGS] {
        let p3 = &self.planes3;
        let mut b = [&self.out; BINDINGS];
        b[..13].copy_from_slice(&[
            p3,
            p3,
            p3,
            p3,
            p3,
            &self.misc,
            &self.ids,
            &self.params,
            &self.blockers,
            &self.scalar,
            &self.scalar,
            &self.scalar,
            &self.scalar,
        ]);
        b[17] = &self.ids;
        // Shadow masks of a batch; the Batch uniform buffer (a batch of 0 lights reads none).
        b[25..STORAGE_BINDINGS].fill(&self.scalar);
        b[STORAGE_BINDINGS] = &self.params;
        b
    }
}
