// The kernel around a light function (docs/light-shaders.md): what the built-in uberlight
// (light.comp) and every light shader (relit_shader.glsl) share. A light defines
//
//     vec3 light(Surface s, LightFrame f)
//
// its contribution at surface s (what reaches it and leaves towards the camera, before the
// coverage weighting), and this file owns the rest: the cache's bindings, the push constants, the
// Surface read from the cache, and relit_shade_pixel, the sum over a pixel's slots front to back
// (sum of A * light(slot); the front slot alone on a cache without fragments, see FRAGMENTS)
// that writes the light's output and, in the FUSE variant, the frame and the display pixels. The
// including kernel declares what only it binds (light.comp: its parameters, cookie, environment
// and batch; relit_shader.glsl: the shader's parameters, textures and status word) and calls
// relit_shade_pixel from its main().
//
// Pixel layout (DESIGN.md): row-major, row 0 at the top, pixel (x, y) at i = y * width + x; a
// plane of N = width * height floats; an RGB or XYZ quantity is three consecutive planes.
//
// Fragments (docs/cache.md, "Version 2"): the cache's planes (bindings 0-6) hold one value per
// *slot*, a surface to shade, with stride pc.slots: slot i < N is pixel i's front surface, a
// fragment cache's further fragments follow, and binding 17 chains each pixel's slots front to
// back. A slot's A is its weight (alpha times the transmittance in front). The light's output,
// like everything after it, stays per pixel: sum over the pixel's slots of A * light(slot), added
// front to back; a shadow mask holds one value per slot.

#ifndef RELIT_LIGHT_MAIN_GLSL
#define RELIT_LIGHT_MAIN_GLSL

#include "brdf.glsl"

// 8x8: on lavapipe (Mesa 22.3, 2 cores) at 720x301, best-of-32 GPU times with the same code were
// 8x8 3.14 / 6.15 / 12.7 ms (simple / average / heavy light, compute/tests/lights.rs
// kernel_time_report), 64x1 3.17 / 6.48 / 13.3 ms, 16x16 3.00 / 6.12 / 12.7 ms: square tiles keep
// the SIMD lanes of a cone or door edge coherent; 8x8 is as fast as 16x16 and wastes less at the
// image border (301 rows).
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer CacheP { float cache_p[]; };
layout(std430, set = 0, binding = 1) readonly buffer CacheN { float cache_n[]; };
layout(std430, set = 0, binding = 2) readonly buffer CacheKd { float cache_kd[]; };
layout(std430, set = 0, binding = 3) readonly buffer CacheKs { float cache_ks[]; };
layout(std430, set = 0, binding = 4) readonly buffer CacheKr { float cache_kr[]; };
// rough plane, ao plane, A plane, Z plane
layout(std430, set = 0, binding = 5) readonly buffer CacheMisc { float cache_misc[]; };
layout(std430, set = 0, binding = 6) readonly buffer CacheIds { uint cache_ids[]; };
// The light's shadow mask, one value per slot (when RELIT_FLAG_SHADOW_MASK).
layout(std430, set = 0, binding = 10) readonly buffer ShadowMask { float shadow_mask[]; };
layout(std430, set = 0, binding = 13) writeonly buffer Result { float result[]; };
// FUSE only: the scheduler's cold sum, the frame and the display pixels.
layout(std430, set = 0, binding = 14) readonly buffer Cold { float cold[]; };
layout(std430, set = 0, binding = 15) writeonly buffer Frame { float frame[]; };
layout(std430, set = 0, binding = 16) writeonly buffer Out { uint outp[]; };
// RELIT_FLAG_FRAGMENTS: per slot, the next slot of the same pixel (0: none).
layout(std430, set = 0, binding = 17) readonly buffer SlotNext { uint slot_next[]; };

// FUSE = 1: this dispatch also finishes the frame for a single hot light (DESIGN.md, "The
// scheduler"): frame = cold + this light (binding 14 -> 15) and the display pixels (16), the same
// f32 addition and the same store_pixel as reduce.comp, so the bytes equal the unfused path's.
// It saves the reduce dispatch on the edit path (one light being dragged). The display is
// compiled in: sRGB RGBA8, premultiplied (PixelFormat::SRGB8, what clients draw), because
// lavapipe runs every encoding a run-time flag could choose, and the two not wanted cost about a
// tenth of an edit at 720x301; a frame in another format takes the unfused path (reduce.comp).
layout(constant_id = 2) const uint FUSE = 0u;

// FRAGMENTS = 1: the cache has fragments, and each pixel's slots are summed front to back
// (relit_shade_slots); FRAGMENTS = 0: the front slot only, for a cache of one surface a pixel.
// A specialization constant, not the run-time flag it was: lavapipe runs a loop's body at least
// once, even behind a uniform flag that is off, so the slot loop shaded every pixel of a
// front-only cache twice (720x301: an average light 15 -> 9.5 ms, a heavy one 31 -> 18 ms
// without it; bench/). Over a fragment cache every pixel still pays the loop; shading only the
// pixels with further fragments in a second dispatch was faster per frame (about 1% of the
// demo's pixels) but doubled the pipelines a rig compiles at load (the demo rig's warm-up, 3-4 s
// of CPU, took 7-9).
layout(constant_id = 6) const uint FRAGMENTS = 0u;

