#version 450
#extension GL_GOOGLE_include_directive : require
// Reduction: sums per-light buffers into the frame (DESIGN.md, "The scheduler"), and on the
// last step of a frame optionally encodes the display pixels in the same pass.
//
// Every buffer is planar RGB: R plane, G plane, B plane, N = width * height floats each, row 0 at
// the top. One dispatch adds COUNT light buffers, in binding order, to the start (binding 1),
// which the scheduler binds to what the sum starts from: the cache's emission (per pixel the sum
// of Ke * A over its slots, computed on the host: CacheData::emission; added once per frame,
// premultiplied like the lights), another sum (a node's first item, the sum of the lights not
// being edited) or the accumulator itself (a chain's later step: each invocation reads its own
// pixel before it writes it, so the alias is safe; neither binding is `restrict`).
// The sum is one f32 addition per light in a fixed order, marked `precise` so no driver may
// reassociate it: summing lights 0..n-1 in chunks of any sizes gives bit-for-bit the same frame,
// which is what makes a settled frame equal to a batch render.
//
// COUNT and DISPLAY are specialization constants, not push constants: lavapipe runs both sides
// of a branch even when its condition is uniform, so a run-time count would read all 24
// bindings whatever it is (measured: 7.9 ms instead of ~1.5 ms for one light at 720x301), and a
// run-time display would encode every step's pixels in every format. The scheduler uses COUNT
// in {1, ..., 8, 16, 24} (frame::REDUCE_SIZES) and warms them without a display and with the
// sRGB RGBA8 one (what clients draw); another format's pipelines compile at their first use.
//
// 24 light bindings + 4 others = 28 storage buffers, under lavapipe's 32 per stage (TOOLCHAIN.md).

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(constant_id = 0) const uint COUNT = 24u;
// 0: no display pixels; else the last step of a frame also writes them, in the encoding
// 1 + (DISPLAY_SRGB | DISPLAY_HALF | DISPLAY_STRAIGHT bits) (frame::ReduceSpec::display).
layout(constant_id = 1) const uint DISPLAY = 0u;
const uint DISPLAY_SRGB = 1u;
const uint DISPLAY_HALF = 2u;
const uint DISPLAY_STRAIGHT = 4u;  // RGBA8: colour divided by coverage (PNG's straight alpha)

