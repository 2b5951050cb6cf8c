#include "noise.hpp"

#include <algorithm>
#include <cmath>

namespace relit {

namespace {

// The twelve directions from a cube's centre to the midpoints of its edges (no axis is
// favoured), padded to sixteen with four of them repeated so that four hash bits pick one
// without a modulo. The four repeats sum to zero, so the padding adds no directional bias.
constexpr float kGradients[16][3] = {
    {1, 1, 0}, {-1, 1, 0}, {1, -1, 0}, {-1, -1, 0},
    {1, 0, 1}, {-1, 0, 1}, {1, 0, -1}, {-1, 0, -1},
    {0, 1, 1}, {0, -1, 1}, {0, 1, -1}, {0, -1, -1},
    {1, 1, 0}, {-1, 1, 0}, {0, -1, 1}, {0, -1, -1},
};

// Scale of the raw interpolated dot products. Their extremes measure about +-1.0 over 2e7 random
// samples (reached near cell centres where the corner gradients agree); the clamp in perlin()
// guards the documented [-1, 1] against the rare excess.
constexpr float kPerlinScale = 1.0f;

// Per-octave domain offsets for fbm/turbulence: without them every octave has a lattice point
// (a zero) at the origin and the sum shows a visible dip there.
constexpr float kOctaveOffset[12][3] = {
    {0.0f, 0.0f, 0.0f},       {17.31f, -5.77f, 9.13f},  {-3.19f, 31.7f, -21.4f},
    {41.9f, 12.3f, -7.71f},   {-27.5f, -19.2f, 33.1f},  {8.37f, 47.1f, 15.9f},
    {-51.3f, 3.93f, -44.7f},  {22.2f, -36.6f, 57.4f},   {63.1f, 28.8f, -12.5f},
    {-14.6f, -61.2f, 5.55f},  {35.5f, 71.3f, -66.6f},   {-77.7f, -9.91f, 49.2f},
};

// Final avalanche of a 32-bit value (xor-shift / odd-multiply rounds).
inline uint32_t avalanche(uint32_t h) {
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    h ^= h >> 16;
    return h;
}

inline uint32_t hash3(int x, int y, int z, uint32_t seed) {
    // Odd multipliers spread each coordinate over all bits before the avalanche mixes them.
    uint32_t h = static_cast<uint32_t>(x) * 0x9e3779b1u;
    h ^= static_cast<uint32_t>(y) * 0x7f4a7c15u + 0x632be5abu;
    h ^= static_cast<uint32_t>(z) * 0xd1b54a33u + 0x1b873593u;
    h ^= seed * 0x27d4eb2fu;
    return avalanche(h);
}

// floor() as an int without a libm call (|x| < 2^31 assumed; patterns stay far below).
inline int fast_floor(float x) {
    const int i = static_cast<int>(x);
    return x < static_cast<float>(i) ? i - 1 : i;
}

// Quintic fade 6t^5 - 15t^4 + 10t^3 (zero first and second derivatives at 0 and 1).
inline float fade(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }
inline float fade_derivative(float t) { return 30.0f * t * t * (t * (t - 2.0f) + 1.0f); }

// The noise before scaling: the eight corners' linear ramps g . (p - corner), blended with
// quintic-faded trilinear weights. With kWithGradient also the exact gradient.
template <bool kWithGradient>
NoiseGrad gradient_noise(const glm::vec3& p) {
    const int ix = fast_floor(p.x), iy = fast_floor(p.y), iz = fast_floor(p.z);
    const glm::vec3 f(p.x - static_cast<float>(ix), p.y - static_cast<float>(iy), p.z - static_cast<float>(iz));
    const glm::vec3 u(fade(f.x), fade(f.y), fade(f.z));
    glm::vec3 du(0.0f);
    if constexpr (kWithGradient) du = glm::vec3(fade_derivative(f.x), fade_derivative(f.y), fade_derivative(f.z));

    NoiseGrad out;
    for (int c = 0; c < 8; ++c) {
        const int cx = c & 1, cy = (c >> 1) & 1, cz = c >> 2;
        const float* g = kGradients[hash3(ix + cx, iy + cy, iz + cz, 0) >> 28];
        const float n = g[0] * (f.x - cx) + g[1] * (f.y - cy) + g[2] * (f.z - cz);
        const float wx = cx ? u.x : 1.0f - u.x;
        const float wy = cy ? u.y : 1.0f - u.y;
        const float wz = cz ? u.z : 1.0f - u.z;
        const float w = wx * wy * wz;
        out.value += w * n;
        if constexpr (kWithGradient) {
            // d(w n)/dp = w g + n dw/dp, with dw/dp_x = +-fade'(f_x) wy wz (+ for the upper corner).
            const float sx = cx ? du.x : -du.x, sy = cy ? du.y : -du.y, sz = cz ? du.z : -du.z;
            out.grad.x += w * g[0] + n * sx * wy * wz;
            out.grad.y += w * g[1] + n * sy * wx * wz;
            out.grad.z += w * g[2] + n * sz * wx * wy;
        }
    }
    return out;
}

}  // namespace

uint32_t lattice_hash(int x, int y, int z, uint32_t seed) { return hash3(x, y, z, seed); }

float cell_random(int x, int y, int z, uint32_t seed) {
    // 24 high bits -> [0, 1) exactly representable in a float.
    return static_cast<float>(hash3(x, y, z, seed) >> 8) * (1.0f / 16777216.0f);
}

float perlin(const glm::vec3& p) {
    return std::clamp(gradient_noise<false>(p).value * kPerlinScale, -1.0f, 1.0f);
}

NoiseGrad perlin_grad(const glm::vec3& p) {
    NoiseGrad out = gradient_noise<true>(p);
    out.value *= kPerlinScale;
    out.grad *= kPerlinScale;
    if (out.value > 1.0f || out.value < -1.0f) {
        // Outside the clamp the clamped function is flat.
        out.value = std::clamp(out.value, -1.0f, 1.0f);
        out.grad = glm::vec3(0.0f);
    }
    return out;
}

float fbm(const glm::vec3& p, int octaves, float lacunarity, float gain) {
    octaves = std::clamp(octaves, 1, 12);
    float sum = 0.0f, norm = 0.0f, amp = 1.0f, freq = 1.0f;
    for (int i = 0; i < octaves; ++i) {
        const glm::vec3 o(kOctaveOffset[i][0], kOctaveOffset[i][1], kOctaveOffset[i][2]);
        sum += amp * perlin(p * freq + o);
        norm += amp;
        amp *= gain;
        freq *= lacunarity;
    }
    return norm > 0.0f ? std::clamp(sum / norm, -1.0f, 1.0f) : 0.0f;
}

NoiseGrad fbm_grad(const glm::vec3& p, int octaves, float lacunarity, float gain) {
    octaves = std::clamp(octaves, 1, 12);
    NoiseGrad out;
    float norm = 0.0f, amp = 1.0f, freq = 1.0f;
    for (int i = 0; i < octaves; ++i) {
        const glm::vec3 o(kOctaveOffset[i][0], kOctaveOffset[i][1], kOctaveOffset[i][2]);
        const NoiseGrad n = perlin_grad(p * freq + o);
        out.value += amp * n.value;
        out.grad += (amp * freq) * n.grad;
        norm += amp;
        amp *= gain;
        freq *= lacunarity;
    }
    if (norm > 0.0f) {
        out.value /= norm;
        out.grad /= norm;
    }
    return out;
}

float turbulence(const glm::vec3& p, int octaves, float lacunarity, float gain) {
    octaves = std::clamp(octaves, 1, 12);
    float sum = 0.0f, norm = 0.0f, amp = 1.0f, freq = 1.0f;
    for (int i = 0; i < octaves; ++i) {
        const glm::vec3 o(kOctaveOffset[i][0], kOctaveOffset[i][1], kOctaveOffset[i][2]);
        sum += amp * std::fabs(perlin(p * freq + o));
        norm += amp;
        amp *= gain;
        freq *= lacunarity;
    }
    return norm > 0.0f ? std::clamp(sum / norm, 0.0f, 1.0f) : 0.0f;
}

}  // namespace relit
