// The surface response relit fixes for every light (docs/lights.md, "Units"): Lambert without
// 1/pi, GGX with height-correlated Smith visibility times pi, and the SH9 irradiance basis of the
// dome. CPU twin: compute/src/light/reference.rs (ggx_specular) and compute/src/light/sh.rs.

#ifndef RELIT_BRDF_GLSL
#define RELIT_BRDF_GLSL

const float PI = 3.14159265358979;

// v / |v|, written out rather than normalize(): drivers lower normalize() to an approximate
// inverse square root, while sqrt and division are correctly rounded, as in the reference.
vec3 unit(vec3 v) {
    return v / sqrt(dot(v, v));
}

// GGX (Trowbridge-Reitz) microfacet specular with the height-correlated Smith visibility term
// (Heitz 2014, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs", eq. 99;
// the form of Karis 2013 / Lagarde 2014), alpha = rough^2 clamped to >= 1e-3, reflectance Ks
// applied by the caller, no Fresnel, multiplied by pi to match relit's Lambert convention:
//   pi * D * Vis * N.L,  D = a2 / (pi ((N.H)^2 (a2 - 1) + 1)^2)
// so pi * D = a2 / (...)^2 (the two pi cancel; the reference does the same). 0 when N.L <= 0 or
// N.V <= 0. N, L, V unit, world space.
float ggx_specular(vec3 N, vec3 L, vec3 V, float rough) {
    float nl = dot(N, L);
    float nv = dot(N, V);
    if (nl <= 0.0 || nv <= 0.0) {
        return 0.0;
    }
    vec3 H = unit(L + V);
    float nh = max(dot(N, H), 0.0);
    float alpha = max(rough * rough, 1.0e-3);
    float a2 = alpha * alpha;
    float t = nh * nh * (a2 - 1.0) + 1.0;
    float pi_d = a2 / (t * t);
    float vis = 0.5 / (nl * sqrt(nv * nv * (1.0 - a2) + a2) + nv * sqrt(nl * nl * (1.0 - a2) + a2));
    return pi_d * vis * nl;
}

// Real SH basis, bands 0-2 (Ramamoorthi & Hanrahan 2001, "An Efficient Representation for
// Irradiance Environment Maps", eq. 3), in relit's world axes, order
// Y00, Y1-1 (y), Y10 (z), Y11 (x), Y2-2 (xy), Y2-1 (yz), Y20 (3z^2 - 1), Y21 (xz), Y22 (x^2 - y^2).
// Any orthonormal basis of the degree-2 polynomials gives the same irradiance; these constants
// must match SH_BASIS in compute/src/light/sh.rs bit for bit.
const float SH_C0 = 0.2820948;  // 1 / (2 sqrt(pi))
const float SH_C1 = 0.48860252;  // sqrt(3 / (4 pi))
const float SH_C2 = 1.0925485;   // sqrt(15 / (4 pi))
const float SH_C20 = 0.31539157; // sqrt(5 / (16 pi))
const float SH_C22 = 0.54627424; // sqrt(15 / (16 pi))

// E(N) / pi from the nine rgb coefficients (each already holds A_l L_lm / pi), clamped at 0:
// the order-2 truncation can ring below zero behind a bright, small source.
vec3 sh9_irradiance_over_pi(vec4 sh[9], vec3 n) {
    vec3 e = sh[0].rgb * SH_C0
           + sh[1].rgb * (SH_C1 * n.y)
           + sh[2].rgb * (SH_C1 * n.z)
           + sh[3].rgb * (SH_C1 * n.x)
           + sh[4].rgb * (SH_C2 * (n.x * n.y))
           + sh[5].rgb * (SH_C2 * (n.y * n.z))
           + sh[6].rgb * (SH_C20 * (3.0 * n.z * n.z - 1.0))
           + sh[7].rgb * (SH_C2 * (n.x * n.z))
           + sh[8].rgb * (SH_C22 * (n.x * n.x - n.y * n.y));
    return max(e, vec3(0.0));
}

#endif
