// The C ABI: every entry point catches everything and reports through relit_last_error().
#include "relit/relit.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>
#include <new>
#include <string>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "relit/glsl.hpp"
#include "relit/image_io.hpp"
#include "relit/embree_scene.hpp"
#include "relit/shadow_map.hpp"
#include "relit/shadows.hpp"
#include "relit/scene.hpp"
#include "ray_util.hpp"

// The BVH shadow maps are rendered from, built from a scene on first use.
struct RelitShadowMapGeometry {
    relit::EmbreeDevice device;
    relit::EmbreeScene scene;
    relit::AlphaSet alpha;
    explicit RelitShadowMapGeometry(const relit::Scene& s) : device(), scene(device, s), alpha(s) {}
};

struct RelitScene {
    relit::Scene scene;
    // Built by the first relit_shadow_map_mask and kept: a BVH costs far more than a map.
    mutable std::mutex shadow_map_mutex;
    mutable std::unique_ptr<RelitShadowMapGeometry> shadow_map_geometry;

    const RelitShadowMapGeometry& shadow_map_geometry_built() const {
        std::lock_guard<std::mutex> lock(shadow_map_mutex);
        if (!shadow_map_geometry) {
            scene.validate(scene.source);
            shadow_map_geometry = std::make_unique<RelitShadowMapGeometry>(scene);
        }
        return *shadow_map_geometry;
    }
};

struct RelitShadowTracer {
    relit::ShadowTracer tracer;
};

struct RelitImage {
    relit::RgbImage image;
};

struct RelitExrParts {
    std::vector<relit::ExrPart> parts;
};

struct RelitBytes {
    std::vector<char> bytes;
};

struct RelitSpirv {
    std::vector<uint32_t> words;
};

struct RelitCache {
    relit::Cache cache;
    std::string description;
    // A fragment cache's slots (relit::slots_of), built when it is read or baked; empty for a
    // flat cache, whose slots are its planes.
    relit::Slots slots;

    RelitCache(relit::Cache c) : cache(std::move(c)) {
        if (cache.has_fragments()) slots = relit::slots_of(cache);
    }
    size_t slot_count() const { return cache.has_fragments() ? slots.count() : cache.pixel_count(); }
    const std::vector<float>& slot_plane(const std::string& name) const {
        if (!cache.has_fragments()) return cache.plane(name);
        const int i = relit::cache_channel_index(name);
        if (i < 0) return cache.plane(name);  // refuses the unknown name
        return slots.planes[size_t(i)];
    }
    // The points shadow passes shade: every slot (A its weight; weight 0 gets mask 1).
    relit::ShadowPoints shadow_points() const {
        return {{slot_plane("P.X").data(), slot_plane("P.Y").data(), slot_plane("P.Z").data()},
                {slot_plane("N.X").data(), slot_plane("N.Y").data(), slot_plane("N.Z").data()},
                slot_plane("A").data(),
                slot_count()};
    }
};

namespace {

thread_local std::string g_last_error;

template <typename F>
RelitStatus guarded(F&& body) {
    try {
        g_last_error.clear();
        body();
        return RELIT_OK;
    } catch (const relit::Error& e) {
        g_last_error = e.what();
        return RelitStatus(int(e.kind()));
    } catch (const std::bad_alloc&) {
        g_last_error = "out of memory";
        return RELIT_ERROR_INTERNAL;
    } catch (const std::exception& e) {
        g_last_error = std::string("internal error: ") + e.what();
        return RELIT_ERROR_INTERNAL;
    } catch (...) {
        g_last_error = "internal error: unknown exception";
        return RELIT_ERROR_INTERNAL;
    }
}

void require(const void* p, const char* what) {
    if (!p) throw relit::fail(relit::ErrorKind::InvalidArgument, what, " is NULL");
}

// The C channel list as the engine's (names checked here; write_exr/encode_exr check the data).
std::vector<relit::ImageChannel> image_channels(const RelitImageChannel* channels, uint32_t count) {
    require(channels, "channels");
    std::vector<relit::ImageChannel> cs;
    for (uint32_t i = 0; i < count; ++i) {
        require(channels[i].name, "channel name");
        cs.push_back({channels[i].name, channels[i].data});
    }
    return cs;
}

// An image side as the engine's int, clamped so huge values are refused as too large, not wrapped.
int image_side(uint32_t v) { return int(std::min<uint32_t>(v, 1u << 30)); }

}  // namespace

