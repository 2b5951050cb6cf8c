#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// The built-in uberlight: one light's contribution to every pixel of a lighting cache,
// A * (diffuse + specular) in planar RGB (docs/lights.md is the normative description;
// compute/src/light/reference.rs is the CPU reference the tests compare this with, step for
// step). Emission Ke is not added here.
//
// It is written against the light-shader interface (docs/light-shaders.md) as a studio's shader
// is: `vec3 light(Surface s, LightFrame f)` below, inside light_main.glsl's kernel (the cache's
// bindings, the Surface, the loop over a pixel's slots, the FUSE variant). What it has of its
// own are its parameters, as a shader has its own: the push constants' multipliers and falloff,
// and per light its components' values, blockers, links, cookie and environment (bindings 7-9,
// 11, 12), and the variants below, which only its kernel compiles.
//
// One light per dispatch, or with MULTI several lights of one specialization, each into its own
// output (see MULTI). LIGHT_TYPE and COMPONENTS are specialization constants: every
// component is behind `if (HAS_X)` on a constant, so a pipeline compiled for a light carries only
// the code of its components (the Lpics macro-preprocessor specialization, done by the driver).
// Components a type does not allow (docs/lights.md, "Types") are compiled out as well. Three
// more constants make variants of the same code: FUSE (the edit path's frame in one dispatch),
// REDUCED (the frame budget's preview) and GENERAL (any light of the type, its components
// read at run time: what renders a light while its own pipeline is not compiled yet).
//
// Spaces: P, N, the light frame and the camera are world space; Q is light space (origin at the
// light, +z along the aim); p is the projection plane (spot: Q.xy / Q.z, distant: Q.xy, omni:
// longitude / latitude of Q in radians).

#include "light_params.glsl"
#include "light_main.glsl"
#include "uberlight.glsl"
#include "noise.glsl"

// model.rs LightType::code and Components bits.
layout(constant_id = 0) const uint LIGHT_TYPE = 0u;
layout(constant_id = 1) const uint COMPONENTS = 2047u;
// Constant 2 is FUSE (light_main.glsl).
// REDUCED = 1: the frame-budget preview of a moving light (docs/architecture.md, "Frame budget";
// upsample.comp finishes it). The grid is the image at 1/f resolution (f: bits 8-15 of the
// flags); each invocation shades the cache pixel at the centre of its f x f block, with unit
// materials (Kd, Ks and Kr read as 1) so what it writes is the light's reaching irradiance,
// split in diffuse and specular and divided by the pixel's coverage, which is smooth across
// textures: three planes of (lw * lh) words (diffuse RGB and specular RGB as half floats).
// upsample.comp
// multiplies them back by each full-resolution pixel's own materials. REDUCED = 0 compiles every part of this
// away: the full-resolution kernel is unchanged by it.
layout(constant_id = 3) const uint REDUCED = 0u;
// GENERAL = 1: the type's general kernel, compiled with every component the type allows
// (COMPONENTS) and taking the light's own components at run time from the flags' high half,
// so one pipeline renders any light of the type: it stands in while a light's own
// specialisation is not compiled yet (a component switched on during a drag), slower but with
// the same arithmetic on every path it takes (compute/tests/general_kernel.rs).
layout(constant_id = 4) const uint GENERAL = 0u;
// MULTI = 1: one dispatch renders up to MULTI_CAPACITY lights of this specialization (pc.light
// of them), each into its own output (bindings 13 and 18-24) with its own shadow mask (10 and
// 25-31): the per-light push constants come from the Batch uniform buffer (binding 32; one scalar
// load on lavapipe, as push constants are), their parameters, blockers and links from bindings
// 7-9 shared by the batch (LightParams.bases: where each light's blockers and links start). The
// front slot's surface is read from the cache once for all of them: what makes a batch cheaper
// than its lights one by one. The loop over the batch is unrolled, so each light's output and
// mask binding is a constant (lavapipe, 1000 lights at 720x301: 7.8 s of kernels unrolled, 10.2 s
// as a loop, 13.9 s one light a dispatch; the unrolled pipeline takes ~0.6 s to compile, see
// scheduler::BATCH_AFTER). Every light runs the same shading code on the same values as
// alone, so each output is bit-identical to its single-light dispatch
// (compute/tests/multi_light.rs). For caches without fragments and lights without cookie or
// environment (the scheduler sends the others alone).
// MULTI = 2, a summing batch: the batch's lights are runs of consecutive lights (the scheduler's
// partial-sum nodes whose items are all lights), flagged in their batch entry's flags
// (RELIT_FLAG_RUN_START on a run's first light, RELIT_FLAG_RUN_END on its last), and the light
// ending a run writes the run's sum, not itself, to its output: the sum starts from the run's
// first light and adds the others in order with the same f32 additions (precise) as reduce.comp
// does from their buffers, so a node summed here has the bits of one summed from its lights'
// own buffers. No other light writes anything: for lights without a buffer of their own (over
// the scheduler's buffer budget) it saves each light's store and the reduce step's loads.
// MULTI = 3, a tree batch: up to TREE_CAPACITY lights (pc.light of them), read one at a time
// from the Batch uniform buffer in a loop (not unrolled), sum into ONE output (binding 13) the
// way a subtree of the scheduler's partial-sum tree sums them: a stack machine whose program is
// the subtree's post-order. Each light's value is pushed; then its entry's adds (flags bits
// 8-15) pop the top two values and push their sum (the lower first: f32 additions in the order
// reduce.comp adds a node's items), so the stack ends with one value, the subtree's root, which
// is what a reduce step over buffers of its children would hold, bit for bit. With
// RELIT_FLAG_TREE_START in the dispatch's flags the stack starts with binding 14 (the cache's
// emission: the frame's or the cold sum's start). Neither a light nor an inner node is stored:
// for a frame where every light renders again and nothing is kept (a sequence with a cache per
// frame) the whole frame is one dispatch that reads the cache once. Lavapipe runs both sides of
// every branch, so the unrolled batches pay for all 8 lights whatever their count, while this
// loop runs its count exactly (lavapipe at 720x301: ~17 ms + ~1.65 ms a light, against ~24 ms
// for an unrolled batch of any size; the uniform buffer's entries are loaded lane by lane with a
// dynamic index). The stack is TREE_STACK registers shifted on every push and pop (an indexed
// array would be loaded lane by lane too); the host checks a program's depth. No shadow mask is
// bound.
// Over a fragment cache (light_main.glsl FRAGMENTS = 1) a tree batch shades each light over all
// the pixel's slots (relit_shade_slots, the surfaces read again for each light, as one light's
// dispatch reads them), with the bits of one light's dispatch; MULTI = 1 and 2 shade front slots
// only (the scheduler sends a fragment cache's lights alone or in tree batches).
layout(constant_id = 5) const uint MULTI = 0u;
const uint MULTI_CAPACITY = 8u;
const uint TREE_CAPACITY = 128u;
const uint TREE_STACK = 8u;

