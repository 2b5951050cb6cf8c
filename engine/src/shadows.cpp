#include "relit/shadows.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "relit/embree_scene.hpp"
#include "relit/error.hpp"
#include "ray_util.hpp"

namespace relit {

namespace {

// Roberts' R2 sequence (the generalised golden ratio in 2D): low discrepancy at every prefix, so
// progressive passes refine a stratified set instead of restarting it.
constexpr double kPlastic = 1.32471795724474602596;
constexpr double kA1 = 1.0 / kPlastic, kA2 = 1.0 / (kPlastic * kPlastic);

glm::vec2 r2(uint32_t i, glm::vec2 rotation) {
    const double x = 0.5 + kA1 * double(i) + rotation.x, y = 0.5 + kA2 * double(i) + rotation.y;
    return {float(x - std::floor(x)), float(y - std::floor(y))};
}

// Per-pixel Cranley-Patterson rotation from an integer hash: neighbouring pixels use different
// sample positions, so a few samples give noise rather than banding.
glm::vec2 rotation_of(uint32_t pixel) {
    return {float(pixel_hash(pixel) >> 8) / 16777216.0f, float(pixel_hash(pixel ^ 0x9e3779b9U) >> 8) / 16777216.0f};
}

// Concentric map of the unit square to the unit disk (Shirley & Chiu 1997): area-preserving.
glm::vec2 concentric_disk(glm::vec2 u) {
    const float a = 2.0f * u.x - 1.0f, b = 2.0f * u.y - 1.0f;
    if (a == 0.0f && b == 0.0f) return {0.0f, 0.0f};
    float r, phi;
    if (std::abs(a) > std::abs(b)) {
        r = a;
        phi = 0.78539816339f * (b / a);
    } else {
        r = b;
        phi = 1.57079632679f - 0.78539816339f * (a / b);
    }
    return {r * std::cos(phi), r * std::sin(phi)};
}

}  // namespace

struct ShadowTracer::Impl {
    EmbreeDevice device;
    EmbreeScene scene;
    AlphaSet alpha;
    mutable std::atomic<uint64_t> rays{0};
    Impl(const Scene& s) : device(), scene(device, s), alpha(s) {}
};

ShadowTracer::ShadowTracer(const Scene& scene) {
    scene.validate(scene.source);
    impl_ = std::make_unique<Impl>(scene);
}

ShadowTracer::~ShadowTracer() = default;

uint64_t ShadowTracer::rays_traced() const { return impl_->rays.load(); }

void ShadowTracer::accumulate(const ShadowPoints& pts, const ShadowLight& light, uint32_t first_sample, uint32_t count,
                              std::vector<float>& visible) const {
    if (visible.size() != pts.count)
        throw fail(ErrorKind::InvalidArgument, "shadow mask has ", visible.size(), " values for ", pts.count, " points");
    if (!(light.radius >= 0.0f) || !(light.angle >= 0.0f) || !std::isfinite(light.radius) || !std::isfinite(light.angle))
        throw fail(ErrorKind::InvalidArgument, "shadow light radius and angle must be finite and >= 0");
    if (light.kind == ShadowLight::Kind::Rect && !(light.size.x > 0.0f && light.size.y > 0.0f))
        throw fail(ErrorKind::InvalidArgument, "rect shadow light size must be positive");
    const glm::vec3 travel = glm::normalize(light.direction);
    if (light.kind == ShadowLight::Kind::Distant && !std::isfinite(travel.x))
        throw fail(ErrorKind::InvalidArgument, "distant shadow light has no direction");
    const float cos_max = std::cos(light.angle);
    glm::vec3 dt, db;
    basis_around(-travel, dt, db);

    tbb::parallel_for(tbb::blocked_range<size_t>(0, pts.count, 1024), [&](const tbb::blocked_range<size_t>& r) {
        NonCasterContext fc;
        rtcInitIntersectContext(&fc.base);
        // Shadow rays from neighbouring pixels to an area light go many ways: Embree's stream
        // path for incoherent rays (rtcOccluded1M) is ~2x faster than single rays here.
        fc.base.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
        fc.non_casters = &light.non_casters;
        uint64_t local = 0;
        constexpr size_t kStream = 256;
        std::vector<float> through(kStream, 1.0f);
        std::vector<uint64_t> last(kStream, ~uint64_t{0});
        if (!impl_->alpha.of.empty()) {
            fc.alpha = &impl_->alpha.of;
            fc.through = through.data();
            fc.last = last.data();
        }
        if (!light.non_casters.empty() || fc.alpha) fc.base.filter = skip_non_casters;
        std::vector<RTCRay> stream;
        std::vector<size_t> owner;
        stream.reserve(kStream);
        owner.reserve(kStream);
        auto flush = [&] {
            if (stream.empty()) return;
            rtcOccluded1M(impl_->scene.get(), &fc.base, stream.data(), unsigned(stream.size()), sizeof(RTCRay));
            // Embree sets tfar = -inf on occluded rays. What an unoccluded ray carries is 1 (whole
            // numbers in float: exact) unless partly transparent surfaces attenuated it.
            for (size_t k = 0; k < stream.size(); ++k) {
                if (stream[k].tfar >= 0.0f) visible[owner[k]] += through[k];
                through[k] = 1.0f;
                last[k] = ~uint64_t{0};
            }
            local += stream.size();
            stream.clear();
            owner.clear();
        };
        for (size_t i = r.begin(); i < r.end(); ++i) {
            if (!(pts.a[i] > 0.0f)) {
                visible[i] += float(count);  // no surface: never in shadow
                continue;
            }
            const glm::vec3 P(pts.p[0][i], pts.p[1][i], pts.p[2][i]);
            const glm::vec3 N(pts.n[0][i], pts.n[1][i], pts.n[2][i]);
            const float scale = std::max({1.0f, std::abs(P.x), std::abs(P.y), std::abs(P.z)});
            const glm::vec3 org = P + N * (1e-4f * scale);
            const glm::vec2 rot = rotation_of(uint32_t(i));
            for (uint32_t k = 0; k < count; ++k) {
                const glm::vec2 u = r2(first_sample + k, rot);
                glm::vec3 dir;
                float tfar;
                switch (light.kind) {
                    case ShadowLight::Kind::Point: {
                        glm::vec3 target = light.position;
                        if (light.radius > 0.0f) {
                            // A disk of the light's radius facing the point: a sphere light's silhouette.
                            const glm::vec3 w = glm::normalize(light.position - org);
                            glm::vec3 t, b;
                            basis_around(w, t, b);
                            const glm::vec2 d = concentric_disk(u) * light.radius;
                            target += t * d.x + b * d.y;
                        }
                        dir = target - org;
                        tfar = 1.0f - 1e-4f;  // dir spans the whole segment: stop just short of the light
                        break;
                    }
                    case ShadowLight::Kind::Distant: {
                        dir = -travel;
                        if (light.angle > 0.0f) {
                            // Uniform over the cone of directions within `angle` of the sun.
                            const float cz = 1.0f - u.x * (1.0f - cos_max), sz = std::sqrt(std::max(0.0f, 1.0f - cz * cz));
                            const float phi = 6.28318530718f * u.y;
                            dir = dt * (sz * std::cos(phi)) + db * (sz * std::sin(phi)) - travel * cz;
                        }
                        tfar = std::numeric_limits<float>::infinity();
                        break;
                    }
                    case ShadowLight::Kind::Rect:
                    default: {
                        const glm::vec3 target = light.position + light.axis_x * ((u.x - 0.5f) * light.size.x) +
                                                 light.axis_y * ((u.y - 0.5f) * light.size.y);
                        dir = target - org;
                        tfar = 1.0f - 1e-4f;
                        break;
                    }
                }
                stream.push_back(occlusion_ray(org, dir, tfar));
                stream.back().id = unsigned(stream.size() - 1);
                owner.push_back(i);
                if (stream.size() == kStream) flush();
            }
        }
        flush();
        impl_->rays += local;
    });
}

}  // namespace relit
