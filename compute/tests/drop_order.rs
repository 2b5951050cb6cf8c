//! Buffers, pipelines and contexts dropped in awkward orders: each object keeps the device alive,
//! so nothing crashes or trips the validation layer (run with
//! VK_INSTANCE_LAYERS=VK_LAYER_KHRONOS_validation to check the latter).

mod common;

use relit_compute::display::{self, DisplayPush};
use relit_compute::{Buffer, Dispatch, Pipeline};

/// A context with a cached pipeline, some buffers and a completed dispatch.
fn setup() -> (relit_compute::Context, std::sync::Arc<Pipeline>, Vec<Buffer>) {
    let ctx = common::context();
    let pipeline = ctx.pipeline(&display::KERNEL, &()).unwrap();
    let mut buffers: Vec<Buffer> = (0..4).map(|_| Buffer::from_slice(&ctx, &[0.5f32; 16]).unwrap()).collect();
    buffers.push(Buffer::zeroed::<u32>(&ctx, 16).unwrap());
    let push = DisplayPush::new(4, 4, 0.0, false);
    {
        let bound: Vec<&Buffer> = buffers.iter().collect();
        ctx.dispatch(&Dispatch::new(&pipeline, &bound, 4, 4).push(&push)).unwrap();
    }
    (ctx, pipeline, buffers)
}

#[test]
fn context_first_then_pipeline_then_buffers() {
    let (ctx, pipeline, buffers) = setup();
    drop(ctx);
    drop(pipeline);
    // Buffers still read after their context is gone.
    assert_eq!(buffers[4].read::<u32>().unwrap()[0], 0x8080_8080, "0.5 in every channel");
    drop(buffers);
}

#[test]
fn buffers_first_then_context_then_pipeline() {
    let (ctx, pipeline, buffers) = setup();
    drop(buffers);
    drop(ctx);
    drop(pipeline);
}

#[test]
fn pipeline_first_then_buffers_then_context() {
    let (ctx, pipeline, buffers) = setup();
    drop(pipeline);
    drop(buffers);
    drop(ctx);
}

#[test]
fn interleaved_and_uncached() {
    let (ctx, pipeline, mut buffers) = setup();
    let uncached = Pipeline::new(&ctx, &display::KERNEL, &()).unwrap();
    let last = buffers.pop().unwrap();
    drop(buffers);
    drop(ctx);
    drop(last);
    drop(uncached);
    drop(pipeline);
}

#[test]
fn many_contexts_at_once() {
    let a = setup();
    let b = setup();
    drop(a.0);
    drop(b.2);
    drop(b.0);
    drop(a.1);
    drop(b.1);
    drop(a.2);
}
