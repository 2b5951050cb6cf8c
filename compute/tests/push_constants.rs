//! Push constants, the dispatch grid and batched dispatches, with
//! `kernels/tests/push_grid.comp`: values[i] = values[i] * a + b; coords[i] = x | y << 16 | tag << 31.

mod common;

use relit_compute::{kernels, Buffer, Context, Dispatch, Error, Kernel, Pipeline, Pod, MAX_PUSH_CONSTANT_SIZE};

#[repr(C)]
#[derive(Clone, Copy)]
struct Push {
    width: u32,
    height: u32,
    a: f32,
    b: f32,
    tag: u32,
}
// SAFETY: five 4-byte fields, no padding.
unsafe impl Pod for Push {}

const KERNEL: Kernel = Kernel::new(kernels::tests::PUSH_GRID, 2, size_of::<Push>() as u32);
const SENTINEL: u32 = 0xdead_beef;

struct Grid {
    values: Buffer,
    coords: Buffer,
}

/// Buffers with room past the image, filled with sentinels to catch out-of-bounds writes.
fn grid(ctx: &Context, width: u32, height: u32) -> Grid {
    let n = (width * height) as usize + 64;
    let values: Vec<f32> = (0..n).map(|i| i as f32).collect();
    Grid { values: Buffer::from_slice(ctx, &values).unwrap(), coords: Buffer::from_slice(ctx, &vec![SENTINEL; n]).unwrap() }
}

#[test]
fn push_constants_arrive_in_order() {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    let (width, height) = (8, 2);
    let g = grid(&ctx, width, height);
    let push = Push { width, height, a: 2.0, b: -0.25, tag: 1 };
    ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values, &g.coords], width, height).push(&push)).unwrap();
    let values = g.values.read::<f32>().unwrap();
    let coords = g.coords.read::<u32>().unwrap();
    for i in 0..(width * height) as usize {
        // Exact: i * 2 - 0.25 is representable for these small i.
        assert_eq!(values[i], i as f32 * 2.0 - 0.25, "value {i}");
        assert_eq!(coords[i] >> 31, 1, "tag at {i}");
    }
}

/// Each pixel of a 37x13 image (not a multiple of the 8x8 workgroup) is written exactly once with
/// its own coordinates, and nothing past the image is touched.
#[test]
fn the_grid_covers_odd_sizes_exactly() {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    assert_eq!(pipeline.local_size(), [8, 8, 1]);
    for (width, height) in [(37, 13), (1, 1), (8, 9), (70, 1)] {
        let g = grid(&ctx, width, height);
        let push = Push { width, height, a: 1.0, b: 1.0, tag: 0 };
        ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values, &g.coords], width, height).push(&push)).unwrap();
        let coords = g.coords.read::<u32>().unwrap();
        let values = g.values.read::<f32>().unwrap();
        let n = (width * height) as usize;
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) as usize;
                assert_eq!(coords[i], x | (y << 16), "{width}x{height}: pixel ({x}, {y})");
                assert_eq!(values[i], i as f32 + 1.0, "{width}x{height}: pixel ({x}, {y}) written once");
            }
        }
        assert!(coords[n..].iter().all(|&c| c == SENTINEL), "{width}x{height}: wrote past the image");
        assert!(values[n..].iter().enumerate().all(|(k, &v)| v == (n + k) as f32));
    }
}

#[test]
fn push_constants_over_128_bytes_are_a_named_error() {
    let ctx = common::context();
    let too_big = Kernel::new(kernels::tests::PUSH_GRID, 2, MAX_PUSH_CONSTANT_SIZE + 4);
    for err in [ctx.pipeline(&too_big, &()).unwrap_err(), Pipeline::new(&ctx, &too_big, &()).unwrap_err()] {
        assert!(matches!(err, Error::PushConstantsTooLarge { size: 132, max: 128, kernel: "tests/push_grid" }), "{err}");
    }
    let misaligned = Kernel::new(kernels::tests::PUSH_GRID, 2, 18);
    let err = ctx.pipeline(&misaligned, &()).unwrap_err();
    assert!(matches!(err, Error::PushConstantsMisaligned { size: 18, .. }), "{err}");
    // Exactly 128 is fine (the GLSL block is smaller, which Vulkan allows).
    Pipeline::new(&ctx, &Kernel::new(kernels::tests::PUSH_GRID, 2, 128), &()).unwrap();
}

