// The library a light shader is compiled with (docs/light-shaders.md; compute/src/shader.rs
// puts it first, then the shader's parameters, then the shader file). The shader defines one
// function,
//
//     vec3 light(Surface s, LightFrame f)
//
// the light's contribution at surface s (what reaches it and leaves towards the camera, before the
// coverage weighting relit applies), and reads its parameters as params.NAME. The kernel around
// it is light_main.glsl, the built-in uberlight's own (light.comp defines its light() against the
// same interface): the bindings, the Surface, the loop over each pixel's slots and the FUSE
// variant. Everything a light of relit's own uses is here for it: the Lambert and GGX terms
// (brdf.glsl), the uberlight's soft edges, superellipse, falloff and noise (uberlight.glsl,
// noise.glsl), the shadow mask.
//
// The output is what a built-in light writes: per pixel, the sum over its slots of
// A * light(slot), front to back, three planes of RGB.

#ifndef RELIT_SHADER_GLSL
#define RELIT_SHADER_GLSL

#include "light_main.glsl"
#include "noise.glsl"
#include "uberlight.glsl"

// Bindings of its own, where light.comp binds a built-in light's cookie (11), environment (12)
// and a batch's uniform buffer (32), so that a shader light is bound, scheduled and fused into
// the edit path as a built-in light is (compute/src/light/gpu.rs GpuLight::bindings).
// Word 0, bit 0: some invocation's loops reached RELIT_LOOP_LIMIT iterations and were left.
layout(std430, set = 0, binding = 11) buffer RelitStatus { uint relit_status[]; };
// The light's textures (texture parameters): RGBA texels, each texture's rows top to bottom, one
// texture after the other (compute/src/shader.rs ShaderDecl::texels).
layout(std430, set = 0, binding = 12) readonly buffer RelitTexels { vec4 relit_texels[]; };
// The shader's parameters, one vec4 each (compute/src/shader.rs ShaderDecl::values).
layout(std140, set = 0, binding = 32) uniform RelitParamBlock { vec4 relit_p[RELIT_PARAM_SLOTS]; };

// Every loop of the kernel (the shader's and the library's) counts its iterations here: relit
// rewrites each loop's header so that it leaves once the count reaches RELIT_LOOP_LIMIT
// (engine/src/glsl.cpp bound_loops), so a shader that loops forever still finishes, and main()
// says so in relit_status.
uint relit_iterations = 0u;

// A texture parameter: where its texels lie in relit_texels, and its size.
struct RelitTexture {
    uint offset;
    uint width;
    uint height;
};

// Texel (x, y) of t (x to the right, y down from the top row), clamped to the edges.
vec3 texel(RelitTexture t, int x, int y) {
    uint cx = uint(clamp(x, 0, int(t.width) - 1));
    uint cy = uint(clamp(y, 0, int(t.height) - 1));
    return relit_texels[t.offset + cy * t.width + cx].rgb;
}

// t at uv, bilinear between the four nearest texel centres: u from 0 (left edge) to 1 (right),
// v from 0 (top) to 1 (bottom), as the image is viewed; outside [0, 1] the edge texels repeat.
vec3 texture_rgb(RelitTexture t, vec2 uv) {
    vec2 p = clamp(uv, 0.0, 1.0) * vec2(float(t.width), float(t.height)) - 0.5;
    vec2 i = floor(p);
    vec2 w = p - i;
    int x = int(i.x);
    int y = int(i.y);
    vec3 top = mix(texel(t, x, y), texel(t, x + 1, y), w.x);
    vec3 bottom = mix(texel(t, x, y + 1), texel(t, x + 1, y + 1), w.x);
    return mix(top, bottom, w.y);
}

// Generated from its parameter declarations.
void relit_load_params();

void main() {
    relit_load_params();
    relit_shade_pixel(LightFrame(pc.position, pc.axis_x, pc.axis_y, pc.axis_z, pc.color));
    if (relit_iterations >= uint(RELIT_LOOP_LIMIT)) {
        atomicOr(relit_status[0], 1u);
    }
}

#endif
