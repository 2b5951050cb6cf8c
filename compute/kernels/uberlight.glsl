// Barzel's uberlight attenuation terms (Barzel 1997, "Lighting Controls for Computer
// Cinematography"; uberlight.sl in Advanced RenderMan), as docs/lights.md fixes them.
// CPU twin: compute/src/light/reference.rs (same names, same operation order).

#ifndef RELIT_UBERLIGHT_GLSL
#define RELIT_UBERLIGHT_GLSL

#include "brdf.glsl"

// smoothstep(e0, e1, x) = t^2 (3 - 2t), t = clamp((x - e0) / (e1 - e0), 0, 1), written out so the
// reference can repeat it. GLSL leaves e0 >= e1 undefined; relit makes a zero-width (or inverted)
// edge a hard step at e0: 0 below it, 1 from it on (wedge, hedge, nearedge, faredge or barn door
// softness of 0 give hard edges).
float soft_step(float e0, float e1, float x) {
    if (!(e0 < e1)) {
        return x < e0 ? 0.0 : 1.0;
    }
    float t = clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// The superellipse norm ((u)^re + (v)^re)^(1/re) of u, v >= 0, computed as
// m (1 + (min/max)^re)^(1/re) with m = max(u, v) so that it neither overflows nor underflows for
// large exponents (small roundness); 0 at the origin.
float superellipse_norm(float u, float v, float re) {
    float m = max(u, v);
    if (m == 0.0) {
        return 0.0;
    }
    float k = min(u, v) / m;
    return m * pow(1.0 + pow(k, re), 1.0 / re);
}

// Barzel's superellipse soft clip of the point (x, y) = (|p.x|, |p.y|): 0 inside the inner
// superellipse (semi-axes a, b), 1 outside the outer one (A, B), smooth between.
// roundness 0: clip = 1 - (1 - smoothstep(a, A, x)) (1 - smoothstep(b, B, y)).
// otherwise:   re = 2 / roundness, q = a b ((b x)^re + (a y)^re)^(-1/re),
//              r = A B ((B x)^re + (A y)^re)^(-1/re), clip = smoothstep(q, r, 1).
// With ki = norm(x/a, y/b) and ko = norm(x/A, y/B): q = 1/ki, r = 1/ko, so
// (1 - q) / (r - q) = ko (ki - 1) / (ki - ko). That form is used: it is finite at the origin
// (clip 0 there, as docs/lights.md says) and for huge exponents. ki == ko (no soft edge along this
// direction) is a hard step: clip = 1 from ki >= 1 on.
float superellipse_clip(float x, float y, float a, float b, float A, float B, float roundness) {
    if (roundness == 0.0) {
        return 1.0 - (1.0 - soft_step(a, A, x)) * (1.0 - soft_step(b, B, y));
    }
    float re = 2.0 / roundness;
    float ki = superellipse_norm(x / a, y / b, re);
    float ko = superellipse_norm(x / A, y / B, re);
    if (!(ko < ki)) {
        return ki < 1.0 ? 0.0 : 1.0;
    }
    float t = clamp(ko * (ki - 1.0) / (ki - ko), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// Distance falloff (docs/lights.md, "falloff"): beyond falloffdist (falloffdist / d)^falloff;
// inside it the uberlight's smooth clamp m exp(s (d / falloffdist)^beta) when m = maxintensity > 1
// (s = ln(1/m), beta = -falloff / s, precomputed on the host), else min(m, (falloffdist/d)^falloff).
// d == 0 gives the limit (m; min(m, 1) with falloff 0). Small integer exponents (0-3, the usual
// ones) use exact products rather than pow(), whose GPU error is several ULP: falloff 2 at d = 4,
// falloffdist 1 gives exactly 1/16. Written with selects: lavapipe flattens small branches and
// evaluates both sides anyway, so the power (fd / d)^e is computed once for both branches that
// use it.
float pow_falloff(float r, float e) {
    return (e == 0.0) ? 1.0
         : (e == 1.0) ? r
         : (e == 2.0) ? r * r
         : (e == 3.0) ? r * r * r
         : pow(r, e);
}

// e: falloff exponent, fd: falloffdist, m: maxintensity, s and beta: the smooth clamp's constants.
float distance_falloff(float d, float e, float fd, float m, float s, float beta) {
    if (d == 0.0) {
        return (e == 0.0) ? min(m, 1.0) : m;
    }
    float r = pow_falloff(fd / d, e);
    if (d > fd) {
        return r;
    }
    if (m > 1.0) {
        // pow(x, 0) and pow(0, y) are undefined in GLSL: beta == 0 (falloff 0) gives m exp(s) = 1.
        float xb = (beta == 0.0) ? 1.0 : pow(d / fd, beta);
        return m * exp(s * xb);
    }
    return min(m, r);
}

// One blocker (docs/lights.md, "blockers"): a superellipse card in the plane through `centre`
// spanned by the unit axes bx, by. The segment from P along `dir` (t in (0, 1), or (0, inf) when
// `unbounded`: towards a distant light) crosses the plane at most once; there the card's soft
// clip (0 inside width x height, 1 outside the wedge and hedge) is what passes. 1 where the
// segment does not cross it (parallel, or the plane is not between P and the light).
float blocker_clip(vec3 P, vec3 dir, bool unbounded, vec3 centre, vec3 bx, vec3 by, float width, float height,
                   float wedge, float hedge, float roundness) {
    vec3 nb = unit(cross(bx, by));
    float denom = dot(dir, nb);
    if (denom == 0.0) {
        return 1.0;  // parallel to the plane: never crosses it
    }
    float t = dot(centre - P, nb) / denom;
    if (t > 0.0 && (unbounded || t < 1.0)) {
        vec3 rel = P + t * dir - centre;
        float u = abs(dot(rel, bx));
        float v = abs(dot(rel, by));
        return superellipse_clip(u, v, width, height, width + wedge, height + hedge, roundness);
    }
    return 1.0;
}

#endif
