//! Safe Rust over the relit C++ engine (`engine/include/relit/relit.h`): scene loading, the
//! Embree cache baker, and lighting-cache I/O. Handles own their C++ objects and free them in
//! `Drop`; every failure comes back as an [`Error`] carrying the engine's message, which names
//! the file, channel or argument at fault.

mod ffi;

use std::ffi::{c_void, CStr, CString};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::ptr::NonNull;

/// What went wrong, with the engine's message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Io(String),
    #[error("{0}")]
    Format(String),
    #[error("{0}")]
    InvalidArgument(String),
    #[error("{0}")]
    Internal(String),
}

pub type Result<T> = std::result::Result<T, Error>;

fn last_error() -> String {
    // SAFETY: relit_last_error returns a valid NUL-terminated thread-local string.
    unsafe { CStr::from_ptr(ffi::relit_last_error()) }.to_string_lossy().into_owned()
}

fn check(status: ffi::RelitStatus) -> Result<()> {
    match status {
        ffi::RELIT_OK => Ok(()),
        ffi::RELIT_ERROR_IO => Err(Error::Io(last_error())),
        ffi::RELIT_ERROR_FORMAT => Err(Error::Format(last_error())),
        ffi::RELIT_ERROR_INVALID_ARGUMENT => Err(Error::InvalidArgument(last_error())),
        _ => Err(Error::Internal(last_error())),
    }
}

fn c_string(what: &str, s: &[u8]) -> Result<CString> {
    CString::new(s).map_err(|_| Error::InvalidArgument(format!("{what} contains a NUL byte")))
}

fn c_path(path: &Path) -> Result<CString> {
    c_string(&format!("path {}", path.display()), path.as_os_str().as_bytes())
}

/// The engine's C ABI version this crate was written against.
pub const ABI_VERSION: u32 = 1;

/// The ABI version of the linked engine library.
pub fn abi_version() -> u32 {
    // SAFETY: no arguments, no state.
    unsafe { ffi::relit_abi_version() }
}

/// A scene loaded for baking (and, later, shadow queries).
pub struct Scene {
    raw: NonNull<ffi::RelitScene>,
}

// SAFETY: the C++ scene has no thread affinity and is only read after loading; the engine's
// bake takes it by const reference and may run from any thread, several at once.
unsafe impl Send for Scene {}
unsafe impl Sync for Scene {}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneInfo {
    pub triangles: u64,
    pub meshes: u32,
    pub materials: u32,
    pub cameras: u32,
}

/// Options for [`Scene::bake`]; `Default` gives the engine's defaults (720x301, 1 spp, 16 AO rays,
/// at most 8 fragments a pixel, a version-2 cache).
#[derive(Debug, Clone, PartialEq)]
pub struct BakeOptions {
    pub width: u32,
    pub height: u32,
    /// Camera name; `None` takes the scene's first camera.
    pub camera: Option<String>,
    pub spp: u32,
    pub ao_samples: u32,
    /// World units; `<= 0` takes 10% of the scene's bounding-box diagonal.
    pub ao_distance: f32,
    /// Most fragments a pixel keeps (1 ..= 64; docs/baking.md).
    pub max_fragments: u32,
    /// A version-1 cache: one surface per pixel, the samples averaged.
    pub flat: bool,
    /// Every sample its own fragment, none merged (needs `max_fragments >= spp`): a reference.
    pub keep_samples: bool,
}

impl Default for BakeOptions {
    fn default() -> Self {
        let mut raw = std::mem::MaybeUninit::<ffi::RelitBakeOptions>::zeroed();
        // SAFETY: fills every field of the struct.
        let raw = unsafe {
            ffi::relit_bake_options_default(raw.as_mut_ptr());
            raw.assume_init()
        };
        BakeOptions {
            width: raw.width,
            height: raw.height,
            camera: None,
            spp: raw.spp,
            ao_samples: raw.ao_samples,
            ao_distance: raw.ao_distance,
            max_fragments: raw.max_fragments,
            flat: raw.flat != 0,
            keep_samples: raw.keep_samples != 0,
        }
    }
}

pub type BakeStats = ffi::RelitBakeStats;

/// A glTF KHR_lights_punctual light's type (cone angles in radians from the axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneLightKind {
    Point,
    Spot { inner_cone: f32, outer_cone: f32 },
    Directional,
}

/// A light the scene file carries, in the file's units ([`Scene::lights`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneLight {
    pub kind: SceneLightKind,
    pub name: String,
    pub color: [f32; 3],
    /// Point and spot: candela; directional: lux.
    pub intensity: f32,
    pub range: Option<f32>,
    pub position: [f32; 3],
    /// The way it shines (unit).
    pub direction: [f32; 3],
    pub up: [f32; 3],
}

type Progress<'a> = &'a mut (dyn FnMut(u64, u64) + Send);

