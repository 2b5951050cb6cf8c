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
// such a branch for every pixel of a SIMD group when one needs it. A sample's guide is the
// cache pixel light.comp shaded for it.
//
// What a pass reads is its cost on lavapipe, so what does not change during a drag is read
// once and kept packed. The four weights depend on the cache and f only, never on the light: a
// computing pass (the scheduler runs one per factor when the budget is set, and again after a
// new cache) writes them (binding 11, one word a pixel: the four normalised weights as unorm8),
// and with them the pixel's coverage-weighted materials (binding 12, four words a pixel: Kd and
// Ks as half floats, then the coverage); drag frames read those words instead of the guides,
// the materials and the slot links (KEPT), and the samples' irradiance comes as half floats
// (three words a sample). The computing pass uses the packed weights and materials too, so
// every frame at a factor is computed alike.
//
// One invocation serves a column of pixels: the rows of one band, those whose samples lie in
// the same two rows of the low grid (up to f rows). It loads its four samples once (and,
// computing, their guides) and reuses them for every row. Loads whose addresses differ from
// lane to lane (a sample for each pixel) cost lavapipe about three times a load of consecutive
// words, and a pass that gathered the four samples for each pixel spent half its time there;
// neighbouring lanes are neighbouring columns, so every other load and store stays consecutive.
// Dispatch width x bands(height, f) (compute/src/preview.rs).
//
// Same layout as light.comp: planar, row 0 at the top, the cache's planes with stride `slots`.

#include "display_common.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

// light.comp REDUCED output, lw * lh words a plane: three planes of half floats (diffuse r g,
// diffuse b specular r, specular g b).
layout(std430, set = 0, binding = 0) readonly buffer Low { uint low_words[]; };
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
// The pixel's four sample weights at this factor, normalised, as unorm8 (x: sample (qx, qy),
// y: (qx + 1, qy), z: (qx, qy + 1), w: (qx + 1, qy + 1)); 0: no sample stands for it.
layout(std430, set = 0, binding = 11) buffer Weights { uint weights[]; };
// The pixel's materials weighted by its slots' coverage, as the light kernel adds them, four
// planes of width * height words: half floats (Kd r, g), (Kd b, Ks r), (Ks g, b), then the
// coverage as a float's bits. Written with any factor's weights (they depend on the cache only).
layout(std430, set = 0, binding = 12) buffer Materials { uint materials[]; };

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

// KEPT = 1: bindings 11 and 12 hold this factor's weights and the materials: read, not
// computed. SPECULAR_KR = 1: the light's specular is a reflection (a dome): it weighs Kr, read
// from the cache. DISPLAY: 0, the display encoding is pc.flags' (FLAG_SRGB, FLAG_HALF,
// FLAG_STRAIGHT); else it is DISPLAY - 1 in the same bits, and pc.flags' are ignored. FRAME = 0:
// the float frame (binding 9) is not written (a drag frame: the scheduler writes it again, with
// FRAME = 1, only when it is asked for).
// Specialization constants, not flags: lavapipe runs both sides of a branch even on a uniform
// condition. The computing side costs as much as the whole reading pass, and the three display
// encodings about a fifth of it.
layout(constant_id = 0) const uint KEPT = 0u;
layout(constant_id = 1) const uint SPECULAR_KR = 0u;
layout(constant_id = 2) const uint DISPLAY = 0u;
layout(constant_id = 3) const uint FRAME = 1u;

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

// Sample (qx, qy)'s index in the low planes (clamped to the grid).
uint sample_index(int qx, int qy) {
    return uint(clamp(qy, 0, int(lh) - 1)) * lw + uint(clamp(qx, 0, int(lw) - 1));
}

// Pixel i's coverage: its slots' together.
float coverage(uint i) {
    float a = cache_misc[2u * pc.slots + i];
    if ((pc.flags & FLAG_FRAGMENTS) != 0u) {
        for (uint s = slot_next[i]; s != 0u; s = slot_next[s]) {
            a += cache_misc[2u * pc.slots + s];
        }
    }
    return a;
}

// A sample's guide, and whether it has a surface: `live` is 0 for a sample whose pixel has no
// coverage (no irradiance to give), else 1.
struct Sample {
    Guide g;
    float live;
};

// Sample (qx, qy)'s guide: the cache pixel light.comp shaded for it (the centre of its f x f
// block, clamped).
Sample sample_guide(int qx, int qy) {
    uint f = pc.factor;
    uint sx = min(uint(clamp(qx, 0, int(lw) - 1)) * f + f / 2u, pc.width - 1u);
    uint sy = min(uint(clamp(qy, 0, int(lh) - 1)) * f + f / 2u, pc.height - 1u);
    uint j = sy * pc.width + sx;
    Sample q;
    q.g = pixel_guide(j);
    q.live = coverage(j) == 0.0 ? 0.0 : 1.0;
    return q;
}

// Bilinear weight `w` times how much sample `q` stands for pixel guide `p`.
float weight(Sample q, float w, Guide p, float inv_dz) {
    return (q.live * w) * similarity(p, inv_dz, q.g);
}

// The four weights of full-resolution pixel i, at (fx, fy) between its samples, normalised and
// packed (see binding 11).
uint pixel_weights(uint i, float fx, float fy, Sample q00, Sample q10, Sample q01, Sample q11) {
    Guide p = pixel_guide(i);
    float inv_dz = 1.0 / max(0.01 * abs(p.z), 1e-6);
    vec4 w = vec4(weight(q00, (1.0 - fx) * (1.0 - fy), p, inv_dz),
                  weight(q10, fx * (1.0 - fy), p, inv_dz),
                  weight(q01, (1.0 - fx) * fy, p, inv_dz),
                  weight(q11, fx * fy, p, inv_dz));
    float wsum = w.x + w.y + w.z + w.w;
    return wsum > 0.0 ? packUnorm4x8(w / wsum) : 0u;
}

