/* relit engine C ABI.
 *
 * Every function that can fail returns a RelitStatus; on failure relit_last_error() gives a
 * message naming what was wrong and where (the file, the channel, the argument). No C++
 * exception ever crosses this interface. Handles are owned by the caller and freed with the
 * matching *_free function; freeing NULL is a no-op. Strings passed in are UTF-8 and are
 * copied; pointers returned point into the handle and live as long as it does.
 *
 * Room is left for the shadow queries of a later issue: they will take a RelitScene.
 */
#ifndef RELIT_H
#define RELIT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RELIT_API __attribute__((visibility("default")))
#define RELIT_ABI_VERSION 1

typedef enum RelitStatus {
    RELIT_OK = 0,
    RELIT_ERROR_IO = 1,               /* a file could not be opened, read or written */
    RELIT_ERROR_FORMAT = 2,           /* a file's content is wrong */
    RELIT_ERROR_INVALID_ARGUMENT = 3, /* a caller passed a bad value */
    RELIT_ERROR_INTERNAL = 4          /* a bug or an unexpected library failure */
} RelitStatus;

typedef struct RelitScene RelitScene;
typedef struct RelitCache RelitCache;

RELIT_API uint32_t relit_abi_version(void);

/* The message of the last failure on this thread ("" if none). Valid until the next call
 * into relit on the same thread. */
RELIT_API const char* relit_last_error(void);

/* ---- scenes ---- */

/* spec: "demo" or a .gltf/.glb path. Files the scene names must lie in its own folder. */
RELIT_API RelitStatus relit_scene_load(const char* spec, RelitScene** out);
/* The same, with every file the scene names (and the scene file itself) resolved, symlinks
 * followed, inside allowed_dir (a service's root); NULL or "": the scene file's folder. A URI
 * that leads out is refused (RELIT_ERROR_IO) naming the URI, never anything about its target. */
RELIT_API RelitStatus relit_scene_load_within(const char* spec, const char* allowed_dir, RelitScene** out);
RELIT_API void relit_scene_free(RelitScene* scene);

typedef struct RelitSceneInfo {
    uint64_t triangles;
    uint32_t meshes;
    uint32_t materials;
    uint32_t cameras;
} RelitSceneInfo;
RELIT_API RelitStatus relit_scene_info(const RelitScene* scene, RelitSceneInfo* out);
/* Name of camera i (NULL if out of range). */
RELIT_API const char* relit_scene_camera_name(const RelitScene* scene, uint32_t i);

/* The lights the scene file carries (glTF KHR_lights_punctual; engine/include/relit/scene.hpp,
 * SceneLight), in the file's units. */
typedef struct RelitSceneLight {
    int32_t kind;          /* 0 point, 1 spot, 2 directional */
    const char* name;      /* owned by the scene */
    float color[3];
    float intensity;       /* point, spot: candela; directional: lux */
    float range;           /* 0: none given */
    float inner_cone;      /* spot: radians from the axis */
    float outer_cone;
    float position[3];
    float direction[3];    /* unit */
    float up[3];           /* unit */
} RelitSceneLight;
RELIT_API uint32_t relit_scene_light_count(const RelitScene* scene);
/* Light i; an error (InvalidArgument) if out of range. */
RELIT_API RelitStatus relit_scene_light(const RelitScene* scene, uint32_t i, RelitSceneLight* out);

/* ---- baking ---- */

/* Called with (user, rows done, rows total) from a baker thread, never concurrently. */
typedef void (*RelitProgressFn)(void* user, uint64_t done, uint64_t total);

typedef struct RelitBakeOptions {
    uint32_t width;
    uint32_t height;
    const char* camera;   /* NULL or "": the scene's first camera */
    uint32_t spp;         /* samples per pixel, >= 1 */
    uint32_t ao_samples;  /* ambient-occlusion rays per pixel, 0 = none (ao = 1) */
    float ao_distance;    /* world units; <= 0: 10% of the scene's bounding-box diagonal */
    RelitProgressFn progress; /* may be NULL */
    void* progress_user;
    uint32_t max_fragments; /* most fragments a pixel keeps, 1 .. 64 (default 8) */
    uint32_t flat;          /* nonzero: a version-1 (flat) cache, samples averaged */
    uint32_t keep_samples;  /* nonzero: every sample its own fragment (needs max_fragments >= spp) */
} RelitBakeOptions;

typedef struct RelitBakeStats {
    double bvh_seconds;
    double trace_seconds;
    double total_seconds;
    uint64_t primary_rays;
    uint64_t ao_rays;
    uint64_t triangles;
    uint64_t fragments;      /* in all; 0 for a flat cache */
    uint32_t most_fragments; /* in one pixel */
    uint32_t reserved;
} RelitBakeStats;