unsafe extern "C" fn progress_trampoline(user: *mut c_void, done: u64, total: u64) {
    // SAFETY: `user` is the `&mut Progress` that Scene::bake passed, alive for the whole bake;
    // the engine never calls this concurrently.
    let f = unsafe { &mut *(user as *mut Progress) };
    // A panic must not unwind into C++.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(done, total)));
}

impl Scene {
    /// Loads `"demo"` (the built-in set) or a `.gltf` / `.glb` file; the files it names must
    /// lie in its own folder.
    pub fn load(spec: &str) -> Result<Scene> {
        let spec = c_string("scene spec", spec.as_bytes())?;
        let mut raw = std::ptr::null_mut();
        // SAFETY: valid C string and out pointer.
        check(unsafe { ffi::relit_scene_load(spec.as_ptr(), &mut raw) })?;
        Ok(Scene { raw: NonNull::new(raw).ok_or_else(|| Error::Internal("relit_scene_load returned NULL".into()))? })
    }

    /// [`Scene::load`] with every file the scene names (buffer and image URIs, symlinks
    /// followed), and the scene file itself, resolved inside `allowed_dir` (a service's root);
    /// `None`: the scene file's own folder. A URI that leads out is refused ([`Error::Io`])
    /// naming the URI and nothing about its target.
    pub fn load_within(spec: &str, allowed_dir: Option<&Path>) -> Result<Scene> {
        let spec = c_string("scene spec", spec.as_bytes())?;
        let dir = allowed_dir.map(c_path).transpose()?;
        let mut raw = std::ptr::null_mut();
        // SAFETY: valid C strings (or NULL) and out pointer.
        check(unsafe { ffi::relit_scene_load_within(spec.as_ptr(), dir.as_ref().map_or(std::ptr::null(), |d| d.as_ptr()), &mut raw) })?;
        Ok(Scene { raw: NonNull::new(raw).ok_or_else(|| Error::Internal("relit_scene_load_within returned NULL".into()))? })
    }

    pub fn info(&self) -> SceneInfo {
        let mut i = ffi::RelitSceneInfo::default();
        // SAFETY: valid handle and out pointer; cannot fail for a valid handle.
        let _ = unsafe { ffi::relit_scene_info(self.raw.as_ptr(), &mut i) };
        SceneInfo { triangles: i.triangles, meshes: i.meshes, materials: i.materials, cameras: i.cameras }
    }

    pub fn camera_names(&self) -> Vec<String> {
        (0..self.info().cameras)
            .filter_map(|i| {
                // SAFETY: in-range index; the pointer lives as long as the scene.
                let p = unsafe { ffi::relit_scene_camera_name(self.raw.as_ptr(), i) };
                (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
            })
            .collect()
    }

    /// The lights the file carries (glTF KHR_lights_punctual), in its units, in node order.
    pub fn lights(&self) -> Result<Vec<SceneLight>> {
        // SAFETY: valid handle.
        let n = unsafe { ffi::relit_scene_light_count(self.raw.as_ptr()) };
        (0..n)
            .map(|i| {
                let mut raw = std::mem::MaybeUninit::<ffi::RelitSceneLight>::zeroed();
                // SAFETY: valid handle, in-range index and out pointer; the engine fills every field.
                check(unsafe { ffi::relit_scene_light(self.raw.as_ptr(), i, raw.as_mut_ptr()) })?;
                let raw = unsafe { raw.assume_init() };
                let kind = match raw.kind {
                    0 => SceneLightKind::Point,
                    1 => SceneLightKind::Spot { inner_cone: raw.inner_cone, outer_cone: raw.outer_cone },
                    _ => SceneLightKind::Directional,
                };
                // SAFETY: a NUL-terminated string living as long as the scene.
                let name = unsafe { CStr::from_ptr(raw.name) }.to_string_lossy().into_owned();
                Ok(SceneLight {
                    kind,
                    name,
                    color: raw.color,
                    intensity: raw.intensity,
                    range: (raw.range > 0.0).then_some(raw.range),
                    position: raw.position,
                    direction: raw.direction,
                    up: raw.up,
                })
            })
            .collect()
    }

    /// 16 hex digits identifying what the scene was built from (the glTF file and its external
    /// buffers, or the demo's generated geometry); `""` when unknown. A cache baked from it
    /// carries the same value ([`Cache::scene_hash`]).
    pub fn content_hash(&self) -> String {
        // SAFETY: valid handle; the string lives in the handle.
        unsafe { CStr::from_ptr(ffi::relit_scene_content_hash(self.raw.as_ptr())) }.to_string_lossy().into_owned()
    }

    /// Bakes a cache. `progress` gets (rows done, rows total) from a baker thread.
    pub fn bake(&self, options: &BakeOptions, progress: Option<&mut (dyn FnMut(u64, u64) + Send)>) -> Result<(Cache, BakeStats)> {
        let camera = options.camera.as_deref().map(|c| c_string("camera name", c.as_bytes())).transpose()?;
        let mut progress: Option<Progress> = progress;
        let (cb, user): (ffi::RelitProgressFn, *mut c_void) = match progress.as_mut() {
            Some(p) => (Some(progress_trampoline), p as *mut Progress as *mut c_void),
            None => (None, std::ptr::null_mut()),
        };
        let raw_options = ffi::RelitBakeOptions {
            width: options.width,
            height: options.height,
            camera: camera.as_ref().map_or(std::ptr::null(), |c| c.as_ptr()),
            spp: options.spp,
            ao_samples: options.ao_samples,
            ao_distance: options.ao_distance,
            progress: cb,
            progress_user: user,
            max_fragments: options.max_fragments,
            flat: u32::from(options.flat),
            keep_samples: u32::from(options.keep_samples),
        };
        let mut raw = std::ptr::null_mut();
        let mut stats = BakeStats::default();
        // SAFETY: all pointers are valid for the duration of the call; `user` outlives it.
        check(unsafe { ffi::relit_bake(self.raw.as_ptr(), &raw_options, &mut raw, &mut stats) })?;
        let raw = NonNull::new(raw).ok_or_else(|| Error::Internal("relit_bake returned NULL".into()))?;
        Ok((Cache { raw }, stats))
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: we own the handle.
        unsafe { ffi::relit_scene_free(self.raw.as_ptr()) }
    }
}

/// Camera information from a cache header (see `engine/include/relit/cache.hpp`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CacheHeader {
    pub version: i32,
    pub has_camera: bool,
    /// Column-vector matrices, column-major: `m[col * 4 + row]`.
    pub world_to_camera: [f32; 16],
    pub world_to_ndc: [f32; 16],
    pub camera_position: [f32; 3],
}

