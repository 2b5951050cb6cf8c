// The built-in demo scene (engine/src/demo_scene.cpp) and the procedural noise it uses
// (engine/src/noise.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../src/noise.hpp"
#include "relit/error.hpp"
#include "relit/scene.hpp"

namespace relit {
namespace {

// The scene is built once for the whole suite (it has over a million triangles).
const Scene& demo() {
    static const Scene scene = [] {
        const auto t0 = std::chrono::steady_clock::now();
        Scene s = make_demo_scene();
        const auto t1 = std::chrono::steady_clock::now();
        std::cout << "[ demo     ] make_demo_scene: " << s.triangle_count() << " triangles in "
                  << std::chrono::duration<double, std::milli>(t1 - t0).count() << " ms\n";
        return s;
    }();
    return scene;
}

// A point on triangle `tri` of mesh `mesh_index` at barycentrics (b1, b2), as the baker would
// build it from a hit.
ShadingPoint point_on(const Scene& scene, size_t mesh_index, size_t tri, float b1, float b2) {
    const Mesh& m = scene.meshes[mesh_index];
    const uint32_t i0 = m.indices[3 * tri], i1 = m.indices[3 * tri + 1], i2 = m.indices[3 * tri + 2];
    const float b0 = 1.0f - b1 - b2;
    ShadingPoint sp;
    sp.P = b0 * m.positions[i0] + b1 * m.positions[i1] + b2 * m.positions[i2];
    sp.N = glm::normalize(b0 * m.normals[i0] + b1 * m.normals[i1] + b2 * m.normals[i2]);
    const glm::vec3 ng = glm::cross(m.positions[i1] - m.positions[i0], m.positions[i2] - m.positions[i0]);
    sp.Ng = glm::length(ng) > 0.0f ? glm::normalize(ng) : sp.N;
    sp.uv = b0 * m.uvs[i0] + b1 * m.uvs[i1] + b2 * m.uvs[i2];
    sp.object = static_cast<unsigned>(mesh_index + 1);
    return sp;
}

// `count` random points on a mesh (uniform over triangles, then over the triangle).
std::vector<ShadingPoint> sample_mesh(const Scene& scene, size_t mesh_index, int count, uint32_t seed) {
    std::mt19937 rng(seed);
    const size_t tris = scene.meshes[mesh_index].indices.size() / 3;
    std::uniform_int_distribution<size_t> pick(0, tris - 1);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<ShadingPoint> out;
    out.reserve(count);
    for (int k = 0; k < count; ++k) {
        float b1 = unit(rng), b2 = unit(rng);
        if (b1 + b2 > 1.0f) {
            b1 = 1.0f - b1;
            b2 = 1.0f - b2;
        }
        out.push_back(point_on(scene, mesh_index, pick(rng), b1, b2));
    }
    return out;
}

bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// The camera's projection of a world point to [-1,1]^2 (x right, y up) at the given aspect;
// returns false behind the camera.
bool project(const Camera& cam, float aspect, const glm::vec3& p, glm::vec2& ndc) {
    const glm::vec3 q = glm::vec3(glm::inverse(cam.camera_to_world) * glm::vec4(p, 1.0f));
    if (q.z >= -cam.znear) return false;
    const float t = std::tan(0.5f * cam.yfov);
    ndc = glm::vec2(q.x / (-q.z * t * aspect), q.y / (-q.z * t));
    return true;
}

constexpr float kMainAspect = 720.0f / 301.0f;

TEST(DemoScene, Validates) {
    const Scene& s = demo();
    EXPECT_EQ(s.source, "demo");
    EXPECT_NO_THROW(s.validate("demo"));
    EXPECT_NO_THROW(load_scene("demo").validate("load_scene(demo)"));
}

TEST(DemoScene, HasOverAMillionTriangles) {
    EXPECT_GT(demo().triangle_count(), 1000000u);
}

TEST(DemoScene, EveryMeshHasSmoothNormalsAndUvs) {
    const Scene& s = demo();
    ASSERT_GE(s.meshes.size(), 6u);
    for (const Mesh& m : s.meshes) {
        SCOPED_TRACE(m.name);
        EXPECT_FALSE(m.name.empty());
        ASSERT_FALSE(m.positions.empty());
        ASSERT_EQ(m.normals.size(), m.positions.size());
        ASSERT_EQ(m.uvs.size(), m.positions.size());
        for (size_t i = 0; i < m.normals.size(); i += 7) {
            ASSERT_NEAR(glm::length(m.normals[i]), 1.0f, 1e-4f) << "vertex " << i;
            ASSERT_TRUE(std::isfinite(m.uvs[i].x) && std::isfinite(m.uvs[i].y)) << "vertex " << i;
        }
    }
}

TEST(DemoScene, FrontFacesAreCounterClockwiseAroundTheNormals) {
    const Scene& s = demo();
    for (const Mesh& m : s.meshes) {
        SCOPED_TRACE(m.name);
        size_t checked = 0, wrong = 0;
        for (size_t t = 0; t < m.indices.size() / 3; t += 3) {
            const uint32_t a = m.indices[3 * t], b = m.indices[3 * t + 1], c = m.indices[3 * t + 2];
            const glm::vec3 ng = glm::cross(m.positions[b] - m.positions[a], m.positions[c] - m.positions[a]);
            if (glm::length(ng) < 1e-12f) continue;
            ++checked;
            if (glm::dot(ng, m.normals[a] + m.normals[b] + m.normals[c]) <= 0.0f) ++wrong;
        }
        EXPECT_GT(checked, 0u);
        EXPECT_EQ(wrong, 0u) << "of " << checked << " triangles";
    }
}

TEST(DemoScene, HasAtLeastThreeLayeredMaterialsInUse) {
    const Scene& s = demo();
    int layered = 0;
    for (size_t i = 0; i < s.materials.size(); ++i) {
        const Material& mat = s.materials[i];
        EXPECT_FALSE(mat.name.empty());
        EXPECT_FALSE(mat.layers.empty()) << mat.name;
        const bool used = std::any_of(s.meshes.begin(), s.meshes.end(), [&](const Mesh& m) { return m.material == i; });
        EXPECT_TRUE(used) << mat.name << " is not used by any mesh";
        if (mat.layers.size() >= 2) {
            ++layered;
            // Layers above the bottom one are combined through a mask or add onto it.
            bool masked = false;
            for (size_t l = 1; l < mat.layers.size(); ++l) masked = masked || static_cast<bool>(mat.layers[l].mask);
            EXPECT_TRUE(masked) << mat.name << ": no layer above the bottom has a mask";
        }
    }
    EXPECT_GE(layered, 3);
}

TEST(DemoScene, HasMainAndSecondCamera) {
    const Scene& s = demo();
    ASSERT_GE(s.cameras.size(), 2u);
    EXPECT_EQ(s.cameras.front().name, "main");
    EXPECT_EQ(&s.camera(""), &s.camera("main"));
    EXPECT_NO_THROW(s.camera("closeup"));
    EXPECT_NE(s.cameras[0].name, s.cameras[1].name);
    try {
        s.camera("no-such-camera");
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::InvalidArgument);
    }
    for (const Camera& c : s.cameras) {
        SCOPED_TRACE(c.name);
        // camera_to_world is a rigid transform: orthonormal axes, right-handed, no scale.
        const glm::mat3 r(c.camera_to_world);
        const glm::mat3 should_be_identity = glm::transpose(r) * r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) EXPECT_NEAR(should_be_identity[i][j], i == j ? 1.0f : 0.0f, 1e-5f);
        EXPECT_NEAR(glm::determinant(r), 1.0f, 1e-5f);
        EXPECT_NEAR(c.camera_to_world[3][3], 1.0f, 0.0f);
        // Level cameras (no roll): the right axis is horizontal.
        EXPECT_NEAR(r[0].y, 0.0f, 1e-5f);
        EXPECT_GT(c.yfov, 0.2f);
        EXPECT_LT(c.yfov, 1.2f);
    }
}

