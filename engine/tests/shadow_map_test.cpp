// Shadow maps against the ray tracer and geometry: a sphere over a floor, seen from straight
// above, lit by spot, distant and omni (cube) maps. The ray-traced hard mask (ShadowTracer) is
// the reference; where they differ the floor point must lie within two map texels of the
// shadow's edge, measured as the angle (spot, omni) or distance (distant) between the line
// from the point to the light and the sphere's silhouette.
#include <cmath>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include "relit/bake.hpp"
#include "relit/embree_scene.hpp"
#include "relit/error.hpp"
#include "relit/shadow_map.hpp"
#include "test_util.hpp"
#include "relit/shadows.hpp"

using namespace relit;

namespace {


// Sphere and floor as in shadows_test.cpp; the sphere is object 1, the floor object 2.
constexpr float kSphereR = 0.5f;
const glm::vec3 kSphereC(0.0f, 1.0f, 0.0f);



Scene make_scene(std::vector<Mesh> meshes) {
    Scene s;
    s.source = "shadow map test";
    s.meshes = std::move(meshes);
    s.materials = {constant_material("grey", SurfaceParams{{0.5f, 0.5f, 0.5f}, {}, 1.0f, {}, {}})};
    Camera c;  // straight above the origin looking down
    c.name = "top";
    c.camera_to_world = glm::inverse(glm::lookAt(glm::vec3(0, 10, 0), glm::vec3(0, 0, 0), glm::vec3(0, 0, -1)));
    c.yfov = 0.8f;
    s.cameras = {c};
    return s;
}

const Scene& sphere_scene() {
    // The sphere's facets are 0.012 world units: far below a map texel, so the map and the ray
    // tracer see the same silhouette.
    static const Scene s = make_scene({relit::test::sphere(kSphereC, kSphereR, 256, 128), relit::test::quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    return s;
}

const Cache& sphere_cache() {
    static const Cache c = [] {
        BakeOptions o;
        o.width = o.height = 240;
        o.ao_samples = 0;
        return bake(sphere_scene(), o, nullptr);
    }();
    return c;
}

ShadowPoints points(const Cache& c) {
    return ShadowPoints{{c.plane("P.X").data(), c.plane("P.Y").data(), c.plane("P.Z").data()},
                        {c.plane("N.X").data(), c.plane("N.Y").data(), c.plane("N.Z").data()},
                        c.plane("A").data(),
                        c.pixel_count()};
}

glm::vec3 point_of(const Cache& c, size_t i) {
    return {c.plane("P.X")[i], c.plane("P.Y")[i], c.plane("P.Z")[i]};
}

std::vector<float> traced(const Scene& s, const Cache& c, const ShadowLight& light) {
    ShadowTracer tracer(s);
    std::vector<float> vis(c.pixel_count(), 0.0f);
    tracer.accumulate(points(c), light, 0, 1, vis);
    return vis;
}

std::vector<float> mapped(const Scene& s, const Cache& c, const ShadowMapLight& light) {
    const ShadowMap map = ShadowMap::render(s, light, bounds_of(points(c)));
    std::vector<float> mask(c.pixel_count(), -1.0f);
    map.lookup(points(c), mask);
    return mask;
}

ShadowMapLight spot_down() {
    ShadowMapLight l;
    l.kind = ShadowMapLight::Kind::Spot;
    l.position = {0, 4, 0};
    l.direction = {0, -1, 0};
    l.up = {0, 0, -1};
    l.tan_half = {1.2f, 1.2f};  // covers the floor the camera sees (+-4.2) from 4 above
    l.resolution = 1024;
    l.bias = 1e-3f;
    return l;
}

// Signed distance between the sphere's centre and the line from floor point P along `to_light`
// (unit), minus the radius: < 0 in the shadow, > 0 lit, 0 on the silhouette.
float edge_distance(const glm::vec3& P, const glm::vec3& to_light) {
    const glm::vec3 q = kSphereC - P;
    return glm::length(q - to_light * glm::dot(q, to_light)) - kSphereR;
}

struct Agreement {
    int floor = 0, shadowed = 0, wrong = 0, wrong_far_from_edge = 0;
};

// Compares the map mask (rounded) with the traced hard mask over the floor; `edge_tolerance`
// (world units, perpendicular to the light ray at the sphere) bounds where they may differ.
template <typename ToLight>
Agreement compare(const Cache& c, const std::vector<float>& map, const std::vector<float>& ray, ToLight to_light,
                  float edge_tolerance) {
    Agreement a;
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        if (c.ids[i] != 2) continue;
        ++a.floor;
        const bool map_lit = map[i] >= 0.5f, ray_lit = ray[i] > 0.0f;
        a.shadowed += !ray_lit;
        if (map_lit == ray_lit) continue;
        ++a.wrong;
        const glm::vec3 P = point_of(c, i);
        const float e = edge_distance(P, to_light(P));
        if (std::abs(e) > edge_tolerance) {
            ++a.wrong_far_from_edge;
            ADD_FAILURE() << "pixel " << i << " at (" << P.x << ", " << P.z << "): map " << map[i] << ", ray " << ray[i]
                          << ", " << e << " from the silhouette (tolerance " << edge_tolerance << ")";
        }
    }
    return a;
}

}  // namespace

TEST(ShadowMap, SpotMapAgreesWithTheRayTracedHardShadow) {
    const Cache& c = sphere_cache();
    ShadowLight rt;
    rt.position = {0, 4, 0};
    const std::vector<float> ray = traced(sphere_scene(), c, rt);
    const ShadowMapLight l = spot_down();
    const std::vector<float> map = mapped(sphere_scene(), c, l);
    // Two texels of the map, as a distance perpendicular to the ray at the sphere (3 from the
    // light): the texel's angle (2 tan_half / resolution at the centre, less off-axis) times 3.
    const float two_texels = 2.0f * 3.0f * 2.0f * l.tan_half.x / float(l.resolution);
    const Agreement a = compare(c, map, ray, [&](glm::vec3 P) { return glm::normalize(l.position - P); }, two_texels);
    EXPECT_GT(a.shadowed, 250);  // the ring of shadow around the sphere's own silhouette
    EXPECT_LE(a.wrong, a.floor / 100) << a.wrong << " of " << a.floor << " floor pixels disagree";
    EXPECT_EQ(a.wrong_far_from_edge, 0);
}

TEST(ShadowMap, BlurGivesAPenumbraThatWidensWithBlur) {
    const Cache& c = sphere_cache();
    ShadowMapLight l = spot_down();
    l.samples = 64;
    int previous = 0;
    for (float blur : {0.0f, 0.004f, 0.008f, 0.016f}) {
        l.blur = blur;
        const std::vector<float> m = mapped(sphere_scene(), c, l);
        // The filter covers a disk of blur * resolution texels; each texel spans 2 tan_half / res
        // of angle, so the blur radius at the sphere (3 from the light) is 3 * 2 tan_half * blur.
        const float radius = 3.0f * 2.0f * l.tan_half.x * blur;
        const float two_texels = 2.0f * 3.0f * 2.0f * l.tan_half.x / float(l.resolution);
        int fractional = 0;
        for (size_t i = 0; i < c.pixel_count(); ++i) {
            if (c.ids[i] != 2) continue;
            const glm::vec3 P = point_of(c, i);
            const float e = edge_distance(P, glm::normalize(l.position - P));
            const bool soft = m[i] > 0.0f && m[i] < 1.0f;
            fractional += m[i] > 0.02f && m[i] < 0.98f;
            // The penumbra is confined to the filter's footprint around the silhouette.
            if (soft) EXPECT_LT(std::abs(e), radius + two_texels) << "blur " << blur << " value " << m[i];
            if (e > radius + two_texels) EXPECT_EQ(m[i], 1.0f) << "blur " << blur;
            if (e < -(radius + two_texels)) EXPECT_EQ(m[i], 0.0f) << "blur " << blur;
        }
        if (blur > 0.0f) {
            EXPECT_GT(fractional, 100) << "blur " << blur << " gives no penumbra";
            EXPECT_GT(fractional, previous) << "the penumbra must widen with blur " << blur;
            // Doubling the radius roughly doubles the ring's area (its circumference is fixed);
            // 1.5 .. 2.6 leaves room for the rotated-tap noise at the ring's edges.
            if (previous > 50) {
                EXPECT_GT(float(fractional) / float(previous), 1.5f) << "blur " << blur;
                EXPECT_LT(float(fractional) / float(previous), 2.6f) << "blur " << blur;
            }
        }
        previous = fractional;
    }
}

TEST(ShadowMap, BiasLeavesALitFloorExactlyLitAwayFromTheSphere) {
    const Cache& c = sphere_cache();
    ShadowMapLight l = spot_down();
    for (float blur : {0.0f, 0.01f}) {
        l.blur = blur;
        const std::vector<float> m = mapped(sphere_scene(), c, l);
        const float margin = 3.0f * 2.0f * l.tan_half.x * (blur + 2.0f / float(l.resolution));
        int checked = 0;
        for (size_t i = 0; i < c.pixel_count(); ++i) {
            if (c.ids[i] != 2) continue;
            const glm::vec3 P = point_of(c, i);
            if (edge_distance(P, glm::normalize(l.position - P)) <= margin) continue;
            ++checked;
            ASSERT_EQ(m[i], 1.0f) << "acne at (" << P.x << ", " << P.z << ") with blur " << blur;
        }
        EXPECT_GT(checked, 40000);
        // The sphere's own lit side (convex: its tangent plane lies in front of it) is lit too.
        int facing = 0;
        for (size_t i = 0; i < c.pixel_count(); ++i) {
            if (c.ids[i] != 1) continue;
            const glm::vec3 P = point_of(c, i);
            const glm::vec3 N(c.plane("N.X")[i], c.plane("N.Y")[i], c.plane("N.Z")[i]);
            if (glm::dot(N, glm::normalize(l.position - P)) < 0.3f) continue;
            ++facing;
            ASSERT_EQ(m[i], 1.0f) << "acne on the sphere at (" << P.x << ", " << P.y << ", " << P.z << ")";
        }
        EXPECT_GT(facing, 500);
    }
}

TEST(ShadowMap, GrazingLightOnAPlaneHasNoAcneEvenWithAWideFilter) {
    // A spot 1 above the floor lighting it at up to 80 degrees from the normal: with one depth per
    // point a wide filter would need a huge constant bias; the receiver plane needs none.
    const Scene s = make_scene({relit::test::quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    BakeOptions o;
    o.width = o.height = 160;
    o.ao_samples = 0;
    const Cache c = bake(s, o, nullptr);
    ShadowMapLight l;
    l.kind = ShadowMapLight::Kind::Spot;
    l.position = {4.0f, 1.0f, 0.0f};
    l.direction = glm::vec3(-4.0f, -1.0f, 0.0f);
    l.up = {0, 1, 0};
    l.tan_half = {2.0f, 2.0f};
    l.resolution = 512;
    l.bias = 0.0f;
    l.blur = 0.05f;
    l.samples = 32;
    const std::vector<float> m = mapped(s, c, l);
    int covered = 0;
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        if (c.ids[i] != 1) continue;
        ++covered;
        ASSERT_EQ(m[i], 1.0f) << "acne at (" << point_of(c, i).x << ", " << point_of(c, i).z << ")";
    }
    EXPECT_GT(covered, 20000);
}

TEST(ShadowMap, DistantOrthographicMapAgreesWithTheRayTracer) {
    const Cache& c = sphere_cache();
    const glm::vec3 travel = glm::normalize(glm::vec3(0.3f, -1.0f, 0.2f));
    ShadowLight rt;
    rt.kind = ShadowLight::Kind::Distant;
    rt.direction = travel;
    const std::vector<float> ray = traced(sphere_scene(), c, rt);
    ShadowMapLight l;
    l.kind = ShadowMapLight::Kind::Distant;
    l.direction = travel;
    l.resolution = 1024;
    const ShadowMapBounds b = bounds_of(points(c));
    const ShadowMap map = ShadowMap::render(sphere_scene(), l, b);
    std::vector<float> m(c.pixel_count());
    map.lookup(points(c), m);
    // The map covers the receivers' box (about 8.5 x 8.5 seen along the light, plus the border).
    const float texel = 2.0f * 9.0f / float(l.resolution);
    const Agreement a = compare(c, m, ray, [&](glm::vec3) { return -travel; }, 2.0f * texel);
    EXPECT_GT(a.shadowed, 150);
    EXPECT_LE(a.wrong, a.floor / 100) << a.wrong << " of " << a.floor;
    EXPECT_EQ(a.wrong_far_from_edge, 0);
    EXPECT_EQ(map.faces(), 1);
}

TEST(ShadowMap, OmniCubeMapAgreesWithTheRayTracerAcrossFaceSeams) {
    // A light 2 above the floor and the sphere 45 degrees below it: the shadow runs from x = 0.9
    // to 4.4 on the floor and crosses the seam between the -y face and the +x face at x = 2.
    const glm::vec3 centre(1.0f, 1.0f, 0.0f);
    const Scene s = make_scene({relit::test::sphere(centre, kSphereR, 256, 128), relit::test::quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    BakeOptions o;
    o.width = o.height = 240;
    o.ao_samples = 0;
    const Cache c = bake(s, o, nullptr);
    const glm::vec3 L(0.0f, 2.0f, 0.0f);
    ShadowLight rt;
    rt.position = L;
    const std::vector<float> ray = traced(s, c, rt);
    ShadowMapLight l;
    l.kind = ShadowMapLight::Kind::Omni;
    l.position = L;
    l.resolution = 1024;
    for (float blur : {0.0f, 0.004f}) {
        l.blur = blur;
        const ShadowMap map = ShadowMap::render(s, l, bounds_of(points(c)));
        EXPECT_EQ(map.faces(), 6);
        std::vector<float> m(c.pixel_count());
        map.lookup(points(c), m);
        // Two texels (2 / resolution of angle at a face's centre) at the sphere, plus the filter
        // radius.
        const float tolerance = glm::length(centre - L) * (2.0f * 2.0f / float(l.resolution) + 2.0f * blur);
        Agreement a;
        int seam_shadowed = 0;
        for (size_t i = 0; i < c.pixel_count(); ++i) {
            if (c.ids[i] != 2) continue;
            ++a.floor;
            const glm::vec3 P = point_of(c, i);
            const bool map_lit = m[i] >= 0.5f, ray_lit = ray[i] > 0.0f;
            a.shadowed += !ray_lit;
            if (!ray_lit && std::abs(std::abs(P.x) - 2.0f) < 0.1f) ++seam_shadowed;
            if (map_lit == ray_lit) continue;
            ++a.wrong;
            const glm::vec3 q = centre - P, d = glm::normalize(L - P);
            const float e = glm::length(q - d * glm::dot(q, d)) - kSphereR;
            EXPECT_LT(std::abs(e), tolerance) << "blur " << blur << " at (" << P.x << ", " << P.z << "): map " << m[i];
        }
        EXPECT_GT(a.shadowed, 1000);
        EXPECT_GT(seam_shadowed, 20) << "the shadow should cross the cube seam";
        EXPECT_LE(a.wrong, a.floor / 100) << "blur " << blur << ": " << a.wrong << " of " << a.floor;
    }
}

TEST(ShadowMap, NonCastersAreLeftOutOfTheMap) {
    const Cache& c = sphere_cache();
    ShadowMapLight l = spot_down();
    l.blur = 0.01f;
    const std::vector<float> with = mapped(sphere_scene(), c, l);
    l.non_casters = {1};  // the sphere
    const std::vector<float> without = mapped(sphere_scene(), c, l);
    int shadowed = 0;
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        if (c.ids[i] != 2) continue;
        shadowed += with[i] < 0.5f;
        EXPECT_EQ(without[i], 1.0f);
    }
    EXPECT_GT(shadowed, 250);
    // The same through a caller-built EmbreeScene (the overload a renderer keeps for many maps).
    EmbreeDevice device;
    EmbreeScene rtc(device, sphere_scene());
    const ShadowMap map = ShadowMap::render(rtc, l, bounds_of(points(c)));
    std::vector<float> again(c.pixel_count());
    map.lookup(points(c), again);
    EXPECT_EQ(again, without);
    EXPECT_EQ(map.rays(), uint64_t(l.resolution) * uint64_t(l.resolution));
}

TEST(ShadowMap, UncoveredPixelsAndPointsOutsideTheFrustumAreLit) {
    const Cache& c = sphere_cache();
    ShadowMapLight l = spot_down();
    l.tan_half = {0.05f, 0.05f};  // a narrow cone: most of the floor lies outside the map
    const std::vector<float> m = mapped(sphere_scene(), c, l);
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        const glm::vec3 P = point_of(c, i);
        if (c.ids[i] == 2 && std::hypot(P.x, P.z) > 0.5f) EXPECT_EQ(m[i], 1.0f);
    }
    // A cache pixel without a surface.
    float p0 = 0, n0 = 0, a0 = 0;
    const ShadowPoints none{{&p0, &p0, &p0}, {&n0, &n0, &n0}, &a0, 1};
    const ShadowMap map = ShadowMap::render(sphere_scene(), l, bounds_of(none));
    std::vector<float> one(1, 0.0f);
    map.lookup(none, one);
    EXPECT_EQ(one[0], 1.0f);
    std::vector<float> wrong_size(2);
    EXPECT_THROW(map.lookup(none, wrong_size), Error);
}

TEST(ShadowMap, BadParametersAreInvalidArgumentsNamingTheField) {
    auto expect_refused = [](const ShadowMapLight& l, const std::string& field) {
        try {
            (void)ShadowMap::render(sphere_scene(), l, ShadowMapBounds{});
            ADD_FAILURE() << "accepted a light with a bad " << field;
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::InvalidArgument) << e.what();
            EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
        }
    };
    const float nan = std::nanf("");
    ShadowMapLight l = spot_down();
    l.resolution = 0;
    expect_refused(l, "resolution");
    l = spot_down();
    l.resolution = 100000;
    expect_refused(l, "resolution");
    l = spot_down();
    l.bias = -0.01f;
    expect_refused(l, "bias");
    l = spot_down();
    l.bias = nan;
    expect_refused(l, "bias");
    l = spot_down();
    l.blur = 0.6f;
    expect_refused(l, "blur");
    l = spot_down();
    l.blur = nan;
    expect_refused(l, "blur");
    l = spot_down();
    l.samples = 0;
    expect_refused(l, "samples");
    l = spot_down();
    l.position.x = nan;
    expect_refused(l, "position");
    l = spot_down();
    l.direction = glm::vec3(0.0f);
    expect_refused(l, "direction");
    l = spot_down();
    l.up = l.direction;
    expect_refused(l, "up");
    l = spot_down();
    l.tan_half.y = 0.0f;
    expect_refused(l, "tan_half");
    l = spot_down();
    l.kind = ShadowMapLight::Kind::Omni;
    l.position.z = std::numeric_limits<float>::infinity();
    expect_refused(l, "position");
    // Fields a kind does not use are not checked: a distant map has no position.
    l = spot_down();
    l.kind = ShadowMapLight::Kind::Distant;
    l.position.x = nan;
    l.up = l.direction;  // any up will do for a distant map
    l.resolution = 16;
    EXPECT_NO_THROW((void)ShadowMap::render(sphere_scene(), l, bounds_of(points(sphere_cache()))));
}

namespace {

// A floor (object 2) under a masked card at y = 1 over x, z in [-1, 1] (object 1) whose vertex
// alpha runs from 0 at x = -1 to 1 at x = 1: cut out where x < 0 (alpha < the cutoff 0.5).
Scene cutout_scene() {
    Mesh card = relit::test::quad({-1, 0, -1}, {1, 0, 1}, 1.0f, 1);
    card.alphas = {0.0f, 1.0f, 1.0f, 0.0f};  // quad's corners: (-1,-1), (1,-1), (1,1), (-1,1)
    Scene s = make_scene({card, relit::test::quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0)});
    Material mask = constant_material("mask", SurfaceParams{{0.5f, 0.5f, 0.5f}, {}, 1.0f, {}, {}});
    mask.alpha_mode = AlphaMode::Mask;
    s.materials.push_back(mask);
    return s;
}

}  // namespace

