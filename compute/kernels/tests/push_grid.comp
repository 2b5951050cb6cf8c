#version 450
// Test kernel for push constants and the dispatch grid (compute/tests/push_constants.rs):
//   values[i] = values[i] * pc.a + pc.b          (push constants arrive, in order)
//   coords[i] = x | (y << 16) | (pc.tag << 31)   (each pixel written once, none outside)
// for pixel (x, y) inside width x height, i = y * width + x. Invocations outside the image (the
// grid is rounded up to whole 8x8 groups) write nothing.

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) buffer Values { float values[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Coords { uint coords[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    float a;
    float b;
    uint tag;  // 0 or 1
} pc;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint i = p.y * pc.width + p.x;
    precise float v = values[i] * pc.a + pc.b;
    values[i] = v;
    coords[i] = p.x | (p.y << 16) | (pc.tag << 31);
}