// Nothing is cut off by the main camera's 720x301 frame: every vertex of every object other
// than the floor and walls projects inside it, and each object covers a fair part of it.
TEST(DemoScene, MainCameraFramesEveryObject) {
    const Scene& s = demo();
    const Camera& cam = s.camera("main");
    size_t objects = 0;
    for (const Mesh& m : s.meshes) {
        if (m.name == "floor" || m.name.find("wall") != std::string::npos) continue;
        SCOPED_TRACE(m.name);
        ++objects;
        glm::vec2 lo(1e9f), hi(-1e9f);
        for (size_t i = 0; i < m.positions.size(); i += 5) {
            glm::vec2 ndc;
            ASSERT_TRUE(project(cam, kMainAspect, m.positions[i], ndc)) << "vertex " << i << " behind the camera";
            lo = glm::min(lo, ndc);
            hi = glm::max(hi, ndc);
        }
        EXPECT_GT(lo.x, -0.98f);
        EXPECT_GT(lo.y, -0.98f);
        EXPECT_LT(hi.x, 0.98f);
        EXPECT_LT(hi.y, 0.98f);
        EXPECT_GT((hi.x - lo.x) * (hi.y - lo.y), 0.01f) << "too small in the frame";
    }
    EXPECT_GE(objects, 4u);
    // The floor is visible below the objects and the back wall behind them: the frame's
    // bottom-centre ray hits the floor and its top-centre ray goes over every object.
    const glm::mat3 r(cam.camera_to_world);
    const glm::vec3 eye(cam.camera_to_world[3]);
    const float t = std::tan(0.5f * cam.yfov);
    const glm::vec3 down = glm::normalize(r * glm::vec3(0.0f, -t * 0.95f, -1.0f));
    ASSERT_LT(down.y, 0.0f);
    const glm::vec3 floor_hit = eye + (-eye.y / down.y) * down;
    EXPECT_GT(floor_hit.z, -3.0f) << "the bottom of the frame does not see the floor";
    const glm::vec3 up = glm::normalize(r * glm::vec3(0.0f, t * 0.95f, -1.0f));
    const float to_back_wall = (-3.0f - eye.z) / up.z;
    ASSERT_GT(to_back_wall, 0.0f);
    const glm::vec3 wall_hit = eye + to_back_wall * up;
    EXPECT_GT(wall_hit.y, 1.5f);
    EXPECT_LT(wall_hit.y, 4.5f) << "the top of the frame looks over the back wall";
}

