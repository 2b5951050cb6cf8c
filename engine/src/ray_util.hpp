// Small helpers shared by the baker's ambient-occlusion rays and the shadow tracer.
#pragma once

#include <cmath>

#include <embree3/rtcore.h>
#include <glm/glm.hpp>

namespace relit {

// Orthonormal basis (t, b) around a unit normal n (Duff et al. 2017, "Building an Orthonormal
// Basis, Revisited"): branch-free and continuous except at n.z = -1's sign flip.
inline void basis_around(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float c = n.x * n.y * a;
    t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x);
    b = glm::vec3(c, sign + n.y * n.y * a, -n.y);
}

// An occlusion ray from org along dir (not necessarily unit) up to ray parameter tfar.
// After rtcOccluded*, tfar < 0 (Embree sets -inf) means something was hit.
inline RTCRay occlusion_ray(const glm::vec3& org, const glm::vec3& dir, float tfar) {
    RTCRay ray{};
    ray.org_x = org.x;
    ray.org_y = org.y;
    ray.org_z = org.z;
    ray.dir_x = dir.x;
    ray.dir_y = dir.y;
    ray.dir_z = dir.z;
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.mask = ~0u;
    return ray;
}

}  // namespace relit