/* Fills options with the defaults (720x301, first camera, 1 spp, 16 AO rays, 8 fragments). */
RELIT_API void relit_bake_options_default(RelitBakeOptions* options);
/* stats may be NULL. */
RELIT_API RelitStatus relit_bake(const RelitScene* scene, const RelitBakeOptions* options, RelitCache** out,
                                 RelitBakeStats* stats);

/* ---- caches ---- */

/* What relit_cache_read would take, from the file's header alone: sizes are checked (limits in
 * engine/include/relit/exr_probe.hpp) and nothing is allocated per pixel, so a caller with a
 * memory budget can refuse before reading. */
typedef struct RelitCacheProbe {
    uint32_t width;      /* the cache's size (the display window) */
    uint32_t height;
    uint32_t channels;   /* in the file */
    uint32_t deep;       /* nonzero: a deep image (cache version 2, fragments) */
    uint64_t file_bytes;
    uint64_t read_bytes; /* host memory relit_cache_read holds at its peak (an estimate) */
    char compression[16]; /* "zip", "piz", "none", ... NUL-terminated */
    uint64_t fragments;   /* a deep file's fragments in all (its sample-count table, read) */
    uint32_t version;     /* the relit.cache attribute; 0: none (a rendered frame, a foreign cache) */
} RelitCacheProbe;
RELIT_API RelitStatus relit_cache_probe(const char* path, RelitCacheProbe* out);

/* mapping: NULL for a relit cache, else a preset name ("generic", "cycles") or a .map file. */
RELIT_API RelitStatus relit_cache_read(const char* path, const char* mapping, RelitCache** out);
/* Atomic: written to a temporary file beside path, then renamed. */
RELIT_API RelitStatus relit_cache_write(const RelitCache* cache, const char* path);
RELIT_API void relit_cache_free(RelitCache* cache);

RELIT_API uint32_t relit_cache_width(const RelitCache* cache);
RELIT_API uint32_t relit_cache_height(const RelitCache* cache);

/* The float channels of the v1 cache, in storage order (P.X ... Z); id is separate. */
RELIT_API uint32_t relit_cache_channel_count(void);
RELIT_API const char* relit_cache_channel_name(uint32_t i);

/* width*height floats of a channel, row 0 at the top; NULL (and an error) for an unknown name. */
RELIT_API const float* relit_cache_plane(const RelitCache* cache, const char* channel);
/* width*height object ids, 0 = no object. */
RELIT_API const uint32_t* relit_cache_ids(const RelitCache* cache);

/* The surfaces the light kernels shade, "slots" (engine/include/relit/cache.hpp, Slots): slot
 * i < width*height is pixel i's front fragment (a flat cache: its one surface), the rest are the
 * pixels' further fragments, pixel by pixel, front to back. In slot planes, A is the slot's
 * weight in its pixel (alpha times the transmittance in front); for a flat cache the slot planes
 * are the planes. */
RELIT_API uint64_t relit_cache_slot_count(const RelitCache* cache);
/* slot_count floats of a channel; NULL (and an error) for an unknown name. */
RELIT_API const float* relit_cache_slot_plane(const RelitCache* cache, const char* channel);
RELIT_API const uint32_t* relit_cache_slot_ids(const RelitCache* cache);
/* slot_count links: each slot's next slot in the same pixel, 0 for none; NULL when every pixel
 * has one slot. */
RELIT_API const uint32_t* relit_cache_slot_next(const RelitCache* cache);

typedef struct RelitCacheHeader {
    int32_t version;
    int32_t has_camera;
    /* Column-vector matrices in column-major order (= OpenEXR's row-vector storage). */
    float world_to_camera[16];
    float world_to_ndc[16];
    float camera_position[3];
} RelitCacheHeader;
RELIT_API RelitStatus relit_cache_header(const RelitCache* cache, RelitCacheHeader* out);

/* The report `relit info` prints; owned by the cache handle. */
RELIT_API const char* relit_cache_describe(RelitCache* cache, const char* path);

/* The objects' names (attribute relit.objects): how many, and the name of object `id` (1-based,
 * as in the id channel); NULL when the cache names no object of that id. Owned by the cache. */
RELIT_API uint32_t relit_cache_object_count(const RelitCache* cache);
RELIT_API const char* relit_cache_object_name(const RelitCache* cache, uint32_t id);