TEST(DemoScene, CombinedParametersAreInRange) {
    const Scene& s = demo();
    const float eps = 1e-5f;
    for (size_t mi = 0; mi < s.meshes.size(); ++mi) {
        const Mesh& mesh = s.meshes[mi];
        const Material& mat = s.materials[mesh.material];
        SCOPED_TRACE(mesh.name + " / " + mat.name);
        for (const ShadingPoint& sp : sample_mesh(s, mi, 4000, 17u + static_cast<uint32_t>(mi))) {
            for (const Layer& l : mat.layers) {
                if (!l.mask) continue;
                const float a = l.mask(sp);
                ASSERT_TRUE(std::isfinite(a)) << l.name;
                ASSERT_GE(a, 0.0f) << l.name;
                ASSERT_LE(a, 1.0f) << l.name;
            }
            const SurfaceParams p = combine_layers(mat, sp);
            ASSERT_TRUE(finite(p.Kd) && finite(p.Ks) && finite(p.Kr) && finite(p.Ke) && std::isfinite(p.rough));
            for (int c = 0; c < 3; ++c) {
                ASSERT_GE(p.Kd[c], 0.0f);
                ASSERT_GE(p.Ks[c], 0.0f);
                ASSERT_GE(p.Kr[c], 0.0f);
                ASSERT_GE(p.Ke[c], 0.0f);
                ASSERT_LE(p.Kd[c] + p.Ks[c], 1.0f + eps) << "channel " << c;
                ASSERT_LE(p.Kr[c], 1.0f);
            }
            ASSERT_GE(p.rough, 0.0f);
            ASSERT_LE(p.rough, 1.0f);
        }
    }
}

