// noise2: 2D gradient noise in [-1, 1] for the uberlight's noise component (docs/lights.md).
//
// Gradient ("Perlin") noise on the integer lattice with Perlin's quintic fade (Perlin 2002,
// "Improving Noise"); lattice gradients are chosen by an integer hash (Wellons' "lowbias32"
// finaliser), so no texture and no permutation table is needed. compute/src/light/noise.rs is a
// bit-for-bit port; keep the two in step (the test `noise_is_bit_identical_on_gpu_and_cpu`
// compares them).
//
// Why the results are bit-identical on every IEEE-754 device:
// - every float operation is `precise` (SPIR-V NoContraction): no FMA fusion, no reassociation,
//   so each step is one correctly rounded add, sub, mul or floor, as in Rust;
// - integer hashing is mod-2^32 arithmetic, the same in GLSL and with Rust's wrapping ops;
// - the input is clamped to [-2^20, 2^20] (so int(floor(x)) is exact) and rounded down to a
//   multiple of 2^-16: fractional parts are then exact multiples of 2^-16 and no intermediate
//   can become denormal (lavapipe, like many GPUs, flushes denormals; Rust does not). The
//   quantisation is far below a lattice cell (2^-16 of it) and invisible.
// - gradients have components in {-1, 0, 1}, so gradient dot products are exact.
//
// Range: with these gradients |n| <= 1 (reached at a cell centre with all four diagonal
// gradients pointing inwards); the result is clamped to [-1, 1] anyway.

#ifndef RELIT_NOISE_GLSL
#define RELIT_NOISE_GLSL

const float NOISE_LIMIT = 1048576.0;  // 2^20
const float NOISE_QUANTUM = 65536.0;  // 2^16

uint noise_hash(int ix, int iy) {
    // Combine the two lattice coordinates, then Wellons' lowbias32 finaliser (2018).
    uint h = uint(ix) * 0x8da6b343u + uint(iy) * 0xd8163841u + 0x9e3779b9u;
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    return h;
}

// Dot product of the hashed lattice gradient with the offset (fx, fy); exact.
float noise_grad(uint h, float fx, float fy) {
    uint k = h & 7u;
    // (1,1) (-1,1) (1,-1) (-1,-1) (1,0) (-1,0) (0,1) (0,-1)
    precise float gx = (k < 4u) ? (((k & 1u) == 0u) ? 1.0 : -1.0)
                                : ((k < 6u) ? ((k == 4u) ? 1.0 : -1.0) : 0.0);
    precise float gy = (k < 4u) ? (((k & 2u) == 0u) ? 1.0 : -1.0)
                                : ((k < 6u) ? 0.0 : ((k == 6u) ? 1.0 : -1.0));
    precise float d = gx * fx + gy * fy;
    return d;
}

// Perlin's quintic fade 6t^5 - 15t^4 + 10t^3, evaluated as t^3 (t (6t - 15) + 10).
float noise_fade(float t) {
    precise float a = t * 6.0 - 15.0;
    precise float b = t * a + 10.0;
    precise float f = t * t * t * b;
    return f;
}

float noise2(vec2 v) {
    precise float cx = clamp(v.x, -NOISE_LIMIT, NOISE_LIMIT);
    precise float cy = clamp(v.y, -NOISE_LIMIT, NOISE_LIMIT);
    precise float qx = floor(cx * NOISE_QUANTUM) / NOISE_QUANTUM;
    precise float qy = floor(cy * NOISE_QUANTUM) / NOISE_QUANTUM;
    precise float x0 = floor(qx);
    precise float y0 = floor(qy);
    precise float fx = qx - x0;
    precise float fy = qy - y0;
    int ix = int(x0);
    int iy = int(y0);
    precise float fx1 = fx - 1.0;
    precise float fy1 = fy - 1.0;
    precise float n00 = noise_grad(noise_hash(ix, iy), fx, fy);
    precise float n10 = noise_grad(noise_hash(ix + 1, iy), fx1, fy);
    precise float n01 = noise_grad(noise_hash(ix, iy + 1), fx, fy1);
    precise float n11 = noise_grad(noise_hash(ix + 1, iy + 1), fx1, fy1);
    precise float u = noise_fade(fx);
    precise float w = noise_fade(fy);
    precise float nx0 = n00 + u * (n10 - n00);
    precise float nx1 = n01 + u * (n11 - n01);
    precise float n = nx0 + w * (nx1 - nx0);
    return clamp(n, -1.0, 1.0);
}

#endif
