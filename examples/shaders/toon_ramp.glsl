// A toon light: a point light whose Lambert term is cut into `bands` flat steps (ceil(k bands) /
// bands), each step tinted from `shade` (the darkest) to white; no highlight. Unlit (k = 0)
// surfaces get nothing, whatever the shade.
#pragma relit param int bands = 3 range(1, 16) group("Look")
#pragma relit param colour shade = (0.15, 0.1, 0.3) group("Look")

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    vec3 L = d / sqrt(dot(d, d));
    float k = lambert(s, L);
    if (k <= 0.0) {
        return vec3(0.0);
    }
    float q = ceil(k * float(params.bands)) / float(params.bands);
    vec3 tone = params.shade + (vec3(1.0) - params.shade) * q;
    return f.color * s.Kd * tone;
}
