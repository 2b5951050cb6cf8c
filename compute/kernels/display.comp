#version 450
#extension GL_GOOGLE_include_directive : require
// Display transform: HDR planar float RGBA -> packed RGBA8 for a client or a file.
//
// Pixel layout (DESIGN.md "Data flow"): every plane is one float per pixel, row-major, row 0 at
// the top, pixel (x, y) at index y * width + x. The output is one uint per pixel with R in the
// low byte, so on a little-endian host its bytes read R, G, B, A.
//
// The CPU reference is display_rgba8_cpu in compute/src/display.rs; keep the two in step. Every
// arithmetic step is marked `precise` so the driver may not fuse x * 255 + 0.5 into an FMA: with
// the same IEEE f32 operations in the same order the linear path is bit-identical to the CPU.

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer PlaneR { float r[]; };
layout(std430, set = 0, binding = 1) readonly buffer PlaneG { float g[]; };
layout(std430, set = 0, binding = 2) readonly buffer PlaneB { float b[]; };
layout(std430, set = 0, binding = 3) readonly buffer PlaneA { float a[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Rgba8 { uint rgba8[]; };

layout(push_constant) uniform Push {
    uint width;   // pixels
    uint height;  // pixels
    // 2^exposure (exposure in stops), computed once on the host: Vulkan allows exp2 an error of
    // several ULP, and the CPU reference must multiply by the bit-identical factor.
    float scale;
    uint flags;   // bit 0: sRGB encode; otherwise linear
} pc;

const uint FLAG_SRGB = 1u;

#include "display_common.glsl"

// One colour channel: exposure, NaN and clamp, optional sRGB, 8-bit rounding.
uint encode(float c, bool srgb) {
    precise float exposed = c * pc.scale;
    float v = saturate_finite(exposed);
    if (srgb) {
        v = srgb_encode(v);
    }
    return to_unorm8(v);
}

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    // The grid is rounded up to whole 8x8 groups: the extra invocations must not touch memory.
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint i = p.y * pc.width + p.x;
    bool srgb = (pc.flags & FLAG_SRGB) != 0u;

    uint packed = encode(r[i], srgb) | (encode(g[i], srgb) << 8) | (encode(b[i], srgb) << 16);
    // Alpha is coverage: never exposed, never sRGB-encoded.
    packed |= to_unorm8(saturate_finite(a[i])) << 24;
    rgba8[i] = packed;
}
