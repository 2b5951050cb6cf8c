// Shadow maps: Embree depth from the light, percentage-closer filtered lookups with
// receiver-plane depths. The filtering and bias choices are explained in shadow_map.hpp.
#include "relit/shadow_map.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "relit/embree_scene.hpp"
#include "relit/error.hpp"
#include "ray_util.hpp"

namespace relit {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kMaxResolution = 8192;  // a cube map of 8192^2 faces is 1.6 GB of depths
constexpr int kMaxSamples = 1024;
constexpr float kMaxTanHalf = 100.0f;  // 89.4 degrees
// The receiver plane is extrapolated with a slope of at most this (86 degrees from the normal).
constexpr float kMaxPlaneSlope = 16.0f;
// Float rounding between Embree's hit distance and the plane intersection, relative to depth.
constexpr float kRelativeEpsilon = 1e-5f;
constexpr float kGoldenAngle = 2.39996322972865332f;  // pi (3 - sqrt 5), Vogel 1979
constexpr float kTwoPi = 6.28318530717958648f;

bool finite3(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// A per-pixel rotation of the tap pattern (the shadow tracer's pixel hash).
float rotation_of(uint32_t v) { return float(pixel_hash(v) >> 8) * (kTwoPi / 16777216.0f); }

template <typename T>
std::string vec_text(const T& v, int n) {
    std::ostringstream os;
    os << "(";
    for (int i = 0; i < n; ++i) os << (i ? ", " : "") << v[i];
    os << ")";
    return os.str();
}

}  // namespace

void ShadowMapLight::validate() const {
    const char* what = "shadow map";
    if (kind != Kind::Spot && kind != Kind::Distant && kind != Kind::Omni)
        throw fail(ErrorKind::InvalidArgument, what, " kind ", int(kind), " is not spot, distant or omni");
    if (resolution < 1 || resolution > kMaxResolution)
        throw fail(ErrorKind::InvalidArgument, what, " resolution ", resolution, " is outside 1 .. ", kMaxResolution);
    if (!std::isfinite(bias) || !(bias >= 0.0f))
        throw fail(ErrorKind::InvalidArgument, what, " bias ", bias, " must be finite and >= 0 (world units)");
    if (!std::isfinite(blur) || !(blur >= 0.0f && blur <= 0.5f))
        throw fail(ErrorKind::InvalidArgument, what, " blur ", blur, " is outside 0 .. 0.5 (a fraction of the map)");
    if (samples < 1 || samples > kMaxSamples)
        throw fail(ErrorKind::InvalidArgument, what, " samples ", samples, " is outside 1 .. ", kMaxSamples);
    if (kind != Kind::Distant && !finite3(position))
        throw fail(ErrorKind::InvalidArgument, what, " position ", vec_text(position, 3), " is not finite");
    if (kind != Kind::Omni) {
        if (!finite3(direction) || !(glm::length(direction) > 0.0f))
            throw fail(ErrorKind::InvalidArgument, what, " direction ", vec_text(direction, 3), " is zero or not finite");
        if (!finite3(up)) throw fail(ErrorKind::InvalidArgument, what, " up ", vec_text(up, 3), " is not finite");
    }
    if (kind == Kind::Spot) {
        const float ul = glm::length(up);
        if (!(ul > 0.0f) || glm::length(glm::cross(glm::normalize(direction), up / ul)) < 1e-4f)
            throw fail(ErrorKind::InvalidArgument, what, " up ", vec_text(up, 3), " is zero or parallel to direction ",
                       vec_text(direction, 3));
        for (int a = 0; a < 2; ++a)
            if (!std::isfinite(tan_half[a]) || !(tan_half[a] > 0.0f && tan_half[a] <= kMaxTanHalf))
                throw fail(ErrorKind::InvalidArgument, what, " tan_half ", vec_text(tan_half, 2), " must lie in (0, ",
                           kMaxTanHalf, "]");
    }
}

ShadowMapBounds bounds_of(const ShadowPoints& pts) {
    ShadowMapBounds b;
    b.lower = glm::vec3(kInf);
    b.upper = glm::vec3(-kInf);
    for (size_t i = 0; i < pts.count; ++i) {
        if (!(pts.a[i] > 0.0f)) continue;
        const glm::vec3 p(pts.p[0][i], pts.p[1][i], pts.p[2][i]);
        if (!finite3(p)) continue;
        b.lower = glm::min(b.lower, p);
        b.upper = glm::max(b.upper, p);
        b.empty = false;
    }
    if (b.empty) b.lower = b.upper = glm::vec3(0.0f);
    return b;
}

ShadowMap ShadowMap::render(const Scene& scene, const ShadowMapLight& light, const ShadowMapBounds& receivers) {
    light.validate();
    scene.validate(scene.source);
    EmbreeDevice device;
    EmbreeScene rtc(device, scene);
    const AlphaSet alpha(scene);
    return render(rtc, light, receivers, &alpha);
}

ShadowMap ShadowMap::render(const EmbreeScene& scene, const ShadowMapLight& light, const ShadowMapBounds& receivers,
                            const AlphaSet* alpha) {
    light.validate();
    ShadowMap map;
    map.light_ = light;
    const int R = light.resolution;

    switch (light.kind) {
        case ShadowMapLight::Kind::Spot: {
            const glm::vec3 f = glm::normalize(light.direction);
            const glm::vec3 r = glm::normalize(glm::cross(f, light.up));
            map.frames_ = {{f, r, glm::cross(r, f)}};
            break;
        }
        case ShadowMapLight::Kind::Omni: {
            // Faces +x, -x, +y, -y, +z, -z, each a 90-degree frustum (tan_half = 1).
            const glm::vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
            for (int k = 0; k < 6; ++k) {
                const glm::vec3 f = axes[k];
                const glm::vec3 u = k < 2 || k >= 4 ? glm::vec3(0, 1, 0) : glm::vec3(0, 0, 1);
                map.frames_.push_back({f, glm::cross(f, u), u});
            }
            map.light_.tan_half = glm::vec2(1.0f);
            break;
        }
        case ShadowMapLight::Kind::Distant: {
            const glm::vec3 f = glm::normalize(light.direction);
            glm::vec3 up = light.up;
            if (!(glm::length(glm::cross(f, up)) > 1e-4f * glm::length(up)))
                up = std::abs(f.y) < 0.9f ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
            const glm::vec3 r = glm::normalize(glm::cross(f, up));
            const glm::vec3 u = glm::cross(r, f);
            map.frames_ = {{f, r, u}};
            // Lateral extent: the receivers' box seen along f (parallel rays: nothing outside it
            // can shadow a receiver), widened by the filter radius and two texels so the taps
            // of points at the box's edge still land in the map. Depth 0 lies before every
            // caster: the nearest corner of the scene's and the receivers' boxes along f.
            ShadowMapBounds box = receivers;
            if (box.empty) box = {scene.lower(), scene.upper(), false};
            const glm::vec3 centre = 0.5f * (box.lower + box.upper);
            float hx = 0.0f, hy = 0.0f, near = kInf;
            for (int c = 0; c < 8; ++c) {
                const glm::vec3 corner((c & 1) ? box.upper.x : box.lower.x, (c & 2) ? box.upper.y : box.lower.y,
                                       (c & 4) ? box.upper.z : box.lower.z);
                const glm::vec3 sc((c & 1) ? scene.upper().x : scene.lower().x, (c & 2) ? scene.upper().y : scene.lower().y,
                                   (c & 4) ? scene.upper().z : scene.lower().z);
                hx = std::max(hx, std::abs(glm::dot(corner - centre, r)));
                hy = std::max(hy, std::abs(glm::dot(corner - centre, u)));
                near = std::min({near, glm::dot(corner - centre, f), glm::dot(sc - centre, f)});
            }
            const float scale = std::max({1.0f, std::abs(centre.x), std::abs(centre.y), std::abs(centre.z), hx, hy});
            const float widen = (1.0f + 2.0f * light.blur) * (1.0f + 4.0f / float(R));
            map.ortho_half_ = glm::vec2(std::max(hx, 1e-4f * scale), std::max(hy, 1e-4f * scale)) * widen;
            map.ortho_origin_ = centre + f * (near - 1e-3f * scale);
            break;
        }
    }

    const size_t faces = map.frames_.size();
    map.depth_.assign(faces, std::vector<float>(size_t(R) * size_t(R), kInf));
    std::atomic<uint64_t> rays{0};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, faces * size_t(R), 4), [&](const tbb::blocked_range<size_t>& rows) {
        NonCasterContext fc;
        rtcInitIntersectContext(&fc.base);
        fc.non_casters = &light.non_casters;
        if (alpha && !alpha->of.empty()) fc.alpha = &alpha->of;
        if (!light.non_casters.empty() || fc.alpha) fc.base.filter = skip_for_depth;
        uint64_t local = 0;
        for (size_t row = rows.begin(); row < rows.end(); ++row) {
            const int face = int(row / size_t(R)), j = int(row % size_t(R));
            float* out = map.depth_[size_t(face)].data() + size_t(j) * size_t(R);
            for (int i = 0; i < R; ++i) {
                glm::vec3 org, dir;
                map.texel_ray(face, float(i), float(j), org, dir);
                RTCRayHit rh = intersection_ray(org, dir, 0.0f, kInf);
                rtcIntersect1(scene.get(), &fc.base, &rh);
                out[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? kInf : rh.ray.tfar;  // depth along the view axis
                ++local;
            }
        }
        rays += local;
    });
    map.rays_ = rays.load();
    return map;
}