/// What [`Cache::read`] would take, from the file's header alone.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CacheProbe {
    /// The cache's size (the display window).
    pub width: u32,
    pub height: u32,
    /// Channels in the file.
    pub channels: u32,
    /// `"zip"`, `"piz"`, `"none"`, ...
    pub compression: String,
    pub file_bytes: u64,
    /// Host memory a read holds at its peak, estimated (planes and ids, 92 bytes per pixel,
    /// plus OpenEXR's line buffers, plus a fragment cache's fragments).
    pub read_bytes: u64,
    /// A fragment cache (version 2, a deep image).
    pub deep: bool,
    /// Its fragments in all (0 for a flat cache).
    pub fragments: u64,
    /// Its `relit.cache` attribute (1 flat, 2 fragments); 0: none, so not a relit cache (a
    /// rendered frame, or another renderer's cache that needs a channel mapping).
    pub version: u32,
}

/// A lighting cache in host memory: one f32 plane per channel plus object ids.
pub struct Cache {
    raw: NonNull<ffi::RelitCache>,
}

// SAFETY: the C++ cache has no thread affinity; shared access only reads it (describe, the one
// mutating call, takes &mut self).
unsafe impl Send for Cache {}
unsafe impl Sync for Cache {}

impl Cache {
    /// Reads a relit cache, or another renderer's file through a channel mapping (a preset
    /// name such as `"generic"` or `"cycles"`, or a `.map` file).
    pub fn read(path: &Path, mapping: Option<&str>) -> Result<Cache> {
        let p = c_path(path)?;
        let m = mapping.map(|m| c_string("mapping", m.as_bytes())).transpose()?;
        let mut raw = std::ptr::null_mut();
        // SAFETY: valid C strings (or NULL) and out pointer.
        check(unsafe { ffi::relit_cache_read(p.as_ptr(), m.as_ref().map_or(std::ptr::null(), |m| m.as_ptr()), &mut raw) })?;
        Ok(Cache { raw: NonNull::new(raw).ok_or_else(|| Error::Internal("relit_cache_read returned NULL".into()))? })
    }

    /// Reads only the header and checks what it claims: the sizes against the engine's limits
    /// and against the file's own bytes (`engine/include/relit/exr_probe.hpp`). Cheap, and
    /// allocates nothing per pixel: a service checks its memory budget with it before reading.
    pub fn probe(path: &Path) -> Result<CacheProbe> {
        let p = c_path(path)?;
        let mut raw = ffi::RelitCacheProbe {
            width: 0,
            height: 0,
            channels: 0,
            deep: 0,
            file_bytes: 0,
            read_bytes: 0,
            compression: [0; 16],
            fragments: 0,
            version: 0,
        };
        // SAFETY: valid C string and out pointer.
        check(unsafe { ffi::relit_cache_probe(p.as_ptr(), &mut raw) })?;
        // SAFETY: the engine NUL-terminates the 16 bytes.
        let compression = unsafe { CStr::from_ptr(raw.compression.as_ptr()) }.to_string_lossy().into_owned();
        Ok(CacheProbe {
            width: raw.width,
            height: raw.height,
            channels: raw.channels,
            compression,
            file_bytes: raw.file_bytes,
            read_bytes: raw.read_bytes,
            deep: raw.deep != 0,
            fragments: raw.fragments,
            version: raw.version,
        })
    }