const uint T_SPOT = 0u;
const uint T_OMNI = 1u;
const uint T_DISTANT = 2u;
const uint T_RECT = 3u;
const uint T_DOME = 4u;

const uint C_SHAPE = 1u;
const uint C_ZRANGE = 2u;
const uint C_FALLOFF = 4u;
const uint C_BARNDOORS = 8u;
const uint C_COOKIE = 16u;
const uint C_NOISE = 32u;
const uint C_BLOCKERS = 64u;
const uint C_SHADOW = 128u;
const uint C_LINKING = 256u;
const uint C_SPECULAR = 512u;
const uint C_DIFFUSE = 1024u;

const bool IS_SPOT = LIGHT_TYPE == T_SPOT;
const bool IS_OMNI = LIGHT_TYPE == T_OMNI;
const bool IS_DISTANT = LIGHT_TYPE == T_DISTANT;
const bool IS_RECT = LIGHT_TYPE == T_RECT;
const bool IS_DOME = LIGHT_TYPE == T_DOME;

// docs/lights.md "Types": which components each type has, as sets of type bits. Every HAS_X is
// one comparison of an integer specialization-constant expression: glslang turns `&&` / `||`
// between specialization constants into short-circuit control flow whose result does not
// dominate later uses (invalid SPIR-V that lavapipe miscompiles), so the sets are combined by
// multiplying bit masks instead: (component bit) * (type bit & types having it) != 0.
const uint TYPE_BIT = 1u << LIGHT_TYPE;
const uint POINT_TYPES = (1u << T_SPOT) | (1u << T_OMNI) | (1u << T_DISTANT);
const uint PROJECTING_TYPES = (1u << T_SPOT) | (1u << T_DISTANT);  // have a projection plane
const uint NON_DOME_TYPES = POINT_TYPES | (1u << T_RECT);
const uint FALLOFF_TYPES = (1u << T_SPOT) | (1u << T_OMNI) | (1u << T_RECT);
const uint ALL_TYPES = NON_DOME_TYPES | (1u << T_DOME);

const bool SPEC_HAS_SHAPE = (COMPONENTS & C_SHAPE) * (TYPE_BIT & PROJECTING_TYPES) != 0u;
const bool SPEC_HAS_ZRANGE = (COMPONENTS & C_ZRANGE) * (TYPE_BIT & NON_DOME_TYPES) != 0u;
const bool SPEC_HAS_FALLOFF = (COMPONENTS & C_FALLOFF) * (TYPE_BIT & FALLOFF_TYPES) != 0u;
const bool SPEC_HAS_BARNDOORS = (COMPONENTS & C_BARNDOORS) * (TYPE_BIT & PROJECTING_TYPES) != 0u;
const bool SPEC_HAS_COOKIE = (COMPONENTS & C_COOKIE) * (TYPE_BIT & PROJECTING_TYPES) != 0u;
const bool SPEC_HAS_NOISE = (COMPONENTS & C_NOISE) * (TYPE_BIT & POINT_TYPES) != 0u;
const bool SPEC_HAS_BLOCKERS = (COMPONENTS & C_BLOCKERS) * (TYPE_BIT & NON_DOME_TYPES) != 0u;
const bool SPEC_HAS_SHADOW = (COMPONENTS & C_SHADOW) * (TYPE_BIT & NON_DOME_TYPES) != 0u;
const bool SPEC_HAS_LINKING = (COMPONENTS & C_LINKING) * (TYPE_BIT & ALL_TYPES) != 0u;
const bool SPEC_HAS_SPECULAR = (COMPONENTS & C_SPECULAR) * (TYPE_BIT & ALL_TYPES) != 0u;
const bool SPEC_HAS_DIFFUSE = (COMPONENTS & C_DIFFUSE) * (TYPE_BIT & ALL_TYPES) != 0u;

