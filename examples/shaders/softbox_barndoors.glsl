// A softbox with barn doors: a spot whose beam is a rounded rectangle with a soft edge (the
// uberlight's superellipse, uberlight.glsl superellipse_clip) cut by four barn doors with soft
// edges (soft_step), all on the projection plane (light-space x / z, y / z). Inverse-square
// falloff; Lambert and GGX specular.
#pragma relit param float width = 0.6 range(0.01, 10) group("Box")
#pragma relit param float height = 0.4 range(0.01, 10) group("Box")
#pragma relit param float edge = 0.2 range(0, 10) group("Box")
#pragma relit param float roundness = 0.5 range(0, 1) group("Box")
#pragma relit param float door_left = 0.5 range(0, 10) group("Barn doors")
#pragma relit param float door_right = 0.5 range(0, 10) group("Barn doors")
#pragma relit param float door_top = 0.4 range(0, 10) group("Barn doors")
#pragma relit param float door_bottom = 0.4 range(0, 10) group("Barn doors")
#pragma relit param float door_softness = 0.05 range(0, 1) group("Barn doors")

vec3 light(Surface s, LightFrame f) {
    vec3 q = to_light(f, s.P);
    if (q.z <= 0.0) {
        return vec3(0.0);
    }
    vec2 p = q.xy / q.z;
    float box = 1.0 - superellipse_clip(abs(p.x), abs(p.y), params.width, params.height, params.width + params.edge,
                                        params.height + params.edge, params.roundness);
    float w = params.door_softness;
    float doors = (1.0 - soft_step(params.door_left, params.door_left + w, -p.x))
                * (1.0 - soft_step(params.door_right, params.door_right + w, p.x))
                * (1.0 - soft_step(params.door_top, params.door_top + w, p.y))
                * (1.0 - soft_step(params.door_bottom, params.door_bottom + w, -p.y));
    vec3 d = f.position - s.P;
    float d2 = dot(d, d);
    vec3 L = d / sqrt(d2);
    return f.color * (box * doors / d2) * (s.Kd * lambert(s, L) + s.Ks * specular(s, L));
}
