// The baker against closed-form answers: a sphere over a plane, seen from a known camera.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>
#include <Imath/half.h>

#include "relit/bake.hpp"
#include "relit/cache.hpp"
#include "relit/error.hpp"
#include "test_util.hpp"

using namespace relit;

namespace {

const glm::vec3 kCentre{0.0f, 1.0f, 0.0f};
constexpr float kRadius = 1.0f;
constexpr float kPlaneHalf = 4.0f;  // the plane y = 0 spans [-4, 4] in x and z


Mesh plane() {
    Mesh m;
    m.name = "plane";
    const float h = kPlaneHalf;
    m.positions = {{-h, 0, -h}, {h, 0, -h}, {h, 0, h}, {-h, 0, h}};
    m.indices = {0, 2, 1, 0, 3, 2};
    m.material = 1;
    return m;
}

Camera look_at(glm::vec3 eye, glm::vec3 target, float yfov) {
    Camera c;
    c.name = "cam";
    c.camera_to_world = glm::inverse(glm::lookAt(eye, target, glm::vec3(0, 1, 0)));
    c.yfov = yfov;
    c.znear = 0.0f;
    return c;
}

Scene analytic_scene() {
    Scene s;
    s.source = "analytic";
    s.meshes = {relit::test::sphere(kCentre, kRadius, 768, 384), plane()};
    s.materials = {constant_material("red", SurfaceParams{{0.8f, 0.1f, 0.1f}, {0.04f, 0.04f, 0.04f}, 0.3f, {}, {}}),
                   constant_material("grey", SurfaceParams{{0.5f, 0.5f, 0.5f}, {}, 1.0f, {}, {}})};
    s.cameras = {look_at({0.0f, 2.0f, 6.0f}, {0.0f, 0.5f, 0.0f}, 0.8f)};
    return s;
}

struct Hit {
    float t;
    glm::vec3 P, N;
    uint32_t id;
};

// Closed-form nearest intersection with the sphere and the finite plane.
std::optional<Hit> trace(glm::vec3 o, glm::vec3 d) {
    std::optional<Hit> best;
    const glm::vec3 oc = o - kCentre;
    const float a = glm::dot(d, d), b = glm::dot(oc, d), c = glm::dot(oc, oc) - kRadius * kRadius;
    const float disc = b * b - a * c;
    if (disc >= 0.0f) {
        const float t = (-b - std::sqrt(disc)) / a;
        if (t > 0.0f) best = Hit{t, o + t * d, glm::normalize(o + t * d - kCentre), 1};
    }
    if (d.y != 0.0f) {
        const float t = -o.y / d.y;
        const glm::vec3 p = o + t * d;
        if (t > 0.0f && std::abs(p.x) <= kPlaneHalf && std::abs(p.z) <= kPlaneHalf && (!best || t < best->t))
            best = Hit{t, p, glm::vec3(0, 1, 0), 2};
    }
    return best;
}

glm::vec3 at(const Cache& c, const char* x, const char* y, const char* z, size_t i) {
    return {c.plane(x)[i], c.plane(y)[i], c.plane(z)[i]};
}

}  // namespace

