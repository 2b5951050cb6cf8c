// Display helpers shared by display.comp and frame_display.comp (CPU twin: compute/src/display.rs).

// NaN -> 0, then clamp to [0, 1]. GLSL leaves clamp(NaN) undefined, so the NaN test comes first;
// +inf clamps to 1 and -inf to 0.
float saturate_finite(float v) {
    return isnan(v) ? 0.0 : clamp(v, 0.0, 1.0);
}

// IEC 61966-2-1:1999 sRGB encoding (the exact piecewise curve, not a 2.2 gamma): linear segment
// of slope 12.92 below 0.0031308, else 1.055 * v^(1/2.4) - 0.055. Input and output in [0, 1].
float srgb_encode(float v) {
    precise float lo = 12.92 * v;
    precise float hi = 1.055 * pow(v, 1.0 / 2.4) - 0.055;
    return v <= 0.0031308 ? lo : hi;
}

// Round to nearest: floor(v * 255 + 0.5) for v in [0, 1], so 0.5/255 rounds up.
uint to_unorm8(float v) {
    precise float scaled = v * 255.0 + 0.5;
    return uint(floor(scaled));
}


// Two values as half floats in one word, for the frame-budget preview's planes (light.comp's
// REDUCED output, upsample.comp's materials): NaN becomes 0 and magnitudes clamp to the largest
// half (65504), so no word holds a NaN or an infinity.
uint pack_half2_finite(vec2 v) {
    vec2 finite = mix(v, vec2(0.0), isnan(v));
    return packHalf2x16(clamp(finite, vec2(-65504.0), vec2(65504.0)));
}