// Bindings 0-6, 10 and 13-17 are light_main.glsl's (the cache, the shadow mask, the output, FUSE's
// and the slot links).
layout(std430, set = 0, binding = 7) readonly buffer Lights { LightParams lights[]; };
layout(std430, set = 0, binding = 8) readonly buffer Blockers { BlockerParams blockers[]; };
layout(std430, set = 0, binding = 9) readonly buffer Links { uint links[]; };
// Cookie and environment: width * height texels, row 0 at the top, each a vec4 (rgb, w unused)
// so that a texel is one 16-byte load.
layout(std430, set = 0, binding = 11) readonly buffer Cookie { vec4 cookie_texels[]; };
layout(std430, set = 0, binding = 12) readonly buffer Environment { vec4 env_texels[]; };
// REDUCED: the output's packed planes, as words (light_main.glsl's Result, the same binding).
layout(std430, set = 0, binding = 13) writeonly buffer ResultWords { uint result_words[]; };
// MULTI: lights 1-7's outputs and shadow masks (light 0's are bindings 13 and 10).
layout(std430, set = 0, binding = 18) writeonly buffer Result1 { float result1[]; };
layout(std430, set = 0, binding = 19) writeonly buffer Result2 { float result2[]; };
layout(std430, set = 0, binding = 20) writeonly buffer Result3 { float result3[]; };
layout(std430, set = 0, binding = 21) writeonly buffer Result4 { float result4[]; };
layout(std430, set = 0, binding = 22) writeonly buffer Result5 { float result5[]; };
layout(std430, set = 0, binding = 23) writeonly buffer Result6 { float result6[]; };
layout(std430, set = 0, binding = 24) writeonly buffer Result7 { float result7[]; };
layout(std430, set = 0, binding = 25) readonly buffer ShadowMask1 { float shadow_mask1[]; };
layout(std430, set = 0, binding = 26) readonly buffer ShadowMask2 { float shadow_mask2[]; };
layout(std430, set = 0, binding = 27) readonly buffer ShadowMask3 { float shadow_mask3[]; };
layout(std430, set = 0, binding = 28) readonly buffer ShadowMask4 { float shadow_mask4[]; };
layout(std430, set = 0, binding = 29) readonly buffer ShadowMask5 { float shadow_mask5[]; };
layout(std430, set = 0, binding = 30) readonly buffer ShadowMask6 { float shadow_mask6[]; };
layout(std430, set = 0, binding = 31) readonly buffer ShadowMask7 { float shadow_mask7[]; };

// What one light of a dispatch reads: the push constants' layout (light_main.glsl Push; std140
// lays it out as std430 does: every vec3 is followed by a float), so the host writes the same
// LightPush values.
struct LightPush {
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
};
// MULTI: light k's push constants (its `light` is its index in bindings 7-9's buffers).
// TREE_CAPACITY entries of 128 bytes: 16 KiB, the uniform buffer range every Vulkan device
// offers; the unrolled batches use the first MULTI_CAPACITY.
layout(std140, set = 0, binding = 32) uniform Batch { LightPush batch[TREE_CAPACITY]; };

// The light being shaded: pc's fields, or batch[k] for the k-th light of a MULTI dispatch.
LightPush cur;
// MULTI: which light of the batch `cur` is.
uint g_k = 0u;

// The flags' low bits are light_main.glsl's RELIT_FLAG_*, MULTI = 2's run bits and MULTI = 3's
// start bit (the dispatch's flags):
const uint RELIT_FLAG_RUN_START = 2u;
const uint RELIT_FLAG_RUN_END = 4u;
const uint RELIT_FLAG_TREE_START = 16u;
// MULTI = 3: bits 8-15 of a light's entry's flags are the additions after its push.
const uint TREE_ADDS_SHIFT = 8u;
// REDUCED: bits 8-15 of the flags are the reduction factor f (>= 2).
const uint REDUCED_SHIFT = 8u;
// GENERAL: bits 16-26 of the flags are the light's components (the Components bits).
const uint COMPONENTS_SHIFT = 16u;