layout(std430, set = 0, binding = 0) buffer Acc { float acc[]; };
layout(std430, set = 0, binding = 1) readonly buffer Start { float start[]; };
// Per pixel, the cache's coverage (the display's alpha): CacheData::coverage.
layout(std430, set = 0, binding = 2) readonly buffer Coverage { float coverage[]; };
layout(std430, set = 0, binding = 3) readonly buffer Light0 { float l0[]; };
layout(std430, set = 0, binding = 4) readonly buffer Light1 { float l1[]; };
layout(std430, set = 0, binding = 5) readonly buffer Light2 { float l2[]; };
layout(std430, set = 0, binding = 6) readonly buffer Light3 { float l3[]; };
layout(std430, set = 0, binding = 7) readonly buffer Light4 { float l4[]; };
layout(std430, set = 0, binding = 8) readonly buffer Light5 { float l5[]; };
layout(std430, set = 0, binding = 9) readonly buffer Light6 { float l6[]; };
layout(std430, set = 0, binding = 10) readonly buffer Light7 { float l7[]; };
layout(std430, set = 0, binding = 11) readonly buffer Light8 { float l8[]; };
layout(std430, set = 0, binding = 12) readonly buffer Light9 { float l9[]; };
layout(std430, set = 0, binding = 13) readonly buffer Light10 { float l10[]; };
layout(std430, set = 0, binding = 14) readonly buffer Light11 { float l11[]; };
layout(std430, set = 0, binding = 15) readonly buffer Light12 { float l12[]; };
layout(std430, set = 0, binding = 16) readonly buffer Light13 { float l13[]; };
layout(std430, set = 0, binding = 17) readonly buffer Light14 { float l14[]; };
layout(std430, set = 0, binding = 18) readonly buffer Light15 { float l15[]; };
layout(std430, set = 0, binding = 19) readonly buffer Light16 { float l16[]; };
layout(std430, set = 0, binding = 20) readonly buffer Light17 { float l17[]; };
layout(std430, set = 0, binding = 21) readonly buffer Light18 { float l18[]; };
layout(std430, set = 0, binding = 22) readonly buffer Light19 { float l19[]; };
layout(std430, set = 0, binding = 23) readonly buffer Light20 { float l20[]; };
layout(std430, set = 0, binding = 24) readonly buffer Light21 { float l21[]; };
layout(std430, set = 0, binding = 25) readonly buffer Light22 { float l22[]; };
layout(std430, set = 0, binding = 26) readonly buffer Light23 { float l23[]; };
// Display pixels (DISPLAY != 0): see display_store.glsl.
layout(std430, set = 0, binding = 27) writeonly buffer Out { uint outp[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    float scale;  // display: 2^exposure, computed on the host
    uint unused;
} pc;

#include "display_common.glsl"
#include "display_store.glsl"

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint n = pc.width * pc.height;
    uint i = p.y * pc.width + p.x;
    precise vec3 s = vec3(start[i], start[n + i], start[2u * n + i]);
    if (COUNT > 0u) s += vec3(l0[i], l0[n + i], l0[2u * n + i]);
    if (COUNT > 1u) s += vec3(l1[i], l1[n + i], l1[2u * n + i]);
    if (COUNT > 2u) s += vec3(l2[i], l2[n + i], l2[2u * n + i]);
    if (COUNT > 3u) s += vec3(l3[i], l3[n + i], l3[2u * n + i]);
    if (COUNT > 4u) s += vec3(l4[i], l4[n + i], l4[2u * n + i]);
    if (COUNT > 5u) s += vec3(l5[i], l5[n + i], l5[2u * n + i]);
    if (COUNT > 6u) s += vec3(l6[i], l6[n + i], l6[2u * n + i]);
    if (COUNT > 7u) s += vec3(l7[i], l7[n + i], l7[2u * n + i]);
    if (COUNT > 8u) s += vec3(l8[i], l8[n + i], l8[2u * n + i]);
    if (COUNT > 9u) s += vec3(l9[i], l9[n + i], l9[2u * n + i]);
    if (COUNT > 10u) s += vec3(l10[i], l10[n + i], l10[2u * n + i]);
    if (COUNT > 11u) s += vec3(l11[i], l11[n + i], l11[2u * n + i]);
    if (COUNT > 12u) s += vec3(l12[i], l12[n + i], l12[2u * n + i]);
    if (COUNT > 13u) s += vec3(l13[i], l13[n + i], l13[2u * n + i]);
    if (COUNT > 14u) s += vec3(l14[i], l14[n + i], l14[2u * n + i]);
    if (COUNT > 15u) s += vec3(l15[i], l15[n + i], l15[2u * n + i]);
    if (COUNT > 16u) s += vec3(l16[i], l16[n + i], l16[2u * n + i]);
    if (COUNT > 17u) s += vec3(l17[i], l17[n + i], l17[2u * n + i]);
    if (COUNT > 18u) s += vec3(l18[i], l18[n + i], l18[2u * n + i]);
    if (COUNT > 19u) s += vec3(l19[i], l19[n + i], l19[2u * n + i]);
    if (COUNT > 20u) s += vec3(l20[i], l20[n + i], l20[2u * n + i]);
    if (COUNT > 21u) s += vec3(l21[i], l21[n + i], l21[2u * n + i]);
    if (COUNT > 22u) s += vec3(l22[i], l22[n + i], l22[2u * n + i]);
    if (COUNT > 23u) s += vec3(l23[i], l23[n + i], l23[2u * n + i]);
    acc[i] = s.r;
    acc[n + i] = s.g;
    acc[2u * n + i] = s.b;
    if (DISPLAY != 0u) {
        uint bits = DISPLAY - 1u;
        store_pixel(i, s, coverage[i], pc.scale, (bits & DISPLAY_SRGB) != 0u, (bits & DISPLAY_HALF) != 0u,
                    (bits & DISPLAY_STRAIGHT) != 0u);
    }
}
