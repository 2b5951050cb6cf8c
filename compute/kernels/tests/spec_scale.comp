#version 450
// Test kernel for specialization constants (compute/tests/spec_constants.rs):
// out[i] = float(in[i] & MASK) * SCALE, for i < count.
// Two constants of different types at different offsets check that every map entry arrives.

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(constant_id = 0) const uint MASK = 0xffffffffu;
layout(constant_id = 1) const float SCALE = 1.0;

layout(std430, set = 0, binding = 0) readonly buffer In { uint in_u[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Out { float out_f[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
} pc;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.width || p.y >= pc.height) {
        return;
    }
    uint i = p.y * pc.width + p.x;
    out_f[i] = float(in_u[i] & MASK) * SCALE;
}
