// The parameters of one light and one blocker as the light kernel reads them (std430).
//
// Twin of `LightParams` / `BlockerParams` in compute/src/light/params.rs: the same fields in the
// same order, every member a vec4 / uvec4 (or an array of vec4), so std430 puts member k at byte
// 16 k with no padding rules to get wrong. The Rust test `params_layout_is_std430` checks the
// offsets; change both files together.
//
// The light's frame, colour, contribution multipliers and falloff are not here but in the push
// constants (light.comp `Push`): every pixel reads them, and on lavapipe (Mesa 22.3) a push
// constant is one scalar load while every storage-buffer value costs a load per invocation.
// What is here is read only by lights that have the component.
//
// Everything derived from the rig (the light frame, colour * intensity * 2^exposure, the falloff
// clamp's constants, the SH9 irradiance) is computed once on the host in f32 by the same
// functions the CPU reference uses, so GPU and reference start from the same bits.

#ifndef RELIT_LIGHT_PARAMS_GLSL
#define RELIT_LIGHT_PARAMS_GLSL

struct LightParams {
    vec4 shape_size;    // width, height, wedge, hedge (projection-plane units)
    vec4 shape_form;    // roundness, shearx, sheary, beamdistribution
    vec4 zrange;        // cuton, cutoff, nearedge, faredge (light-space z, world units)
    vec4 barndoors;     // left, right, top, bottom edges (projection plane, from the axis)
    vec4 noise;         // noiseamp, noisefreq, noiseoffset.x, noiseoffset.y
    vec4 shadowcolor;   // rgb: shadow colour; w: barn door softness
    vec4 area;          // rect: x width W, y height H (world units), z 1 / (2 W H), w unused
    uvec4 counts;       // x: blockers, y: linked ids, z: LINK_INCLUDE / LINK_EXCLUDE, w unused
    uvec4 images;       // cookie width, cookie height, environment width, environment height
    vec4 sh[9];         // dome: rgb SH9 coefficients of E(N) / pi (R&H 2001 A_l folded in)
    uvec4 bases;        // x: the light's first blocker, y: its first link id (in the dispatch's
                        // buffers: 0 for one light, where a light.comp MULTI batch's start), zw unused
};

// counts.z
const uint LINK_INCLUDE = 0u;
const uint LINK_EXCLUDE = 1u;

// A blocker in 4 vec4 loads; its plane normal normalize(cross(xaxis, yaxis)) is recomputed per
// pixel (cheaper on lavapipe than a fifth load, see light.comp).
struct BlockerParams {
    vec4 center;  // xyz: world-space centre; w: width (world units in the blocker plane)
    vec4 xaxis;   // xyz: unit blocker-plane x axis (world); w: height
    vec4 yaxis;   // xyz: unit blocker-plane y axis (world); w: wedge
    vec4 form;    // x: hedge, y: roundness
};

#endif