// Push constants: the grid and everything every pixel of a light reads (its frame, colour,
// contribution multipliers, falloff), 128 bytes, the most every Vulkan device offers. On
// lavapipe (Mesa 22.3) a push constant is one scalar load broadcast to the SIMD lanes while a
// storage-buffer value is loaded lane by lane: moving these here made a simple light about 2x
// faster (~6 ms -> ~3 ms at 720x301). Twin of LightPush in compute/src/light/params.rs (std430:
// a float after a vec3 fills its fourth slot). A light shader reads the frame and colour (as its
// LightFrame) and leaves the uberlight's multipliers and falloff alone.
layout(push_constant) uniform Push {
    uint width;          // pixels
    uint height;         // pixels
    uint pixels;         // width * height: the output's plane stride
    uint light;          // index of this light in light.comp's `lights`
    uint flags;          // RELIT_FLAG_*
    float diffuse;       // contribution multipliers
    float specular;
    float falloff;       // falloff exponent
    vec3 position;       // world-space light position (rect: its centre)
    float falloffdist;   // world units
    vec3 axis_x;         // light-space x, y, z in world space (unit; z = aim direction)
    float maxintensity;
    vec3 axis_y;
    float falloff_s;     // s = ln(1 / maxintensity), for maxintensity > 1
    vec3 axis_z;
    float falloff_beta;  // beta = -falloff / s
    vec3 color;          // color * intensity * 2^exposure (linear RGB)
    float display_scale;  // FUSE: 2^exposure for the display pixels
    vec3 camera;         // world-space camera position (V points towards it)
    uint slots;          // the cache planes' stride: pixels + further fragments
} pc;

const uint RELIT_FLAG_SHADOW_MASK = 1u;    // binding 10 holds `slots` mask values
const uint RELIT_FLAG_FRAGMENTS = 8u;      // binding 17 holds `slots` slot links

#include "display_common.glsl"
#include "display_store.glsl"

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

// Defined by the light: the built-in uberlight (light.comp) or the shader file.
vec3 light(Surface s, LightFrame f);

// Slot i of the cache (plane stride n) as seen from `camera`; with `unit_materials` Kd, Ks and
// Kr are 1 (light.comp's REDUCED preview: the light's reaching irradiance). Every value is read
// here; a light that does not use one leaves it to the compiler to drop.
Surface relit_surface(uint i, uint n, vec3 camera, bool unit_materials) {
    Surface s;
    s.P = vec3(cache_p[i], cache_p[n + i], cache_p[2u * n + i]);
    s.N = vec3(cache_n[i], cache_n[n + i], cache_n[2u * n + i]);
    s.V = unit(camera - s.P);
    if (unit_materials) {
        s.Kd = vec3(1.0);
        s.Ks = vec3(1.0);
        s.Kr = vec3(1.0);
    } else {
        s.Kd = vec3(cache_kd[i], cache_kd[n + i], cache_kd[2u * n + i]);
        s.Ks = vec3(cache_ks[i], cache_ks[n + i], cache_ks[2u * n + i]);
        s.Kr = vec3(cache_kr[i], cache_kr[n + i], cache_kr[2u * n + i]);
    }
    s.rough = cache_misc[i];
    s.ao = cache_misc[n + i];
    s.id = cache_ids[i];
    s.slot = i;
    return s;
}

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

// What relit_pixel_index gives an invocation with nothing to shade.
const uint RELIT_NO_PIXEL = 0xffffffffu;

// The pixel this invocation shades (its front slot's index), i = y * width + x; RELIT_NO_PIXEL
// past the image (the grid is rounded up to whole workgroups: those invocations must not touch
// memory).
uint relit_pixel_index(uvec2 g) {
    return (g.x >= pc.width || g.y >= pc.height) ? RELIT_NO_PIXEL : g.y * pc.width + g.x;
}

// FRAGMENTS: the sum over pixel i's slots front to back: rgb = A * light(front), then
// rgb += w * light(slot) for each further slot whose weight w is not 0 (precise: one rounding
// each, as the reference adds them), and a = the weights' sum. One loop with a single call of
// light(): a call before the loop and one in it doubled the inlined light, and lavapipe's
// compile time with it.
void relit_shade_slots(uint i, uint stride, vec3 camera, LightFrame f, out vec3 rgb, out float a) {
    precise vec3 sum = vec3(0.0);
    float weights = 0.0;
    bool front = true;
    uint s = i;
    do {
        float w = cache_misc[2u * stride + s];
        if (w != 0.0) {
            precise vec3 term = w * light(relit_surface(s, stride, camera, false), f);
            sum = front ? term : sum + term;
        }
        weights = front ? w : weights + w;
        front = false;
        s = slot_next[s];
    } while (s != 0u);
    rgb = sum;
    a = weights;
}

// The light's output at this invocation's pixel: its slots front to back, each light(slot)
// weighted by the slot's A (precise: the CPU reference adds the weighted terms one by one, no
// FMA); with FUSE also frame = cold + output and the display pixel.
void relit_shade_pixel(LightFrame f) {
    uint n = pc.pixels;
    uint stride = pc.slots;
    uint i = relit_pixel_index(gl_GlobalInvocationID.xy);
    if (i == RELIT_NO_PIXEL) {
        return;
    }
    float a = cache_misc[2u * stride + i];
    precise vec3 rgb = vec3(0.0);
    if (FRAGMENTS != 0u) {
        relit_shade_slots(i, stride, pc.camera, f, rgb, a);
    } else if (a != 0.0) {
        rgb = a * light(relit_surface(i, stride, pc.camera, false), f);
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
        store_pixel(i, sum, a, pc.display_scale, true, false, false);
    }
}

#endif
