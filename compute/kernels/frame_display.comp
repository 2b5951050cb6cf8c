#version 450
#extension GL_GOOGLE_include_directive : require
// Frame display: the reduced HDR frame (planar RGB, premultiplied by coverage) plus the cache's
// coverage A -> packed RGBA8 (sRGB or linear) or RGBA16F (linear HDR) for a client or a file.
// The RGBA8 path is display.comp's transform exactly (same helpers); its CPU twin is
// display_rgba8_cpu in compute/src/display.rs.

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Frame { float frame[]; };
// rough, ao, A, Z planes of the cache; A is the third.
layout(std430, set = 0, binding = 1) readonly buffer Misc { float misc[]; };
// RGBA8: one uint per pixel (R in the low byte). RGBA16F: two uints per pixel, (R,G) then (B,A)
// as packHalf2x16 pairs, so the bytes read R, G, B, A halves on a little-endian host.
layout(std430, set = 0, binding = 2) writeonly buffer Out { uint outp[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    float scale;  // 2^exposure, computed on the host (see display.comp)
    uint flags;
} pc;

const uint FLAG_SRGB = 1u;
const uint FLAG_HALF = 2u;

#include "display_common.glsl"

uint encode8(float c, bool srgb) {
    precise float exposed = c * pc.scale;
    float v = saturate_finite(exposed);
    if (srgb) {
        v = srgb_encode(v);
    }
    return to_unorm8(v);
}

float finite_or_zero(float v) {
    return (isnan(v) || isinf(v)) ? 0.0 : v;
}

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint n = pc.width * pc.height;
    uint i = p.y * pc.width + p.x;
    float r = frame[i], g = frame[n + i], b = frame[2u * n + i];
    float a = misc[2u * n + i];
    if ((pc.flags & FLAG_HALF) != 0u) {
        // Linear HDR: exposure only; NaN and infinities become 0 so a file never carries them.
        precise float rs = r * pc.scale;
        precise float gs = g * pc.scale;
        precise float bs = b * pc.scale;
        outp[2u * i] = packHalf2x16(vec2(finite_or_zero(rs), finite_or_zero(gs)));
        outp[2u * i + 1u] = packHalf2x16(vec2(finite_or_zero(bs), saturate_finite(a)));
        return;
    }
    bool srgb = (pc.flags & FLAG_SRGB) != 0u;
    uint packed = encode8(r, srgb) | (encode8(g, srgb) << 8) | (encode8(b, srgb) << 16);
    packed |= to_unorm8(saturate_finite(a)) << 24;
    outp[i] = packed;
}