// Whether the light has component `c`: the specialisation's constant, and for the general kernel
// also the light's own bit.
bool on(uint c) {
    return GENERAL == 0u || ((cur.flags >> COMPONENTS_SHIFT) & c) != 0u;
}
#define HAS_SHAPE (SPEC_HAS_SHAPE && on(C_SHAPE))
#define HAS_ZRANGE (SPEC_HAS_ZRANGE && on(C_ZRANGE))
#define HAS_FALLOFF (SPEC_HAS_FALLOFF && on(C_FALLOFF))
#define HAS_BARNDOORS (SPEC_HAS_BARNDOORS && on(C_BARNDOORS))
#define HAS_COOKIE (SPEC_HAS_COOKIE && on(C_COOKIE))
#define HAS_NOISE (SPEC_HAS_NOISE && on(C_NOISE))
#define HAS_BLOCKERS (SPEC_HAS_BLOCKERS && on(C_BLOCKERS))
#define HAS_SHADOW (SPEC_HAS_SHADOW && on(C_SHADOW))
#define HAS_LINKING (SPEC_HAS_LINKING && on(C_LINKING))
#define HAS_SPECULAR (SPEC_HAS_SPECULAR && on(C_SPECULAR))
#define HAS_DIFFUSE (SPEC_HAS_DIFFUSE && on(C_DIFFUSE))
const bool DEMOD = REDUCED != 0u;
// REDUCED: the diffuse and specular parts of the last light() (unit materials).
vec3 g_diffuse = vec3(0.0);
vec3 g_specular = vec3(0.0);

// The shadow mask of the light being shaded, at slot i.
float mask_at(uint i) {
    if (MULTI == 0u || g_k == 0u) {
        return shadow_mask[i];
    } else if (g_k == 1u) {
        return shadow_mask1[i];
    } else if (g_k == 2u) {
        return shadow_mask2[i];
    } else if (g_k == 3u) {
        return shadow_mask3[i];
    } else if (g_k == 4u) {
        return shadow_mask4[i];
    } else if (g_k == 5u) {
        return shadow_mask5[i];
    } else if (g_k == 6u) {
        return shadow_mask6[i];
    }
    return shadow_mask7[i];
}

// This light's component parameters (binding 7).
#define LP lights[cur.light]

// Light linking: whether object `id` receives this light.
bool linked(uint id) {
    uvec4 counts = LP.counts;
    bool found = false;
    for (uint k = 0u; k < counts.y && !found; ++k) {
        found = links[LP.bases.y + k] == id;
    }
    return (counts.z == LINK_EXCLUDE) ? !found : found;
}

// Blockers: each blocker of the light (uberlight.glsl blocker_clip) multiplies what reaches P
// along `dir`.
float blocker_attenuation(vec3 P, vec3 dir, bool unbounded) {
    float atten = 1.0;
    uint count = LP.counts.x;
    for (uint k = 0u; k < count; ++k) {
        vec4 c = blockers[LP.bases.x + k].center;
        vec4 bx = blockers[LP.bases.x + k].xaxis;
        vec4 by = blockers[LP.bases.x + k].yaxis;
        vec4 f = blockers[LP.bases.x + k].form;
        atten *= blocker_clip(P, dir, unbounded, c.xyz, bx.xyz, by.xyz, c.w, bx.w, by.w, f.x, f.y);
    }
    return atten;
}

// Bilinear lookup between texel centres of an RGB image, rows from the top.
// Cookie: clamped at the border, black outside [0,1]^2. Environment: wraps in u (longitude),
// clamped in v (latitude).
vec3 texel(uint image, uint w, int x, int y) {
    uint k = uint(y) * w + uint(x);
    return (image == 0u) ? cookie_texels[k].rgb : env_texels[k].rgb;
}

vec3 bilinear(uint image, uint w, uint h, float u, float v, bool wrap_u) {
    float x = u * float(w) - 0.5;
    float y = v * float(h) - 0.5;
    float x0f = floor(x);
    float y0f = floor(y);
    float fx = x - x0f;
    float fy = y - y0f;
    int iw = int(w);
    int ih = int(h);
    int x0 = int(x0f);
    int y0 = int(y0f);
    int x1 = x0 + 1;
    int y1 = y0 + 1;
    if (wrap_u) {
        // u in [0, 1] puts x0 in [-1, w - 1] and x1 in [0, w]: one period at most. (GLSL's %
        // is undefined for negative operands.) The clamp below guards u a rounding outside.
        x0 = (x0 < 0) ? x0 + iw : x0;
        x1 = (x1 >= iw) ? x1 - iw : x1;
    }
    x0 = clamp(x0, 0, iw - 1);
    x1 = clamp(x1, 0, iw - 1);
    y0 = clamp(y0, 0, ih - 1);
    y1 = clamp(y1, 0, ih - 1);
    vec3 t00 = texel(image, w, x0, y0);
    vec3 t10 = texel(image, w, x1, y0);
    vec3 t01 = texel(image, w, x0, y1);
    vec3 t11 = texel(image, w, x1, y1);
    vec3 top = t00 + fx * (t10 - t00);
    vec3 bottom = t01 + fx * (t11 - t01);
    return top + fy * (bottom - top);
}

