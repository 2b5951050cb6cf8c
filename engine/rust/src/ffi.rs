//! Raw declarations of `engine/include/relit/relit.h`. Keep in step with that header.
#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_void};

pub type RelitStatus = i32;
pub const RELIT_OK: RelitStatus = 0;
pub const RELIT_ERROR_IO: RelitStatus = 1;
pub const RELIT_ERROR_FORMAT: RelitStatus = 2;
pub const RELIT_ERROR_INVALID_ARGUMENT: RelitStatus = 3;

#[repr(C)]
pub struct RelitScene {
    _private: [u8; 0],
}
#[repr(C)]
pub struct RelitCache {
    _private: [u8; 0],
}

#[repr(C)]
#[derive(Default, Clone, Copy)]
pub struct RelitSceneInfo {
    pub triangles: u64,
    pub meshes: u32,
    pub materials: u32,
    pub cameras: u32,
}

#[repr(C)]
pub struct RelitSceneLight {
    pub kind: i32,
    pub name: *const c_char,
    pub color: [f32; 3],
    pub intensity: f32,
    pub range: f32,
    pub inner_cone: f32,
    pub outer_cone: f32,
    pub position: [f32; 3],
    pub direction: [f32; 3],
    pub up: [f32; 3],
}

pub type RelitProgressFn = Option<unsafe extern "C" fn(user: *mut c_void, done: u64, total: u64)>;

#[repr(C)]
pub struct RelitBakeOptions {
    pub width: u32,
    pub height: u32,
    pub camera: *const c_char,
    pub spp: u32,
    pub ao_samples: u32,
    pub ao_distance: f32,
    pub progress: RelitProgressFn,
    pub progress_user: *mut c_void,
    pub max_fragments: u32,
    pub flat: u32,
    pub keep_samples: u32,
}