// The test's own camera model: pinhole at the eye, pixel centres at (x + 0.5, y + 0.5), NDC
// with y down, as documented in bake.hpp and OpenEXR's worldToNDC.
TEST(Bake, AnalyticSphereAndPlaneMatchClosedForm) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 160;
    o.height = 90;
    o.ao_samples = 0;
    BakeStats stats;
    const Cache cache = bake(scene, o, &stats);
    EXPECT_EQ(stats.primary_rays, 160u * 90u);

    const glm::vec3 eye(0, 2, 6), fwd = glm::normalize(glm::vec3(0, 0.5f, 0) - eye);
    const glm::vec3 right = glm::normalize(glm::cross(fwd, glm::vec3(0, 1, 0))), up = glm::cross(right, fwd);
    const float th = std::tan(0.4f), aspect = 160.0f / 90.0f;

    int covered = 0, empty = 0, silhouette = 0, checked_sphere = 0;
    for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
            const size_t i = size_t(y) * size_t(o.width) + size_t(x);
            const float u = (2.0f * (float(x) + 0.5f) / float(o.width) - 1.0f) * th * aspect;
            const float v = (1.0f - 2.0f * (float(y) + 0.5f) / float(o.height)) * th;
            const glm::vec3 d = fwd + u * right + v * up;  // forward component 1: t is view depth
            const auto hit = trace(eye, d);
            const float A = cache.plane("A")[i];
            if (!hit) {
                EXPECT_EQ(A, 0.0f) << "pixel " << x << "," << y << " has coverage but no surface";
                EXPECT_EQ(cache.ids[i], 0u);
                ++empty;
                continue;
            }
            ++covered;
            ASSERT_EQ(A, 1.0f) << "pixel " << x << "," << y;
            if (cache.ids[i] != hit->id) {
                // Only where the tessellated silhouette and the true sphere disagree.
                ++silhouette;
                continue;
            }
            const glm::vec3 P = at(cache, "P.X", "P.Y", "P.Z", i), N = at(cache, "N.X", "N.Y", "N.Z", i);
            const float cosv = -glm::dot(hit->N, glm::normalize(d));
            if (hit->id == 1 && cosv < 0.2f) continue;  // grazing: chord error grows as 1/cos
            if (hit->id == 1) ++checked_sphere;
            // P: a 768x384 UV sphere's chords sag at most r(1 - cos(pi/768)) = 8.4e-6 from the
            // sphere; along a ray at cos >= 0.2 that is <= 4.2e-5. Float P of magnitude ~6: 1e-6.
            // 2e-4 leaves a 4x margin for the quad's diagonal, where the sag is up to 2x.
            EXPECT_LT(glm::length(P - hit->P), 2e-4f) << "P at " << x << "," << y;
            // N: interpolated exact vertex normals differ from the true normal by at most half
            // an angular step (pi/768 / 2 = 2e-3 rad); half storage adds 1e-3. So 4e-3.
            EXPECT_LT(glm::length(N - hit->N), 4e-3f) << "N at " << x << "," << y;
            // Z: view depth; same sag bound times |d| <= 1.5, plus float: 3e-4.
            EXPECT_NEAR(cache.plane("Z")[i], hit->t, 3e-4f) << "Z at " << x << "," << y;
            // worldToNDC takes P back to the pixel centre (0.01 px: float rounding of the projection).
            const glm::vec4 ndc = cache.header.world_to_ndc * glm::vec4(P, 1.0f);
            EXPECT_NEAR(ndc.x / ndc.w * float(o.width), float(x) + 0.5f, 0.01f);
            EXPECT_NEAR(ndc.y / ndc.w * float(o.height), float(y) + 0.5f, 0.01f);
            // worldToCamera gives OpenEXR camera space: +z forward, so z is the depth.
            EXPECT_NEAR((cache.header.world_to_camera * glm::vec4(P, 1.0f)).z, hit->t, 3e-4f);
            const float kd = cache.plane("Kd.R")[i];
            EXPECT_FLOAT_EQ(kd, hit->id == 1 ? float(half(0.8f)) : 0.5f);
        }
    EXPECT_GT(covered, 4000);
    EXPECT_GT(empty, 1000);         // the sky above the plane's far edge
    EXPECT_GT(checked_sphere, 700);  // the sphere covers ~1000 px at this resolution
    EXPECT_LT(silhouette, 40);      // a thin ring one pixel wide at most
    // 1e-5: inverting glm::lookAt rounds the eye position in the last bits.
    EXPECT_LT(glm::length(cache.header.camera_position - glm::vec3(0, 2, 6)), 1e-5f);
}

