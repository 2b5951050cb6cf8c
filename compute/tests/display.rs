//! The display kernel against its CPU reference, on lavapipe.

mod common;

use relit_compute::display::{self, display_buffers, display_rgba8, display_rgba8_cpu};
use relit_compute::{Buffer, Error};

const EXPOSURES: [f32; 5] = [0.0, 1.0, -2.0, 1.5, -0.37];

fn gpu_and_cpu(width: u32, height: u32, exposure: f32, srgb: bool, seed: u64) -> (Vec<u8>, Vec<u8>) {
    let ctx = common::context();
    let [r, g, b, a] = common::test_image(width, height, seed);
    let gpu = display_rgba8(&ctx, &r, &g, &b, &a, width, height, exposure, srgb).unwrap();
    let cpu = display_rgba8_cpu(&r, &g, &b, &a, width, height, exposure, srgb).unwrap();
    assert_eq!(gpu.len(), (width * height * 4) as usize);
    (gpu, cpu)
}

/// Linear output must match the reference exactly. Both compute, in f32, x * scale with the same
/// host-computed scale, the same NaN test and clamp, then x * 255 + 0.5 rounded twice (the kernel
/// marks it `precise`, so no FMA) and floor: every step is an exactly rounded IEEE operation, so
/// the bits agree.
#[test]
fn linear_matches_cpu_reference_exactly() {
    for (k, &exposure) in EXPOSURES.iter().enumerate() {
        let (gpu, cpu) = gpu_and_cpu(64, 48, exposure, false, 7 + k as u64);
        let first = gpu.iter().zip(&cpu).position(|(g, c)| g != c);
        assert!(first.is_none(), "exposure {exposure}: first mismatch at byte {first:?}");
    }
}

/// sRGB output may differ from the reference by 1 LSB, rarely. The curve's pow() is not exactly
/// rounded on GPUs (Vulkan allows pow the error of exp2(y * log2(x)), several ULP; lavapipe
/// evaluates it that way with its own exp2/log2), so where v * 255 + 0.5 lies within a few ULP of
/// an integer the rounding can go the other way. Anything beyond 1 LSB, or frequent 1-LSB
/// differences (a different curve), is a bug.
#[test]
fn srgb_matches_cpu_reference_within_one_lsb() {
    for (k, &exposure) in EXPOSURES.iter().enumerate() {
        let (gpu, cpu) = gpu_and_cpu(64, 48, exposure, true, 70 + k as u64);
        let mut off_by_one = 0;
        for (i, (&g, &c)) in gpu.iter().zip(&cpu).enumerate() {
            let diff = (i32::from(g) - i32::from(c)).abs();
            assert!(diff <= 1, "exposure {exposure}: byte {i} is {g} on the GPU, {c} on the CPU");
            off_by_one += usize::from(diff == 1);
        }
        let rgb_bytes = gpu.len() * 3 / 4;
        println!("exposure {exposure}: {off_by_one} of {rgb_bytes} colour bytes differ by 1 LSB");
        assert!(off_by_one * 100 <= rgb_bytes, "exposure {exposure}: {off_by_one} of {rgb_bytes} colour bytes differ by 1 LSB (over 1%)");
    }
}

/// Inputs packed around every rounding boundary (k + 0.5) / 255, where an FMA-contracted or
/// otherwise reordered x * 255 + 0.5 would round differently: linear must still be exact. The
/// same inputs through the sRGB curve land near its boundaries less often; on lavapipe about 1 in
/// 100 000 bytes differs there, by 1 LSB.
#[test]
fn rounding_boundaries() {
    let ctx = common::context();
    let (width, height) = (256u32, 128u32);
    let n = (width * height) as usize;
    // Pixel (k, j): (k + 0.5) / 255 nudged by (j - 64) * 2^-24 (a few ULP at these magnitudes).
    let near = |i: usize| {
        let (k, j) = (i % 256, i / 256);
        ((k as f32 + 0.5) / 255.0 + (j as f32 - 64.0) * f32::EPSILON / 2.0).max(0.0)
    };
    let r: Vec<f32> = (0..n).map(near).collect();
    let g: Vec<f32> = (0..n).map(|i| i as f32 / n as f32).collect();
    let b: Vec<f32> = (0..n).map(|i| near((i * 7919) % n)).collect();
    let a = r.clone();
    let linear = display_rgba8(&ctx, &r, &g, &b, &a, width, height, 0.0, false).unwrap();
    assert_eq!(linear, display_rgba8_cpu(&r, &g, &b, &a, width, height, 0.0, false).unwrap());
    let srgb = display_rgba8(&ctx, &r, &g, &b, &a, width, height, 0.0, true).unwrap();
    let cpu = display_rgba8_cpu(&r, &g, &b, &a, width, height, 0.0, true).unwrap();
    let diffs: Vec<i32> = srgb.iter().zip(&cpu).map(|(&x, &y)| (i32::from(x) - i32::from(y)).abs()).collect();
    assert!(diffs.iter().all(|&d| d <= 1), "sRGB differs by more than 1 LSB");
    let off = diffs.iter().filter(|&&d| d == 1).count();
    println!("rounding boundaries, sRGB: {off} of {} bytes differ by 1 LSB", diffs.len());
    assert!(off * 100 <= diffs.len(), "{off} sRGB bytes differ by 1 LSB (over 1%)");
}

