//! Shared by the integration tests: the device and test images.
#![allow(dead_code)] // each test binary uses a different part

use relit_compute::{Context, DeviceSelector};

/// The device the tests run on: lavapipe when the caller pins it (VK_DRIVER_FILES, as ctest
/// does), or what RELIT_DEVICE names. No test in these binaries changes the environment.
pub fn context() -> Context {
    Context::new(DeviceSelector::from_env()).expect("a Vulkan 1.2 device (is mesa-vulkan-drivers installed?)")
}

/// xorshift64* (Vigna 2016): deterministic test data without a crate.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        let unit = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * unit
    }
}

/// An HDR test image as four planes: a horizontal ramp over [-0.25, 1.25] in R, a vertical one
/// in G, random values over [-0.5, 4) in B and A, and every 17th pixel of each plane replaced by a
/// special value (NaN, +inf, -inf, -0, a denormal, or exactly 0.5/255).
pub fn test_image(width: u32, height: u32, seed: u64) -> [Vec<f32>; 4] {
    let mut rng = Rng::new(seed);
    let n = (width * height) as usize;
    let mut planes: [Vec<f32>; 4] = Default::default();
    for y in 0..height {
        for x in 0..width {
            let u = if width > 1 { x as f32 / (width - 1) as f32 } else { 0.0 };
            let v = if height > 1 { y as f32 / (height - 1) as f32 } else { 0.0 };
            planes[0].push(-0.25 + 1.5 * u);
            planes[1].push(-0.25 + 1.5 * v);
            planes[2].push(rng.range(-0.5, 4.0));
            planes[3].push(rng.range(-0.5, 1.5));
        }
    }
    let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 1e-40, 0.5 / 255.0];
    for (p, plane) in planes.iter_mut().enumerate() {
        for i in (p * 5..n).step_by(17) {
            plane[i] = specials[(i / 17 + p) % specials.len()];
        }
    }
    planes
}

/// `c` as a fragment cache: every fourth pixel (x % 4 == 1) of a covered pixel gets a second
/// surface behind it, and x % 7 == 3 two more, each a different object (id + 100, + 200) with
/// its own position, normal, colours and roughness; the front slot keeps 0.6 (or 0.5) of the
/// pixel's weight and the others share the rest, so weights still sum to the pixel's coverage.
pub fn with_fragments(c: &relit_compute::light::CacheData) -> relit_compute::light::CacheData {
    let mut f = c.clone();
    let pixels = c.pixels();
    f.next = vec![0; pixels];
    let mut rng = Rng::new(7);
    for i in 0..pixels {
        let x = i % c.width as usize;
        let extra = if x % 7 == 3 { 2 } else { usize::from(x % 4 == 1) };
        if extra == 0 || c.a[i] == 0.0 {
            continue;
        }
        let coverage = c.a[i];
        let front = if extra == 1 { 0.6 } else { 0.5 };
        f.a[i] = coverage * front;
        let mut previous = i;
        for k in 0..extra {
            let s = f.ids.len();
            let push3 = |planes: &mut [Vec<f32>; 3], v: [f32; 3]| planes.iter_mut().zip(v).for_each(|(p, v)| p.push(v));
            let depth = 0.3 * (k + 1) as f32;
            push3(&mut f.p, [c.p[0][i] + 0.05, c.p[1][i] - 0.02 * k as f32, c.p[2][i] - depth]);
            let (nx, ny) = (rng.range(-0.4, 0.4), rng.range(-0.4, 0.4));
            let len = (nx * nx + ny * ny + 1.0f32).sqrt();
            push3(&mut f.n, [nx / len, ny / len, 1.0 / len]);
            push3(&mut f.kd, [rng.range(0.1, 0.9), rng.range(0.1, 0.9), rng.range(0.1, 0.9)]);
            push3(&mut f.ks, [0.04, 0.05, 0.06]);
            push3(&mut f.kr, [0.02, 0.02, 0.02]);
            push3(&mut f.ke, [0.0, if k == 0 { 0.1 } else { 0.0 }, 0.0]);
            f.rough.push(rng.range(0.2, 0.8));
            f.ao.push(rng.range(0.5, 1.0));
            f.a.push(coverage * (1.0 - front) / extra as f32);
            f.z.push(c.z[i] + depth);
            f.ids.push(c.ids[i] + 100 * (k as u32 + 1));
            f.next.push(0);
            f.next[previous] = s as u32;
            previous = s;
        }
    }
    f.check().expect("a well-formed fragment cache");
    f
}

/// Whether two float slices hold the same bits, value for value (the same length too).
pub fn bits_equal(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}
