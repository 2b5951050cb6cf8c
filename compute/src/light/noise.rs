//! `noise2`: the 2D gradient noise of the uberlight's noise component, a bit-for-bit port of
//! `compute/kernels/noise.glsl` (read that file for why the two agree exactly: `precise`
//! arithmetic, mod-2^32 hashing, a clamped and quantised input, gradients in {-1, 0, 1}).
//!
//! Gradient noise after Perlin 2002 ("Improving Noise": quintic fade), lattice gradients picked by
//! an integer hash (Wellons' lowbias32 finaliser) instead of a permutation table.

/// Inputs are clamped to [-2^20, 2^20], so `floor` converts to `i32` exactly.
const NOISE_LIMIT: f32 = 1_048_576.0;
/// Inputs are rounded down to a multiple of 1/2^16 of a lattice cell (no denormal can arise).
const NOISE_QUANTUM: f32 = 65_536.0;

fn hash(ix: i32, iy: i32) -> u32 {
    let mut h = (ix as u32).wrapping_mul(0x8da6_b343).wrapping_add((iy as u32).wrapping_mul(0xd816_3841)).wrapping_add(0x9e37_79b9);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h
}

/// The hashed lattice gradient dotted with (fx, fy); exact (components are -1, 0 or 1).
fn grad(h: u32, fx: f32, fy: f32) -> f32 {
    // (1,1) (-1,1) (1,-1) (-1,-1) (1,0) (-1,0) (0,1) (0,-1)
    const G: [[f32; 2]; 8] = [[1.0, 1.0], [-1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]];
    let [gx, gy] = G[(h & 7) as usize];
    gx * fx + gy * fy
}

/// Perlin's quintic fade 6t^5 - 15t^4 + 10t^3 as t^3 (t (6t - 15) + 10).
fn fade(t: f32) -> f32 {
    let a = t * 6.0 - 15.0;
    let b = t * a + 10.0;
    t * t * t * b
}

/// 2D gradient noise in [-1, 1]; 0 at every lattice point, continuous with continuous first and
/// second derivatives.
pub fn noise2(x: f32, y: f32) -> f32 {
    let cx = x.clamp(-NOISE_LIMIT, NOISE_LIMIT);
    let cy = y.clamp(-NOISE_LIMIT, NOISE_LIMIT);
    let qx = (cx * NOISE_QUANTUM).floor() / NOISE_QUANTUM;
    let qy = (cy * NOISE_QUANTUM).floor() / NOISE_QUANTUM;
    let x0 = qx.floor();
    let y0 = qy.floor();
    let fx = qx - x0;
    let fy = qy - y0;
    let (ix, iy) = (x0 as i32, y0 as i32);
    let fx1 = fx - 1.0;
    let fy1 = fy - 1.0;
    let n00 = grad(hash(ix, iy), fx, fy);
    let n10 = grad(hash(ix.wrapping_add(1), iy), fx1, fy);
    let n01 = grad(hash(ix, iy.wrapping_add(1)), fx, fy1);
    let n11 = grad(hash(ix.wrapping_add(1), iy.wrapping_add(1)), fx1, fy1);
    let u = fade(fx);
    let w = fade(fy);
    let nx0 = n00 + u * (n10 - n00);
    let nx1 = n01 + u * (n11 - n01);
    let n = nx0 + w * (nx1 - nx0);
    n.clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_on_the_lattice_and_bounded() {
        for (x, y) in [(0.0, 0.0), (3.0, -7.0), (-1.0, 12.0), (1e6, -1e6)] {
            assert_eq!(noise2(x, y), 0.0, "lattice point ({x}, {y})");
        }
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for i in 0..20_000 {
            let x = (i % 200) as f32 * 0.0731 - 5.0;
            let y = (i / 200) as f32 * 0.0917 - 3.0;
            let n = noise2(x, y);
            assert!((-1.0..=1.0).contains(&n), "noise2({x}, {y}) = {n}");
            lo = lo.min(n);
            hi = hi.max(n);
        }
        // Gradient noise spans a good part of its range over a few dozen cells.
        assert!(lo < -0.4 && hi > 0.4, "range seen [{lo}, {hi}]");
    }

    #[test]
    fn continuous_across_cell_borders() {
        // The quintic fade makes noise C2: values just either side of a border agree closely.
        for k in 0..50 {
            let y = k as f32 * 0.173 + 0.01;
            let border = (k % 7) as f32 - 3.0;
            let a = noise2(border - 1.0 / 65_536.0, y);
            let b = noise2(border, y);
            assert!((a - b).abs() < 1e-3, "jump at x = {border}: {a} vs {b}");
        }
    }

    #[test]
    fn hash_is_not_trivially_periodic() {
        // Different cells get different gradients (the lattice is not visibly repetitive).
        let distinct: std::collections::BTreeSet<u32> = (0..64).map(|i| hash(i % 8, i / 8) & 7).collect();
        assert_eq!(distinct.len(), 8);
    }
}
