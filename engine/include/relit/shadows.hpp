// Ray-traced shadow masks (docs/architecture.md, "Shadows"): per covered cache pixel, the fraction of a
// light's samples visible from the cached position, by Embree occlusion rays on all cores.
// Masks accumulate progressively: each call adds `count` more samples of a low-discrepancy
// sequence, so a first pass is cheap and later passes refine towards the converged shadow.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "relit/scene.hpp"

namespace relit {

struct ShadowLight {
    enum class Kind {
        Point,    // a position; soft with radius > 0 (a disk facing the shaded point: a sphere light)
        Distant,  // a direction; soft with angle > 0 (the sun's angular radius, radians)
        Rect,     // a rectangle centred at position spanning size along axis_x / axis_y
    };
    Kind kind = Kind::Point;
    // Where shadow rays go: the light's position, or a moved "cheated" shadow origin.
    glm::vec3 position{0.0f};
    glm::vec3 direction{0.0f, -1.0f, 0.0f};  // distant: the direction light travels
    float radius = 0.0f;                      // point: world units
    float angle = 0.0f;                       // distant: angular radius, radians
    glm::vec3 axis_x{1.0f, 0.0f, 0.0f}, axis_y{0.0f, 0.0f, 1.0f};  // rect: unit axes
    glm::vec2 size{1.0f};                                           // rect: world units
    // Object ids (1-based, as in the cache) that cast no shadow for this light.
    std::vector<uint32_t> non_casters;
};

// The shaded points: planar world-space P and N and coverage A, `count` pixels each
// (the cache's P.X.. planes). Pixels with A = 0 get mask 1.
struct ShadowPoints {
    const float* p[3];
    const float* n[3];
    const float* a;
    size_t count;
};

class ShadowTracer {
public:
    explicit ShadowTracer(const Scene& scene);
    ~ShadowTracer();
    ShadowTracer(const ShadowTracer&) = delete;
    ShadowTracer& operator=(const ShadowTracer&) = delete;

    // Adds samples first_sample .. first_sample + count - 1 of `light` for every point to
    // `visible` (one sum of visible samples per point, in [0, samples so far]). The mask is
    // visible / total samples. Hard lights (radius/angle 0, Point/Distant) need one sample.
    // Rays start at P + N * 1e-4 * max(1, |P|inf) (offset along the camera-facing normal, so a
    // surface does not shadow itself) and stop just short of the light.
    void accumulate(const ShadowPoints& points, const ShadowLight& light, uint32_t first_sample, uint32_t count,
                    std::vector<float>& visible) const;

    uint64_t rays_traced() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace relit
