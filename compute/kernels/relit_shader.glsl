// The library a light shader is compiled with (docs/light-shaders.md; compute/src/shader.rs
// puts it first, then the shader's parameters, then the shader file). It owns the kernel: the
// bindings, main() and the loop over each pixel's slots; the shader defines one function,
//
//     vec3 light(Surface s, LightFrame f)
//
// the light's contribution at surface s (what reaches it and leaves towards the camera, before the
// coverage weighting relit applies), and reads its parameters as params.NAME. Everything a light
// kernel of relit's own uses is here for it: the Lambert and GGX terms (brdf.glsl), the
// uberlight's soft edges, superellipse, falloff and noise (uberlight.glsl, noise.glsl), the
// shadow mask.
//
// The output is what a built-in light writes (light.comp): per pixel, the sum over its slots of
// A * light(slot), front to back, three planes of RGB.

#ifndef RELIT_SHADER_GLSL
#define RELIT_SHADER_GLSL

#include "brdf.glsl"
#include "noise.glsl"
#include "uberlight.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer CacheP { float cache_p[]; };
layout(std430, set = 0, binding = 1) readonly buffer CacheN { float cache_n[]; };
layout(std430, set = 0, binding = 2) readonly buffer CacheKd { float cache_kd[]; };
layout(std430, set = 0, binding = 3) readonly buffer CacheKs { float cache_ks[]; };
layout(std430, set = 0, binding = 4) readonly buffer CacheKr { float cache_kr[]; };
// rough plane, ao plane, A plane, Z plane
layout(std430, set = 0, binding = 5) readonly buffer CacheMisc { float cache_misc[]; };
layout(std430, set = 0, binding = 6) readonly buffer CacheIds { uint cache_ids[]; };
// The bindings are the built-in light kernel's (light.comp), so that a shader light is bound,
// scheduled and fused into the edit path as a built-in light is (compute/src/light/gpu.rs
// GpuLight::bindings): the light's output at 13, the slot links at 17, its shadow mask at 10,
// its status word where a built-in light has its cookie (11) and its parameter block where a
// batch has its uniform buffer (32).
layout(std430, set = 0, binding = 10) readonly buffer ShadowMask { float shadow_mask[]; };
// Word 0, bit 0: some invocation's loops reached RELIT_LOOP_LIMIT iterations and were left.
layout(std430, set = 0, binding = 11) buffer RelitStatus { uint relit_status[]; };
// The light's textures (texture parameters): RGBA texels, each texture's rows top to bottom, one
// texture after the other (compute/src/shader.rs ShaderDecl::texels; light.comp binds a dome's
// environment here).
layout(std430, set = 0, binding = 12) readonly buffer RelitTexels { vec4 relit_texels[]; };
layout(std430, set = 0, binding = 13) writeonly buffer Result { float result[]; };
// FUSE only: the scheduler's cold sum, the frame and the display pixels (light.comp FUSE).
layout(std430, set = 0, binding = 14) readonly buffer Cold { float cold[]; };
layout(std430, set = 0, binding = 15) writeonly buffer Frame { float frame[]; };
layout(std430, set = 0, binding = 16) writeonly buffer Out { uint outp[]; };
layout(std430, set = 0, binding = 17) readonly buffer SlotNext { uint slot_next[]; };
// The shader's parameters, one vec4 each (compute/src/shader.rs ShaderDecl::values).
layout(std140, set = 0, binding = 32) uniform RelitParamBlock { vec4 relit_p[RELIT_PARAM_SLOTS]; };

// FUSE = 1 (light.comp's constant 2): the dispatch also writes frame = cold + this light and the
// display pixels, the edit path of one light being dragged. The other constants of light.comp
// are not declared here and are ignored.
layout(constant_id = 2) const uint FUSE = 0u;
const uint RELIT_FLAG_FUSE_SRGB = 2u;
const uint RELIT_FLAG_FUSE_HALF = 4u;
const uint RELIT_FLAG_FUSE_STRAIGHT = 16u;
#include "display_common.glsl"
#include "display_store.glsl"

// Every loop of the kernel (the shader's and this file's) counts its iterations here: relit
// rewrites each loop's header so that it leaves once the count reaches RELIT_LOOP_LIMIT
// (engine/src/glsl.cpp bound_loops), so a shader that loops forever still finishes, and main()
// says so in relit_status.
uint relit_iterations = 0u;

