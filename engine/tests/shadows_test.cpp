// Ray-traced shadow masks against geometry: a hard shadow edge where similar triangles put it,
// a penumbra profile and width from the closed form, shadow linking, progressive passes.
#include <cmath>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include "relit/bake.hpp"
#include "relit/shadows.hpp"
#include "test_util.hpp"

using namespace relit;
using relit::test::quad;
using relit::test::sphere;

namespace {




// A camera straight above the origin looking down (+x right, -z up in the image).
Camera top_camera() {
    Camera c;
    c.name = "top";
    c.camera_to_world = glm::inverse(glm::lookAt(glm::vec3(0, 10, 0), glm::vec3(0, 0, 0), glm::vec3(0, 0, -1)));
    c.yfov = 0.8f;
    return c;
}

Scene make_scene(std::vector<Mesh> meshes) {
    Scene s;
    s.source = "shadow test";
    s.meshes = std::move(meshes);
    s.materials = {constant_material("grey", SurfaceParams{{0.5f, 0.5f, 0.5f}, {}, 1.0f, {}, {}})};
    s.cameras = {top_camera()};
    return s;
}

Cache bake_top(const Scene& s, int res) {
    BakeOptions o;
    o.width = res;
    o.height = res;
    o.ao_samples = 0;
    return bake(s, o, nullptr);
}

ShadowPoints points(const Cache& c) {
    return ShadowPoints{{c.plane("P.X").data(), c.plane("P.Y").data(), c.plane("P.Z").data()},
                        {c.plane("N.X").data(), c.plane("N.Y").data(), c.plane("N.Z").data()},
                        c.plane("A").data(),
                        c.pixel_count()};
}

}  // namespace

TEST(Shadows, HardShadowEdgeOfASphereIsWhereGeometrySaysWithinAPixel) {
    // Sphere radius 0.5 centred 1 above the floor, point light 4 above the floor over it: the
    // tangent cone from the light has half-angle asin(R / (L - c)); the shadow on the floor is a
    // disk of radius L tan(asin(R / (L - c))).
    const float R = 0.5f, c = 1.0f, L = 4.0f;
    const Scene s = make_scene({sphere({0, c, 0}, R, 768, 384), quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    const int res = 240;
    const Cache cache = bake_top(s, res);
    ShadowTracer tracer(s);
    ShadowLight light;
    light.position = {0, L, 0};
    std::vector<float> vis(cache.pixel_count(), 0.0f);
    tracer.accumulate(points(cache), light, 0, 1, vis);
    const float shadow_r = L * std::tan(std::asin(R / (L - c)));
    // One pixel on the floor: the image spans 2 * 10 * tan(0.4) world units over `res` pixels.
    const float pixel = 2.0f * 10.0f * std::tan(0.4f) / float(res);
    int shadowed = 0, lit = 0, wrong = 0;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        if (cache.ids[i] != 2) continue;  // the floor only
        const float d = std::hypot(cache.plane("P.X")[i], cache.plane("P.Z")[i]);
        const bool in_shadow = vis[i] == 0.0f;
        const bool expected = d < shadow_r;
        if (in_shadow != expected) {
            ++wrong;
            EXPECT_LT(std::abs(d - shadow_r), pixel) << "shadow boundary off by more than a pixel at distance " << d;
        }
        shadowed += in_shadow;
        lit += !in_shadow;
    }
    EXPECT_GT(shadowed, 200);
    EXPECT_GT(lit, 10000);
    EXPECT_LT(wrong, 60);  // only boundary pixels may disagree (the ring is ~2 pi rs / pixel ~ 100 px)
    EXPECT_GE(tracer.rays_traced(), uint64_t(lit + shadowed));
}

namespace {

// A straight edge at height h over x < 0 (a big quad), a square rect light of side `side` at
// height L centred over the edge. From a floor point at x the ray to light point xl crosses
// height h at x + (xl - x) h / L, blocked where that is < 0, i.e. xl < x (1 - L / h). So the
// visible fraction is clamp((side/2 - x (1 - L/h)) / side, 0, 1): linear across a penumbra of
// width side * h / (L - h).
float visible_closed_form(float x, float side, float h, float L) {
    const float cut = x * (1.0f - L / h);
    return std::clamp((0.5f * side - cut) / side, 0.0f, 1.0f);
}

struct Penumbra {
    float width;
    float max_error;
};

Penumbra penumbra(float side, uint32_t samples) {
    const float h = 1.0f, L = 3.0f;
    const Scene s = make_scene({quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0), quad({-6, 0, -6}, {0, 0, 6}, h, 0)});
    const Cache cache = bake_top(s, 200);
    ShadowTracer tracer(s);
    ShadowLight light;
    light.kind = ShadowLight::Kind::Rect;
    light.position = {0, L, 0};
    light.axis_x = {1, 0, 0};
    light.axis_y = {0, 0, 1};
    light.size = {side, side};
    std::vector<float> vis(cache.pixel_count(), 0.0f);
    tracer.accumulate(points(cache), light, 0, samples, vis);
    // The top camera sees the floor only at x > 0 (the occluder hides the rest), where the mask
    // ramps from 0.5 at the edge to 1. Its slope over the ramp is 1 / (full penumbra width):
    // fit it by least squares over the pixels well inside the ramp.
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    float err = 0.0f;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        if (cache.ids[i] != 1) continue;  // floor
        const float x = cache.plane("P.X")[i];
        const float m = vis[i] / float(samples);
        err = std::max(err, std::abs(m - visible_closed_form(x, side, h, L)));
        if (m > 0.55f && m < 0.95f) {
            sx += x;
            sy += m;
            sxx += double(x) * x;
            sxy += double(x) * m;
            ++n;
        }
    }
    const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    return {float(1.0 / slope), err};
}

}  // namespace