// Every masked layer of every layered material really varies over the objects that wear it:
// somewhere it covers (mask >= 0.9) and somewhere what is below shows (mask <= 0.1).
TEST(DemoScene, LayerMasksShowBothLayers) {
    const Scene& s = demo();
    for (size_t matIndex = 0; matIndex < s.materials.size(); ++matIndex) {
        const Material& mat = s.materials[matIndex];
        if (mat.layers.size() < 2) continue;
        std::vector<ShadingPoint> points;
        for (size_t mi = 0; mi < s.meshes.size(); ++mi)
            if (s.meshes[mi].material == matIndex) {
                const auto more = sample_mesh(s, mi, 6000, 99u + static_cast<uint32_t>(mi));
                points.insert(points.end(), more.begin(), more.end());
            }
        ASSERT_FALSE(points.empty()) << mat.name;
        for (size_t l = 1; l < mat.layers.size(); ++l) {
            const Layer& layer = mat.layers[l];
            if (!layer.mask) continue;
            SCOPED_TRACE(mat.name + " / " + layer.name);
            size_t covered = 0, clear = 0;
            for (const ShadingPoint& sp : points) {
                const float a = layer.mask(sp);
                covered += a >= 0.9f;
                clear += a <= 0.1f;
            }
            const double n = static_cast<double>(points.size());
            EXPECT_GT(covered / n, 0.01) << covered << " of " << points.size() << " covered";
            EXPECT_GT(clear / n, 0.01) << clear << " of " << points.size() << " clear";
        }
    }
}

// The rust on the painted sphere: both the paint and the rust appear in the combined Kd.
TEST(DemoScene, RustAndPaintBothVisibleOnTheSphere) {
    const Scene& s = demo();
    size_t sphere = s.meshes.size();
    for (size_t i = 0; i < s.meshes.size(); ++i)
        if (s.materials[s.meshes[i].material].name == "rusty_paint") sphere = i;
    ASSERT_LT(sphere, s.meshes.size()) << "no mesh wears rusty_paint";
    const Material& mat = s.materials[s.meshes[sphere].material];
    size_t bluish = 0, rusty = 0;
    const auto points = sample_mesh(s, sphere, 5000, 7u);
    for (const ShadingPoint& sp : points) {
        const glm::vec3 kd = combine_layers(mat, sp).Kd;
        bluish += kd.z > kd.x;  // the paint is petrol blue
        rusty += kd.x > 1.5f * kd.z;  // rust is red-brown
    }
    EXPECT_GT(bluish, points.size() / 10);
    EXPECT_GT(rusty, points.size() / 10);
}

TEST(DemoScene, HasAnEmissiveSurface) {
    const Scene& s = demo();
    bool emissive = false;
    for (size_t mi = 0; mi < s.meshes.size() && !emissive; ++mi)
        for (const ShadingPoint& sp : sample_mesh(s, mi, 500, 3u))
            if (glm::length(combine_layers(s.materials[s.meshes[mi].material], sp).Ke) > 0.5f) {
                emissive = true;
                break;
            }
    EXPECT_TRUE(emissive);
}

// The baker calls the patterns from many threads: they must give the same answers there.
TEST(DemoScene, PatternsAreThreadSafe) {
    const Scene& s = demo();
    std::vector<std::pair<uint32_t, ShadingPoint>> points;
    for (size_t mi = 0; mi < s.meshes.size(); ++mi)
        for (const ShadingPoint& sp : sample_mesh(s, mi, 300, 5u)) points.emplace_back(s.meshes[mi].material, sp);
    std::vector<SurfaceParams> expected;
    for (const auto& [mat, sp] : points) expected.push_back(combine_layers(s.materials[mat], sp));

    const int threads = 4;
    std::vector<int> mismatches(threads, 0);
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
        pool.emplace_back([&, t] {
            for (int round = 0; round < 3; ++round)
                for (size_t i = (t * 37) % points.size(), k = 0; k < points.size(); ++k, i = (i + 1) % points.size()) {
                    const SurfaceParams p = combine_layers(s.materials[points[i].first], points[i].second);
                    const SurfaceParams& e = expected[i];
                    if (p.Kd != e.Kd || p.Ks != e.Ks || p.Kr != e.Kr || p.Ke != e.Ke || p.rough != e.rough)
                        ++mismatches[t];
                }
        });
    for (std::thread& th : pool) th.join();
    for (int t = 0; t < threads; ++t) EXPECT_EQ(mismatches[t], 0) << "thread " << t;
}

