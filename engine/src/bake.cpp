#include "relit/bake.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "relit/embree_scene.hpp"
#include "relit/error.hpp"
#include "ray_util.hpp"

namespace relit {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Van der Corput radical inverse in base 2: the second coordinate of the Hammersley set.
float radical_inverse2(uint32_t i) {
    i = (i << 16u) | (i >> 16u);
    i = ((i & 0x55555555u) << 1u) | ((i & 0xAAAAAAAAu) >> 1u);
    i = ((i & 0x33333333u) << 2u) | ((i & 0xCCCCCCCCu) >> 2u);
    i = ((i & 0x0F0F0F0Fu) << 4u) | ((i & 0xF0F0F0F0u) >> 4u);
    i = ((i & 0x00FF00FFu) << 8u) | ((i & 0xFF00FF00u) >> 8u);
    return float(i) * 2.3283064365386963e-10f;
}

glm::vec2 pixel_sample(int i, int n) {
    if (n == 1) return {0.5f, 0.5f};
    return {(float(i) + 0.5f) / float(n), radical_inverse2(uint32_t(i))};
}

// A small integer hash (PCG output permutation) for per-pixel AO sample rotation: the bake is
// deterministic, the same input always gives the same cache.
uint32_t hash32(uint32_t v) {
    uint32_t state = v * 747796405u + 2891336453u;
    uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

float to_unit(uint32_t v) { return float(v >> 8) * (1.0f / 16777216.0f); }


// Sums over samples: a pixel's (flat caches) or a fragment's.
struct Accum {
    glm::dvec3 P{0.0}, N{0.0};
    // The interpolated normal, before a normal map bends it: what the merge rule compares
    // (a bumpy normal map must not split one surface into fragments).
    glm::dvec3 Nm{0.0};
    glm::dvec3 Kd{0.0}, Ks{0.0}, Kr{0.0}, Ke{0.0};
    double rough = 0.0, ao = 0.0, Z = 0.0;
    int hits = 0;
    // The samples' coverage: a sample's surface weighs its alpha times what the surfaces in front
    // of it let through (1 for an opaque surface seen directly).
    double weight = 0.0;

    Accum& operator+=(const Accum& o) {
        P += o.P;
        N += o.N;
        Nm += o.Nm;
        Kd += o.Kd;
        Ks += o.Ks;
        Kr += o.Kr;
        Ke += o.Ke;
        rough += o.rough;
        ao += o.ao;
        Z += o.Z;
        hits += o.hits;
        weight += o.weight;
        return *this;
    }
    double mean_z() const { return Z / hits; }
    glm::dvec3 mean_merge_n() const {
        const double l = glm::length(Nm);
        return l > 0.0 ? Nm / l : glm::dvec3(0.0);
    }
};

enum { PX, PY, PZ, NX, NY, NZ, KDR, KDG, KDB, KSR, KSG, KSB, ROUGH, KRR, KRG, KRB, KER, KEG, KEB, AO, A, Z, kValues };

// A pixel's or a fragment's values from its samples: means, the normal renormalised; `a` is A.
void mean_values(const Accum& acc, float a, float* vals) {
    const double inv = 1.0 / acc.hits;
    glm::dvec3 n = acc.N * inv;
    const double nl = glm::length(n);
    n = nl > 0.0 ? n / nl : glm::dvec3(0.0);
    const float v[kValues] = {float(acc.P.x * inv),  float(acc.P.y * inv),  float(acc.P.z * inv),
                              float(n.x),            float(n.y),            float(n.z),
                              float(acc.Kd.x * inv), float(acc.Kd.y * inv), float(acc.Kd.z * inv),
                              float(acc.Ks.x * inv), float(acc.Ks.y * inv), float(acc.Ks.z * inv),
                              float(acc.rough * inv), float(acc.Kr.x * inv), float(acc.Kr.y * inv),
                              float(acc.Kr.z * inv), float(acc.Ke.x * inv), float(acc.Ke.y * inv),
                              float(acc.Ke.z * inv), float(acc.ao * inv),   a,
                              float(acc.Z * inv)};
    std::copy(v, v + kValues, vals);
}

// Most surfaces one primary ray records (docs/baking.md, "Transparency"): past them, what is left
// of the sample is dropped (it adds nothing to the pixel's coverage).
constexpr int kMaxLayers = 8;

// Samples of one pixel that hit the same surface: docs/baking.md, "Fragments".
struct Cluster {
    Accum acc;
    uint32_t object = 0;
};

// The merge rule: a sample joins a fragment of the same object whose mean normal is within
// acos(kMergeCos) of its own and whose mean tangent plane passes within kMergeGap of the
// sample's depth from it. The plane, not the depth: a floor seen at a grazing angle spans a
// large range of depths across one pixel but lies in its plane.
constexpr double kMergeCos = 0.9;    // 25.8 degrees
constexpr double kMergeGap = 0.01;   // 1% of the depth

bool joins(const Cluster& c, uint32_t object, const Accum& sample) {
    if (c.object != object) return false;
    const glm::dvec3 n = c.acc.mean_merge_n();
    const glm::dvec3 p = c.acc.P / double(c.acc.hits);
    return glm::dot(n, sample.Nm) >= kMergeCos && std::abs(glm::dot(sample.P - p, n)) <= kMergeGap * std::abs(sample.Z);
}

// Over the cap, the two closest fragments in depth merge, those of one object first.
void cap_clusters(std::vector<Cluster>& clusters, size_t most) {
    while (clusters.size() > most) {
        size_t bi = 0, bj = 1;
        double best = std::numeric_limits<double>::infinity();
        for (size_t i = 0; i < clusters.size(); ++i)
            for (size_t j = i + 1; j < clusters.size(); ++j) {
                const double gap = std::abs(clusters[i].acc.mean_z() - clusters[j].acc.mean_z()) +
                                   (clusters[i].object == clusters[j].object ? 0.0 : 1e30);
                if (gap < best) {
                    best = gap;
                    bi = i;
                    bj = j;
                }
            }
        // The merged fragment keeps the object of the one with more samples (the first of equals).
        if (clusters[bj].acc.hits > clusters[bi].acc.hits) clusters[bi].object = clusters[bj].object;
        clusters[bi].acc += clusters[bj].acc;
        clusters.erase(clusters.begin() + long(bj));
    }
}

struct Fragment {
    float vals[kValues];
    uint32_t id;
};

// How the uv sets change across one sample's extent on screen (docs/textures.md, "Footprint"):
// the camera rays through the sample's point moved `step` pixels along x and along y meet the
// hit triangle's plane (ray differentials, Igehy 1999); the barycentric change of those points
// times the triangle's uv edges. An offset ray parallel to the plane or meeting it behind the
// camera (a surface seen edge-on) leaves that derivative zero.
void set_footprint(ShadingPoint& sp, const CameraFrame& frame, glm::vec2 pixel, float step, const Mesh& mesh,
                   const uint32_t* tri) {
    if (mesh.uvs.empty() && mesh.uvs1.empty()) return;
    const glm::vec3& v0 = mesh.positions[tri[0]];
    const glm::vec3 e1 = mesh.positions[tri[1]] - v0, e2 = mesh.positions[tri[2]] - v0;
    const glm::vec3 ng = glm::cross(e1, e2);
    const float d00 = glm::dot(e1, e1), d01 = glm::dot(e1, e2), d11 = glm::dot(e2, e2);
    const float den = d00 * d11 - d01 * d01;
    if (!(den > 0.0f)) return;
    for (int axis = 0; axis < 2; ++axis) {
        const glm::vec3 dir = frame.direction(pixel.x + (axis == 0 ? step : 0.0f), pixel.y + (axis == 1 ? step : 0.0f));
        const float t = glm::dot(v0 - frame.origin, ng) / glm::dot(dir, ng);
        if (!(t > 0.0f) || !std::isfinite(t)) continue;
        const glm::vec3 dp = frame.origin + t * dir - sp.P;
        const float d20 = glm::dot(dp, e1), d21 = glm::dot(dp, e2);
        const float a = (d11 * d20 - d01 * d21) / den, b = (d00 * d21 - d01 * d20) / den;
        if (!mesh.uvs.empty())
            sp.duv[0][axis] = a * (mesh.uvs[tri[1]] - mesh.uvs[tri[0]]) + b * (mesh.uvs[tri[2]] - mesh.uvs[tri[0]]);
        if (!mesh.uvs1.empty())
            sp.duv[1][axis] = a * (mesh.uvs1[tri[1]] - mesh.uvs1[tri[0]]) + b * (mesh.uvs1[tri[2]] - mesh.uvs1[tri[0]]);
    }
}

}  // namespace

CameraFrame::CameraFrame(const Camera& camera, int width, int height) {
    const glm::mat4& c2w = camera.camera_to_world;
    origin = glm::vec3(c2w[3]);
    basis = glm::mat3(glm::normalize(glm::vec3(c2w[0])), glm::normalize(glm::vec3(c2w[1])),
                      glm::normalize(glm::vec3(c2w[2])));
    tan_half_y = std::tan(0.5f * camera.yfov);
    aspect = float(width) / float(height);
    znear = camera.znear;
    this->width = width;
    this->height = height;

    // OpenEXR camera space is glTF camera space with z negated (+z looks forward).
    glm::mat4 exr_to_world(1.0f);
    exr_to_world[0] = glm::vec4(basis[0], 0.0f);
    exr_to_world[1] = glm::vec4(basis[1], 0.0f);
    exr_to_world[2] = glm::vec4(-basis[2], 0.0f);
    exr_to_world[3] = glm::vec4(origin, 1.0f);
    world_to_camera = glm::inverse(exr_to_world);
    // Projection to OpenEXR NDC: x' = 0.5 + 0.5 x / (z tan * aspect), y' = 0.5 - 0.5 y / (z tan),
    // after dividing by w = z. z' = 1 (OpenEXR discards it).
    glm::mat4 proj(0.0f);  // column-major: proj[col][row]
    proj[0][0] = 0.5f / (tan_half_y * aspect);
    proj[1][1] = -0.5f / tan_half_y;
    proj[2][0] = 0.5f;
    proj[2][1] = 0.5f;
    proj[2][2] = 1.0f;
    proj[2][3] = 1.0f;
    world_to_ndc = proj * world_to_camera;
}

glm::vec3 CameraFrame::direction(float x, float y) const {
    // Pixel edges map to NDC 0..1 (the OpenEXR display window corners); y grows downwards.
    const float u = (2.0f * x / float(width) - 1.0f) * tan_half_y * aspect;
    const float v = (1.0f - 2.0f * y / float(height)) * tan_half_y;
    return basis[0] * u + basis[1] * v - basis[2];
}

Cache bake(const Scene& scene, const BakeOptions& options, BakeStats* stats) {
    const auto t_start = Clock::now();
    const int W = options.width, H = options.height;
    if (W < 1 || H < 1 || W > 16384 || H > 16384)
        throw fail(ErrorKind::InvalidArgument, "bake resolution ", W, "x", H, " is outside 1x1 .. 16384x16384");
    if (options.spp < 1 || options.spp > 4096)
        throw fail(ErrorKind::InvalidArgument, "--spp ", options.spp, " is outside 1 .. 4096");
    if (options.max_fragments < 1 || options.max_fragments > 64)
        throw fail(ErrorKind::InvalidArgument, "--max-fragments ", options.max_fragments, " is outside 1 .. 64");
    if (options.keep_samples && options.flat)
        throw fail(ErrorKind::InvalidArgument, "--keep-samples keeps fragments: it cannot make a --flat cache");
    if (options.keep_samples && options.max_fragments < options.spp)
        throw fail(ErrorKind::InvalidArgument, "--keep-samples needs --max-fragments (", options.max_fragments,
                   ") of at least --spp (", options.spp, ")");
    if (options.ao_samples < 0 || options.ao_samples > 4096)
        throw fail(ErrorKind::InvalidArgument, "--ao-samples ", options.ao_samples, " is outside 0 .. 4096");
    if (!std::isfinite(options.ao_distance))
        throw fail(ErrorKind::InvalidArgument, "--ao-distance must be finite");
    scene.validate(scene.source);
    const Camera& camera = scene.camera(options.camera);
    const CameraFrame frame(camera, W, H);

    const auto t_bvh = Clock::now();
    EmbreeDevice device;
    EmbreeScene rtc(device, scene);
    const double bvh_seconds = seconds_since(t_bvh);

    float ao_distance = options.ao_distance;
    if (ao_distance <= 0.0f) ao_distance = 0.1f * glm::length(rtc.upper() - rtc.lower());
    if (!(ao_distance > 0.0f)) ao_distance = 1.0f;
    const int spp = options.spp;
    const int ao_per_sample = options.ao_samples == 0 ? 0 : std::max(1, options.ao_samples / spp);
    // A sample stands for 1/spp of its pixel's area: its texel footprint is 1/sqrt(spp) pixels wide.
    const float footprint_step = 1.0f / std::sqrt(float(spp));

    Cache cache = Cache::blank(W, H);
    cache.header.has_camera = true;
    cache.header.world_to_camera = frame.world_to_camera;
    cache.header.world_to_ndc = frame.world_to_ndc;
    cache.header.camera_position = frame.origin;
    cache.header.camera = camera.name;
    cache.header.scene = scene.source;
    cache.header.scene_hash = scene.content_hash;
    for (const Mesh& m : scene.meshes) cache.header.objects.push_back(m.name);
    const std::vector<std::string> names = {"P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "Kd.R", "Kd.G", "Kd.B",
                                            "Ks.R", "Ks.G", "Ks.B", "rough", "Kr.R", "Kr.G", "Kr.B", "Ke.R",
                                            "Ke.G", "Ke.B", "ao", "A", "Z"};
    std::vector<float*> out;
    for (const auto& n : names) out.push_back(cache.plane(n).data());
    const bool fragments = !options.flat;
    std::vector<std::vector<Fragment>> pixel_fragments(fragments ? size_t(W) * size_t(H) : 0);

    std::atomic<uint64_t> rows_done{0};
    std::atomic<uint64_t> ao_rays{0};
    std::mutex progress_mutex;
    const auto t_trace = Clock::now();

    // Ambient-occlusion rays see through what does not cover everything (the shadow rays' rule,
    // docs/shadows.md "Transparency"): a cut-out lets the ray through, a blended surface lets
    // 1 - alpha of it through, and the open fraction of a ray counts.
    const AlphaSet alpha_set(scene);

    tbb::parallel_for(tbb::blocked_range<int>(0, H, 4), [&](const tbb::blocked_range<int>& rows) {
        RTCIntersectContext ctx;
        NonCasterContext ao_ctx;
        float ao_through = 1.0f;
        uint64_t ao_last = ~uint64_t{0};
        rtcInitIntersectContext(&ao_ctx.base);
        ao_ctx.non_casters = nullptr;
        if (!alpha_set.of.empty()) {
            ao_ctx.alpha = &alpha_set.of;
            ao_ctx.through = &ao_through;
            ao_ctx.last = &ao_last;
            ao_ctx.base.filter = skip_non_casters;
        }
        uint64_t local_ao = 0;
        std::vector<std::pair<uint32_t, int>> votes;
        std::vector<Cluster> clusters;
        for (int y = rows.begin(); y < rows.end(); ++y) {
            for (int x = 0; x < W; ++x) {
                const size_t pix = size_t(y) * size_t(W) + size_t(x);
                Accum acc;
                votes.clear();
                clusters.clear();
                for (int s = 0; s < spp; ++s) {
                    const glm::vec2 off = pixel_sample(s, spp);
                    const glm::vec3 dir = frame.direction(float(x) + off.x, float(y) + off.y);
                    // The primary ray goes on through what does not cover it all (docs/baking.md,
                    // "Transparency"): each blended surface is a layer weighing its alpha times
                    // what the layers in front let through; a mask's cut-outs are looked through.
                    float through = 1.0f;
                    float tnear = frame.znear;  // |dir . forward| = 1, so t is view depth
                    for (int layer = 0; layer < kMaxLayers && through > 0.0f; ++layer) {
                        RTCRayHit rh = intersection_ray(frame.origin, dir, tnear, std::numeric_limits<float>::infinity());
                        rtcInitIntersectContext(&ctx);
                        rtcIntersect1(rtc.get(), &ctx, &rh);
                        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) break;
                        // The next layer starts just past this hit (the offset scales with the depth,
                        // as float spacing does).
                        tnear = rh.ray.tfar + 1e-5f * std::max(1.0f, rh.ray.tfar);

                        const Mesh& mesh = scene.meshes[rh.hit.geomID];
                        const Material& material = scene.materials[mesh.material];
                        const uint32_t* tri = &mesh.indices[3 * size_t(rh.hit.primID)];
                        const float bu = rh.hit.u, bv = rh.hit.v, bw = 1.0f - bu - bv;
                        const glm::vec3& v0 = mesh.positions[tri[0]];
                        const glm::vec3& v1 = mesh.positions[tri[1]];
                        const glm::vec3& v2 = mesh.positions[tri[2]];
                        ShadingPoint sp;
                        // Barycentric interpolation is exact on the triangle, unlike org + t * dir.
                        sp.P = bw * v0 + bu * v1 + bv * v2;
                        if (!mesh.uvs.empty()) sp.uv = interpolate(mesh.uvs, tri, bw, bu, bv);
                        if (!mesh.uvs1.empty()) sp.uv1 = interpolate(mesh.uvs1, tri, bw, bu, bv);
                        if (!mesh.colors.empty()) sp.color = interpolate(mesh.colors, tri, bw, bu, bv);
                        set_footprint(sp, frame, glm::vec2(float(x) + off.x, float(y) + off.y), footprint_step, mesh, tri);
                        float alpha = 1.0f;
                        if (!material.opaque()) {
                            const float va = mesh.alphas.empty() ? 1.0f : interpolate(mesh.alphas, tri, bw, bu, bv);
                            alpha = material.coverage(sp, va);
                            if (alpha <= 0.0f) continue;  // a cut-out or a clear surface: look through
                        }
                        sp.Ng = glm::normalize(glm::cross(v1 - v0, v2 - v0));
                        if (!mesh.normals.empty()) {
                            sp.N = interpolate(mesh.normals, tri, bw, bu, bv);
                            const float len = glm::length(sp.N);
                            sp.N = len > 0.0f ? sp.N / len : sp.Ng;
                        } else {
                            sp.N = sp.Ng;
                        }
                        if (!mesh.tangents.empty()) {
                            // The tangent frame in the plane of N; the handedness of the first corner.
                            const glm::vec3 t = glm::vec3(interpolate(mesh.tangents, tri, bw, bu, bv));
                            const glm::vec3 tp = t - sp.N * glm::dot(sp.N, t);
                            const float len = glm::length(tp);
                            if (len > 0.0f && std::isfinite(len)) {
                                sp.T = tp / len;
                                sp.B = (mesh.tangents[tri[0]].w < 0.0f ? -1.0f : 1.0f) * glm::cross(sp.N, sp.T);
                            }
                        }
                        // Face the camera: the cache stores normals on the viewer's side. A back
                        // face turns its whole tangent frame, so a normal map bends it alike.
                        if (glm::dot(sp.Ng, dir) > 0.0f) sp.Ng = -sp.Ng;
                        if (glm::dot(sp.N, dir) > 0.0f) {
                            sp.N = -sp.N;
                            sp.T = -sp.T;
                            sp.B = -sp.B;
                        }
                        sp.object = rh.hit.geomID + 1;
                        const SurfaceParams p = combine_layers(material, sp);
                        const glm::vec3 shading_n = material.normal ? material.normal(sp) : sp.N;

                        double ao = 1.0;
                        if (ao_per_sample > 0) {
                            // Offset along the geometric normal, scaled with the magnitude of P, so
                            // the occlusion ray does not hit its own triangle (float spacing grows with |P|).
                            const float scale = std::max({1.0f, std::abs(sp.P.x), std::abs(sp.P.y), std::abs(sp.P.z)});
                            const glm::vec3 org = sp.P + sp.Ng * (1e-4f * scale);
                            glm::vec3 t, b;
                            basis_around(sp.N, t, b);
                            double open = 0.0;
                            for (int k = 0; k < ao_per_sample; ++k) {
                                // Cosine-weighted hemisphere (Malley's method) over a stratified
                                // Hammersley set, rotated per pixel by a hash.
                                const uint32_t h = hash32(uint32_t(pix) * 9781u + uint32_t(s) * 131u);
                                const float u1 = (float(k) + 0.5f) / float(ao_per_sample);
                                const float u2 = std::fmod(radical_inverse2(uint32_t(k)) + to_unit(h), 1.0f);
                                const float r = std::sqrt(u1), phi = 6.28318530718f * u2;
                                const glm::vec3 d = t * (r * std::cos(phi)) + b * (r * std::sin(phi)) +
                                                    sp.N * std::sqrt(std::max(0.0f, 1.0f - u1));
                                if (glm::dot(d, sp.Ng) <= 0.0f) continue;  // below the surface: blocked
                                RTCRay ray = occlusion_ray(org, d, ao_distance);  // id 0: ao_through
                                ao_through = 1.0f;
                                ao_last = ~uint64_t{0};
                                rtcOccluded1(rtc.get(), &ao_ctx.base, &ray);
                                if (ray.tfar >= 0.0f) open += ao_through;  // Embree sets tfar = -inf when occluded
                            }
                            local_ao += uint64_t(ao_per_sample);
                            ao = open / double(ao_per_sample);
                        }
                        // The material's own occlusion (a glTF occlusionTexture) multiplies the
                        // baked ao, or is the ao where none is baked.
                        if (material.occlusion) ao *= double(material.occlusion(sp));

                        Accum one;
                        one.P = glm::dvec3(sp.P);
                        one.N = glm::dvec3(shading_n);
                        one.Nm = glm::dvec3(sp.N);
                        one.Kd = glm::dvec3(p.Kd);
                        one.Ks = glm::dvec3(p.Ks);
                        one.Kr = glm::dvec3(p.Kr);
                        one.Ke = glm::dvec3(p.Ke);
                        one.rough = p.rough;
                        one.ao = ao;
                        one.Z = double(glm::dot(sp.P - frame.origin, -frame.basis[2]));
                        one.hits = 1;
                        one.weight = double(through * alpha);
                        through *= 1.0f - alpha;
                        if (fragments) {
                            auto c = options.keep_samples
                                         ? clusters.end()
                                         : std::find_if(clusters.begin(), clusters.end(),
                                                        [&](const Cluster& c) { return joins(c, sp.object, one); });
                            if (c == clusters.end()) clusters.push_back({one, sp.object});
                            else c->acc += one;
                            continue;
                        }
                        acc += one;
                        auto it = std::find_if(votes.begin(), votes.end(), [&](auto& v) { return v.first == sp.object; });
                        if (it == votes.end()) votes.emplace_back(sp.object, 1);
                        else it->second += 1;
                    }
                }
                if (fragments) {
                    // Front to back; each fragment's alpha is its share of the pixel over what
                    // the fragments in front leave (docs/cache.md: weights), so its weight is
                    // exactly its share. One fragment covering every sample has alpha 1.
                    cap_clusters(clusters, size_t(options.max_fragments));
                    std::stable_sort(clusters.begin(), clusters.end(),
                                     [](const Cluster& a, const Cluster& b) { return a.acc.mean_z() < b.acc.mean_z(); });
                    auto& frags = pixel_fragments[pix];
                    double left = spp;
                    for (const Cluster& c : clusters) {
                        Fragment f;
                        mean_values(c.acc, std::min(1.0f, float(c.acc.weight) / float(left)), f.vals);
                        if (c.acc.hits > 1) {
                            // The mean of the samples' positions lies below a convex or bumpy
                            // surface (a chord's midpoint: on a sphere of radius R seen through
                            // a footprint d, about d^2 / 8R below it), which a shadow ray's small
                            // offset along N does not clear: the surface would shadow itself in
                            // specks. So P is the fragment's own surface where the camera ray
                            // through the mean meets it in front of the mean (a point the
                            // camera sees, as a one-sample fragment's is), else the mean (a
                            // concave or flat surface: the mean is on or in front of it).
                            const glm::vec3 mean(c.acc.P / double(c.acc.hits));
                            const glm::vec3 ray = mean - frame.origin;
                            const float depth = glm::dot(ray, -frame.basis[2]);
                            if (depth > frame.znear) {
                                // dir / depth: t is view depth.
                                RTCRayHit rh = intersection_ray(frame.origin, ray / depth, frame.znear, depth);
                                rtcInitIntersectContext(&ctx);
                                rtcIntersect1(rtc.get(), &ctx, &rh);
                                if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID && rh.hit.geomID + 1 == c.object) {
                                    const Mesh& mesh = scene.meshes[rh.hit.geomID];
                                    const uint32_t* tri = &mesh.indices[3 * size_t(rh.hit.primID)];
                                    const float bu = rh.hit.u, bv = rh.hit.v, bw = 1.0f - bu - bv;
                                    const glm::vec3 hit = interpolate(mesh.positions, tri, bw, bu, bv);
                                    f.vals[PX] = hit.x;
                                    f.vals[PY] = hit.y;
                                    f.vals[PZ] = hit.z;
                                }
                            }
                        }
                        f.id = c.object;
                        frags.push_back(f);
                        left -= c.acc.weight;
                    }
                    continue;
                }
                if (acc.hits == 0) continue;  // the blank cache already says "no surface"
                float vals[kValues];
                mean_values(acc, float(acc.weight) / float(spp), vals);
                for (int c = 0; c <= Z; ++c) out[size_t(c)][pix] = vals[c];
                // The id is the object covering most of the pixel (first seen wins ties).
                auto best = std::max_element(votes.begin(), votes.end(),
                                             [](auto& a, auto& b) { return a.second < b.second; });
                cache.ids[pix] = best->first;
            }
        }
        ao_rays += local_ao;
        const uint64_t done = rows_done += uint64_t(rows.size());
        if (options.progress && done < uint64_t(H)) {
            std::unique_lock<std::mutex> lock(progress_mutex, std::try_to_lock);
            if (lock.owns_lock()) options.progress(done, uint64_t(H));
        }
    });
    if (options.progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        options.progress(uint64_t(H), uint64_t(H));
    }
    const double trace_seconds = seconds_since(t_trace);
    uint32_t most_fragments = 0;
    if (fragments) {
        std::vector<uint32_t> counts(pixel_fragments.size());
        for (size_t k = 0; k < counts.size(); ++k) {
            counts[k] = uint32_t(pixel_fragments[k].size());
            most_fragments = std::max(most_fragments, counts[k]);
        }
        Fragments& f = cache.fragments;
        f = Fragments::blank(counts);
        std::vector<float*> plane_of;
        for (int c = 0; c < kValues; ++c) plane_of.push_back(f.planes[size_t(cache_channel_index(names[size_t(c)]))].data());
        for (size_t k = 0; k < counts.size(); ++k)
            for (uint32_t i = 0; i < counts[k]; ++i) {
                const Fragment& src = pixel_fragments[k][i];
                for (int c = 0; c < kValues; ++c) plane_of[size_t(c)][f.first[k] + i] = src.vals[c];
                f.ids[f.first[k] + i] = src.id;
            }
        pixel_fragments.clear();
        cache.header.version = kFragmentCacheVersion;
        cache.quantize();
        cache.flatten();  // what a reader of the file gets
    } else {
        cache.quantize();  // in memory exactly what the file will hold
    }

    if (stats) {
        stats->bvh_seconds = bvh_seconds;
        stats->trace_seconds = trace_seconds;
        stats->total_seconds = seconds_since(t_start);
        stats->primary_rays = uint64_t(W) * uint64_t(H) * uint64_t(spp);
        stats->ao_rays = ao_rays;
        stats->triangles = scene.triangle_count();
        stats->fragments = cache.has_fragments() ? uint64_t(cache.fragments.total()) : 0;
        stats->most_fragments = most_fragments;
    }
    return cache;
}

}  // namespace relit
