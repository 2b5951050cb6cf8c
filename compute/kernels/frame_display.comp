#version 450
#extension GL_GOOGLE_include_directive : require
// Frame display: the reduced HDR frame (planar RGB, premultiplied by coverage) plus the cache's
// coverage -> packed RGBA8 (sRGB or linear) or RGBA16F (linear HDR) for a client or a file.
// The RGBA8 path is display.comp's transform exactly (same helpers); its CPU twin is
// display_rgba8_cpu in compute/src/display.rs. The scheduler usually fuses this into the last
// reduce step (reduce.comp, same store_pixel); this kernel serves frames that are already reduced.

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Frame { float frame[]; };
// Per pixel, the cache's coverage (CacheData::coverage).
layout(std430, set = 0, binding = 1) readonly buffer Coverage { float coverage[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { uint outp[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    float scale;  // 2^exposure, computed on the host (see display.comp)
    uint flags;
} pc;

const uint FLAG_SRGB = 1u;
const uint FLAG_HALF = 2u;
const uint FLAG_STRAIGHT = 4u;  // RGBA8: colour divided by coverage (PNG's straight alpha)

#include "display_common.glsl"
#include "display_store.glsl"

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint n = pc.width * pc.height;
    uint i = p.y * pc.width + p.x;
    vec3 rgb = vec3(frame[i], frame[n + i], frame[2u * n + i]);
    store_pixel(i, rgb, coverage[i], pc.scale, (pc.flags & FLAG_SRGB) != 0u, (pc.flags & FLAG_HALF) != 0u, (pc.flags & FLAG_STRAIGHT) != 0u);
}