TEST(Bake, SupersamplingGivesFractionalCoverageOnlyAtSilhouettes) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 80;
    o.height = 45;
    o.spp = 16;
    o.ao_samples = 0;
    o.flat = true;  // the fragment cache's counterpart: FragmentsKeepTheSurfacesOfAnEdgePixelApart
    const Cache cache = bake(scene, o, nullptr);
    EXPECT_FALSE(cache.has_fragments());
    int partial = 0, full = 0;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        const float a = cache.plane("A")[i];
        EXPECT_GE(a, 0.0f);
        EXPECT_LE(a, 1.0f);
        if (a > 0.0f && a < 1.0f) {
            ++partial;
            EXPECT_EQ(a * 16.0f, std::round(a * 16.0f));  // a whole number of samples
        }
        if (a == 1.0f) ++full;
        if (a > 0.0f) {
            const glm::vec3 n = at(cache, "N.X", "N.Y", "N.Z", i);
            EXPECT_NEAR(glm::length(n), 1.0f, 2e-3f);  // renormalised mean; half precision
        }
    }
    EXPECT_GT(partial, 10);   // the plane's far edge against the sky
    EXPECT_GT(full, 1000);
}

TEST(Bake, AmbientOcclusionDarkensNearContactOnly) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 96;
    o.height = 54;
    o.ao_samples = 64;
    o.ao_distance = 1.0f;
    const Cache cache = bake(scene, o, nullptr);
    const auto& ao = cache.plane("ao");
    float min_plane = 1.0f;
    int open_plane = 0;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        if (cache.ids[i] != 2) continue;
        const glm::vec3 P = at(cache, "P.X", "P.Y", "P.Z", i);
        const float dist = glm::length(glm::vec2(P.x, P.z));
        if (dist > 2.2f) {
            // Farther than ao_distance from the sphere's bounding radius: nothing can occlude.
            EXPECT_EQ(ao[i], 1.0f) << "ao at distance " << dist;
            ++open_plane;
        }
        min_plane = std::min(min_plane, ao[i]);
    }
    EXPECT_GT(open_plane, 100);
    EXPECT_LT(min_plane, 0.6f);  // right under the sphere the hemisphere is mostly blocked
}

TEST(Bake, LayerMaskShowsInTheCache) {
    Scene scene = analytic_scene();
    // The plane gets a layer that covers x > 0 only.
    SurfaceParams base{{0.2f, 0.2f, 0.2f}, {}, 1.0f, {}, {}}, top{{0.9f, 0.6f, 0.3f}, {}, 1.0f, {}, {}};
    Material m{"split",
               {Layer{"base", LayerBlend::Over, [base](const ShadingPoint&) { return base; }, {}},
                Layer{"top", LayerBlend::Over, [top](const ShadingPoint&) { return top; },
                      [](const ShadingPoint& sp) { return sp.P.x > 0.0f ? 1.0f : 0.0f; }}}};
    scene.materials[1] = m;
    BakeOptions o;
    o.width = 64;
    o.height = 36;
    o.ao_samples = 0;
    const Cache cache = bake(scene, o, nullptr);
    int left = 0, right = 0;
    for (size_t i = 0; i < cache.pixel_count(); ++i) {
        if (cache.ids[i] != 2) continue;
        const float px = cache.plane("P.X")[i];
        if (std::abs(px) < 0.05f) continue;
        const float kd = cache.plane("Kd.R")[i];
        if (px > 0) {
            EXPECT_EQ(kd, float(half(0.9f)));
            ++right;
        } else {
            EXPECT_EQ(kd, float(half(0.2f)));
            ++left;
        }
    }
    EXPECT_GT(left, 50);
    EXPECT_GT(right, 50);
}

TEST(Bake, IsDeterministic) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 48;
    o.height = 27;
    o.spp = 4;
    o.ao_samples = 8;
    const Cache a = bake(scene, o, nullptr), b = bake(scene, o, nullptr);
    EXPECT_EQ(a.planes, b.planes);
    EXPECT_EQ(a.ids, b.ids);
    EXPECT_EQ(a.fragments.counts, b.fragments.counts);
    EXPECT_EQ(a.fragments.planes, b.fragments.planes);
    EXPECT_EQ(a.fragments.ids, b.fragments.ids);
}

