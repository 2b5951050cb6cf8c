//! The reduce kernel (compute/kernels/reduce.comp) on its own: a step adds its buffers, in
//! binding order, to what its start binding holds, and the start may be the target itself (a
//! chain's later step reads each pixel before it writes it). The host's IEEE f32 additions in
//! the same order give the same bits.
mod common;

use relit_compute::frame::{self, FramePipelines, ReducePush, REDUCE_SIZES};
use relit_compute::{Buffer, Dispatch};

/// Planar RGB values of `n` pixels, in [0.5, 4): normal floats, no denormal a driver could flush.
fn values(rng: &mut common::Rng, n: usize) -> Vec<f32> {
    (0..3 * n).map(|_| rng.range(0.5, 4.0)).collect()
}

#[test]
fn a_step_adds_its_buffers_in_order_to_its_start_even_when_the_start_is_its_target() {
    let ctx = common::context();
    let pipelines = FramePipelines::new(&ctx).unwrap();
    // 13 x 7 pixels: not a multiple of the 64-wide workgroup, so the edge is covered too.
    let (w, h) = (13u32, 7u32);
    let n = (w * h) as usize;
    let mut rng = common::Rng::new(11);
    let dummy = Buffer::zeroed::<f32>(&ctx, 4).unwrap();
    let coverage = Buffer::from_slice(&ctx, &vec![1.0f32; n]).unwrap();
    let pixels = Buffer::zeroed::<u32>(&ctx, 2 * n).unwrap();
    let push = ReducePush { width: w, height: h, scale: 1.0, unused: 0 };
    for &count in &REDUCE_SIZES {
        let count = count as usize;
        let lights: Vec<Vec<f32>> = (0..count).map(|_| values(&mut rng, n)).collect();
        let bufs: Vec<Buffer> = lights.iter().map(|l| Buffer::from_slice(&ctx, l).unwrap()).collect();
        let refs: Vec<&Buffer> = bufs.iter().collect();
        let sum_onto = |start: &[f32]| -> Vec<f32> {
            let mut want = start.to_vec();
            for l in &lights {
                for (s, v) in want.iter_mut().zip(l) {
                    *s += *v;
                }
            }
            want
        };
        let pipeline = pipelines.reduce(&ctx, count, 0).unwrap();
        // From another buffer (the target's old content is not read).
        let start = values(&mut rng, n);
        let base = Buffer::from_slice(&ctx, &start).unwrap();
        let acc = Buffer::from_slice(&ctx, &values(&mut rng, n)).unwrap();
        let b = frame::reduce_bindings(&acc, &base, &coverage, &refs, &pixels, &dummy);
        ctx.dispatch(&Dispatch::new(&pipeline, &b, w, h).push(&push)).unwrap();
        assert!(common::bits_equal(&acc.read::<f32>().unwrap(), &sum_onto(&start)), "{count} buffers onto a base");
        // From the target itself.
        let own = values(&mut rng, n);
        let acc = Buffer::from_slice(&ctx, &own).unwrap();
        let b = frame::reduce_bindings(&acc, &acc, &coverage, &refs, &pixels, &dummy);
        ctx.dispatch(&Dispatch::new(&pipeline, &b, w, h).push(&push)).unwrap();
        assert!(common::bits_equal(&acc.read::<f32>().unwrap(), &sum_onto(&own)), "{count} buffers onto the target");
    }
}