void ShadowMap::texel_ray(int face, float i, float j, glm::vec3& org, glm::vec3& dir) const {
    const Frame& fr = frames_[size_t(face)];
    const float R = float(light_.resolution);
    const float x = (i + 0.5f) * (2.0f / R) - 1.0f, y = (j + 0.5f) * (2.0f / R) - 1.0f;  // -1 .. 1 across the map
    if (light_.kind == ShadowMapLight::Kind::Distant) {
        org = ortho_origin_ + fr.right * (x * ortho_half_.x) + fr.up * (y * ortho_half_.y);
        dir = fr.forward;
    } else {
        org = light_.position;
        dir = fr.forward + fr.right * (x * light_.tan_half.x) + fr.up * (y * light_.tan_half.y);
    }
}

bool ShadowMap::project_on(const glm::vec3& p, int face, float& x, float& y, float& depth) const {
    const Frame& fr = frames_[size_t(face)];
    if (light_.kind == ShadowMapLight::Kind::Distant) {
        const glm::vec3 q = p - ortho_origin_;
        x = glm::dot(q, fr.right) / ortho_half_.x;
        y = glm::dot(q, fr.up) / ortho_half_.y;
        depth = glm::dot(q, fr.forward);
    } else {
        const glm::vec3 q = p - light_.position;
        depth = glm::dot(q, fr.forward);
        if (!(depth > 0.0f)) return false;  // behind a spot light or this cube face
        x = glm::dot(q, fr.right) / (depth * light_.tan_half.x);
        y = glm::dot(q, fr.up) / (depth * light_.tan_half.y);
    }
    return std::isfinite(x) && std::isfinite(y) && std::isfinite(depth);
}

