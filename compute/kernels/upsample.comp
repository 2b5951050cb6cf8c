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
// whose four samples is on its surface looks further (the 4x4 samples around it), then takes
// plain bilinear weights.
//
// Same layout as light.comp: planar, row 0 at the top, the cache's planes with stride `slots`.

#include "display_common.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

// light.comp REDUCED output: diffuse RGB, specular RGB, coverage; lw * lh values a plane.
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

// The guide of full-resolution pixel i (its front slot): normal, depth, object.
struct Guide {
    vec3 n;
    float z;
    uint id;
};

Guide guide(uint i) {
    Guide g;
    g.n = plane3(i, pc.slots, 1u);
    g.z = cache_misc[3u * pc.slots + i];
    g.id = cache_ids[i];
    return g;
}

// How much sample guide `q` stands for pixel guide `p`: 0 on another object; the normals'
// cosine to the 8th power (a 30-degree crease weighs 0.3, 60 degrees 0.004); depth within 1% of
// the pixel's distance weighs 0.5 or more, 10% about 0.01.
float similarity(Guide p, Guide q) {
    if (p.id != q.id) {
        return 0.0;
    }
    float c = max(dot(p.n, q.n), 0.0);
    float c2 = c * c;
    float c4 = c2 * c2;
    float dz = abs(p.z - q.z) / max(0.01 * abs(p.z), 1e-6);
    return c4 * c4 / (1.0 + dz * dz);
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
    uint lw = (W + f - 1u) / f;
    uint lh = (H + f - 1u) / f;
    uint L = lw * lh;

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
        Guide p = guide(i);
        // Sample (qx, qy) sits at full-resolution pixel (qx f + f/2, qy f + f/2), clamped.
        float u = (float(g.x) - float(f / 2u)) / float(f);
        float v = (float(g.y) - float(f / 2u)) / float(f);
        int qx0 = int(floor(u));
        int qy0 = int(floor(v));
        float fx = u - float(qx0);
        float fy = v - float(qy0);
        vec3 dsum = vec3(0.0);
        vec3 ssum = vec3(0.0);
        float wsum = 0.0;
        vec3 dplain = vec3(0.0);
        vec3 splain = vec3(0.0);
        float wplain = 0.0;
        // Pass 0: the 4 nearest samples, bilinear x similarity. Pass 1 (nothing matched): the
        // 4 x 4 around them, similarity over distance squared.
        for (uint pass = 0u; pass < 2u && wsum == 0.0; ++pass) {
            int lo = (pass == 0u) ? 0 : -1;
            int hi = (pass == 0u) ? 1 : 2;
            for (int dy = lo; dy <= hi; ++dy) {
                for (int dx = lo; dx <= hi; ++dx) {
                    int qx = clamp(qx0 + dx, 0, int(lw) - 1);
                    int qy = clamp(qy0 + dy, 0, int(lh) - 1);
                    uint o = uint(qy) * lw + uint(qx);
                    float qa = low[6u * L + o];
                    if (qa == 0.0) {
                        continue;  // no surface there: no irradiance to take
                    }
                    float w;
                    if (pass == 0u) {
                        w = ((dx == 0) ? 1.0 - fx : fx) * ((dy == 0) ? 1.0 - fy : fy);
                    } else {
                        float ex = float(qx0 + dx) - u;
                        float ey = float(qy0 + dy) - v;
                        w = 1.0 / (1.0 + ex * ex + ey * ey);
                    }
                    vec3 qd = vec3(low[o], low[L + o], low[2u * L + o]);
                    vec3 qs = vec3(low[3u * L + o], low[4u * L + o], low[5u * L + o]);
                    if (pass == 0u) {
                        dplain += w * qd;
                        splain += w * qs;
                        wplain += w;
                    }
                    uint sx = min(uint(qx) * f + f / 2u, W - 1u);
                    uint sy = min(uint(qy) * f + f / 2u, H - 1u);
                    float ws = w * similarity(p, guide(sy * W + sx));
                    dsum += ws * qd;
                    ssum += ws * qs;
                    wsum += ws;
                }
            }
        }
        if (wsum > 0.0) {
            c = md * (dsum / wsum) + ms * (ssum / wsum);
        } else if (wplain > 0.0) {
            c = md * (dplain / wplain) + ms * (splain / wplain);
        }
    }
    precise vec3 fr = vec3(cold[i], cold[n + i], cold[2u * n + i]);
    fr += c;
    frame[i] = fr.r;
    frame[n + i] = fr.g;
    frame[2u * n + i] = fr.b;
    store_pixel(i, fr, a, pc.scale, (pc.flags & FLAG_SRGB) != 0u, (pc.flags & FLAG_HALF) != 0u, (pc.flags & FLAG_STRAIGHT) != 0u);
}