vec3 cookie_lookup(vec2 p, float A, float B) {
    float u = 0.5 + 0.5 * p.x / A;
    float v = 0.5 - 0.5 * p.y / B;
    if (!(u >= 0.0 && u <= 1.0 && v >= 0.0 && v <= 1.0)) {
        return vec3(0.0);
    }
    uvec4 images = LP.images;
    return bilinear(0u, images.x, images.y, u, v, false);
}

// Lat-long of a world direction (+Y up): u = 0.5 + atan2(x, -z) / (2 pi), v = acos(y) / pi.
// acos(y) is evaluated as atan2(|(x, z)|, y): equal for a unit d, accurate near the poles, and
// lavapipe's acos is a short polynomial (~5e-5 rad) while its atan is good to ~1e-6.
vec3 env_lookup(vec3 d) {
    float u = 0.5 + atan(d.x, -d.z) / (2.0 * PI);
    float v = atan(sqrt(d.x * d.x + d.z * d.z), d.y) / PI;
    uvec4 images = LP.images;
    return bilinear(1u, images.z, images.w, u, v, true);
}

// The shadow mask at s (MULTI: the light's own mask binding; the library's shadow() reads the
// dispatch's one).
float shadow_value(Surface s) {
    return ((cur.flags & RELIT_FLAG_SHADOW_MASK) != 0u) ? mask_at(s.slot) : 1.0;
}

// mix(shadowcolor, 1, m), written out as in the reference.
vec3 shadow_tint(float m) {
    vec3 sc = LP.shadowcolor.rgb;
    return sc + (vec3(1.0) - sc) * m;
}

// Spot, omni and distant: a point (or direction) source with the uberlight attenuations.
// A distant light reaches points on both sides of its position (only its z range limits it);
// docs/lights.md cuts off Q.z <= 0 for spot and rect lights only.
vec3 shade_point(Surface s, LightFrame f) {
    vec3 P = s.P;
    vec3 d = P - f.position;
    vec3 Q = vec3(dot(d, f.x), dot(d, f.y), dot(d, f.z));
    if (IS_SPOT && Q.z <= 0.0) {
        return vec3(0.0);  // behind the spot
    }
    float dist = sqrt(dot(d, d));
    if (!IS_DISTANT && dist == 0.0) {
        return vec3(0.0);  // at the light itself: no direction
    }
    vec3 L = IS_DISTANT ? -f.z : -d / dist;

    vec2 p = vec2(0.0);
    if (IS_SPOT) {
        p = Q.xy / Q.z;
    } else if (IS_DISTANT) {
        p = Q.xy;
    } else if (HAS_NOISE) {
        // Omni: longitude around light-space y (0 along the aim) and latitude, in radians, so
        // that near the aim axis p matches a spot's tangent plane and noisefreq means the same.
        float h = sqrt(Q.x * Q.x + Q.z * Q.z);
        p = vec2(h > 0.0 ? atan(Q.x, Q.z) : 0.0, atan(Q.y, h));
    }

    float atten = 1.0;
    // Outer frustum half-sizes for the cookie; [-1, 1]^2 without a shape.
    float outer_a = 1.0;
    float outer_b = 1.0;
    if (HAS_SHAPE) {
        vec4 size = LP.shape_size;
        vec4 form = LP.shape_form;
        p -= form.yz;
        outer_a = size.x + size.z;
        outer_b = size.y + size.w;
        atten *= 1.0 - superellipse_clip(abs(p.x), abs(p.y), size.x, size.y, outer_a, outer_b, form.x);
        if (IS_SPOT && form.w != 0.0) {
            atten *= pow(Q.z / dist, form.w);  // beamdistribution
        }
    }
    if (HAS_ZRANGE) {
        vec4 z = LP.zrange;
        atten *= soft_step(z.x - z.z, z.x, Q.z) * (1.0 - soft_step(z.y, z.y + z.w, Q.z));
    }
    if (HAS_FALLOFF) {
        atten *= distance_falloff(dist, cur.falloff, cur.falloffdist, cur.maxintensity, cur.falloff_s,
                                  cur.falloff_beta);
    }
    if (HAS_BARNDOORS) {
        vec4 b = LP.barndoors;
        float soft = LP.shadowcolor.w;
        atten *= (1.0 - soft_step(b.x, b.x + soft, -p.x)) * (1.0 - soft_step(b.y, b.y + soft, p.x))
               * (1.0 - soft_step(b.z, b.z + soft, p.y)) * (1.0 - soft_step(b.w, b.w + soft, -p.y));
    }
    if (atten == 0.0) {
        return vec3(0.0);  // outside the cone, range or doors: skip the rest
    }
    if (HAS_NOISE) {
        vec4 nz = LP.noise;
        // precise: the reference multiplies, then adds (no FMA), and noise2 is bit-exact.
        precise vec2 np = nz.y * p + nz.zw;
        atten *= max(0.0, 1.0 + nz.x * noise2(np));
    }
    if (HAS_BLOCKERS) {
        atten *= blocker_attenuation(P, IS_DISTANT ? L : -d, IS_DISTANT);
    }
    vec3 C = f.color * atten;
    if (HAS_COOKIE) {
        C *= cookie_lookup(p, outer_a, outer_b);
    }
    float m = HAS_SHADOW ? shadow_value(s) : 1.0;

    vec3 rgb = vec3(0.0);
    if (HAS_DIFFUSE) {
        vec3 diff = s.Kd * lambert(s, L) * C;
        if (HAS_SHADOW) {
            diff *= shadow_tint(m);
        }
        rgb += diff * cur.diffuse;
        g_diffuse = rgb;
    }
    if (HAS_SPECULAR) {
        vec3 spec = s.Ks * specular(s, L) * C * m * cur.specular;
        rgb += spec;
        g_specular = spec;
    }
    return rgb;
}