bool ShadowMap::project(const glm::vec3& p, int& face, float& x, float& y, float& depth) const {
    face = 0;
    if (light_.kind == ShadowMapLight::Kind::Omni) {
        const glm::vec3 q = p - light_.position;
        const float ax = std::abs(q.x), ay = std::abs(q.y), az = std::abs(q.z);
        face = ax >= ay && ax >= az ? (q.x >= 0.0f ? 0 : 1) : ay >= az ? (q.y >= 0.0f ? 2 : 3) : (q.z >= 0.0f ? 4 : 5);
    }
    return project_on(p, face, x, y, depth);
}

// The plane through P with normal N seen from one face, in that face's map coordinates (x, y)
// and depths (the ray parameter of texel_ray, see render()). Along the ray through (x, y) the
// plane lies at depth (a0 + ax x + ay y) / (b0 + bx x + by y):
//   perspective, ray L + d D, D = f + x tx r + y ty u:  d = (P - L).N / (f.N + x tx r.N + y ty u.N)
//   orthographic, ray O + x hx r + y hy u + d f:        d = ((P - O).N - x hx r.N - y hy u.N) / f.N
// The lateral distance between that ray and P, in depth units, is at most kx |x - xp| + ky |y - yp|.
struct ShadowMap::Receiver {
    bool known = false, valid = false;
    float a0 = 0, ax = 0, ay = 0, b0 = 0, bx = 0, by = 0;
    float depth = 0, xp = 0, yp = 0, kx = 0, ky = 0;
    float bias = 0;  // ShadowMapLight::bias in depth units
};