    /// Writes atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        let p = c_path(path)?;
        // SAFETY: valid handle and C string.
        check(unsafe { ffi::relit_cache_write(self.raw.as_ptr(), p.as_ptr()) })
    }

    pub fn width(&self) -> u32 {
        // SAFETY: valid handle.
        unsafe { ffi::relit_cache_width(self.raw.as_ptr()) }
    }

    pub fn height(&self) -> u32 {
        // SAFETY: valid handle.
        unsafe { ffi::relit_cache_height(self.raw.as_ptr()) }
    }

    fn pixels(&self) -> usize {
        self.width() as usize * self.height() as usize
    }

    /// The float channels of the v1 cache in storage order (`P.X` ... `Z`).
    pub fn channel_names() -> Vec<&'static str> {
        // SAFETY: no state; names are static strings in the engine.
        let n = unsafe { ffi::relit_cache_channel_count() };
        (0..n).map(|i| unsafe { CStr::from_ptr(ffi::relit_cache_channel_name(i)) }.to_str().unwrap_or("?")).collect()
    }

    /// One channel, width*height values, row 0 at the top.
    pub fn plane(&self, channel: &str) -> Result<&[f32]> {
        let c = c_string("channel name", channel.as_bytes())?;
        // SAFETY: valid handle and C string.
        let p = unsafe { ffi::relit_cache_plane(self.raw.as_ptr(), c.as_ptr()) };
        if p.is_null() {
            return Err(Error::InvalidArgument(last_error()));
        }
        // SAFETY: the engine guarantees width*height floats that live as long as the handle.
        Ok(unsafe { std::slice::from_raw_parts(p, self.pixels()) })
    }

    /// Object id per pixel, 0 where no surface.
    pub fn ids(&self) -> &[u32] {
        // SAFETY: valid handle; width*height ids living as long as the handle.
        unsafe { std::slice::from_raw_parts(ffi::relit_cache_ids(self.raw.as_ptr()), self.pixels()) }
    }

    /// The name of object `id` (1-based, as in the id channel; attribute relit.objects), or
    /// `None` when the cache names no object of that id.
    pub fn object_name(&self, id: u32) -> Option<String> {
        // SAFETY: valid handle; the string lives as long as the handle.
        let p = unsafe { ffi::relit_cache_object_name(self.raw.as_ptr(), id) };
        (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }

    /// Every object's name, object id i + 1 at index i (empty when the cache names none).
    pub fn object_names(&self) -> Vec<String> {
        // SAFETY: valid handle.
        let n = unsafe { ffi::relit_cache_object_count(self.raw.as_ptr()) };
        (1..=n).map(|id| self.object_name(id).unwrap_or_default()).collect()
    }

    /// The surfaces the light kernels shade (relit.h, "slots"): slot i < width*height is pixel
    /// i's front fragment (a flat cache: its one surface), further fragments follow, pixel by
    /// pixel, front to back.
    pub fn slot_count(&self) -> usize {
        // SAFETY: valid handle.
        unsafe { ffi::relit_cache_slot_count(self.raw.as_ptr()) as usize }
    }

    /// One channel per slot ([`Cache::slot_count`] values); `A` is the slot's weight in its
    /// pixel. For a flat cache, [`Cache::plane`].
    pub fn slot_plane(&self, channel: &str) -> Result<&[f32]> {
        let c = c_string("channel name", channel.as_bytes())?;
        // SAFETY: valid handle and C string.
        let p = unsafe { ffi::relit_cache_slot_plane(self.raw.as_ptr(), c.as_ptr()) };
        if p.is_null() {
            return Err(Error::InvalidArgument(last_error()));
        }
        // SAFETY: the engine guarantees slot_count floats that live as long as the handle.
        Ok(unsafe { std::slice::from_raw_parts(p, self.slot_count()) })
    }

    /// Object id per slot.
    pub fn slot_ids(&self) -> &[u32] {
        // SAFETY: valid handle; slot_count ids living as long as the handle.
        unsafe { std::slice::from_raw_parts(ffi::relit_cache_slot_ids(self.raw.as_ptr()), self.slot_count()) }
    }

    /// Per slot, the next slot of the same pixel (0: none); `None` when every pixel has one.
    pub fn slot_next(&self) -> Option<&[u32]> {
        // SAFETY: valid handle; NULL or slot_count links living as long as the handle.
        let p = unsafe { ffi::relit_cache_slot_next(self.raw.as_ptr()) };
        (!p.is_null()).then(|| unsafe { std::slice::from_raw_parts(p, self.slot_count()) })
    }

    pub fn header(&self) -> CacheHeader {
        let mut h = ffi::RelitCacheHeader {
            version: 0,
            has_camera: 0,
            world_to_camera: [0.0; 16],
            world_to_ndc: [0.0; 16],
            camera_position: [0.0; 3],
        };
        // SAFETY: valid handle and out pointer; cannot fail for a valid handle.
        let _ = unsafe { ffi::relit_cache_header(self.raw.as_ptr(), &mut h) };
        CacheHeader {
            version: h.version,
            has_camera: h.has_camera != 0,
            world_to_camera: h.world_to_camera,
            world_to_ndc: h.world_to_ndc,
            camera_position: h.camera_position,
        }
    }

    /// The scene camera the cache was baked from, or `""` when the file does not say.
    pub fn camera(&self) -> String {
        // SAFETY: valid handle; the string lives in the handle.
        unsafe { CStr::from_ptr(ffi::relit_cache_camera(self.raw.as_ptr())) }.to_string_lossy().into_owned()
    }

    /// What the cache was baked from: `"demo"`, a scene path, or `""` when the file does not say.
    pub fn scene(&self) -> String {
        // SAFETY: valid handle; the string lives in the handle.
        unsafe { CStr::from_ptr(ffi::relit_cache_scene(self.raw.as_ptr())) }.to_string_lossy().into_owned()
    }

    /// The content hash of the scene the cache was baked from ([`Scene::content_hash`]), or `""`
    /// for caches that predate it or come from other renderers.
    pub fn scene_hash(&self) -> String {
        // SAFETY: valid handle; the string lives in the handle.
        unsafe { CStr::from_ptr(ffi::relit_cache_scene_hash(self.raw.as_ptr())) }.to_string_lossy().into_owned()
    }

    /// The report `relit info` prints: resolution, channels, camera, value ranges.
    pub fn describe(&mut self, path: &Path) -> String {
        let p = c_path(path).unwrap_or_else(|_| CString::new("cache").unwrap());
        // SAFETY: valid handle; the returned string lives in the handle until the next call.
        unsafe { CStr::from_ptr(ffi::relit_cache_describe(self.raw.as_ptr(), p.as_ptr())) }.to_string_lossy().into_owned()
    }
}