// Rect area light: one-sided, W x H centred at the light position in its x-y plane, emitting
// towards +z, intensity spread evenly over the area, each element Lambertian (cos theta_e).
vec3 shade_rect(Surface s, LightFrame f) {
    vec3 P = s.P;
    vec3 pos = f.position;
    vec3 ax = f.x;
    vec3 ay = f.y;
    vec3 az = f.z;
    vec3 d = P - pos;
    float qz = dot(d, az);
    if (qz <= 0.0) {
        return vec3(0.0);  // behind the emitting face
    }
    float dist = sqrt(dot(d, d));
    float atten = 1.0;
    if (HAS_ZRANGE) {
        vec4 z = LP.zrange;
        atten *= soft_step(z.x - z.z, z.x, qz) * (1.0 - soft_step(z.y, z.y + z.w, qz));
    }
    if (HAS_FALLOFF) {
        atten *= distance_falloff(dist, cur.falloff, cur.falloffdist, cur.maxintensity, cur.falloff_s,
                                  cur.falloff_beta);  // from the centre
    }
    if (atten == 0.0) {
        return vec3(0.0);
    }
    if (HAS_BLOCKERS) {
        atten *= blocker_attenuation(P, -d, false);  // through the centre
    }
    vec3 C = f.color * atten;
    float m = HAS_SHADOW ? shadow_value(s) : 1.0;
    vec3 N = s.N;
    vec4 area = LP.area;
    float hw = 0.5 * area.x;
    float hh = 0.5 * area.y;

    vec3 rgb = vec3(0.0);
    if (HAS_DIFFUSE) {
        // Lambert's polygon formula (Lambert 1760; Arvo 1995, "Applications of Irradiance
        // Tensors"): the form factor of the rectangle, clipped to the surface's upper hemisphere
        // (Sutherland-Hodgman against the plane N.v = 0), is (1/2pi) sum_i angle_i N.unit(v_i x
        // v_{i+1}). Corners are wound so that the sum is positive seen from the lit side. (The
        // docs' light frame is left-handed: x = cross(z, up), y = cross(x, z) give x X y = -z.)
        // angle_i = atan2(|v_i x v_{i+1}|, v_i . v_{i+1}), accurate for the small angles of a
        // distant light (acos is not).
        vec3 corner[4];
        corner[0] = pos - hw * ax - hh * ay - P;
        corner[1] = pos + hw * ax - hh * ay - P;
        corner[2] = pos + hw * ax + hh * ay - P;
        corner[3] = pos - hw * ax + hh * ay - P;
        vec3 poly[5];
        uint count = 0u;
        for (uint k = 0u; k < 4u; ++k) {
            vec3 a = corner[k];
            vec3 b = corner[(k + 1u) & 3u];
            float ha = dot(a, N);
            float hb = dot(b, N);
            if (ha >= 0.0) {
                poly[count] = a;
                count += 1u;
            }
            if ((ha >= 0.0) != (hb >= 0.0)) {
                poly[count] = a + (ha / (ha - hb)) * (b - a);
                count += 1u;
            }
        }
        float sum = 0.0;
        if (count >= 3u) {
            for (uint k = 0u; k < count; ++k) {
                vec3 a = poly[k];
                vec3 b = poly[(k + 1u) % count];
                vec3 c = cross(a, b);
                float lc = sqrt(dot(c, c));
                if (lc > 0.0) {
                    sum += atan(lc, dot(a, b)) * (dot(N, c) / lc);
                }
            }
        }
        // Kd * C * (pi / (W H)) * sum / (2 pi) = Kd * C * sum / (2 W H); area.z = 1 / (2 W H).
        vec3 diff = s.Kd * (max(sum, 0.0) * area.z) * C;
        if (HAS_SHADOW) {
            diff *= shadow_tint(m);
        }
        rgb += diff * cur.diffuse;
        g_diffuse = rgb;
    }
    if (HAS_SPECULAR) {
        // 8 x 8 stratified samples at the cell centres, each a point light of intensity
        // I cos(theta_e) / 64 with the inverse square of its distance (the area integral's
        // 1/r^2, as in the analytic diffuse), through the same GGX as the point lights.
        float sum = 0.0;
        for (uint jy = 0u; jy < 8u; ++jy) {
            float oy = ((float(jy) + 0.5) / 8.0 - 0.5) * area.y;
            for (uint jx = 0u; jx < 8u; ++jx) {
                float ox = ((float(jx) + 0.5) / 8.0 - 0.5) * area.x;
                vec3 ls = pos + ox * ax + oy * ay - P;
                float d2 = dot(ls, ls);
                float dl = sqrt(d2);
                vec3 L = ls / dl;
                float cos_e = -dot(L, az);
                if (cos_e > 0.0) {
                    sum += specular(s, L) * (cos_e / d2);
                }
            }
        }
        vec3 spec = s.Ks * (sum / 64.0) * C * m * cur.specular;
        rgb += spec;
        g_specular = spec;
    }
    return rgb;
}