TEST(Shadows, RectLightPenumbraMatchesTheClosedFormAndShrinksWithTheLight) {
    // 256 R2 samples over the square: the visible fraction is a 1D function of the sample's x,
    // so its error is the 1D discrepancy of the sequence's x coordinates, < 2/256 + the per-pixel
    // rotation; 0.03 also covers the floor pixel's own width across the ramp.
    float previous = 1e9f;
    for (float side : {1.2f, 0.8f, 0.4f}) {
        const Penumbra p = penumbra(side, 256);
        const float expected = side * 1.0f / (3.0f - 1.0f);  // side * h / (L - h)
        EXPECT_LT(p.max_error, 0.03f) << "side " << side;
        // 5%: the fit over a ramp a few tens of pixels wide, sampled with 256 samples.
        EXPECT_NEAR(p.width, expected, 0.05f * expected) << "side " << side;
        EXPECT_LT(p.width, previous) << "the penumbra must shrink with the light";
        previous = p.width;
    }
}

TEST(Shadows, ShadowLinkedObjectCastsNothingForThatLight) {
    const Scene s = make_scene({sphere({0, 1, 0}, 0.5f, 128, 64), quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    const Cache cache = bake_top(s, 120);
    ShadowTracer tracer(s);
    ShadowLight light;
    light.position = {0, 4, 0};
    std::vector<float> with(cache.pixel_count(), 0.0f), without(cache.pixel_count(), 0.0f);
    tracer.accumulate(points(cache), light, 0, 1, with);
    light.non_casters = {1};  // the sphere
    tracer.accumulate(points(cache), light, 0, 1, without);
    int shadowed = 0;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        if (cache.ids[i] != 2) continue;
        shadowed += with[i] == 0.0f;
        EXPECT_EQ(without[i], 1.0f);
    }
    EXPECT_GT(shadowed, 50);
}

TEST(Shadows, ProgressivePassesAddUpToOneLongPass) {
    const Scene s = make_scene({quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0), quad({-6, 0, -6}, {0, 0, 6}, 1.0f, 0)});
    const Cache cache = bake_top(s, 64);
    ShadowTracer tracer(s);
    ShadowLight light;
    light.kind = ShadowLight::Kind::Point;
    light.position = {0, 3, 0};
    light.radius = 0.4f;
    std::vector<float> passes(cache.pixel_count(), 0.0f), once(cache.pixel_count(), 0.0f);
    for (uint32_t p = 0; p < 4; ++p) tracer.accumulate(points(cache), light, p * 8, 8, passes);
    tracer.accumulate(points(cache), light, 0, 32, once);
    EXPECT_EQ(passes, once);  // the same samples, summed in passes
    int soft = 0;
    for (float v : once) soft += v > 0.0f && v < 32.0f;
    EXPECT_GT(soft, 20);  // a disk light does give a penumbra
}