impl Drop for Cache {
    fn drop(&mut self) {
        // SAFETY: we own the handle.
        unsafe { ffi::relit_cache_free(self.raw.as_ptr()) }
    }
}

/// A light as the shadow tracer sees it (see `engine/include/relit/shadows.hpp`).
#[derive(Debug, Clone, PartialEq)]
pub enum ShadowLight {
    /// Towards `position`; a sphere light of `radius` when > 0 (soft).
    Point { position: [f32; 3], radius: f32 },
    /// Along `direction` (the way light travels); a sun of angular radius `angle` when > 0.
    Distant { direction: [f32; 3], angle: f32 },
    /// A rectangle centred at `position`, `size` along the unit axes.
    Rect { position: [f32; 3], axis_x: [f32; 3], axis_y: [f32; 3], size: [f32; 2] },
}

/// Ray-traced shadow masks over a cache, from the scene's geometry (Embree, all cores).
pub struct ShadowTracer {
    raw: NonNull<ffi::RelitShadowTracer>,
}

// SAFETY: the tracer only reads its BVH after construction; Embree queries are thread-safe.
unsafe impl Send for ShadowTracer {}
unsafe impl Sync for ShadowTracer {}

impl ShadowTracer {
    pub fn new(scene: &Scene) -> Result<ShadowTracer> {
        let mut raw = std::ptr::null_mut();
        // SAFETY: valid scene handle and out pointer.
        check(unsafe { ffi::relit_shadow_tracer_new(scene.raw.as_ptr(), &mut raw) })?;
        Ok(ShadowTracer { raw: NonNull::new(raw).ok_or_else(|| Error::Internal("relit_shadow_tracer_new returned NULL".into()))? })
    }

    /// Adds samples `first .. first + count` to `visible` (one sum per cache slot,
    /// [`Cache::slot_count`]: per fragment, from its own P and N; the mask is visible / samples
    /// so far). `non_casters`: object ids that cast no shadow for this light.
    pub fn accumulate(
        &self,
        cache: &Cache,
        light: &ShadowLight,
        non_casters: &[u32],
        first: u32,
        count: u32,
        visible: &mut [f32],
    ) -> Result<()> {
        let n = cache.slot_count();
        if visible.len() != n {
            return Err(Error::InvalidArgument(format!("shadow sums have {} values for {n} cache slots", visible.len())));
        }
        let mut raw = ffi::RelitShadowLight {
            kind: 0,
            position: [0.0; 3],
            direction: [0.0, -1.0, 0.0],
            radius: 0.0,
            angle: 0.0,
            axis_x: [1.0, 0.0, 0.0],
            axis_y: [0.0, 0.0, 1.0],
            size: [1.0, 1.0],
            non_casters: non_casters.as_ptr(),
            non_caster_count: non_casters.len() as u32,
        };
        match *light {
            ShadowLight::Point { position, radius } => {
                raw.position = position;
                raw.radius = radius;
            }
            ShadowLight::Distant { direction, angle } => {
                raw.kind = 1;
                raw.direction = direction;
                raw.angle = angle;
            }
            ShadowLight::Rect { position, axis_x, axis_y, size } => {
                raw.kind = 2;
                raw.position = position;
                raw.axis_x = axis_x;
                raw.axis_y = axis_y;
                raw.size = size;
            }
        }
        // SAFETY: valid handles; `visible` holds one value per cache slot; the non-caster
        // slice outlives the call.
        check(unsafe { ffi::relit_shadow_accumulate(self.raw.as_ptr(), cache.raw.as_ptr(), &raw, first, count, visible.as_mut_ptr()) })
    }
}

