//! Specialization constants and the pipeline cache, with `kernels/tests/spec_scale.comp`:
//! out[i] = float(in[i] & MASK) * SCALE.

mod common;

use std::sync::Arc;

use relit_compute::{kernels, spec_constants, vk, Buffer, Dispatch, Error, Kernel, Pipeline, SpecConstants};

spec_constants! {
    /// Constants of spec_scale.comp.
    #[derive(Debug)]
    struct MaskScale {
        #[id = 0]
        mask: u32,
        #[id = 1]
        scale: f32,
    }
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Size {
    width: u32,
    height: u32,
}
// SAFETY: two u32 fields, no padding.
unsafe impl relit_compute::Pod for Size {}

const KERNEL: Kernel = Kernel::new(kernels::tests::SPEC_SCALE, 2, 8);
const WIDTH: u32 = 19;
const HEIGHT: u32 = 5;

fn input() -> Vec<u32> {
    (0..WIDTH * HEIGHT).map(|i| i.wrapping_mul(2_654_435_761) >> 20).collect()
}

fn run(ctx: &relit_compute::Context, pipeline: &Pipeline) -> Vec<f32> {
    let input = Buffer::from_slice(ctx, &input()).unwrap();
    let output = Buffer::zeroed::<f32>(ctx, (WIDTH * HEIGHT) as usize).unwrap();
    let push = Size { width: WIDTH, height: HEIGHT };
    ctx.dispatch(&Dispatch::new(pipeline, &[&input, &output], WIDTH, HEIGHT).push(&push)).unwrap();
    output.read().unwrap()
}

/// Exact: a u32 below 2^24 converts to f32 exactly, and one multiplication rounds the same way
/// on both sides.
fn expected(mask: u32, scale: f32) -> Vec<f32> {
    input().iter().map(|&v| (v & mask) as f32 * scale).collect()
}

#[test]
fn two_masks_give_two_correct_pipelines_and_the_cache_shares_them() {
    let ctx = common::context();
    let low = MaskScale { mask: 0x00f, scale: 3.0 };
    let high = MaskScale { mask: 0xff0, scale: 0.5 };
    let p_low = ctx.pipeline(&KERNEL, &low).unwrap();
    let p_high = ctx.pipeline(&KERNEL, &high).unwrap();
    assert!(!Arc::ptr_eq(&p_low, &p_high), "different constants, different pipelines");
    assert_eq!(ctx.cached_pipelines(), 2);

    assert_eq!(run(&ctx, &p_low), expected(0x00f, 3.0));
    assert_eq!(run(&ctx, &p_high), expected(0xff0, 0.5));

    let again = ctx.pipeline(&KERNEL, &MaskScale { mask: 0x00f, scale: 3.0 }).unwrap();
    assert!(Arc::ptr_eq(&p_low, &again), "same key, same pipeline");
    assert_eq!(ctx.cached_pipelines(), 2);
}

#[test]
fn without_constants_the_glsl_defaults_apply() {
    let ctx = common::context();
    // MASK = 0xffffffff and SCALE = 1.0 in the GLSL source.
    let pipeline = ctx.pipeline(&KERNEL, &()).unwrap();
    assert_eq!(run(&ctx, &pipeline), expected(u32::MAX, 1.0));
    // An uncached pipeline with the same constants computes the same thing.
    let uncached = Pipeline::new(&ctx, &KERNEL, &MaskScale { mask: u32::MAX, scale: 1.0 }).unwrap();
    assert_eq!(run(&ctx, &uncached), expected(u32::MAX, 1.0));
}

/// The same bytes under different constant ids are different pipelines.
#[test]
fn the_cache_key_includes_the_constant_ids() {
    spec_constants! {
        struct ScaleOnly {
            #[id = 1]
            scale: f32,
        }
    }
    spec_constants! {
        struct MaskOnly {
            #[id = 0]
            mask: u32,
        }
    }
    let ctx = common::context();
    let bits = 2.0f32.to_bits();
    let scale = ctx.pipeline(&KERNEL, &ScaleOnly { scale: 2.0 }).unwrap();
    let mask = ctx.pipeline(&KERNEL, &MaskOnly { mask: bits }).unwrap();
    assert!(!Arc::ptr_eq(&scale, &mask));
    assert_eq!(run(&ctx, &scale), expected(u32::MAX, 2.0));
    assert_eq!(run(&ctx, &mask), expected(bits, 1.0));
}

/// A hand-written implementation whose entry points past its data is refused, not passed on.
#[test]
fn entries_outside_the_data_are_a_named_error() {
    struct Broken;
    impl SpecConstants for Broken {
        fn map_entries() -> Vec<vk::SpecializationMapEntry> {
            vec![vk::SpecializationMapEntry { constant_id: 1, offset: 4, size: 4 }]
        }
        fn bytes(&self) -> &[u8] {
            &[0; 4]
        }
    }
    let ctx = common::context();
    let err = ctx.pipeline(&KERNEL, &Broken).unwrap_err();
    assert!(matches!(err, Error::InvalidSpecConstants { constant_id: 1, offset: 4, len: 4, .. }), "{err}");
    assert_eq!(ctx.cached_pipelines(), 0);
}