TEST(Bake, OneSampleFragmentCacheIsBitIdenticalToTheFlatOne) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 64;
    o.height = 36;
    o.ao_samples = 4;
    const Cache frags = bake(scene, o, nullptr);
    o.flat = true;
    const Cache flat = bake(scene, o, nullptr);
    ASSERT_TRUE(frags.has_fragments());
    for (size_t k = 0; k < frags.pixel_count(); ++k) EXPECT_EQ(frags.fragments.counts[k], flat.plane("A")[k] > 0.0f ? 1u : 0u);
    ASSERT_EQ(frags.planes.size(), flat.planes.size());
    for (size_t c = 0; c < flat.planes.size(); ++c)
        EXPECT_EQ(0, std::memcmp(frags.planes[c].data(), flat.planes[c].data(), flat.planes[c].size() * sizeof(float)))
            << cache_channels()[c].name;
    EXPECT_EQ(frags.ids, flat.ids);
    // And through a file.
    relit::test::TempDir dir;
    write_cache(frags, dir.file("f.exr"));
    const Cache back = read_cache(dir.file("f.exr"));
    EXPECT_EQ(back.header.version, kFragmentCacheVersion);
    for (size_t c = 0; c < flat.planes.size(); ++c)
        EXPECT_EQ(0, std::memcmp(back.planes[c].data(), flat.planes[c].data(), flat.planes[c].size() * sizeof(float)))
            << cache_channels()[c].name;
}

TEST(Bake, FragmentsKeepTheSurfacesOfAnEdgePixelApart) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 160;
    o.height = 90;
    o.spp = 16;
    o.ao_samples = 0;
    BakeStats stats;
    const Cache cache = bake(scene, o, &stats);
    o.flat = true;
    const Cache flat = bake(scene, o, nullptr);
    ASSERT_TRUE(cache.has_fragments());
    EXPECT_EQ(stats.fragments, cache.fragments.total());
    const Fragments& f = cache.fragments;
    const std::vector<float> w = f.weights();
    const auto& fa = f.planes[size_t(cache_channel_index("A"))];
    const auto& fz = f.planes[size_t(cache_channel_index("Z"))];
    int inside = 0, inside_one = 0, edges = 0, edges_apart = 0;
    for (size_t k = 0; k < cache.pixel_count(); ++k) {
        const uint64_t b = f.first[k], n = f.counts[k];
        EXPECT_LE(n, 8u);
        double sum = 0.0;
        for (uint64_t i = b; i < b + n; ++i) {
            sum += w[i];
            if (i > b) EXPECT_GE(fz[i], fz[i - 1]) << "front to back at " << k;
        }
        // The weights are the share of samples that hit: the flat cache's A, up to the half
        // precision the alphas are stored at (2^-11 each, compounded over at most 3 here).
        EXPECT_NEAR(sum, flat.plane("A")[k], 3e-3) << k;
        const float a = flat.plane("A")[k];
        if (a == 1.0f && flat.ids[k] == 2) {
            // Inside the plane (no silhouette): one fragment, alpha 1.
            bool all_plane = true;
            for (uint64_t i = b; i < b + n; ++i) all_plane &= f.ids[i] == 2;
            if (!all_plane) continue;
            ++inside;
            if (n == 1 && fa[b] == 1.0f) ++inside_one;
        }
        // The sphere's silhouette over the plane: both objects are in the pixel.
        bool sphere = false, ground = false;
        for (uint64_t i = b; i < b + n; ++i) (f.ids[i] == 1 ? sphere : ground) = true;
        if (sphere && ground) {
            ++edges;
            // The sphere's fragment lies on the sphere, not between it and the plane.
            for (uint64_t i = b; i < b + n; ++i)
                if (f.ids[i] == 1) {
                    const glm::vec3 p(f.planes[0][i], f.planes[1][i], f.planes[2][i]);
                    if (std::abs(glm::length(p - kCentre) - kRadius) < 0.01f) ++edges_apart;
                }
        }
    }
    std::printf("%d floor pixels, %d of them one fragment; %d sphere-over-floor edges, %d with the sphere's on the sphere\n",
                inside, inside_one, edges, edges_apart);
    EXPECT_GT(inside, 1000);
    EXPECT_GE(inside_one, inside * 99 / 100);  // a flat floor is one fragment
    EXPECT_GT(edges, 15);
    EXPECT_GE(edges_apart, edges);  // every edge keeps its sphere fragment on the sphere
    // With a cap of one, every pixel is one fragment again.
    o.flat = false;
    o.max_fragments = 1;
    const Cache one = bake(scene, o, nullptr);
    for (uint32_t n : one.fragments.counts) ASSERT_LE(n, 1u);
}