TEST(DemoScene, IsDeterministic) {
    const Scene& a = demo();
    const Scene b = make_demo_scene();
    ASSERT_EQ(a.meshes.size(), b.meshes.size());
    for (size_t i = 0; i < a.meshes.size(); ++i) {
        SCOPED_TRACE(a.meshes[i].name);
        EXPECT_EQ(a.meshes[i].positions, b.meshes[i].positions);
        EXPECT_EQ(a.meshes[i].normals, b.meshes[i].normals);
        EXPECT_EQ(a.meshes[i].uvs, b.meshes[i].uvs);
        EXPECT_EQ(a.meshes[i].indices, b.meshes[i].indices);
        EXPECT_EQ(a.meshes[i].material, b.meshes[i].material);
    }
}

// --- noise -----------------------------------------------------------------------------------

struct Stats {
    double mean = 0, variance = 0, lo = 1e9, hi = -1e9;
};

template <typename F>
Stats sample_stats(const F& f, int n, float extent, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> coord(-extent, extent);
    double sum = 0, sum2 = 0;
    Stats st;
    for (int i = 0; i < n; ++i) {
        const float v = f(glm::vec3(coord(rng), coord(rng), coord(rng)));
        EXPECT_TRUE(std::isfinite(v));
        sum += v;
        sum2 += double(v) * v;
        st.lo = std::min(st.lo, double(v));
        st.hi = std::max(st.hi, double(v));
    }
    st.mean = sum / n;
    st.variance = sum2 / n - st.mean * st.mean;
    return st;
}

TEST(Noise, PerlinIsInRangeAndNotConstant) {
    const Stats st = sample_stats([](const glm::vec3& p) { return perlin(p); }, 200000, 100.0f, 1u);
    EXPECT_GE(st.lo, -1.0);
    EXPECT_LE(st.hi, 1.0);
    EXPECT_NEAR(st.mean, 0.0, 0.01);
    EXPECT_GT(st.variance, 0.04);  // measured about 0.073
    EXPECT_LT(st.lo, -0.7);
    EXPECT_GT(st.hi, 0.7);
}

TEST(Noise, FbmIsInRangeAndNotConstant) {
    const Stats st = sample_stats([](const glm::vec3& p) { return fbm(p); }, 100000, 50.0f, 2u);
    EXPECT_GE(st.lo, -1.0);
    EXPECT_LE(st.hi, 1.0);
    EXPECT_NEAR(st.mean, 0.0, 0.01);
    EXPECT_GT(st.variance, 0.01);  // measured about 0.026
    for (int octaves : {1, 3, 8, 12}) {
        const Stats s2 = sample_stats([&](const glm::vec3& p) { return fbm(p, octaves, 2.3f, 0.6f); }, 5000, 20.0f, 3u);
        EXPECT_GE(s2.lo, -1.0) << octaves;
        EXPECT_LE(s2.hi, 1.0) << octaves;
        EXPECT_GT(s2.variance, 0.005) << octaves;
    }
}

TEST(Noise, TurbulenceIsInRangeAndNotConstant) {
    const Stats st = sample_stats([](const glm::vec3& p) { return turbulence(p); }, 100000, 50.0f, 4u);
    EXPECT_GE(st.lo, 0.0);
    EXPECT_LE(st.hi, 1.0);
    EXPECT_GT(st.mean, 0.05);
    EXPECT_GT(st.variance, 0.003);
}