namespace {

// Does the segment from a to b touch the sphere (c, R)?
bool segment_hits_sphere(glm::dvec3 a, glm::dvec3 b, glm::dvec3 c, double R) {
    const glm::dvec3 d = b - a;
    const double t = std::clamp(glm::dot(c - a, d) / glm::dot(d, d), 0.0, 1.0);
    return glm::length(a + t * d - c) < R;
}

// The tracer's sphere light, seen from a floor point g: the disk of radius r centred on the
// light, facing g. In the vertical plane through the axis its extreme points are the centre
// plus or minus r times the in-plane perpendicular to (light - g).
std::pair<glm::dvec3, glm::dvec3> disk_extremes(glm::dvec3 g, glm::dvec3 light, double r) {
    const glm::dvec3 w = glm::normalize(light - g);
    const glm::dvec3 perp = glm::normalize(glm::dvec3(-w.y, w.x, 0.0));  // in the x-y plane
    return {light + r * perp, light - r * perp};
}

// Closed-form umbra and penumbra radii on the floor (y = 0) for a sphere light of radius r at
// height L over a sphere occluder (radius R, centre height c) on the same vertical axis, found
// by bisection on the exact tangency predicates: the umbra ends where the segment to the disk's
// extreme point on the floor point's own side stops touching the occluder, the penumbra where
// the segment to the opposite extreme point does.
std::pair<double, double> umbra_penumbra(double r, double L, double R, double c) {
    const glm::dvec3 light(0, L, 0), centre(0, c, 0);
    auto edge = [&](bool same_side) {
        double lo = 0.0, hi = 10.0;
        for (int k = 0; k < 60; ++k) {
            const double mid = 0.5 * (lo + hi);
            const glm::dvec3 g(mid, 0, 0);
            auto [e1, e2] = disk_extremes(g, light, r);
            // g is at +x: the extreme point with the larger x is on its side.
            const glm::dvec3 same = e1.x > e2.x ? e1 : e2, opposite = e1.x > e2.x ? e2 : e1;
            const bool blocked = segment_hits_sphere(g, same_side ? same : opposite, centre, R);
            (blocked ? lo : hi) = mid;
        }
        return 0.5 * (lo + hi);
    };
    return {edge(true), edge(false)};  // (umbra radius, penumbra radius)
}

}  // namespace

TEST(Shadows, SphereLightPenumbraOfASphereMatchesTheClosedFormAndShrinksWithTheRadius) {
    // Occluder R = 0.5 at height 1, light 4 above the floor: the floor is seen from straight above.
    const float R = 0.5f, c = 1.0f, L = 4.0f;
    const Scene s = make_scene({sphere({0, c, 0}, R, 768, 384), quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    const int res = 240;
    const Cache cache = bake_top(s, res);
    ShadowTracer tracer(s);
    const float pixel = 2.0f * 10.0f * std::tan(0.4f) / float(res);
    double previous = 1e9;
    for (float r : {0.4f, 0.2f, 0.1f}) {
        ShadowLight light;
        light.position = {0, L, 0};
        light.radius = r;
        const uint32_t samples = 256;
        std::vector<float> vis(cache.pixel_count(), 0.0f);
        tracer.accumulate(points(cache), light, 0, samples, vis);
        const auto [umbra, penumbra] = umbra_penumbra(r, L, R, c);
        // Measured: the radii on the floor where the mask leaves 0 and reaches 1.
        double lo = 1e9, hi = 0.0;
        for (size_t i = 0; i < cache.pixel_count(); ++i) {
            if (cache.ids[i] != 2) continue;
            const double d = std::hypot(cache.plane("P.X")[i], cache.plane("P.Z")[i]);
            const float m = vis[i] / float(samples);
            if (m > 0.0f && m < 1.0f) {
                lo = std::min(lo, d);
                hi = std::max(hi, d);
            }
        }
        // Two pixels: the mask's first and last fractional pixels lie within a pixel of the true
        // boundaries, and the occluder is a tessellation (chord sag 8e-6 of R: negligible).
        EXPECT_NEAR(lo, umbra, 2.0 * pixel) << "umbra edge, radius " << r;
        EXPECT_NEAR(hi, penumbra, 2.0 * pixel) << "penumbra edge, radius " << r;
        EXPECT_NEAR(hi - lo, penumbra - umbra, 3.0 * pixel) << "penumbra width, radius " << r;
        EXPECT_LT(hi - lo, previous) << "the penumbra must shrink with the light's radius";
        previous = hi - lo;
    }
}