TEST(Bake, RefusesBadOptions) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 0;
    EXPECT_THROW(bake(scene, o, nullptr), Error);
    o.width = 10;
    o.spp = 0;
    relit::test::expect_error([&] { bake(scene, o, nullptr); }, ErrorKind::InvalidArgument, {"--spp 0"});
    o.spp = 1;
    o.max_fragments = 65;
    relit::test::expect_error([&] { bake(scene, o, nullptr); }, ErrorKind::InvalidArgument,
                              {"--max-fragments 65 is outside 1 .. 64"});
    o.max_fragments = 8;
    o.camera = "nope";
    relit::test::expect_error([&] { bake(scene, o, nullptr); }, ErrorKind::InvalidArgument,
                              {"no camera named 'nope' (cameras: cam)"});
}

TEST(Bake, ProgressReachesTheTotal) {
    const Scene scene = analytic_scene();
    BakeOptions o;
    o.width = 32;
    o.height = 40;
    o.ao_samples = 0;
    uint64_t last = 0, total = 0;
    int calls = 0;
    o.progress = [&](uint64_t d, uint64_t t) {
        EXPECT_GE(d, last);
        last = d;
        total = t;
        ++calls;
    };
    bake(scene, o, nullptr);
    EXPECT_EQ(last, 40u);
    EXPECT_EQ(total, 40u);
    EXPECT_GE(calls, 1);
}

// Ambient-occlusion rays see through a mask's cut-outs: a vertical card standing on the floor
// (the plane x = 0, seen edge-on from above) darkens the floor beside it when opaque, and not at
// all when it is cut out everywhere (alpha 0 under a MASK).
TEST(Bake, AmbientOcclusionSeesThroughCutouts) {
    relit::Mesh floor = relit::test::quad({-5, 0, -5}, {5, 0, 5}, 0.0f, 0);
    relit::Mesh card;
    card.name = "card";
    card.positions = {{0, 0, -2}, {0, 0, 2}, {0, 2, 2}, {0, 2, -2}};
    card.indices = {0, 1, 2, 0, 2, 3};
    card.alphas = {0, 0, 0, 0};
    card.material = 1;
    relit::Scene s;
    s.source = "ao cut-out test";
    s.meshes = {floor, card};
    relit::Material grey = relit::constant_material("grey", relit::SurfaceParams{{0.5f, 0.5f, 0.5f}, {}, 1.0f, {}, {}});
    relit::Material cut = grey;
    cut.alpha_mode = relit::AlphaMode::Mask;
    s.materials = {grey, cut};
    relit::Camera cam;
    cam.camera_to_world = glm::inverse(glm::lookAt(glm::vec3(0, 10, 0), glm::vec3(0, 0, 0), glm::vec3(0, 0, -1)));
    cam.yfov = 0.6f;
    s.cameras = {cam};
    relit::BakeOptions o;
    o.width = o.height = 64;
    o.ao_samples = 64;
    o.ao_distance = 1.0f;
    auto floor_ao_near_card = [&](const relit::Scene& scene) {
        const relit::Cache c = relit::bake(scene, o, nullptr);
        double sum = 0.0;
        int n = 0;
        for (size_t i = 0; i < c.pixel_count(); ++i) {
            const float x = c.plane("P.X")[i], z = c.plane("P.Z")[i];
            if (std::abs(c.plane("P.Y")[i]) < 1e-4f && std::abs(x) > 0.05f && std::abs(x) < 0.3f && std::abs(z) < 1.5f) {
                sum += c.plane("ao")[i];
                ++n;
            }
        }
        EXPECT_GT(n, 20);
        return sum / n;
    };
    EXPECT_EQ(floor_ao_near_card(s), 1.0) << "every AO ray passes the cut-out card";
    s.materials[1].alpha_mode = relit::AlphaMode::Opaque;
    EXPECT_LT(floor_ao_near_card(s), 0.85) << "the opaque card occludes the floor beside it";
}