// Dome: SH9 irradiance diffuse and a mirror reflection of the environment, both scaled by ao.
vec3 shade_dome(Surface s, LightFrame f) {
    vec3 N = s.N;
    float ao = s.ao;
    vec3 C = f.color;
    vec3 rgb = vec3(0.0);
    if (HAS_DIFFUSE) {
        vec3 e = sh9_irradiance_over_pi(LP.sh, N);
        rgb += s.Kd * ao * C * e * cur.diffuse;
        g_diffuse = rgb;
    }
    if (HAS_SPECULAR) {
        vec3 V = s.V;
        vec3 R = 2.0 * dot(N, V) * N - V;  // reflect(-V, N)
        vec3 spec = s.Kr * C * env_lookup(R) * ao * cur.specular;
        rgb += spec;
        g_specular = spec;
    }
    return rgb;
}

// The uberlight as a light function (light_main.glsl): one slot's diffuse + specular (not yet
// weighted), 0 for an object unlinked from the light.
vec3 light(Surface s, LightFrame f) {
    g_diffuse = vec3(0.0);
    g_specular = vec3(0.0);
    if (HAS_LINKING && !linked(s.id)) {
        return vec3(0.0);
    }
    if (IS_DOME) {
        return shade_dome(s, f);
    } else if (IS_RECT) {
        return shade_rect(s, f);
    }
    return shade_point(s, f);
}

// The frame of `cur`, the light being shaded.
LightFrame frame_of_cur() {
    return LightFrame(cur.position, cur.axis_x, cur.axis_y, cur.axis_z, cur.color);
}

// REDUCED: one sample of the preview grid (see REDUCED), the pixel's slots front to back.
void main_reduced() {
    uint f = (pc.flags >> REDUCED_SHIFT) & 0xffu;
    uint lw = (pc.width + f - 1u) / f;
    uint lh = (pc.height + f - 1u) / f;
    uvec2 g = gl_GlobalInvocationID.xy;
    if (g.x >= lw || g.y >= lh) {
        return;
    }
    LightFrame frame = frame_of_cur();
    uint stride = pc.slots;
    uint x = min(g.x * f + f / 2u, pc.width - 1u);
    uint y = min(g.y * f + f / 2u, pc.height - 1u);
    uint i = y * pc.width + x;
    uint L = pc.pixels;  // lw * lh: the output's plane stride
    uint o = g.y * lw + g.x;
    float a = cache_misc[2u * stride + i];
    vec3 d = vec3(0.0);
    vec3 sp = vec3(0.0);
    // Unit materials (see REDUCED).
    Surface front = relit_surface(i, stride, pc.camera, true);
    if (a != 0.0) {
        light(front, frame);
        d = a * g_diffuse;
        sp = a * g_specular;
    }
    if ((pc.flags & RELIT_FLAG_FRAGMENTS) != 0u) {
        for (uint s = slot_next[i]; s != 0u; s = slot_next[s]) {
            float w = cache_misc[2u * stride + s];
            a += w;
            if (w != 0.0) {
                light(relit_surface(s, stride, pc.camera, true), frame);
                d += w * g_diffuse;
                sp += w * g_specular;
            }
        }
    }
    if (a > 0.0) {
        d /= a;
        sp /= a;
    }
    // The irradiance as half floats, three words: (diffuse r, g), (diffuse b, specular r),
    // (specular g, b). Each full-resolution pixel reads four samples: half the loads of floats.
    result_words[o] = pack_half2_finite(d.rg);
    result_words[L + o] = pack_half2_finite(vec2(d.b, sp.r));
    result_words[2u * L + o] = pack_half2_finite(sp.gb);
}

// Light k's output at pixel i (MULTI: its own binding).
void store_light(uint k, uint i, uint n, vec3 rgb) {
    if (MULTI == 0u || k == 0u) {
        result[i] = rgb.r;
        result[n + i] = rgb.g;
        result[2u * n + i] = rgb.b;
    } else if (k == 1u) {
        result1[i] = rgb.r;
        result1[n + i] = rgb.g;
        result1[2u * n + i] = rgb.b;
    } else if (k == 2u) {
        result2[i] = rgb.r;
        result2[n + i] = rgb.g;
        result2[2u * n + i] = rgb.b;
    } else if (k == 3u) {
        result3[i] = rgb.r;
        result3[n + i] = rgb.g;
        result3[2u * n + i] = rgb.b;
    } else if (k == 4u) {
        result4[i] = rgb.r;
        result4[n + i] = rgb.g;
        result4[2u * n + i] = rgb.b;
    } else if (k == 5u) {
        result5[i] = rgb.r;
        result5[n + i] = rgb.g;
        result5[2u * n + i] = rgb.b;
    } else if (k == 6u) {
        result6[i] = rgb.r;
        result6[n + i] = rgb.g;
        result6[2u * n + i] = rgb.b;
    } else {
        result7[i] = rgb.r;
        result7[n + i] = rgb.g;
        result7[2u * n + i] = rgb.b;
    }
}

