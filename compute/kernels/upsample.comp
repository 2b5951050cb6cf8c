#version 450
#extension GL_GOOGLE_include_directive : require
// The frame-budget preview's second half (docs/architecture.md, "Frame budget"): a moving light
// rendered at 1/f resolution by light.comp (REDUCED) is brought back to full resolution, added to
// the cold sum and encoded for display, like the fused light kernel's frame.
//
// The low-resolution planes hold the light's irradiance with unit materials (diffuse and
// specular, per unit of coverage), so textures come back sharp: each full-resolution pixel
// multiplies the interpolated irradiance by its own materials (the coverage-weighted sum of
// Kd, and of Ks or for a dome Kr, over its slots). The interpolation is a joint bilateral
// upsampling (Kopf et al. 2007) guided by the cache: of the four nearest samples, each weighs
// its bilinear weight times whether it lies on the same object (id), how close its normal is and
// how close its depth is, so light does not bleed across silhouettes or creases. A pixel none of
// whose four samples is on its surface (an object thinner than f pixels) gets no light from this
// light in the preview: a search further out cost 2.5x the whole pass on lavapipe, which runs
// such a branch for every pixel of a SIMD group when one needs it. The samples' guides come
// from light.comp too (planes 7-11: normal, depth, id), so the samples are read from one small
// buffer.
//
// Same layout as light.comp: planar, row 0 at the top, the cache's planes with stride `slots`.

#include "display_common.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

// light.comp REDUCED output: diffuse RGB, specular RGB, coverage, the sample's normal, depth and
// object id (as a float: exact below 2^24); lw * lh values a plane.
layout(std430, set = 0, binding = 0) readonly buffer Low { float low[]; };
layout(std430, set = 0, binding = 1) readonly buffer CacheN { float cache_n[]; };
layout(std430, set = 0, binding = 2) readonly buffer CacheKd { float cache_kd[]; };
layout(std430, set = 0, binding = 3) readonly buffer CacheKs { float cache_ks[]; };
layout(std430, set = 0, binding = 4) readonly buffer CacheKr { float cache_kr[]; };
// rough plane, ao plane, A plane, Z plane
layout(std430, set = 0, binding = 5) readonly buffer CacheMisc { float cache_misc[]; };
layout(std430, set = 0, binding = 6) readonly buffer CacheIds { uint cache_ids[]; };
layout(std430, set = 0, binding = 7) readonly buffer SlotNext { uint slot_next[]; };
layout(std430, set = 0, binding = 8) readonly buffer Cold { float cold[]; };
layout(std430, set = 0, binding = 9) writeonly buffer Frame { float frame[]; };
layout(std430, set = 0, binding = 10) writeonly buffer Out { uint outp[]; };

layout(push_constant) uniform Push {
    uint width;    // full resolution
    uint height;
    uint slots;    // the cache planes' stride
    uint factor;   // f: the low grid is ceil(width / f) x ceil(height / f)
    uint flags;
    float scale;   // display: 2^exposure
} pc;

const uint FLAG_FRAGMENTS = 1u;  // binding 7 holds `slots` slot links
const uint FLAG_SRGB = 2u;
const uint FLAG_HALF = 4u;
const uint FLAG_STRAIGHT = 8u;
const uint FLAG_SPECULAR_KR = 16u;  // the light's specular is a reflection (dome): weighs Kr

#include "display_store.glsl"

vec3 plane3(uint i, uint n, uint which) {
    if (which == 1u) {
        return vec3(cache_n[i], cache_n[n + i], cache_n[2u * n + i]);
    } else if (which == 2u) {
        return vec3(cache_kd[i], cache_kd[n + i], cache_kd[2u * n + i]);
    } else if (which == 3u) {
        return vec3(cache_ks[i], cache_ks[n + i], cache_ks[2u * n + i]);
    }
    return vec3(cache_kr[i], cache_kr[n + i], cache_kr[2u * n + i]);
}

// A pixel's or a sample's guide: normal, depth, object.
struct Guide {
    vec3 n;
    float z;
    uint id;
};

// Full-resolution pixel i's guide (its front slot).
Guide pixel_guide(uint i) {
    Guide g;
    g.n = plane3(i, pc.slots, 1u);
    g.z = cache_misc[3u * pc.slots + i];
    g.id = cache_ids[i];
    return g;
}

