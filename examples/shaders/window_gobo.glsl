// A window gobo: a light projecting a window of panes x panes panes through its aim (the
// projection plane of a spot: light-space x / z, y / z), its frame and mullions with soft edges,
// the pattern slid by (offset_x, offset_y) panes: animate the offset in a rig to make the
// shadow of a window crawl across the set. Inverse-square falloff, Lambert.
#pragma relit param float size = 0.5 range(0.01, 10) group("Window")  // half-size on the projection plane
#pragma relit param int panes = 3 range(1, 12) group("Window")
#pragma relit param float mullion = 0.08 range(0, 0.9) group("Window")  // width, as a fraction of a pane
#pragma relit param float softness = 0.02 range(0.0001, 1) group("Window")
#pragma relit param float offset_x = 0 range(-100, 100) group("Animation")
#pragma relit param float offset_y = 0 range(-100, 100) group("Animation")

vec3 light(Surface s, LightFrame f) {
    vec3 q = to_light(f, s.P);
    if (q.z <= 0.0) {
        return vec3(0.0);  // behind the light
    }
    vec2 p = q.xy / q.z;
    float a = params.size;
    float frame_x = 1.0 - soft_step(a, a + params.softness, abs(p.x));
    float frame_y = 1.0 - soft_step(a, a + params.softness, abs(p.y));
    // Pane coordinates: 0 at a mullion, 0.5 at a pane's centre.
    vec2 u = (p / (2.0 * a) + 0.5) * float(params.panes) + vec2(params.offset_x, params.offset_y);
    vec2 e = abs(u - floor(u + 0.5));
    float half_bar = 0.5 * params.mullion;
    float soft = params.softness * float(params.panes) / (2.0 * a);
    float bars = soft_step(half_bar, half_bar + soft, e.x) * soft_step(half_bar, half_bar + soft, e.y);
    vec3 d = f.position - s.P;
    float d2 = dot(d, d);
    vec3 L = d / sqrt(d2);
    return f.color * s.Kd * (lambert(s, L) * frame_x * frame_y * bars / d2);
}
