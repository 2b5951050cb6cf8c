// Writes one display pixel into `outp` (declared by the including kernel, before this file):
// RGBA8 (one uint, R in the low byte; sRGB or linear; the colour premultiplied by coverage, or
// divided by it first when `straight`: PNG's unassociated alpha) or RGBA16F (two uints:
// packHalf2x16 of (R, G) then (B, A); linear HDR, premultiplied). Shared by frame_display.comp and reduce.comp so the fused
// and the separate display paths give identical bytes. Needs display_common.glsl.

uint encode8(float c, float scale, bool srgb) {
    precise float exposed = c * scale;
    float v = saturate_finite(exposed);
    if (srgb) {
        v = srgb_encode(v);
    }
    return to_unorm8(v);
}

float finite_or_zero(float v) {
    return (isnan(v) || isinf(v)) ? 0.0 : v;
}

void store_pixel(uint i, vec3 rgb, float a, float scale, bool srgb, bool half_float, bool straight) {
    if (half_float) {
        // Linear HDR: exposure only; NaN and infinities become 0 so a file never carries them.
        precise vec3 e = rgb * scale;
        outp[2u * i] = packHalf2x16(vec2(finite_or_zero(e.r), finite_or_zero(e.g)));
        outp[2u * i + 1u] = packHalf2x16(vec2(finite_or_zero(e.b), saturate_finite(a)));
        return;
    }
    if (straight && a > 0.0) {
        // Unassociated: the colour of the covered part. Where nothing is covered it stays
        // (black: no surface gave it light).
        precise vec3 unassociated = rgb / a;
        rgb = unassociated;
    }
    uint packed = encode8(rgb.r, scale, srgb) | (encode8(rgb.g, scale, srgb) << 8) | (encode8(rgb.b, scale, srgb) << 16);
    packed |= to_unorm8(saturate_finite(a)) << 24;
    outp[i] = packed;
}