impl Drop for ShadowTracer {
    fn drop(&mut self) {
        // SAFETY: we own the handle.
        unsafe { ffi::relit_shadow_tracer_free(self.raw.as_ptr()) }
    }
}

/// Where a shadow map looks from (see `engine/include/relit/shadow_map.hpp`).
#[derive(Debug, Clone, PartialEq)]
pub enum ShadowMapKind {
    /// A perspective frustum from `position` along `direction` (the way light travels), `up` the
    /// map's +y (not parallel to `direction`); `tan_half`: tangents of the half-angles along x
    /// and y, e.g. the uberlight's `width + wedge`, `height + hedge`.
    Spot { position: [f32; 3], direction: [f32; 3], up: [f32; 3], tan_half: [f32; 2] },
    /// An orthographic map along `direction` covering the cache's covered points.
    Distant { direction: [f32; 3] },
    /// A cube map (six 90-degree faces) around `position`.
    Omni { position: [f32; 3] },
}

/// A shadow-mapped light: where the map looks from and how it is filtered. `Default` is the
/// engine's default (a spot at the origin looking down -y, 1024 texels, bias 0.001, no blur,
/// 32 taps).
#[derive(Debug, Clone, PartialEq)]
pub struct ShadowMapLight {
    pub kind: ShadowMapKind,
    /// Texels per side (per cube face), 1 ..= 8192.
    pub resolution: u32,
    /// World units along the light ray, >= 0 (on top of the engine's receiver-plane depth).
    pub bias: f32,
    /// Filter radius as a fraction of the map (uberlight `shadowblur`), 0 ..= 0.5.
    pub blur: f32,
    /// Percentage-closer filter taps when `blur > 0`, 1 ..= 1024.
    pub samples: u32,
    /// Object ids left out of the map (they cast no shadow for this light).
    pub non_casters: Vec<u32>,
}

fn shadow_map_light_default_raw() -> ffi::RelitShadowMapLight {
    let mut raw = std::mem::MaybeUninit::<ffi::RelitShadowMapLight>::zeroed();
    // SAFETY: fills every field of the struct (the pointer field is set to NULL).
    unsafe {
        ffi::relit_shadow_map_light_default(raw.as_mut_ptr());
        raw.assume_init()
    }
}

impl Default for ShadowMapLight {
    fn default() -> Self {
        let raw = shadow_map_light_default_raw();
        ShadowMapLight {
            kind: ShadowMapKind::Spot { position: raw.position, direction: raw.direction, up: raw.up, tan_half: raw.tan_half },
            resolution: raw.resolution,
            bias: raw.bias,
            blur: raw.blur,
            samples: raw.samples,
            non_casters: Vec::new(),
        }
    }
}

impl ShadowMapLight {
    /// A light of `kind` with the default resolution, bias, blur and taps.
    pub fn new(kind: ShadowMapKind) -> ShadowMapLight {
        ShadowMapLight { kind, ..Default::default() }
    }
}

/// Renders `light`'s shadow map from `scene`'s geometry and looks it up for every pixel of
/// `cache`: `mask` gets one visibility per slot ([`Cache::slot_count`]; 1 = lit, 0 = shadowed,
/// percentage-closer filtered in between; 1 where the slot has no surface). The scene builds its shadow-map BVH
/// on the first call and keeps it, so moving a light re-renders only the map.
pub fn shadow_map_mask(scene: &Scene, cache: &Cache, light: &ShadowMapLight, mask: &mut [f32]) -> Result<()> {
    let n = cache.slot_count();
    if mask.len() != n {
        return Err(Error::InvalidArgument(format!("shadow map mask has {} values for {n} cache slots", mask.len())));
    }
    let non_caster_count =
        u32::try_from(light.non_casters.len()).map_err(|_| Error::InvalidArgument("too many shadow map non-casters".into()))?;
    let mut raw = shadow_map_light_default_raw();
    match light.kind {
        ShadowMapKind::Spot { position, direction, up, tan_half } => {
            raw.kind = 0;
            raw.position = position;
            raw.direction = direction;
            raw.up = up;
            raw.tan_half = tan_half;
        }
        ShadowMapKind::Distant { direction } => {
            raw.kind = 1;
            raw.direction = direction;
        }
        ShadowMapKind::Omni { position } => {
            raw.kind = 2;
            raw.position = position;
        }
    }
    raw.resolution = light.resolution;
    raw.bias = light.bias;
    raw.blur = light.blur;
    raw.samples = light.samples;
    raw.non_casters = light.non_casters.as_ptr();
    raw.non_caster_count = non_caster_count;
    // SAFETY: valid handles; `mask` holds one value per cache slot; the non-caster slice
    // outlives the call.
    check(unsafe { ffi::relit_shadow_map_mask(scene.raw.as_ptr(), cache.raw.as_ptr(), &raw, mask.as_mut_ptr()) })
}