// The push constants of a built-in light (light.comp Push, compute/src/light/params.rs LightPush).
layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint pixels;
    uint light;
    uint flags;
    float diffuse;
    float specular;
    float falloff;
    vec3 position;
    float falloffdist;
    vec3 axis_x;
    float maxintensity;
    vec3 axis_y;
    float falloff_s;
    vec3 axis_z;
    float falloff_beta;
    vec3 color;
    float display_scale;
    vec3 camera;
    uint slots;
} pc;

const uint RELIT_FLAG_SHADOW_MASK = 1u;
const uint RELIT_FLAG_FRAGMENTS = 8u;

// A surface to shade: one slot of the cache (world space; V points to the camera).
struct Surface {
    vec3 P;
    vec3 N;
    vec3 V;
    vec3 Kd;
    vec3 Ks;
    vec3 Kr;
    float rough;
    float ao;
    uint id;
    uint slot;
};

// The light's frame and colour as the rig gives them: position, its light-space axes in world
// space (z: the aim; the frame of docs/lights.md) and colour * intensity * 2^exposure.
struct LightFrame {
    vec3 position;
    vec3 x;
    vec3 y;
    vec3 z;
    vec3 color;
};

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

// Defined by the shader.
vec3 light(Surface s, LightFrame f);
// Generated from its parameter declarations.
void relit_load_params();

// Lambert's cosine (relit's convention: no 1/pi; docs/lights.md "Units") towards unit L.
float lambert(Surface s, vec3 L) {
    return max(0.0, dot(s.N, L));
}

// The GGX specular term towards unit L (brdf.glsl ggx_specular), Ks not applied.
float specular(Surface s, vec3 L) {
    return ggx_specular(s.N, L, s.V, s.rough);
}

// P in the light's space (x, y, z along the light's axes, from its position).
vec3 to_light(LightFrame f, vec3 P) {
    vec3 d = P - f.position;
    return vec3(dot(d, f.x), dot(d, f.y), dot(d, f.z));
}

// The light's shadow mask at the surface (1: unoccluded, also when the light has no mask).
float shadow(Surface s) {
    return ((pc.flags & RELIT_FLAG_SHADOW_MASK) != 0u) ? shadow_mask[s.slot] : 1.0;
}

Surface relit_surface(uint i, uint n) {
    Surface s;
    s.P = vec3(cache_p[i], cache_p[n + i], cache_p[2u * n + i]);
    s.N = vec3(cache_n[i], cache_n[n + i], cache_n[2u * n + i]);
    s.V = unit(pc.camera - s.P);
    s.Kd = vec3(cache_kd[i], cache_kd[n + i], cache_kd[2u * n + i]);
    s.Ks = vec3(cache_ks[i], cache_ks[n + i], cache_ks[2u * n + i]);
    s.Kr = vec3(cache_kr[i], cache_kr[n + i], cache_kr[2u * n + i]);
    s.rough = cache_misc[i];
    s.ao = cache_misc[n + i];
    s.id = cache_ids[i];
    s.slot = i;
    return s;
}

void main() {
    uvec2 g = gl_GlobalInvocationID.xy;
    if (g.x >= pc.width || g.y >= pc.height) {
        return;
    }
    relit_load_params();
    LightFrame f = LightFrame(pc.position, pc.axis_x, pc.axis_y, pc.axis_z, pc.color);
    uint n = pc.pixels;
    uint stride = pc.slots;
    uint i = g.y * pc.width + g.x;
    float a = cache_misc[2u * stride + i];
    precise vec3 rgb = vec3(0.0);
    if (a != 0.0) {
        rgb = a * light(relit_surface(i, stride), f);
    }
    if ((pc.flags & RELIT_FLAG_FRAGMENTS) != 0u) {
        for (uint s = slot_next[i]; s != 0u; s = slot_next[s]) {
            float w = cache_misc[2u * stride + s];
            a += w;
            if (w != 0.0) {
                rgb += w * light(relit_surface(s, stride), f);
            }
        }
    }
    result[i] = rgb.r;
    result[n + i] = rgb.g;
    result[2u * n + i] = rgb.b;
    if (FUSE != 0u) {
        precise vec3 sum = vec3(cold[i], cold[n + i], cold[2u * n + i]);
        sum += rgb;
        frame[i] = sum.r;
        frame[n + i] = sum.g;
        frame[2u * n + i] = sum.b;
        store_pixel(i, sum, a, pc.display_scale, (pc.flags & RELIT_FLAG_FUSE_SRGB) != 0u,
                    (pc.flags & RELIT_FLAG_FUSE_HALF) != 0u, (pc.flags & RELIT_FLAG_FUSE_STRAIGHT) != 0u);
    }
    if (relit_iterations >= uint(RELIT_LOOP_LIMIT)) {
        atomicOr(relit_status[0], 1u);
    }
}

#endif