/* What the cache was baked from ("demo" or a scene path; "" if unknown). */
RELIT_API const char* relit_cache_scene(const RelitCache* cache);

/* The name of the scene camera the cache was baked from ("" if unknown). */
RELIT_API const char* relit_cache_camera(const RelitCache* cache);

/* ---- shadows ---- */

typedef struct RelitShadowTracer RelitShadowTracer;

/* Builds the shadow BVH from a scene (the tracer keeps its own copy of the geometry). */
RELIT_API RelitStatus relit_shadow_tracer_new(const RelitScene* scene, RelitShadowTracer** out);
RELIT_API void relit_shadow_tracer_free(RelitShadowTracer* tracer);

typedef enum RelitShadowKind {
    RELIT_SHADOW_POINT = 0,   /* position; soft with radius > 0 */
    RELIT_SHADOW_DISTANT = 1, /* direction (the way light travels); soft with angle > 0 */
    RELIT_SHADOW_RECT = 2     /* position (centre), axis_x, axis_y (unit), size */
} RelitShadowKind;

typedef struct RelitShadowLight {
    int32_t kind;
    float position[3];
    float direction[3];
    float radius;
    float angle;
    float axis_x[3];
    float axis_y[3];
    float size[2];
    const uint32_t* non_casters; /* object ids that cast no shadow for this light */
    uint32_t non_caster_count;
} RelitShadowLight;

/* Adds samples first_sample .. first_sample + count - 1 to `visible` (relit_cache_slot_count
 * sums of visible samples, one per cache slot: per fragment, from its own P and N); the mask is
 * visible / samples so far. */
RELIT_API RelitStatus relit_shadow_accumulate(const RelitShadowTracer* tracer, const RelitCache* cache,
                                              const RelitShadowLight* light, uint32_t first_sample, uint32_t count,
                                              float* visible);

/* ---- scene content hashes ---- */

/* 16 hex digits identifying the scene's content (the glTF file and its external buffers, or the
 * demo's generated geometry); "" if unknown. Owned by the scene handle. */
RELIT_API const char* relit_scene_content_hash(const RelitScene* scene);
/* The content hash of the scene the cache was baked from (header relit.sceneHash); "" in caches
 * that predate it or come from other renderers. Owned by the cache handle. */
RELIT_API const char* relit_cache_scene_hash(const RelitCache* cache);

/* ---- shadow maps (the second shadow mode; engine/include/relit/shadow_map.hpp) ---- */

typedef enum RelitShadowMapKind {
    RELIT_SHADOW_MAP_SPOT = 0,    /* perspective: position, direction, up, tan_half */
    RELIT_SHADOW_MAP_DISTANT = 1, /* orthographic along direction over the cache's covered points */
    RELIT_SHADOW_MAP_OMNI = 2     /* a cube map around position */
} RelitShadowMapKind;

typedef struct RelitShadowMapLight {
    int32_t kind;
    float position[3];
    float direction[3];  /* the way light travels */
    float up[3];         /* spot: the map's +y, not parallel to direction */
    float tan_half[2];   /* spot: tangents of the half-angles along x and y (uberlight width+wedge, height+hedge) */
    uint32_t resolution; /* texels per side (per cube face), 1 .. 8192 */
    float bias;          /* world units along the light ray, >= 0 */
    float blur;          /* filter radius as a fraction of the map, 0 .. 0.5 (uberlight shadowblur) */
    uint32_t samples;    /* filter taps when blur > 0, 1 .. 1024 */
    const uint32_t* non_casters; /* object ids left out of the map */
    uint32_t non_caster_count;
} RelitShadowMapLight;

/* Fills light with the defaults: a spot at the origin looking down -y (up -z), tan_half 1,
 * 1024 texels, bias 0.001, blur 0, 32 samples, no non-casters. */
RELIT_API void relit_shadow_map_light_default(RelitShadowMapLight* light);

/* Renders the light's shadow map from the scene's geometry and writes relit_cache_slot_count
 * visibility values (one per slot; 1 = lit, 0 = shadowed, filtered in between; 1 where the
 * slot has no surface) to
 * mask_out. The scene builds its shadow-map BVH on the first call and keeps it (thread-safe),
 * so later calls only render the map and look it up. */
RELIT_API RelitStatus relit_shadow_map_mask(const RelitScene* scene, const RelitCache* cache,
                                            const RelitShadowMapLight* light, float* mask_out);

/* ---- images (frames, light groups, cookies, environments) ---- */

typedef struct RelitImageChannel {
    const char* name;   /* "R", "G", "B", "A" or "layer.R" */
    const float* data;  /* width*height values, row 0 at the top */
} RelitImageChannel;