#[repr(C)]
#[derive(Default, Clone, Copy, Debug)]
pub struct RelitBakeStats {
    pub bvh_seconds: f64,
    pub trace_seconds: f64,
    pub total_seconds: f64,
    pub primary_rays: u64,
    pub ao_rays: u64,
    pub triangles: u64,
    /// In all; 0 for a flat cache.
    pub fragments: u64,
    /// In one pixel.
    pub most_fragments: u32,
    pub reserved: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct RelitCacheHeader {
    pub version: i32,
    pub has_camera: i32,
    pub world_to_camera: [f32; 16],
    pub world_to_ndc: [f32; 16],
    pub camera_position: [f32; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct RelitCacheProbe {
    pub width: u32,
    pub height: u32,
    pub channels: u32,
    pub deep: u32,
    pub file_bytes: u64,
    pub read_bytes: u64,
    pub compression: [c_char; 16],
    pub fragments: u64,
    pub version: u32,
}

#[repr(C)]
pub struct RelitImageChannel {
    pub name: *const c_char,
    pub data: *const f32,
}

#[repr(C)]
pub struct RelitImage {
    _private: [u8; 0],
}

#[repr(C)]
pub struct RelitExrParts {
    _private: [u8; 0],
}

#[repr(C)]
pub struct RelitBytes {
    _private: [u8; 0],
}

#[repr(C)]
pub struct RelitSpirv {
    _private: [u8; 0],
}

#[repr(C)]
pub struct RelitGlslFile {
    pub name: *const c_char,
    pub text: *const c_char,
    pub length: usize,
}

#[repr(C)]
pub struct RelitShadowTracer {
    _private: [u8; 0],
}

#[repr(C)]
pub struct RelitShadowLight {
    pub kind: i32,
    pub position: [f32; 3],
    pub direction: [f32; 3],
    pub radius: f32,
    pub angle: f32,
    pub axis_x: [f32; 3],
    pub axis_y: [f32; 3],
    pub size: [f32; 2],
    pub non_casters: *const u32,
    pub non_caster_count: u32,
}

#[repr(C)]
pub struct RelitShadowMapLight {
    pub kind: i32,
    pub position: [f32; 3],
    pub direction: [f32; 3],
    pub up: [f32; 3],
    pub tan_half: [f32; 2],
    pub resolution: u32,
    pub bias: f32,
    pub blur: f32,
    pub samples: u32,
    pub non_casters: *const u32,
    pub non_caster_count: u32,
}

extern "C" {
    pub fn relit_scene_content_hash(scene: *const RelitScene) -> *const c_char;
    pub fn relit_cache_scene_hash(cache: *const RelitCache) -> *const c_char;
    pub fn relit_shadow_map_light_default(light: *mut RelitShadowMapLight);
    pub fn relit_shadow_map_mask(
        scene: *const RelitScene,
        cache: *const RelitCache,
        light: *const RelitShadowMapLight,
        mask_out: *mut f32,
    ) -> RelitStatus;
}

extern "C" {
    pub fn relit_cache_scene(cache: *const RelitCache) -> *const c_char;
    pub fn relit_cache_camera(cache: *const RelitCache) -> *const c_char;
    pub fn relit_shadow_tracer_new(scene: *const RelitScene, out: *mut *mut RelitShadowTracer) -> RelitStatus;
    pub fn relit_shadow_tracer_free(tracer: *mut RelitShadowTracer);
    pub fn relit_shadow_accumulate(
        tracer: *const RelitShadowTracer,
        cache: *const RelitCache,
        light: *const RelitShadowLight,
        first_sample: u32,
        count: u32,
        visible: *mut f32,
    ) -> RelitStatus;
    pub fn relit_image_write_exr(
        path: *const c_char,
        width: u32,
        height: u32,
        channels: *const RelitImageChannel,
        count: u32,
        half_float: i32,
        world_to_camera: *const f32,
        world_to_ndc: *const f32,
    ) -> RelitStatus;
    pub fn relit_image_encode_exr(
        width: u32,
        height: u32,
        channels: *const RelitImageChannel,
        count: u32,
        half_float: i32,
        world_to_camera: *const f32,
        world_to_ndc: *const f32,
        out: *mut *mut RelitBytes,
    ) -> RelitStatus;
    pub fn relit_bytes_data(bytes: *const RelitBytes) -> *const u8;
    pub fn relit_bytes_size(bytes: *const RelitBytes) -> usize;
    pub fn relit_bytes_free(bytes: *mut RelitBytes);
    pub fn relit_glsl_compile(
        name: *const c_char,
        text: *const c_char,
        length: usize,
        includes: *const RelitGlslFile,
        include_count: usize,
        loop_counter: *const c_char,
        loop_limit: u32,
        out: *mut *mut RelitSpirv,
    ) -> RelitStatus;
    pub fn relit_spirv_words(spirv: *const RelitSpirv) -> *const u32;
    pub fn relit_spirv_word_count(spirv: *const RelitSpirv) -> usize;
    pub fn relit_spirv_free(spirv: *mut RelitSpirv);
    pub fn relit_image_read_exr_rgb(path: *const c_char, out: *mut *mut RelitImage) -> RelitStatus;
    pub fn relit_image_free(image: *mut RelitImage);
    pub fn relit_image_width(image: *const RelitImage) -> u32;
    pub fn relit_image_height(image: *const RelitImage) -> u32;
    pub fn relit_image_rgb(image: *const RelitImage) -> *const f32;
    pub fn relit_exr_parts_read(path: *const c_char, out: *mut *mut RelitExrParts) -> RelitStatus;
    pub fn relit_exr_parts_free(parts: *mut RelitExrParts);
    pub fn relit_exr_parts_count(parts: *const RelitExrParts) -> u32;
    pub fn relit_exr_part_x(parts: *const RelitExrParts, part: u32) -> i32;
    pub fn relit_exr_part_y(parts: *const RelitExrParts, part: u32) -> i32;
    pub fn relit_exr_part_width(parts: *const RelitExrParts, part: u32) -> u32;
    pub fn relit_exr_part_height(parts: *const RelitExrParts, part: u32) -> u32;
    pub fn relit_exr_part_channels(parts: *const RelitExrParts, part: u32) -> u32;
    pub fn relit_exr_part_channel_name(parts: *const RelitExrParts, part: u32, channel: u32) -> *const c_char;
    pub fn relit_exr_part_channel_data(parts: *const RelitExrParts, part: u32, channel: u32) -> *const f32;

    pub fn relit_abi_version() -> u32;
    pub fn relit_last_error() -> *const c_char;
    pub fn relit_scene_load(spec: *const c_char, out: *mut *mut RelitScene) -> RelitStatus;
    pub fn relit_scene_load_within(spec: *const c_char, allowed_dir: *const c_char, out: *mut *mut RelitScene) -> RelitStatus;
    pub fn relit_cache_probe(path: *const c_char, out: *mut RelitCacheProbe) -> RelitStatus;
    pub fn relit_scene_free(scene: *mut RelitScene);
    pub fn relit_scene_info(scene: *const RelitScene, out: *mut RelitSceneInfo) -> RelitStatus;
    pub fn relit_scene_camera_name(scene: *const RelitScene, i: u32) -> *const c_char;
    pub fn relit_scene_light_count(scene: *const RelitScene) -> u32;
    pub fn relit_scene_light(scene: *const RelitScene, i: u32, out: *mut RelitSceneLight) -> RelitStatus;
    pub fn relit_bake_options_default(options: *mut RelitBakeOptions);
    pub fn relit_bake(
        scene: *const RelitScene,
        options: *const RelitBakeOptions,
        out: *mut *mut RelitCache,
        stats: *mut RelitBakeStats,
    ) -> RelitStatus;
    pub fn relit_cache_read(path: *const c_char, mapping: *const c_char, out: *mut *mut RelitCache) -> RelitStatus;
    pub fn relit_cache_write(cache: *const RelitCache, path: *const c_char) -> RelitStatus;
    pub fn relit_cache_free(cache: *mut RelitCache);
    pub fn relit_cache_width(cache: *const RelitCache) -> u32;
    pub fn relit_cache_height(cache: *const RelitCache) -> u32;
    pub fn relit_cache_channel_count() -> u32;
    pub fn relit_cache_channel_name(i: u32) -> *const c_char;
    pub fn relit_cache_plane(cache: *const RelitCache, channel: *const c_char) -> *const f32;
    pub fn relit_cache_ids(cache: *const RelitCache) -> *const u32;
    pub fn relit_cache_slot_count(cache: *const RelitCache) -> u64;
    pub fn relit_cache_object_count(cache: *const RelitCache) -> u32;
    pub fn relit_cache_object_name(cache: *const RelitCache, id: u32) -> *const c_char;
    pub fn relit_cache_slot_plane(cache: *const RelitCache, channel: *const c_char) -> *const f32;
    pub fn relit_cache_slot_ids(cache: *const RelitCache) -> *const u32;
    pub fn relit_cache_slot_next(cache: *const RelitCache) -> *const u32;
    pub fn relit_cache_header(cache: *const RelitCache, out: *mut RelitCacheHeader) -> RelitStatus;
    pub fn relit_cache_describe(cache: *mut RelitCache, path: *const c_char) -> *const c_char;
}