// Pixel i's materials weighted by its slots' coverage (Kd, and Ks or Kr), and the coverage.
void slot_materials(uint i, bool kr, out vec3 md, out vec3 ms, out float a) {
    uint stride = pc.slots;
    a = cache_misc[2u * stride + i];
    md = a * plane3(i, stride, 2u);
    ms = a * plane3(i, stride, kr ? 4u : 3u);
    if ((pc.flags & FLAG_FRAGMENTS) != 0u) {
        for (uint s = slot_next[i]; s != 0u; s = slot_next[s]) {
            float w = cache_misc[2u * stride + s];
            a += w;
            md += w * plane3(s, stride, 2u);
            ms += w * plane3(s, stride, kr ? 4u : 3u);
        }
    }
}

// Sample o's irradiance: diffuse d and specular s.
void sample_at(uint o, out vec3 d, out vec3 s) {
    vec2 drg = unpackHalf2x16(low_words[o]);
    vec2 dbsr = unpackHalf2x16(low_words[L + o]);
    vec2 sgb = unpackHalf2x16(low_words[2u * L + o]);
    d = vec3(drg, dbsr.x);
    s = vec3(dbsr.y, sgb);
}

void main() {
    uint x = gl_GlobalInvocationID.x;
    uint band = gl_GlobalInvocationID.y;
    uint W = pc.width;
    uint H = pc.height;
    if (x >= W) {
        return;
    }
    uint n = W * H;
    uint f = pc.factor;
    uint hf = f / 2u;
    lw = (W + f - 1u) / f;
    lh = (H + f - 1u) / f;
    L = lw * lh;
    bool ready = KEPT != 0u;
    bool kr = SPECULAR_KR != 0u;
    uint display = DISPLAY == 0u ? pc.flags : DISPLAY - 1u;

    // Sample (qx, qy) sits at full-resolution pixel (qx f + f/2, qy f + f/2), clamped. Band b
    // holds the rows whose samples are rows qy = b - 1 and b: y in [(b - 1) f + f/2, b f + f/2).
    int qy = int(band) - 1;
    int y0 = max(qy * int(f) + int(hf), 0);
    int y1 = min(qy * int(f) + int(hf) + int(f), int(H));
    float u = (float(x) - float(hf)) / float(f);
    int qx = int(floor(u));
    vec3 d00, s00, d10, s10, d01, s01, d11, s11;
    sample_at(sample_index(qx, qy), d00, s00);
    sample_at(sample_index(qx + 1, qy), d10, s10);
    sample_at(sample_index(qx, qy + 1), d01, s01);
    sample_at(sample_index(qx + 1, qy + 1), d11, s11);
    // The computing pass weighs the samples by their guides, also loaded once.
    Sample q00, q10, q01, q11;
    if (!ready) {
        q00 = sample_guide(qx, qy);
        q10 = sample_guide(qx + 1, qy);
        q01 = sample_guide(qx, qy + 1);
        q11 = sample_guide(qx + 1, qy + 1);
    }

    for (int y = y0; y < y1; ++y) {
        uint i = uint(y) * W + x;
        // The pixel's materials, weighted by its slots' coverage (as the light kernel adds
        // them), as kept in binding 12 (a dome's Kr is not kept: read from the cache).
        float a;
        vec3 md;
        vec3 ms;
        if (ready) {
            a = uintBitsToFloat(materials[3u * n + i]);
        } else {
            slot_materials(i, false, md, ms, a);
            materials[i] = pack_half2_finite(md.rg);
            materials[n + i] = pack_half2_finite(vec2(md.b, ms.r));
            materials[2u * n + i] = pack_half2_finite(ms.gb);
            materials[3u * n + i] = floatBitsToUint(a);
        }

        vec3 c = vec3(0.0);
        if (a != 0.0) {
            uint packed;
            if (ready) {
                packed = weights[i];
            } else {
                float v = (float(y) - float(hf)) / float(f);
                packed = pixel_weights(i, u - float(qx), v - float(qy), q00, q10, q01, q11);
                weights[i] = packed;
            }
            if (packed != 0u) {
                vec2 kd_rg = unpackHalf2x16(materials[i]);
                vec2 kd_b_ks_r = unpackHalf2x16(materials[n + i]);
                md = vec3(kd_rg, kd_b_ks_r.x);
                if (kr) {
                    float unused;
                    vec3 ignored;
                    slot_materials(i, true, ignored, ms, unused);
                } else {
                    ms = vec3(kd_b_ks_r.y, unpackHalf2x16(materials[2u * n + i]));
                }
                // Normalised again: each weight was rounded to 1/255.
                vec4 w = unpackUnorm4x8(packed);
                w /= w.x + w.y + w.z + w.w;
                vec3 dsum = w.x * d00 + w.y * d10 + w.z * d01 + w.w * d11;
                vec3 ssum = w.x * s00 + w.y * s10 + w.z * s01 + w.w * s11;
                c = md * dsum + ms * ssum;
            }
        }
        precise vec3 fr = vec3(cold[i], cold[n + i], cold[2u * n + i]);
        fr += c;
        if (FRAME != 0u) {
            frame[i] = fr.r;
            frame[n + i] = fr.g;
            frame[2u * n + i] = fr.b;
        }
        store_pixel(i, fr, a, pc.scale, (display & FLAG_SRGB) != 0u, (display & FLAG_HALF) != 0u, (display & FLAG_STRAIGHT) != 0u);
    }
}