TEST(Noise, IsDeterministic) {
    std::mt19937 rng(5u);
    std::uniform_real_distribution<float> coord(-1000.0f, 1000.0f);
    std::vector<glm::vec3> points(2000);
    for (glm::vec3& p : points) p = glm::vec3(coord(rng), coord(rng), coord(rng));
    std::vector<float> first;
    for (const glm::vec3& p : points) first.push_back(perlin(p) + fbm(p) + turbulence(p) + fbm_grad(p).grad.x);
    // Again, and from another thread: bit-identical.
    std::vector<float> again, other;
    for (const glm::vec3& p : points) again.push_back(perlin(p) + fbm(p) + turbulence(p) + fbm_grad(p).grad.x);
    std::thread([&] {
        for (const glm::vec3& p : points) other.push_back(perlin(p) + fbm(p) + turbulence(p) + fbm_grad(p).grad.x);
    }).join();
    EXPECT_EQ(first, again);
    EXPECT_EQ(first, other);
    EXPECT_EQ(lattice_hash(3, -7, 11, 2u), lattice_hash(3, -7, 11, 2u));
    EXPECT_NE(lattice_hash(3, -7, 11, 2u), lattice_hash(3, -7, 11, 3u));
    EXPECT_NE(lattice_hash(3, -7, 11), lattice_hash(-7, 3, 11));
}

TEST(Noise, PerlinIsZeroAtLatticePoints) {
    for (int x = -3; x <= 3; ++x)
        for (int y = -3; y <= 3; ++y)
            for (int z = -3; z <= 3; ++z) EXPECT_EQ(perlin(glm::vec3(x, y, z)), 0.0f) << x << "," << y << "," << z;
}

TEST(Noise, IsContinuousAndItsGradientIsExact) {
    std::mt19937 rng(6u);
    std::uniform_real_distribution<float> coord(-20.0f, 20.0f);
    const float h = 1e-3f;
    for (int i = 0; i < 2000; ++i) {
        const glm::vec3 p(coord(rng), coord(rng), coord(rng));
        for (int which = 0; which < 2; ++which) {
            auto f = [&](const glm::vec3& q) { return which == 0 ? perlin(q) : fbm(q, 4); };
            const NoiseGrad g = which == 0 ? perlin_grad(p) : fbm_grad(p, 4);
            EXPECT_NEAR(g.value, f(p), 1e-6f);
            glm::vec3 fd;
            for (int k = 0; k < 3; ++k) {
                glm::vec3 e(0.0f);
                e[k] = h;
                fd[k] = (f(p + e) - f(p - e)) / (2.0f * h);
            }
            ASSERT_LT(glm::length(fd - g.grad), 2e-3f + 1e-2f * glm::length(g.grad))
                << (which == 0 ? "perlin" : "fbm") << " at " << p.x << "," << p.y << "," << p.z;
            // Continuity: a tiny step changes the value by about |grad| * step.
            EXPECT_LT(std::fabs(f(p + glm::vec3(1e-4f)) - f(p)), 1e-4f * (2.0f * glm::length(g.grad) + 1.0f) + 1e-5f);
        }
    }
}

TEST(Noise, HasNoShortPeriod) {
    // A 256-entry permutation table would repeat every 256 units; the hashed lattice does not.
    std::mt19937 rng(8u);
    std::uniform_real_distribution<float> coord(0.0f, 10.0f);
    int same = 0;
    for (int i = 0; i < 200; ++i) {
        const glm::vec3 p(coord(rng), coord(rng), coord(rng));
        for (float period : {16.0f, 64.0f, 256.0f})
            same += std::fabs(perlin(p) - perlin(p + glm::vec3(period, 0.0f, 0.0f))) < 1e-6f;
    }
    EXPECT_LT(same, 10);
}

TEST(Noise, CellRandomIsUniformInUnitInterval) {
    double sum = 0;
    int n = 0, low = 0;
    for (int x = -20; x < 20; ++x)
        for (int z = -20; z < 20; ++z) {
            const float v = cell_random(x, 0, z, 9u);
            ASSERT_GE(v, 0.0f);
            ASSERT_LT(v, 1.0f);
            sum += v;
            low += v < 0.5f;
            ++n;
        }
    EXPECT_NEAR(sum / n, 0.5, 0.03);
    EXPECT_NEAR(static_cast<double>(low) / n, 0.5, 0.05);
}

}  // namespace
}  // namespace relit