// MULTI: pc.light lights (see MULTI), front slots only: the slot's Surface is read once for
// all of them. (A FRAGMENTS variant here, a second call of light() in the unrolled loop, made
// every light pipeline's compile 15-20% slower: lavapipe inlines before it drops the dead
// variant.)
void main_multi() {
    uint n = pc.pixels;
    uint stride = pc.slots;
    uint i = relit_pixel_index(gl_GlobalInvocationID.xy);
    if (i == RELIT_NO_PIXEL) {
        return;
    }
    float a = cache_misc[2u * stride + i];
    // Every light of a batch sees the same camera (one cache).
    Surface s = relit_surface(i, stride, batch[0].camera, false);
    uint count = min(pc.light, MULTI_CAPACITY);
    // MULTI = 2: the current run's sum.
    precise vec3 run = vec3(0.0);
    [[unroll]] for (uint k = 0u; k < MULTI_CAPACITY; ++k) {
        if (k < count) {
            g_k = k;
            cur = batch[k];
            // As relit_shade_pixel does for one light (precise: no FMA, the same bits).
            precise vec3 rgb = vec3(0.0);
            if (a != 0.0) {
                rgb = a * light(s, frame_of_cur());
            }
            if (MULTI == 2u) {
                run = ((cur.flags & RELIT_FLAG_RUN_START) != 0u) ? rgb : run + rgb;
                if ((cur.flags & RELIT_FLAG_RUN_END) != 0u) {
                    store_light(k, i, n, run);
                }
            } else {
                store_light(k, i, n, rgb);
            }
        }
    }
}

// MULTI = 3: the tree batch's stack machine (see MULTI).
void main_tree() {
    uint n = pc.pixels;
    uint stride = pc.slots;
    uint i = relit_pixel_index(gl_GlobalInvocationID.xy);
    if (i == RELIT_NO_PIXEL) {
        return;
    }
    float a = cache_misc[2u * stride + i];
    Surface s = relit_surface(i, stride, batch[0].camera, false);
    // The stack: `top` over s0 (next), s1, ..., s6 (deepest). Values under the bottom are never
    // read (the host checks every program).
    precise vec3 top = vec3(0.0);
    precise vec3 s0 = vec3(0.0);
    precise vec3 s1 = vec3(0.0);
    precise vec3 s2 = vec3(0.0);
    precise vec3 s3 = vec3(0.0);
    precise vec3 s4 = vec3(0.0);
    precise vec3 s5 = vec3(0.0);
    precise vec3 s6 = vec3(0.0);
    if ((pc.flags & RELIT_FLAG_TREE_START) != 0u) {
        top = vec3(cold[i], cold[n + i], cold[2u * n + i]);
    }
    uint count = min(pc.light, TREE_CAPACITY);
    vec3 camera = batch[0].camera;
    for (uint k = 0u; k < count; ++k) {
        cur = batch[k];
        // As relit_shade_pixel does for one light, the pixel's further fragments included
        // (their surfaces read again for each light; precise: no FMA, the same bits).
        precise vec3 rgb = vec3(0.0);
        if (FRAGMENTS != 0u) {
            float weights;
            relit_shade_slots(i, stride, camera, frame_of_cur(), rgb, weights);
        } else if (a != 0.0) {
            rgb = a * light(s, frame_of_cur());
        }
        s6 = s5;
        s5 = s4;
        s4 = s3;
        s3 = s2;
        s2 = s1;
        s1 = s0;
        s0 = top;
        top = rgb;
        uint adds = (cur.flags >> TREE_ADDS_SHIFT) & 0xffu;
        for (uint j = 0u; j < adds; ++j) {
            top = s0 + top;
            s0 = s1;
            s1 = s2;
            s2 = s3;
            s3 = s4;
            s4 = s5;
            s5 = s6;
        }
    }
    result[i] = top.r;
    result[n + i] = top.g;
    result[2u * n + i] = top.b;
}

void main() {
    if (MULTI == 3u) {
        main_tree();
        return;
    }
    if (MULTI != 0u) {
        main_multi();
        return;
    }
    cur = LightPush(pc.width, pc.height, pc.pixels, pc.light, pc.flags, pc.diffuse, pc.specular, pc.falloff,
                    pc.position, pc.falloffdist, pc.axis_x, pc.maxintensity, pc.axis_y, pc.falloff_s, pc.axis_z,
                    pc.falloff_beta, pc.color, pc.display_scale, pc.camera, pc.slots);
    if (DEMOD) {
        main_reduced();
        return;
    }
    relit_shade_pixel(frame_of_cur());
}
