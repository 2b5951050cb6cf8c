// A ring light: `samples` point emitters spaced evenly on a circle of `radius` around the light's
// position, in its x-y plane, each emitting into the light's +z half-space (towards its aim) with
// a cosine and the inverse square of its distance, all of them together as bright as the light.
// Diffuse (Lambert) and GGX specular, each with its own multiplier.
#pragma relit param float radius = 0.5 range(0.001, 100) group("Shape")  // world units
#pragma relit param int samples = 16 range(1, 64) group("Quality")
#pragma relit param float diffuse = 1 range(0, 10) group("Contribution")
#pragma relit param float specular = 1 range(0, 10) group("Contribution")

vec3 light(Surface s, LightFrame f) {
    float d_sum = 0.0;
    float s_sum = 0.0;
    for (int k = 0; k < params.samples; ++k) {
        float a = 6.2831853 * (float(k) + 0.5) / float(params.samples);
        vec3 e = f.position + params.radius * (cos(a) * f.x + sin(a) * f.y);
        vec3 d = e - s.P;
        float d2 = dot(d, d);
        vec3 L = d / sqrt(d2);
        float cos_e = -dot(L, f.z);
        if (cos_e > 0.0) {
            d_sum += lambert(s, L) * cos_e / d2;
            s_sum += specular(s, L) * cos_e / d2;
        }
    }
    float w = 1.0 / float(params.samples);
    return f.color * w * (params.diffuse * d_sum * s.Kd + params.specular * s_sum * s.Ks);
}
