//! Storage buffers: typed round trips and the named errors for bad sizes and ranges.

mod common;

use relit_compute::{Buffer, Error, Pod};

#[test]
fn write_read_round_trip() {
    let ctx = common::context();
    let floats: Vec<f32> = (0..1000).map(|i| i as f32 * 0.37 - 12.0).collect();
    let buffer = Buffer::from_slice(&ctx, &floats).unwrap();
    assert_eq!(buffer.size(), 4000);
    assert_eq!(buffer.len::<f32>(), 1000);
    assert_eq!(buffer.read::<f32>().unwrap(), floats);

    // Special values survive bit for bit (NaN payloads included).
    let specials = [f32::NAN, f32::from_bits(0x7fc0_1234), -0.0, f32::INFINITY, 1e-42];
    let bits: Vec<u32> = specials.iter().map(|v| v.to_bits()).collect();
    let buffer = Buffer::from_slice(&ctx, &specials).unwrap();
    assert_eq!(buffer.read::<u32>().unwrap(), bits, "same bytes seen as u32");
}

#[test]
fn partial_writes_and_reads_at_offsets() {
    let ctx = common::context();
    let mut buffer = Buffer::zeroed::<u32>(&ctx, 8).unwrap();
    assert_eq!(buffer.read::<u32>().unwrap(), vec![0; 8], "new buffers are zeroed");
    buffer.write_at(8, &[7u32, 9]).unwrap();
    buffer.write(&[1u32]).unwrap();
    assert_eq!(buffer.read::<u32>().unwrap(), vec![1, 0, 7, 9, 0, 0, 0, 0]);
    let mut two = [0u32; 2];
    buffer.read_into(8, &mut two).unwrap();
    assert_eq!(two, [7, 9]);
    // A #[repr(C)] struct through the Pod trait.
    #[repr(C)]
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Pair {
        a: u32,
        b: f32,
    }
    // SAFETY: two 4-byte fields, no padding, every bit pattern valid.
    unsafe impl Pod for Pair {}
    buffer.write_at(16, &[Pair { a: 5, b: 0.5 }]).unwrap();
    let mut pair = [Pair { a: 0, b: 0.0 }];
    buffer.read_into(16, &mut pair).unwrap();
    assert_eq!(pair[0], Pair { a: 5, b: 0.5 });
}

#[test]
fn out_of_range_accesses_are_named_errors() {
    let ctx = common::context();
    let mut buffer = Buffer::zeroed::<u32>(&ctx, 4).unwrap();
    let err = buffer.write(&[0u32; 5]).unwrap_err();
    assert!(matches!(err, Error::OutOfBounds { offset: 0, len: 20, size: 16 }), "{err}");
    let err = buffer.write_at(u64::MAX, &[0u8]).unwrap_err();
    assert!(matches!(err, Error::OutOfBounds { .. }), "offset overflow: {err}");
    let mut out = [0u32; 2];
    let err = buffer.read_into(12, &mut out).unwrap_err();
    assert!(matches!(err, Error::OutOfBounds { offset: 12, len: 8, size: 16 }), "{err}");
    let odd = Buffer::new(&ctx, 6).unwrap();
    let err = odd.read::<u32>().unwrap_err();
    assert!(matches!(err, Error::PartialElement { size: 6, element: 4 }), "{err}");
    assert_eq!(odd.read::<u16>().unwrap(), vec![0; 3]);
}

#[test]
fn empty_and_oversized_buffers_are_named_errors() {
    let ctx = common::context();
    assert!(matches!(Buffer::new(&ctx, 0), Err(Error::EmptyBuffer)));
    assert!(matches!(Buffer::from_slice::<f32>(&ctx, &[]), Err(Error::EmptyBuffer)));
    let max = ctx.max_storage_buffer_range();
    let err = Buffer::new(&ctx, max + 4).unwrap_err();
    assert!(matches!(err, Error::BufferTooLarge { size, max: m } if size == max + 4 && m == max), "{err}");
    // Overflowing element counts saturate and are refused the same way.
    assert!(matches!(Buffer::zeroed::<u64>(&ctx, usize::MAX), Err(Error::BufferTooLarge { .. })));
}

#[test]
fn context_describes_its_device() {
    let ctx = common::context();
    assert!(!ctx.device_name().is_empty());
    assert!(ctx.describe().contains(ctx.device_name()));
    assert!(ctx.max_storage_buffers_per_kernel() >= 8, "Vulkan's minimum");
    assert!(ctx.timestamp_period_ns().is_some_and(|p| p > 0.0), "lavapipe has timestamps");
    println!("{}", ctx.describe());
}

/// Compile-time: contexts and pipelines can be shared between threads, buffers moved between
/// them (not shared: a dispatch uses a buffer while borrowing it).
#[test]
fn thread_safety_markers() {
    fn send_sync<T: Send + Sync>() {}
    fn send<T: Send>() {}
    send_sync::<relit_compute::Context>();
    send_sync::<relit_compute::Pipeline>();
    send_sync::<std::sync::Arc<relit_compute::Pipeline>>();
    send::<Buffer>();
}