// Shadow maps look through a mask's cut-outs as the ray tracer does: the floor seen through the
// card's cut half (x < 0) is lit by a spot straight above; with the card opaque the same floor
// points are in its shadow.
TEST(ShadowMap, MaskCutoutsLetTheLightThroughAsRayTracedShadowsDo) {
    const Scene s = cutout_scene();
    BakeOptions o;
    o.width = o.height = 160;
    o.ao_samples = 0;
    const Cache c = bake(s, o, nullptr);
    ShadowLight rt;
    rt.kind = ShadowLight::Kind::Point;
    rt.position = {0, 4, 0};
    const std::vector<float> ref = traced(s, c, rt);
    const std::vector<float> map = mapped(s, c, spot_down());
    int through = 0;
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        const glm::vec3 p = point_of(c, i);
        // Floor points seen through the cut half, away from the card's edges by 4 map texels.
        if (std::abs(p.y) < 1e-3f && p.x > -0.9f && p.x < -0.1f && std::abs(p.z) < 0.9f) {
            EXPECT_EQ(ref[i], 1.0f) << "the ray tracer sees through the cut-out at " << p.x << ", " << p.z;
            EXPECT_EQ(map[i], 1.0f) << "the shadow map sees through the cut-out at " << p.x << ", " << p.z;
            ++through;
        }
    }
    EXPECT_GT(through, 200);
    // The same card opaque: those floor points are in its shadow in both.
    Scene opaque = s;
    opaque.materials[1].alpha_mode = AlphaMode::Opaque;
    const std::vector<float> shadowed = mapped(opaque, c, spot_down());
    int dark = 0;
    for (size_t i = 0; i < c.pixel_count(); ++i) {
        const glm::vec3 p = point_of(c, i);
        if (std::abs(p.y) < 1e-3f && p.x > -0.9f && p.x < -0.1f && std::abs(p.z) < 0.9f) dark += shadowed[i] == 0.0f;
    }
    EXPECT_EQ(dark, through);
}