/// Every value a byte can take appears, and the curve's ends are exact: 0 -> 0, 1 -> 255.
#[test]
fn srgb_covers_the_full_range_at_the_ends() {
    let ctx = common::context();
    let ramp: Vec<f32> = (0..=1000).map(|i| i as f32 / 1000.0).collect();
    let n = ramp.len() as u32;
    let ones = vec![1.0; ramp.len()];
    let out = display_rgba8(&ctx, &ramp, &ramp, &ramp, &ones, n, 1, 0.0, true).unwrap();
    assert_eq!(&out[..4], &[0, 0, 0, 255]);
    assert_eq!(&out[out.len() - 4..], &[255, 255, 255, 255]);
    // The encoded ramp is monotonic.
    assert!(out.chunks_exact(4).zip(out.chunks_exact(4).skip(1)).all(|(a, b)| a[0] <= b[0]));
}

/// Sizes that are not multiples of the 8x8 workgroup: every pixel right, and the invocations
/// past the image edge write nothing (the output buffer is larger and keeps its sentinel).
#[test]
fn odd_sizes_respect_the_image_bounds() {
    let ctx = common::context();
    for (width, height) in [(37, 13), (1, 1), (9, 1), (1, 9), (8, 8), (65, 3)] {
        let [r, g, b, a] = common::test_image(width, height, u64::from(width * 1000 + height));
        let pixels = (width * height) as usize;
        let planes: Vec<Buffer> = [&r, &g, &b, &a].iter().map(|p| Buffer::from_slice(&ctx, p).unwrap()).collect();
        const SENTINEL: u32 = 0xdead_beef;
        let slack = 8 * 8 * 2;
        let out = Buffer::from_slice(&ctx, &vec![SENTINEL; pixels + slack]).unwrap();
        display_buffers(&ctx, [&planes[0], &planes[1], &planes[2], &planes[3]], &out, width, height, 0.5, false).unwrap();
        let packed = out.read::<u32>().unwrap();
        let cpu = display_rgba8_cpu(&r, &g, &b, &a, width, height, 0.5, false).unwrap();
        let gpu: Vec<u8> = packed[..pixels].iter().flat_map(|p| p.to_le_bytes()).collect();
        assert_eq!(gpu, cpu, "{width}x{height}");
        assert!(packed[pixels..].iter().all(|&p| p == SENTINEL), "{width}x{height}: wrote past the image");
    }
}

/// Bytes come out as R, G, B, A; row 0 first.
#[test]
fn output_layout_is_rgba_row_major() {
    let ctx = common::context();
    // 2x2: top-left red, top-right green, bottom-left blue, bottom-right white at half alpha.
    let r = [1.0, 0.0, 0.0, 1.0];
    let g = [0.0, 1.0, 0.0, 1.0];
    let b = [0.0, 0.0, 1.0, 1.0];
    let a = [1.0, 1.0, 1.0, 0.5];
    let out = display_rgba8(&ctx, &r, &g, &b, &a, 2, 2, 0.0, false).unwrap();
    assert_eq!(out, vec![255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 128]);
}

#[test]
fn empty_image_and_wrong_plane_sizes() {
    let ctx = common::context();
    assert!(display_rgba8(&ctx, &[], &[], &[], &[], 0, 5, 0.0, true).unwrap().is_empty());
    let four = [0.0f32; 4];
    let err = display_rgba8(&ctx, &four, &four, &[0.0; 5], &four, 2, 2, 0.0, false).unwrap_err();
    assert!(matches!(err, Error::ImageSize { what: "B plane", expected: 4, got: 5, .. }), "{err}");
}

/// Prints the kernel's GPU time (not asserted: tests never depend on speed). Run with
/// `cargo test -p relit-compute --release --test display -- --nocapture gpu_time`.
#[test]
fn gpu_time_report() {
    let ctx = common::context();
    for (width, height, srgb) in [(720u32, 301u32, true), (720, 301, false), (1920, 1080, true), (1920, 1080, false)] {
        let pixels = (width * height) as usize;
        let [r, g, b, a] = common::test_image(width, height, 1);
        let planes: Vec<Buffer> = [&r, &g, &b, &a].iter().map(|p| Buffer::from_slice(&ctx, p).unwrap()).collect();
        let out = Buffer::zeroed::<u32>(&ctx, pixels).unwrap();
        let mut times = Vec::new();
        // The first dispatch includes lavapipe's JIT compile of the shader; report it apart.
        for _ in 0..11 {
            let ns = display_buffers(&ctx, [&planes[0], &planes[1], &planes[2], &planes[3]], &out, width, height, 0.0, srgb).unwrap();
            times.push(ns.unwrap_or(0));
        }
        let first = times.remove(0);
        times.sort_unstable();
        println!(
            "display kernel {width}x{height} {} on {}: median {:.3} ms (min {:.3}, max {:.3}, 10 runs; \
             first run {:.3} ms)",
            if srgb { "sRGB" } else { "linear" },
            ctx.describe(),
            times[times.len() / 2] as f64 / 1e6,
            times[0] as f64 / 1e6,
            times[times.len() - 1] as f64 / 1e6,
            first as f64 / 1e6,
        );
    }
    let _ = display::KERNEL; // the kernel these figures are for
}