// How much sample guide `q` stands for pixel guide `p` (whose `inv_dz` is 1 / (1% of its
// depth)): 0 on another object; the normals' cosine to the 8th power (a 30-degree crease weighs
// 0.3, 60 degrees 0.004); depth within 1% of the pixel's weighs 0.5 or more, 10% about 0.01.
// Branch-free: lavapipe runs both sides of a branch anyway.
float similarity(Guide p, float inv_dz, Guide q) {
    float c = max(dot(p.n, q.n), 0.0);
    float c2 = c * c;
    float c4 = c2 * c2;
    float dz = abs(p.z - q.z) * inv_dz;
    return (p.id == q.id ? 1.0 : 0.0) * c4 * c4 / (1.0 + dz * dz);
}

// The low grid: lw x lh samples, L = lw * lh values a plane.
uint lw;
uint lh;
uint L;

// Sample o's guide, from the planes light.comp wrote beside its irradiance.
Guide sample_guide(uint o) {
    Guide g;
    g.n = vec3(low[7u * L + o], low[8u * L + o], low[9u * L + o]);
    g.z = low[10u * L + o];
    g.id = uint(low[11u * L + o]);
    return g;
}

// Adds sample (qx, qy), weighed by `w` and its similarity to `p`, to the sums.
void gather(int qx, int qy, float w, Guide p, float inv_dz, inout vec3 dsum, inout vec3 ssum, inout float wsum) {
    uint o = uint(clamp(qy, 0, int(lh) - 1)) * lw + uint(clamp(qx, 0, int(lw) - 1));
    // No surface there (coverage 0): no irradiance to take.
    float ws = (low[6u * L + o] == 0.0 ? 0.0 : w) * similarity(p, inv_dz, sample_guide(o));
    dsum += ws * vec3(low[o], low[L + o], low[2u * L + o]);
    ssum += ws * vec3(low[3u * L + o], low[4u * L + o], low[5u * L + o]);
    wsum += ws;
}

void main() {
    uvec2 g = gl_GlobalInvocationID.xy;
    if (g.x >= pc.width || g.y >= pc.height) {
        return;
    }
    uint W = pc.width;
    uint H = pc.height;
    uint n = W * H;
    uint stride = pc.slots;
    uint i = g.y * W + g.x;
    uint f = pc.factor;
    lw = (W + f - 1u) / f;
    lh = (H + f - 1u) / f;
    L = lw * lh;

    // The pixel's materials, weighted by its slots' coverage (as the light kernel adds them).
    float a = cache_misc[2u * stride + i];
    bool kr = (pc.flags & FLAG_SPECULAR_KR) != 0u;
    vec3 md = a * plane3(i, stride, 2u);
    vec3 ms = a * plane3(i, stride, kr ? 4u : 3u);
    if ((pc.flags & FLAG_FRAGMENTS) != 0u) {
        for (uint s = slot_next[i]; s != 0u; s = slot_next[s]) {
            float w = cache_misc[2u * stride + s];
            a += w;
            md += w * plane3(s, stride, 2u);
            ms += w * plane3(s, stride, kr ? 4u : 3u);
        }
    }

    vec3 c = vec3(0.0);
    if (a != 0.0) {
        Guide p = pixel_guide(i);
        float inv_dz = 1.0 / max(0.01 * abs(p.z), 1e-6);
        // Sample (qx, qy) sits at full-resolution pixel (qx f + f/2, qy f + f/2), clamped.
        float u = (float(g.x) - float(f / 2u)) / float(f);
        float v = (float(g.y) - float(f / 2u)) / float(f);
        int qx = int(floor(u));
        int qy = int(floor(v));
        float fx = u - float(qx);
        float fy = v - float(qy);
        vec3 dsum = vec3(0.0);
        vec3 ssum = vec3(0.0);
        float wsum = 0.0;
        // The 4 nearest samples: bilinear weight x similarity.
        gather(qx, qy, (1.0 - fx) * (1.0 - fy), p, inv_dz, dsum, ssum, wsum);
        gather(qx + 1, qy, fx * (1.0 - fy), p, inv_dz, dsum, ssum, wsum);
        gather(qx, qy + 1, (1.0 - fx) * fy, p, inv_dz, dsum, ssum, wsum);
        gather(qx + 1, qy + 1, fx * fy, p, inv_dz, dsum, ssum, wsum);
        if (wsum > 0.0) {
            c = md * (dsum / wsum) + ms * (ssum / wsum);
        }
    }
    precise vec3 fr = vec3(cold[i], cold[n + i], cold[2u * n + i]);
    fr += c;
    frame[i] = fr.r;
    frame[n + i] = fr.g;
    frame[2u * n + i] = fr.b;
    store_pixel(i, fr, a, pc.scale, (pc.flags & FLAG_SRGB) != 0u, (pc.flags & FLAG_HALF) != 0u, (pc.flags & FLAG_STRAIGHT) != 0u);
}
