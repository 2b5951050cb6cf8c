// Small helpers shared by the baker's ambient-occlusion rays, the shadow tracer and the shadow
// maps.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <embree3/rtcore.h>
#include <glm/glm.hpp>

#include "relit/material.hpp"
#include "relit/scene.hpp"

namespace relit {

// Orthonormal basis (t, b) around a unit normal n (Duff et al. 2017, "Building an Orthonormal
// Basis, Revisited"): branch-free and continuous except at n.z = -1's sign flip.
inline void basis_around(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float c = n.x * n.y * a;
    t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x);
    b = glm::vec3(c, sign + n.y * n.y * a, -n.y);
}

// A per-vertex attribute at a hit: the corners of triangle `tri` weighted by its barycentric
// coordinates (bw = 1 - u - v, bu = Embree's u, bv = its v), in that order.
template <typename T>
T interpolate(const std::vector<T>& v, const uint32_t* tri, float bw, float bu, float bv) {
    return bw * v[tri[0]] + bu * v[tri[1]] + bv * v[tri[2]];
}

// A ray for rtcIntersect1 from org along dir between tnear and tfar, nothing hit yet.
inline RTCRayHit intersection_ray(const glm::vec3& org, const glm::vec3& dir, float tnear, float tfar) {
    RTCRayHit rh{};
    rh.ray.org_x = org.x;
    rh.ray.org_y = org.y;
    rh.ray.org_z = org.z;
    rh.ray.dir_x = dir.x;
    rh.ray.dir_y = dir.y;
    rh.ray.dir_z = dir.z;
    rh.ray.tnear = tnear;
    rh.ray.tfar = tfar;
    rh.ray.mask = ~0u;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    return rh;
}

// An occlusion ray from org along dir (not necessarily unit) up to ray parameter tfar.
// After rtcOccluded*, tfar < 0 (Embree sets -inf) means something was hit.
inline RTCRay occlusion_ray(const glm::vec3& org, const glm::vec3& dir, float tfar) {
    RTCRay ray{};
    ray.org_x = org.x;
    ray.org_y = org.y;
    ray.org_z = org.z;
    ray.dir_x = dir.x;
    ray.dir_y = dir.y;
    ray.dir_z = dir.z;
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.mask = ~0u;
    return ray;
}

// A 32-bit integer hash (xor-shift / odd-multiply rounds): per-pixel rotations of sample and
// tap patterns, so neighbouring pixels use different positions and few samples give noise
// rather than banding.
inline uint32_t pixel_hash(uint32_t v) {
    v ^= v >> 16;
    v *= 0x7feb352dU;
    v ^= v >> 15;
    v *= 0x846ca68bU;
    v ^= v >> 16;
    return v;
}

// What a shadow ray's filter needs of a mesh that does not cover everything behind it
// (Material::alpha_at; docs/shadows.md, "Transparency").
struct AlphaGeometry {
    Material material;  // its alpha mode, opacity, cutoff and alpha pattern (no layers)
    std::vector<uint32_t> indices;
    std::vector<float> alphas;          // per vertex, or empty
    std::vector<glm::vec2> uvs, uvs1;   // kept where the material has an alpha pattern (a texture)

    float alpha(uint32_t prim, float u, float v) const {
        const uint32_t* t = &indices[3 * size_t(prim)];
        const float w = 1.0f - u - v;
        const float va = alphas.empty() ? 1.0f : interpolate(alphas, t, w, u, v);
        if (!material.alpha) return material.alpha_at(va);
        // The pattern at the hit, read at the texture's finest level (a shadow ray has no footprint).
        ShadingPoint sp;
        if (!uvs.empty()) sp.uv = interpolate(uvs, t, w, u, v);
        if (!uvs1.empty()) sp.uv1 = interpolate(uvs1, t, w, u, v);
        return material.coverage(sp, va);
    }
};

// The scene's meshes that do not cover everything behind them, and per mesh a pointer to its
// entry (null: opaque); `of` is empty when every mesh is opaque.
struct AlphaSet {
    std::vector<AlphaGeometry> geometry;
    std::vector<const AlphaGeometry*> of;