/* ZIP-compressed scanline EXR, half (half_float != 0) or float, written atomically, with the
 * working space's chromaticities; with world_to_camera and world_to_ndc (16 floats each,
 * column-major, both or neither: NULL) a frame's worldToCamera and worldToNDC attributes. */
RELIT_API RelitStatus relit_image_write_exr(const char* path, uint32_t width, uint32_t height,
                                            const RelitImageChannel* channels, uint32_t count, int32_t half_float,
                                            const float* world_to_camera, const float* world_to_ndc);

typedef struct RelitBytes RelitBytes;
/* The same EXR, encoded into memory (the same optional camera); free with relit_bytes_free. */
RELIT_API RelitStatus relit_image_encode_exr(uint32_t width, uint32_t height, const RelitImageChannel* channels,
                                             uint32_t count, int32_t half_float, const float* world_to_camera,
                                             const float* world_to_ndc, RelitBytes** out);
RELIT_API const uint8_t* relit_bytes_data(const RelitBytes* bytes);
RELIT_API size_t relit_bytes_size(const RelitBytes* bytes);
RELIT_API void relit_bytes_free(RelitBytes* bytes);

typedef struct RelitImage RelitImage;
/* Reads R, G, B (or Y) of an EXR as interleaved RGB floats. */
RELIT_API RelitStatus relit_image_read_exr_rgb(const char* path, RelitImage** out);
RELIT_API void relit_image_free(RelitImage* image);
RELIT_API uint32_t relit_image_width(const RelitImage* image);
RELIT_API uint32_t relit_image_height(const RelitImage* image);
/* width*height*3 floats. */
RELIT_API const float* relit_image_rgb(const RelitImage* image);

typedef struct RelitExrParts RelitExrParts;
/* Every part of a flat EXR, every channel as float planes (for comparing images). */
RELIT_API RelitStatus relit_exr_parts_read(const char* path, RelitExrParts** out);
RELIT_API void relit_exr_parts_free(RelitExrParts* parts);
RELIT_API uint32_t relit_exr_parts_count(const RelitExrParts* parts);
/* Part `part`'s data window: origin (x, y) and size; 0 on a bad index. */
RELIT_API int32_t relit_exr_part_x(const RelitExrParts* parts, uint32_t part);
RELIT_API int32_t relit_exr_part_y(const RelitExrParts* parts, uint32_t part);
RELIT_API uint32_t relit_exr_part_width(const RelitExrParts* parts, uint32_t part);
RELIT_API uint32_t relit_exr_part_height(const RelitExrParts* parts, uint32_t part);
RELIT_API uint32_t relit_exr_part_channels(const RelitExrParts* parts, uint32_t part);
/* Channel `channel`'s name (NUL-terminated, owned by `parts`) and its width*height floats; NULL on a bad index. */
RELIT_API const char* relit_exr_part_channel_name(const RelitExrParts* parts, uint32_t part, uint32_t channel);
RELIT_API const float* relit_exr_part_channel_data(const RelitExrParts* parts, uint32_t part, uint32_t channel);

/* ---- GLSL compute shaders compiled at run time (engine/include/relit/glsl.hpp) ---- */

typedef struct RelitSpirv RelitSpirv;
/* An in-memory file `#include "name"` resolves to. */
typedef struct RelitGlslFile {
    const char* name;
    const char* text;
    size_t length;
} RelitGlslFile;
/* Compiles the compute shader `text` (`length` bytes; `name` names it in messages) to validated
 * SPIR-V 1.5 for Vulkan 1.2, as the build compiles the built-in kernels. `includes`: the only
 * files it may #include. `loop_counter` (NULL: none): the name of a Private uint variable of the
 * shader in which every loop counts its iterations, leaving once the count reaches `loop_limit`
 * (glsl.hpp GlslOptions). A shader glslang or the validator refuses: RELIT_ERROR_FORMAT, and
 * relit_last_error() gives one "NAME:LINE: message" line per problem. */
RELIT_API RelitStatus relit_glsl_compile(const char* name, const char* text, size_t length, const RelitGlslFile* includes,
                                         size_t include_count, const char* loop_counter, uint32_t loop_limit, RelitSpirv** out);
RELIT_API const uint32_t* relit_spirv_words(const RelitSpirv* spirv);
RELIT_API size_t relit_spirv_word_count(const RelitSpirv* spirv);
RELIT_API void relit_spirv_free(RelitSpirv* spirv);

#ifdef __cplusplus
}
#endif

#endif /* RELIT_H */