extern "C" {

uint32_t relit_abi_version(void) { return RELIT_ABI_VERSION; }

const char* relit_last_error(void) { return g_last_error.c_str(); }

RelitStatus relit_scene_load(const char* spec, RelitScene** out) {
    return guarded([&] {
        require(spec, "scene spec");
        require(out, "output pointer");
        *out = nullptr;
        auto* s = new RelitScene{relit::load_scene(spec)};
        *out = s;
    });
}

RelitStatus relit_scene_load_within(const char* spec, const char* allowed_dir, RelitScene** out) {
    return guarded([&] {
        require(spec, "scene spec");
        require(out, "output pointer");
        *out = nullptr;
        auto* s = new RelitScene{relit::load_scene(spec, allowed_dir ? allowed_dir : "")};
        *out = s;
    });
}

void relit_scene_free(RelitScene* scene) { delete scene; }

RelitStatus relit_scene_info(const RelitScene* scene, RelitSceneInfo* out) {
    return guarded([&] {
        require(scene, "scene");
        require(out, "output pointer");
        out->triangles = scene->scene.triangle_count();
        out->meshes = uint32_t(scene->scene.meshes.size());
        out->materials = uint32_t(scene->scene.materials.size());
        out->cameras = uint32_t(scene->scene.cameras.size());
    });
}

const char* relit_scene_camera_name(const RelitScene* scene, uint32_t i) {
    if (!scene || i >= scene->scene.cameras.size()) return nullptr;
    return scene->scene.cameras[i].name.c_str();
}

uint32_t relit_scene_light_count(const RelitScene* scene) {
    return scene ? uint32_t(std::min<size_t>(scene->scene.lights.size(), UINT32_MAX)) : 0;
}

RelitStatus relit_scene_light(const RelitScene* scene, uint32_t i, RelitSceneLight* out) {
    return guarded([&] {
        require(scene, "scene");
        require(out, "output pointer");
        if (i >= scene->scene.lights.size())
            throw relit::fail(relit::ErrorKind::InvalidArgument, "scene light ", i, " is out of range (",
                              scene->scene.lights.size(), " lights)");
        const relit::SceneLight& l = scene->scene.lights[i];
        out->kind = int32_t(l.kind);
        out->name = l.name.c_str();
        out->intensity = l.intensity;
        out->range = l.range;
        out->inner_cone = l.inner_cone;
        out->outer_cone = l.outer_cone;
        for (int k = 0; k < 3; ++k) {
            out->color[k] = l.color[k];
            out->position[k] = l.position[k];
            out->direction[k] = l.direction[k];
            out->up[k] = l.up[k];
        }
    });
}

void relit_bake_options_default(RelitBakeOptions* o) {
    if (!o) return;
    const relit::BakeOptions d;
    *o = RelitBakeOptions{};
    o->width = uint32_t(d.width);
    o->height = uint32_t(d.height);
    o->spp = uint32_t(d.spp);
    o->ao_samples = uint32_t(d.ao_samples);
    o->ao_distance = d.ao_distance;
    o->max_fragments = uint32_t(d.max_fragments);
    o->flat = d.flat ? 1u : 0u;
    o->keep_samples = d.keep_samples ? 1u : 0u;
}

RelitStatus relit_bake(const RelitScene* scene, const RelitBakeOptions* options, RelitCache** out,
                       RelitBakeStats* stats) {
    return guarded([&] {
        require(scene, "scene");
        require(options, "bake options");
        require(out, "output pointer");
        *out = nullptr;
        relit::BakeOptions o;
        o.width = int(std::min<uint32_t>(options->width, 1u << 30));
        o.height = int(std::min<uint32_t>(options->height, 1u << 30));
        o.camera = options->camera ? options->camera : "";
        o.spp = int(std::min<uint32_t>(options->spp, 1u << 30));
        o.ao_samples = int(std::min<uint32_t>(options->ao_samples, 1u << 30));
        o.ao_distance = options->ao_distance;
        o.max_fragments = int(std::min<uint32_t>(options->max_fragments, 1u << 30));
        o.flat = options->flat != 0;
        o.keep_samples = options->keep_samples != 0;
        if (options->progress) {
            auto fn = options->progress;
            void* user = options->progress_user;
            o.progress = [fn, user](uint64_t done, uint64_t total) { fn(user, done, total); };
        }
        relit::BakeStats s;
        auto* c = new RelitCache(relit::bake(scene->scene, o, &s));
        *out = c;
        if (stats) {
            stats->bvh_seconds = s.bvh_seconds;
            stats->trace_seconds = s.trace_seconds;
            stats->total_seconds = s.total_seconds;
            stats->primary_rays = s.primary_rays;
            stats->ao_rays = s.ao_rays;
            stats->triangles = s.triangles;
            stats->fragments = s.fragments;
            stats->most_fragments = s.most_fragments;
        }
    });
}

RelitStatus relit_cache_probe(const char* path, RelitCacheProbe* out) {
    return guarded([&] {
        require(path, "cache path");
        require(out, "output pointer");
        const relit::CacheProbe p = relit::probe_cache(path);
        *out = RelitCacheProbe{};
        out->width = uint32_t(p.width);
        out->height = uint32_t(p.height);
        out->channels = uint32_t(p.channels);
        out->file_bytes = p.file_bytes;
        out->read_bytes = p.read_bytes;
        out->deep = p.deep ? 1u : 0u;
        out->fragments = p.fragments;
        out->version = uint32_t(std::max(0, p.version));
        std::snprintf(out->compression, sizeof out->compression, "%s", p.compression.c_str());
    });
}

RelitStatus relit_cache_read(const char* path, const char* mapping, RelitCache** out) {
    return guarded([&] {
        require(path, "cache path");
        require(out, "output pointer");
        *out = nullptr;
        if (mapping) {
            const relit::ChannelMapping m = relit::load_channel_mapping(mapping);
            *out = new RelitCache(relit::read_cache(path, &m));
        } else {
            *out = new RelitCache(relit::read_cache(path, nullptr));
        }
    });
}

RelitStatus relit_cache_write(const RelitCache* cache, const char* path) {
    return guarded([&] {
        require(cache, "cache");
        require(path, "cache path");
        relit::write_cache(cache->cache, path);
    });
}

void relit_cache_free(RelitCache* cache) { delete cache; }

uint32_t relit_cache_width(const RelitCache* cache) { return cache ? uint32_t(cache->cache.width) : 0; }
uint32_t relit_cache_height(const RelitCache* cache) { return cache ? uint32_t(cache->cache.height) : 0; }

uint32_t relit_cache_channel_count(void) { return uint32_t(relit::cache_channels().size()); }

const char* relit_cache_channel_name(uint32_t i) {
    const auto& t = relit::cache_channels();
    return i < t.size() ? t[i].name : nullptr;
}

const float* relit_cache_plane(const RelitCache* cache, const char* channel) {
    const float* result = nullptr;
    guarded([&] {
        require(cache, "cache");
        require(channel, "channel name");
        result = cache->cache.plane(channel).data();
    });
    return result;
}

uint32_t relit_cache_object_count(const RelitCache* cache) {
    return cache ? uint32_t(std::min<size_t>(cache->cache.header.objects.size(), UINT32_MAX)) : 0;
}

const char* relit_cache_object_name(const RelitCache* cache, uint32_t id) {
    if (!cache || id == 0 || id > cache->cache.header.objects.size()) return nullptr;
    return cache->cache.header.objects[id - 1].c_str();
}

uint64_t relit_cache_slot_count(const RelitCache* cache) { return cache ? cache->slot_count() : 0; }

const float* relit_cache_slot_plane(const RelitCache* cache, const char* channel) {
    const float* result = nullptr;
    guarded([&] {
        require(cache, "cache");
        require(channel, "channel name");
        result = cache->slot_plane(channel).data();
    });
    return result;
}

const uint32_t* relit_cache_slot_ids(const RelitCache* cache) {
    if (!cache) return nullptr;
    return cache->cache.has_fragments() ? cache->slots.ids.data() : cache->cache.ids.data();
}

const uint32_t* relit_cache_slot_next(const RelitCache* cache) {
    if (!cache || cache->slots.next.empty()) return nullptr;
    return cache->slots.next.data();
}

const uint32_t* relit_cache_ids(const RelitCache* cache) { return cache ? cache->cache.ids.data() : nullptr; }

RelitStatus relit_cache_header(const RelitCache* cache, RelitCacheHeader* out) {
    return guarded([&] {
        require(cache, "cache");
        require(out, "output pointer");
        const relit::CacheHeader& h = cache->cache.header;
        out->version = h.version;
        out->has_camera = h.has_camera ? 1 : 0;
        std::memcpy(out->world_to_camera, &h.world_to_camera[0][0], sizeof out->world_to_camera);
        std::memcpy(out->world_to_ndc, &h.world_to_ndc[0][0], sizeof out->world_to_ndc);
        out->camera_position[0] = h.camera_position.x;
        out->camera_position[1] = h.camera_position.y;
        out->camera_position[2] = h.camera_position.z;
    });
}

const char* relit_cache_describe(RelitCache* cache, const char* path) {
    if (!cache) return "";
    guarded([&] { cache->description = relit::describe_cache(cache->cache, path ? path : "cache"); });
    return cache->description.c_str();
}

const char* relit_cache_scene(const RelitCache* cache) { return cache ? cache->cache.header.scene.c_str() : ""; }

const char* relit_cache_camera(const RelitCache* cache) { return cache ? cache->cache.header.camera.c_str() : ""; }

RelitStatus relit_shadow_tracer_new(const RelitScene* scene, RelitShadowTracer** out) {
    return guarded([&] {
        require(scene, "scene");
        require(out, "output pointer");
        *out = nullptr;
        *out = new RelitShadowTracer{relit::ShadowTracer(scene->scene)};
    });
}

void relit_shadow_tracer_free(RelitShadowTracer* tracer) { delete tracer; }

RelitStatus relit_shadow_accumulate(const RelitShadowTracer* tracer, const RelitCache* cache, const RelitShadowLight* l,
                                    uint32_t first_sample, uint32_t count, float* visible) {
    return guarded([&] {
        require(tracer, "shadow tracer");
        require(cache, "cache");
        require(l, "shadow light");
        require(visible, "visible sums");
        if (l->non_caster_count) require(l->non_casters, "non-caster ids");
        relit::ShadowLight light;
        if (l->kind < 0 || l->kind > 2)
            throw relit::fail(relit::ErrorKind::InvalidArgument, "shadow light kind ", l->kind, " is not 0, 1 or 2");
        light.kind = relit::ShadowLight::Kind(l->kind);
        light.position = {l->position[0], l->position[1], l->position[2]};
        light.direction = {l->direction[0], l->direction[1], l->direction[2]};
        light.radius = l->radius;
        light.angle = l->angle;
        light.axis_x = {l->axis_x[0], l->axis_x[1], l->axis_x[2]};
        light.axis_y = {l->axis_y[0], l->axis_y[1], l->axis_y[2]};
        light.size = {l->size[0], l->size[1]};
        light.non_casters.assign(l->non_casters, l->non_casters + l->non_caster_count);
        const relit::ShadowPoints pts = cache->shadow_points();
        std::vector<float> v(visible, visible + pts.count);
        tracer->tracer.accumulate(pts, light, first_sample, count, v);
        std::copy(v.begin(), v.end(), visible);
    });
}

const char* relit_scene_content_hash(const RelitScene* scene) {
    return scene ? scene->scene.content_hash.c_str() : "";
}

const char* relit_cache_scene_hash(const RelitCache* cache) {
    return cache ? cache->cache.header.scene_hash.c_str() : "";
}

void relit_shadow_map_light_default(RelitShadowMapLight* l) {
    if (!l) return;
    const relit::ShadowMapLight d;
    *l = RelitShadowMapLight{};
    l->kind = RELIT_SHADOW_MAP_SPOT;
    for (int k = 0; k < 3; ++k) {
        l->position[k] = d.position[k];
        l->direction[k] = d.direction[k];
        l->up[k] = d.up[k];
    }
    l->tan_half[0] = d.tan_half.x;
    l->tan_half[1] = d.tan_half.y;
    l->resolution = uint32_t(d.resolution);
    l->bias = d.bias;
    l->blur = d.blur;
    l->samples = uint32_t(d.samples);
}

RelitStatus relit_shadow_map_mask(const RelitScene* scene, const RelitCache* cache, const RelitShadowMapLight* l,
                                  float* mask_out) {
    return guarded([&] {
        require(scene, "scene");
        require(cache, "cache");
        require(l, "shadow map light");
        require(mask_out, "mask");
        if (l->non_caster_count) require(l->non_casters, "non-caster ids");
        if (l->kind < 0 || l->kind > 2)
            throw relit::fail(relit::ErrorKind::InvalidArgument, "shadow map kind ", l->kind, " is not 0, 1 or 2");
        relit::ShadowMapLight light;
        light.kind = relit::ShadowMapLight::Kind(l->kind);
        light.position = {l->position[0], l->position[1], l->position[2]};
        light.direction = {l->direction[0], l->direction[1], l->direction[2]};
        light.up = {l->up[0], l->up[1], l->up[2]};
        light.tan_half = {l->tan_half[0], l->tan_half[1]};
        // Out-of-range values stay out of range (validate() names them) instead of wrapping.
        light.resolution = int(std::min<uint32_t>(l->resolution, 1u << 30));
        light.bias = l->bias;
        light.blur = l->blur;
        light.samples = int(std::min<uint32_t>(l->samples, 1u << 30));
        light.non_casters.assign(l->non_casters, l->non_casters + l->non_caster_count);
        light.validate();  // before building any BVH
        const relit::ShadowPoints pts = cache->shadow_points();
        const RelitShadowMapGeometry& g = scene->shadow_map_geometry_built();
        const relit::ShadowMap map = relit::ShadowMap::render(g.scene, light, relit::bounds_of(pts), &g.alpha);
        std::vector<float> mask(pts.count);
        map.lookup(pts, mask);
        std::copy(mask.begin(), mask.end(), mask_out);
    });
}

// A frame's camera from the C ABI's two optional matrices (both or neither).
std::optional<relit::ExrCamera> exr_camera(const float* world_to_camera, const float* world_to_ndc) {
    if (!world_to_camera != !world_to_ndc)
        throw relit::fail(relit::ErrorKind::InvalidArgument, "a frame's camera needs both matrices");
    if (!world_to_camera) return std::nullopt;
    relit::ExrCamera camera{};
    std::copy(world_to_camera, world_to_camera + 16, camera.world_to_camera);
    std::copy(world_to_ndc, world_to_ndc + 16, camera.world_to_ndc);
    return camera;
}

RelitStatus relit_image_write_exr(const char* path, uint32_t width, uint32_t height, const RelitImageChannel* channels,
                                  uint32_t count, int32_t half_float, const float* world_to_camera,
                                  const float* world_to_ndc) {
    return guarded([&] {
        require(path, "image path");
        const auto camera = exr_camera(world_to_camera, world_to_ndc);
        relit::write_exr(path, image_side(width), image_side(height), image_channels(channels, count), half_float != 0,
                         camera ? &*camera : nullptr);
    });
}

RelitStatus relit_image_encode_exr(uint32_t width, uint32_t height, const RelitImageChannel* channels,
                                   uint32_t count, int32_t half_float, const float* world_to_camera,
                                   const float* world_to_ndc, RelitBytes** out) {
    return guarded([&] {
        require(out, "output pointer");
        *out = nullptr;
        const auto camera = exr_camera(world_to_camera, world_to_ndc);
        *out = new RelitBytes{relit::encode_exr(image_side(width), image_side(height), image_channels(channels, count),
                                                half_float != 0, camera ? &*camera : nullptr)};
    });
}

const uint8_t* relit_bytes_data(const RelitBytes* bytes) {
    return bytes ? reinterpret_cast<const uint8_t*>(bytes->bytes.data()) : nullptr;
}
size_t relit_bytes_size(const RelitBytes* bytes) { return bytes ? bytes->bytes.size() : 0; }
void relit_bytes_free(RelitBytes* bytes) { delete bytes; }

RelitStatus relit_image_read_exr_rgb(const char* path, RelitImage** out) {
    return guarded([&] {
        require(path, "image path");
        require(out, "output pointer");
        *out = nullptr;
        *out = new RelitImage{relit::read_exr_rgb(path)};
    });
}

void relit_image_free(RelitImage* image) { delete image; }
uint32_t relit_image_width(const RelitImage* image) { return image ? uint32_t(image->image.width) : 0; }
uint32_t relit_image_height(const RelitImage* image) { return image ? uint32_t(image->image.height) : 0; }
const float* relit_image_rgb(const RelitImage* image) { return image ? image->image.rgb.data() : nullptr; }

RelitStatus relit_exr_parts_read(const char* path, RelitExrParts** out) {
    return guarded([&] {
        require(path, "image path");
        require(out, "output pointer");
        *out = nullptr;
        *out = new RelitExrParts{relit::read_exr_parts(path)};
    });
}

void relit_exr_parts_free(RelitExrParts* parts) { delete parts; }
uint32_t relit_exr_parts_count(const RelitExrParts* parts) { return parts ? uint32_t(parts->parts.size()) : 0; }

static const relit::ExrPart* exr_part(const RelitExrParts* parts, uint32_t part) {
    return parts && part < parts->parts.size() ? &parts->parts[part] : nullptr;
}

int32_t relit_exr_part_x(const RelitExrParts* parts, uint32_t part) {
    const auto* p = exr_part(parts, part);
    return p ? p->x : 0;
}
int32_t relit_exr_part_y(const RelitExrParts* parts, uint32_t part) {
    const auto* p = exr_part(parts, part);
    return p ? p->y : 0;
}
uint32_t relit_exr_part_width(const RelitExrParts* parts, uint32_t part) {
    const auto* p = exr_part(parts, part);
    return p ? uint32_t(p->width) : 0;
}
uint32_t relit_exr_part_height(const RelitExrParts* parts, uint32_t part) {
    const auto* p = exr_part(parts, part);
    return p ? uint32_t(p->height) : 0;
}
uint32_t relit_exr_part_channels(const RelitExrParts* parts, uint32_t part) {
    const auto* p = exr_part(parts, part);
    return p ? uint32_t(p->names.size()) : 0;
}
const char* relit_exr_part_channel_name(const RelitExrParts* parts, uint32_t part, uint32_t channel) {
    const auto* p = exr_part(parts, part);
    return p && channel < p->names.size() ? p->names[channel].c_str() : nullptr;
}
const float* relit_exr_part_channel_data(const RelitExrParts* parts, uint32_t part, uint32_t channel) {
    const auto* p = exr_part(parts, part);
    return p && channel < p->names.size() ? p->planes.data() + size_t(channel) * size_t(p->width) * size_t(p->height)
                                          : nullptr;
}

RelitStatus relit_glsl_compile(const char* name, const char* text, size_t length, const RelitGlslFile* includes,
                               size_t include_count, const char* loop_counter, uint32_t loop_limit, RelitSpirv** out) {
    return guarded([&] {
        require(name, "name");
        require(text, "text");
        require(out, "out");
        if (include_count > 0) require(includes, "includes");
        relit::GlslOptions options;
        for (size_t i = 0; i < include_count; ++i) {
            require(includes[i].name, "include name");
            require(includes[i].text, "include text");
            options.includes[includes[i].name] = std::string(includes[i].text, includes[i].length);
        }
        if (loop_counter) {
            options.loop_counter = loop_counter;
            options.loop_limit = loop_limit;
        }
        auto spirv = std::make_unique<RelitSpirv>();
        spirv->words = relit::compile_glsl({name, std::string(text, length)}, options);
        *out = spirv.release();
    });
}
const uint32_t* relit_spirv_words(const RelitSpirv* spirv) { return spirv ? spirv->words.data() : nullptr; }
size_t relit_spirv_word_count(const RelitSpirv* spirv) { return spirv ? spirv->words.size() : 0; }
void relit_spirv_free(RelitSpirv* spirv) { delete spirv; }

}  // extern "C"