bool ShadowMap::receiver(const glm::vec3& P, const glm::vec3& N, int face, Receiver& r) const {
    r.known = true;
    r.valid = project_on(P, face, r.xp, r.yp, r.depth);
    if (!r.valid) return false;
    const Frame& fr = frames_[size_t(face)];
    const float fn = glm::dot(fr.forward, N), rn = glm::dot(fr.right, N), un = glm::dot(fr.up, N);
    if (light_.kind == ShadowMapLight::Kind::Distant) {
        const float hx = ortho_half_.x, hy = ortho_half_.y;
        r.a0 = glm::dot(P - ortho_origin_, N);
        r.ax = -hx * rn;
        r.ay = -hy * un;
        r.b0 = fn;
        r.kx = hx;
        r.ky = hy;
        r.bias = light_.bias;
    } else {
        const float tx = light_.tan_half.x, ty = light_.tan_half.y;
        r.a0 = glm::dot(P - light_.position, N);
        r.b0 = fn;
        r.bx = tx * rn;
        r.by = ty * un;
        // World distances along the ray are depth * |D|; |D| at P converts the bias and the
        // slope limit (it changes little across the filter).
        const float dlen = std::sqrt(1.0f + r.xp * r.xp * tx * tx + r.yp * r.yp * ty * ty);
        r.kx = r.depth * tx / dlen;
        r.ky = r.depth * ty / dlen;
        r.bias = light_.bias / dlen;
    }
    r.kx *= kMaxPlaneSlope;
    r.ky *= kMaxPlaneSlope;
    return true;
}

namespace {

// The comparison of texel_lit for a texel inside the face, given P's receiver on that face.
template <typename Receiver>
inline bool lit_against(const Receiver& r, float stored, float x, float y) {
    float ref = r.depth;
    const float den = r.b0 + r.bx * x + r.by * y;
    if (std::abs(den) > 1e-8f) {
        const float plane = (r.a0 + r.ax * x + r.ay * y) / den;
        const float dev = r.kx * std::abs(x - r.xp) + r.ky * std::abs(y - r.yp);
        if (std::isfinite(plane)) ref = std::clamp(plane, r.depth - dev, r.depth + dev);
    }
    return stored >= ref - r.bias - kRelativeEpsilon * std::abs(ref);  // +inf (no hit) is always lit
}

}  // namespace

bool ShadowMap::texel_lit(const glm::vec3& P, const glm::vec3& N, Receiver* per_face, int face, int i, int j) const {
    const int R = light_.resolution;
    if (i < 0 || j < 0 || i >= R || j >= R) {
        if (light_.kind != ShadowMapLight::Kind::Omni) return true;  // off the map: nothing known to occlude
        // A cube face's neighbour texel lies on another face: follow its direction there and
        // take that face's nearest texel.
        glm::vec3 org, dir;
        texel_ray(face, float(i), float(j), org, dir);
        float x, y, d;
        if (!project(light_.position + dir, face, x, y, d)) return true;
        i = std::clamp(int(std::floor((x + 1.0f) * (0.5f * float(R)))), 0, R - 1);
        j = std::clamp(int(std::floor((y + 1.0f) * (0.5f * float(R)))), 0, R - 1);
    }
    const float stored = depth_[size_t(face)][size_t(j) * size_t(R) + size_t(i)];
    if (stored == kInf) return true;
    Receiver& r = per_face[face];
    if (!r.known) receiver(P, N, face, r);
    if (!r.valid) return true;
    const float x = (float(i) + 0.5f) * (2.0f / float(R)) - 1.0f, y = (float(j) + 0.5f) * (2.0f / float(R)) - 1.0f;
    return lit_against(r, stored, x, y);
}