#[test]
fn dispatch_arguments_are_checked_against_the_kernel() {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    let g = grid(&ctx, 4, 4);
    let push = Push { width: 4, height: 4, a: 1.0, b: 0.0, tag: 0 };

    let err = ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values], 4, 4).push(&push)).unwrap_err();
    assert!(matches!(err, Error::BufferCount { expected: 2, got: 1, .. }), "{err}");

    let short = [0u32; 4];
    let err = ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values, &g.coords], 4, 4).push(&short)).unwrap_err();
    assert!(matches!(err, Error::PushConstantsSize { expected: 20, got: 16, .. }), "{err}");

    // 65536 groups of 8 in x: one more than lavapipe's (and Vulkan's minimum) 65535.
    let both = [&g.values, &g.coords];
    let wide = Dispatch::new(&pipeline, &both, 65_536 * 8, 1).push(&push);
    let err = ctx.dispatch(&wide).unwrap_err();
    assert!(matches!(err, Error::GridTooLarge { groups: [65_536, 1], .. }), "{err}");

    let other = common::context();
    let foreign = Buffer::zeroed::<u32>(&other, 4).unwrap();
    let err = ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values, &foreign], 4, 4).push(&push)).unwrap_err();
    assert!(matches!(err, Error::ForeignResource { what: "buffer" }), "{err}");

    // The context still works after refused dispatches.
    ctx.dispatch(&Dispatch::new(&pipeline, &[&g.values, &g.coords], 4, 4).push(&push)).unwrap();
}

/// Two dispatches in one submission: the second reads what the first wrote (the barrier
/// between them), and each gets its own GPU time.
#[test]
fn batched_dispatches_see_each_others_writes() {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    let (width, height) = (33, 17);
    let g = grid(&ctx, width, height);
    let first = Push { width, height, a: 2.0, b: 1.0, tag: 0 };
    let second = Push { width, height, a: 3.0, b: -1.0, tag: 1 };
    let buffers = [&g.values, &g.coords];
    let times = ctx
        .submit(&[
            Dispatch::new(&pipeline, &buffers, width, height).push(&first),
            Dispatch::new(&pipeline, &buffers, width, height).push(&second),
        ])
        .unwrap();
    let values = g.values.read::<f32>().unwrap();
    for (i, &v) in values[..(width * height) as usize].iter().enumerate() {
        assert_eq!(v, (i as f32 * 2.0 + 1.0) * 3.0 - 1.0, "value {i}");
    }
    assert_eq!(times.map(|t| t.len()), Some(2), "lavapipe has timestamps");
    assert_eq!(ctx.submit(&[]).unwrap(), Some(vec![]));
}

/// More dispatches than the initial descriptor and query pools hold: the pools grow.
#[test]
fn large_batches_grow_the_pools() {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    let g = grid(&ctx, 3, 3);
    let push = Push { width: 3, height: 3, a: 1.0, b: 1.0, tag: 0 };
    let buffers = [&g.values, &g.coords];
    let batch: Vec<_> = (0..100).map(|_| Dispatch::new(&pipeline, &buffers, 3, 3).push(&push)).collect();
    let times = ctx.submit(&batch).unwrap().unwrap();
    assert_eq!(times.len(), 100);
    assert_eq!(g.values.read::<f32>().unwrap()[..9], [100.0, 101.0, 102.0, 103.0, 104.0, 105.0, 106.0, 107.0, 108.0]);
}
