// Procedural noise for pattern generation: 3D gradient (Perlin-style) noise, its analytic
// gradient, fractal sums (fbm, turbulence) and lattice hashes.
//
// Everything here is a pure function of its arguments: no tables to initialise, no state, so it is
// deterministic (the same input gives the same bits on every call and every thread) and safe to
// call from any number of threads. The lattice gradients come from an integer hash of the cell
// corner, so the noise does not repeat with a short period.
#pragma once

#include <cstdint>

#include <glm/glm.hpp>

namespace relit {

// A noise value together with its gradient (d value / d p).
struct NoiseGrad {
    float value = 0.0f;
    glm::vec3 grad{0.0f};
};

// A 32-bit hash of an integer lattice point (and a seed). Well mixed: neighbouring points give
// unrelated hashes.
uint32_t lattice_hash(int x, int y, int z, uint32_t seed = 0);

// lattice_hash mapped to [0, 1): one random number per integer cell (tiles, planks, cells).
float cell_random(int x, int y, int z, uint32_t seed = 0);

// Gradient noise in [-1, 1]. Zero at every integer lattice point, C2 continuous (quintic fade),
// mean 0, standard deviation about 0.27 over space. Feature size about 1 unit: scale p for others.
float perlin(const glm::vec3& p);

// perlin() and its exact gradient (for normals of displaced surfaces, bump patterns).
NoiseGrad perlin_grad(const glm::vec3& p);

// Fractal Brownian motion: sum over octaves i of gain^i * perlin(lacunarity^i * p + o_i), divided
// by the sum of the weights, so the result is in [-1, 1] (typical magnitude much smaller: the
// standard deviation is about 0.16 with the defaults). o_i are fixed per-octave offsets that break
// the alignment of the octaves' lattices at the origin. octaves is clamped to [1, 12].
float fbm(const glm::vec3& p, int octaves = 5, float lacunarity = 2.0f, float gain = 0.5f);

// fbm() and its exact gradient.
NoiseGrad fbm_grad(const glm::vec3& p, int octaves = 5, float lacunarity = 2.0f, float gain = 0.5f);

// Turbulence: like fbm but summing |perlin|, in [0, 1]. Billowy, creased patterns (marble veins,
// clouds, rust blooms).
float turbulence(const glm::vec3& p, int octaves = 5, float lacunarity = 2.0f, float gain = 0.5f);

}  // namespace relit