float ShadowMap::tap(const glm::vec3& P, const glm::vec3& N, Receiver* per_face, int face, float s, float t) const {
    // Bilinear PCF of the four texels around (s, t): the comparisons are weighted, not the depths.
    const float fs = std::floor(s), ft = std::floor(t);
    const int i = int(fs), j = int(ft);
    const float wx = s - fs, wy = t - ft;
    const int R = light_.resolution;
    bool l00, l10, l01, l11;
    const Receiver& r = per_face[face];
    if (i >= 0 && j >= 0 && i + 1 < R && j + 1 < R && r.valid) {
        // The common case, inline: all four texels on this face.
        const float* row0 = depth_[size_t(face)].data() + size_t(j) * size_t(R) + size_t(i);
        const float* row1 = row0 + R;
        const float step = 2.0f / float(R);
        const float x0 = (float(i) + 0.5f) * step - 1.0f, y0 = (float(j) + 0.5f) * step - 1.0f;
        const float x1 = x0 + step, y1 = y0 + step;
        l00 = lit_against(r, row0[0], x0, y0);
        l10 = lit_against(r, row0[1], x1, y0);
        l01 = lit_against(r, row1[0], x0, y1);
        l11 = lit_against(r, row1[1], x1, y1);
    } else {
        l00 = texel_lit(P, N, per_face, face, i, j);
        l10 = texel_lit(P, N, per_face, face, i + 1, j);
        l01 = texel_lit(P, N, per_face, face, i, j + 1);
        l11 = texel_lit(P, N, per_face, face, i + 1, j + 1);
    }
    if (l00 && l10 && l01 && l11) return 1.0f;  // exact 1 and 0, not 1 - rounding
    if (!(l00 || l10 || l01 || l11)) return 0.0f;
    const float v = (1.0f - wy) * ((1.0f - wx) * float(l00) + wx * float(l10)) + wy * ((1.0f - wx) * float(l01) + wx * float(l11));
    return std::clamp(v, 0.0f, 1.0f);
}

void ShadowMap::set_filter(float blur, int samples) {
    ShadowMapLight l = light_;
    l.blur = blur;
    l.samples = samples;
    l.validate();
    light_.blur = blur;
    light_.samples = samples;
}

void ShadowMap::lookup(const ShadowPoints& pts, std::vector<float>& mask) const {
    if (mask.size() != pts.count)
        throw fail(ErrorKind::InvalidArgument, "shadow map mask has ", mask.size(), " values for ", pts.count, " points");
    const bool blurred = light_.blur > 0.0f;
    const int taps = blurred ? light_.samples : 1;
    const float R = float(light_.resolution);
    const float radius = light_.blur * R;  // texels
    // The Vogel spiral: tap k at radius sqrt((k + 1/2) / n), angle k * golden angle. Equal-area
    // rings, so each tap stands for the same share of the disk (a box filter over it).
    std::vector<glm::vec2> disk(size_t(taps), glm::vec2(0.0f));
    if (blurred)
        for (int k = 0; k < taps; ++k) {
            const float r = radius * std::sqrt((float(k) + 0.5f) / float(taps)), a = float(k) * kGoldenAngle;
            disk[size_t(k)] = glm::vec2(r * std::cos(a), r * std::sin(a));
        }

    tbb::parallel_for(tbb::blocked_range<size_t>(0, pts.count, 256), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t i = range.begin(); i < range.end(); ++i) {
            mask[i] = 1.0f;
            if (!(pts.a[i] > 0.0f)) continue;  // no surface: never in shadow
            const glm::vec3 P(pts.p[0][i], pts.p[1][i], pts.p[2][i]);
            glm::vec3 N(pts.n[0][i], pts.n[1][i], pts.n[2][i]);
            const float nl = glm::length(N);
            N = nl > 0.0f && std::isfinite(nl) ? N / nl : glm::vec3(0.0f);  // zero: compare with P's own depth
            if (!finite3(P)) continue;
            int face;
            float x, y, depth;
            if (!project(P, face, x, y, depth)) continue;
            Receiver per_face[6];
            receiver(P, N, face, per_face[face]);  // the others only if taps cross a cube seam
            const float s = (x + 1.0f) * (0.5f * R) - 0.5f, t = (y + 1.0f) * (0.5f * R) - 0.5f;
            // Beyond a spot's or a distant map's edge by more than the filter reaches: lit.
            const float reach = radius + 2.0f;
            if (light_.kind != ShadowMapLight::Kind::Omni && (s < -reach || t < -reach || s > R + reach || t > R + reach))
                continue;
            if (!blurred) {
                mask[i] = tap(P, N, per_face, face, s, t);
                continue;
            }
            const float rot = rotation_of(uint32_t(i));
            const float c = std::cos(rot), sn = std::sin(rot);
            float sum = 0.0f;
            for (int k = 0; k < taps; ++k) {
                const glm::vec2 d = disk[size_t(k)];
                sum += tap(P, N, per_face, face, s + c * d.x - sn * d.y, t + sn * d.x + c * d.y);
            }
            mask[i] = sum == float(taps) ? 1.0f : std::clamp(sum / float(taps), 0.0f, 1.0f);
        }
    });
}

}  // namespace relit