/// Writes a ZIP-compressed scanline EXR (half or float) atomically. Each channel is
/// `(name, width*height values)`; names like `key.R` make layers (light groups).
pub fn write_exr(path: &Path, width: u32, height: u32, channels: &[(&str, &[f32])], half_float: bool) -> Result<()> {
    write_exr_frame(path, width, height, channels, half_float, None)
}

/// [`write_exr`] for a frame: with the camera of a cache header that has one, the file's
/// `worldToCamera` and `worldToNDC` attributes say where it was seen from (compositors read them).
pub fn write_exr_frame(
    path: &Path,
    width: u32,
    height: u32,
    channels: &[(&str, &[f32])],
    half_float: bool,
    camera: Option<&CacheHeader>,
) -> Result<()> {
    let what = path.display().to_string();
    let names = exr_channel_names(&what, width, height, channels)?;
    let raw = exr_channels(&names, channels);
    let p = c_path(path)?;
    let (w2c, w2ndc) = camera_pointers(camera);
    // SAFETY: every pointer is valid for the call; each data slice holds width*height floats;
    // the matrices are 16 floats or both null.
    check(unsafe { ffi::relit_image_write_exr(p.as_ptr(), width, height, raw.as_ptr(), raw.len() as u32, half_float as i32, w2c, w2ndc) })
}

/// The matrices of a header that has a camera, as the C ABI takes them (both null otherwise).
fn camera_pointers(camera: Option<&CacheHeader>) -> (*const f32, *const f32) {
    match camera.filter(|h| h.has_camera) {
        Some(h) => (h.world_to_camera.as_ptr(), h.world_to_ndc.as_ptr()),
        None => (std::ptr::null(), std::ptr::null()),
    }
}

/// The EXR [`write_exr_frame`] would write, as bytes in memory (frames sent over the network).
pub fn encode_exr(width: u32, height: u32, channels: &[(&str, &[f32])], half_float: bool, camera: Option<&CacheHeader>) -> Result<Vec<u8>> {
    let names = exr_channel_names("EXR frame", width, height, channels)?;
    let raw = exr_channels(&names, channels);
    let mut out = std::ptr::null_mut();
    let (w2c, w2ndc) = camera_pointers(camera);
    // SAFETY: every pointer is valid for the call; each data slice holds width*height floats;
    // the matrices are 16 floats or both null.
    check(unsafe { ffi::relit_image_encode_exr(width, height, raw.as_ptr(), raw.len() as u32, half_float as i32, w2c, w2ndc, &mut out) })?;
    // SAFETY: a successful encode returned a valid handle holding `size` bytes, freed here.
    unsafe {
        let bytes = std::slice::from_raw_parts(ffi::relit_bytes_data(out), ffi::relit_bytes_size(out)).to_vec();
        ffi::relit_bytes_free(out);
        Ok(bytes)
    }
}

fn exr_channel_names(what: &str, width: u32, height: u32, channels: &[(&str, &[f32])]) -> Result<Vec<CString>> {
    let n = width as usize * height as usize;
    channels
        .iter()
        .map(|(name, data)| {
            if data.len() != n {
                return Err(Error::InvalidArgument(format!("{what}: channel {name} has {} values for {width}x{height}", data.len())));
            }
            c_string("channel name", name.as_bytes())
        })
        .collect()
}

fn exr_channels(names: &[CString], channels: &[(&str, &[f32])]) -> Vec<ffi::RelitImageChannel> {
    names.iter().zip(channels).map(|(n, (_, d))| ffi::RelitImageChannel { name: n.as_ptr(), data: d.as_ptr() }).collect()
}

/// An RGB image read from an EXR: (width, height, interleaved RGB).
pub fn read_exr_rgb(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let p = c_path(path)?;
    let mut raw = std::ptr::null_mut();
    // SAFETY: valid C string and out pointer.
    check(unsafe { ffi::relit_image_read_exr_rgb(p.as_ptr(), &mut raw) })?;
    // SAFETY: a successful read returned a valid handle, freed below; rgb holds w*h*3 floats.
    unsafe {
        let (w, h) = (ffi::relit_image_width(raw), ffi::relit_image_height(raw));
        let rgb = std::slice::from_raw_parts(ffi::relit_image_rgb(raw), w as usize * h as usize * 3).to_vec();
        ffi::relit_image_free(raw);
        Ok((w, h, rgb))
    }
}