    explicit AlphaSet(const Scene& s) {
        for (const Mesh& m : s.meshes) {
            const Material& mat = s.materials[m.material];
            if (mat.opaque()) continue;
            Material rule = mat;
            rule.layers.clear();  // the filter needs the alpha rule only
            rule.normal = nullptr;
            rule.occlusion = nullptr;
            const bool pattern = bool(rule.alpha);
            geometry.push_back({std::move(rule), m.indices, m.alphas, pattern ? m.uvs : std::vector<glm::vec2>{},
                                pattern ? m.uvs1 : std::vector<glm::vec2>{}});
        }
        if (geometry.empty()) return;
        of.assign(s.meshes.size(), nullptr);
        size_t k = 0;
        for (size_t i = 0; i < s.meshes.size(); ++i)
            if (!s.materials[s.meshes[i].material].opaque()) of[i] = &geometry[k++];
    }
    AlphaSet(const AlphaSet&) = delete;  // `of` points into `geometry`
    AlphaSet& operator=(const AlphaSet&) = delete;
};

// An Embree context carrying the object ids (the cache's `id`: geometry id + 1) that do not
// cast for the light being traced, and the partly transparent meshes the filter attenuates by.
struct NonCasterContext {
    RTCIntersectContext base;  // first member: Embree passes a pointer to it
    const std::vector<uint32_t>* non_casters;
    // Per geometry (mesh index), its alpha geometry or null where opaque; null when all are.
    const std::vector<const AlphaGeometry*>* alpha = nullptr;
    // Per ray of the stream (RTCRay::id): the light let through so far, and the last primitive
    // that attenuated it (the filter may see one hit twice).
    float* through = nullptr;
    uint64_t* last = nullptr;
};

// What a filter function sees of hit i: nothing when it is on an object that casts no shadow
// for the light (the hit is to be ignored), else the hit's alpha geometry (null: opaque).
struct FilterHit {
    bool non_caster;
    const AlphaGeometry* alpha;
};
inline FilterHit filter_hit(const NonCasterContext* ctx, uint32_t geom) {
    if (ctx->non_casters && std::find(ctx->non_casters->begin(), ctx->non_casters->end(), geom + 1) != ctx->non_casters->end())
        return {true, nullptr};
    return {false, ctx->alpha && geom < ctx->alpha->size() ? (*ctx->alpha)[geom] : nullptr};
}

// Filter function: hits on non-casting objects are ignored (the scene is built with
// RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION, see embree_scene.cpp); a partly transparent surface
// multiplies what the ray carries by 1 - alpha and lets it go on (a mask's cut-out lets it
// through whole), so the ray counts as occluded only by an opaque surface or when next to
// nothing is left.
inline void skip_non_casters(const RTCFilterFunctionNArguments* args) {
    const auto* ctx = reinterpret_cast<const NonCasterContext*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const uint32_t geom = RTCHitN_geomID(args->hit, args->N, i);
        const FilterHit h = filter_hit(ctx, geom);
        if (h.non_caster) {
            args->valid[i] = 0;
            continue;
        }
        if (!h.alpha) continue;  // opaque: occluded
        const uint32_t prim = RTCHitN_primID(args->hit, args->N, i);
        const float a = h.alpha->alpha(prim, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i));
        if (a >= 1.0f) continue;
        if (a > 0.0f) {
            const unsigned ray = RTCRayN_id(args->ray, args->N, i);
            const uint64_t key = (uint64_t(geom) << 32) | prim;
            if (ctx->last[ray] != key) {
                ctx->last[ray] = key;
                ctx->through[ray] *= 1.0f - a;
            }
            if (ctx->through[ray] <= 1e-6f) continue;  // nothing left: occluded
        }
        args->valid[i] = 0;  // looked through
    }
}

// Filter function for depth maps (shadow maps): hits on non-casters are ignored, and so is a
// surface whose coverage at the hit is under one half (a mask's cut-out, a faint pane); a
// depth map holds one surface per texel, so partial transparency cannot be carried.
inline void skip_for_depth(const RTCFilterFunctionNArguments* args) {
    const auto* ctx = reinterpret_cast<const NonCasterContext*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const FilterHit h = filter_hit(ctx, RTCHitN_geomID(args->hit, args->N, i));
        if (h.non_caster ||
            (h.alpha && h.alpha->alpha(RTCHitN_primID(args->hit, args->N, i), RTCHitN_u(args->hit, args->N, i),
                                       RTCHitN_v(args->hit, args->N, i)) < 0.5f))
            args->valid[i] = 0;
    }
}

}  // namespace relit