/// One part (subimage) of an EXR: its data window and every channel, as the file lists them.
#[derive(Debug, Clone, PartialEq)]
pub struct ExrPart {
    pub x: i32,
    pub y: i32,
    pub width: u32,
    pub height: u32,
    /// (name, width * height values, row 0 at the top), in the file's (alphabetical) order.
    pub channels: Vec<(String, Vec<f32>)>,
}

/// Every part of a flat EXR with every channel as float (tiled parts at full resolution).
pub fn read_exr_parts(path: &Path) -> Result<Vec<ExrPart>> {
    let p = c_path(path)?;
    let mut raw = std::ptr::null_mut();
    // SAFETY: valid C string and out pointer.
    check(unsafe { ffi::relit_exr_parts_read(p.as_ptr(), &mut raw) })?;
    // SAFETY: a successful read returned a valid handle, freed below; every index is below the
    // counts it reports, and each plane holds width * height floats.
    unsafe {
        let mut parts = Vec::new();
        for i in 0..ffi::relit_exr_parts_count(raw) {
            let (width, height) = (ffi::relit_exr_part_width(raw, i), ffi::relit_exr_part_height(raw, i));
            let n = width as usize * height as usize;
            let channels = (0..ffi::relit_exr_part_channels(raw, i))
                .map(|c| {
                    let name = std::ffi::CStr::from_ptr(ffi::relit_exr_part_channel_name(raw, i, c)).to_string_lossy().into_owned();
                    (name, std::slice::from_raw_parts(ffi::relit_exr_part_channel_data(raw, i, c), n).to_vec())
                })
                .collect();
            parts.push(ExrPart { x: ffi::relit_exr_part_x(raw, i), y: ffi::relit_exr_part_y(raw, i), width, height, channels });
        }
        ffi::relit_exr_parts_free(raw);
        Ok(parts)
    }
}

#[cfg(test)]
mod tests;

/// Compiles the GLSL compute shader `text` (named `name` in messages: the file as the user wrote
/// it) to validated SPIR-V 1.5 for Vulkan 1.2 with glslang and SPIRV-Tools linked in, the
/// options the build compiles the built-in kernels with. `includes` (name, text) are the only
/// files it may `#include`. A refused shader is [`Error::Format`] with one `NAME:LINE: message`
/// line per problem, NAME the file the problem is in.
pub fn compile_glsl(name: &str, text: &str, includes: &[(&str, &str)]) -> Result<Vec<u32>> {
    compile_glsl_bounded(name, text, includes, None)
}

/// [`compile_glsl`], and with `loops` = (counter, limit) every loop of the module counts its
/// iterations in the shader's Private uint variable `counter` and leaves once the count reaches
/// `limit`, so no invocation can run forever (a light shader's loops: relit_shader.glsl).
pub fn compile_glsl_bounded(name: &str, text: &str, includes: &[(&str, &str)], loops: Option<(&str, u32)>) -> Result<Vec<u32>> {
    let c_name = c_string("shader name", name.as_bytes())?;
    let counter = loops.map(|(c, _)| c_string("loop counter", c.as_bytes())).transpose()?;
    let limit = loops.map_or(0, |(_, l)| l);
    let names = includes.iter().map(|(n, _)| c_string("include name", n.as_bytes())).collect::<Result<Vec<_>>>()?;
    let files: Vec<ffi::RelitGlslFile> = names
        .iter()
        .zip(includes)
        .map(|(n, (_, t))| ffi::RelitGlslFile { name: n.as_ptr(), text: t.as_ptr().cast(), length: t.len() })
        .collect();
    let mut out = std::ptr::null_mut();
    // SAFETY: every pointer is valid for the call; texts are passed with their lengths (no NUL
    // needed); the engine copies what it keeps.
    let counter_ptr = counter.as_ref().map_or(std::ptr::null(), |c| c.as_ptr());
    check(unsafe {
        ffi::relit_glsl_compile(
            c_name.as_ptr(),
            text.as_ptr().cast(),
            text.len(),
            files.as_ptr(),
            files.len(),
            counter_ptr,
            limit,
            &mut out,
        )
    })?;
    // SAFETY: on success `out` is a valid handle; its words live until it is freed below.
    let words = unsafe {
        let spirv = NonNull::new(out).ok_or_else(|| Error::Internal("relit_glsl_compile returned no module".into()))?;
        let w = std::slice::from_raw_parts(ffi::relit_spirv_words(spirv.as_ptr()), ffi::relit_spirv_word_count(spirv.as_ptr())).to_vec();
        ffi::relit_spirv_free(spirv.as_ptr());
        w
    };
    Ok(words)
}
