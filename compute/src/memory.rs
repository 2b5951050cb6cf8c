//! Which memory type a storage buffer lives in.
//!
//! Buffers are persistently mapped and host-coherent, so the host reads and writes them directly
//! and no flush/invalidate calls are needed. In order of preference:
//!
//! 1. device-local + host-visible + coherent: lavapipe's only type, integrated GPUs (unified
//!    memory) and discrete GPUs with resizable BAR. The GPU reads it at full speed.
//! 2. host-visible + coherent + cached: system memory; host readback is fast, the GPU reads it over
//!    PCIe. Chosen on discrete GPUs without a large BAR.
//! 3. host-visible + coherent.
//!
//! On a discrete GPU without resizable BAR the device-local + host-visible heap is only 256 MiB,
//! so [`Buffer`](crate::Buffer) falls through to the next candidate when an allocation fails with
//! out-of-memory. Caches far larger than that, read by every light, will want device-local memory
//! filled through a staging copy: a later step.

use ash::vk;

const PREFERENCES: [vk::MemoryPropertyFlags; 3] = [
    vk::MemoryPropertyFlags::from_raw(
        vk::MemoryPropertyFlags::DEVICE_LOCAL.as_raw()
            | vk::MemoryPropertyFlags::HOST_VISIBLE.as_raw()
            | vk::MemoryPropertyFlags::HOST_COHERENT.as_raw(),
    ),
    vk::MemoryPropertyFlags::from_raw(
        vk::MemoryPropertyFlags::HOST_VISIBLE.as_raw()
            | vk::MemoryPropertyFlags::HOST_COHERENT.as_raw()
            | vk::MemoryPropertyFlags::HOST_CACHED.as_raw(),
    ),
    vk::MemoryPropertyFlags::from_raw(vk::MemoryPropertyFlags::HOST_VISIBLE.as_raw() | vk::MemoryPropertyFlags::HOST_COHERENT.as_raw()),
];

/// Memory type indices allowed by `type_bits` (`VkMemoryRequirements::memoryTypeBits`), best
/// first, without repeats. Empty when no host-visible coherent type is allowed.
pub(crate) fn candidates(props: &vk::PhysicalDeviceMemoryProperties, type_bits: u32) -> Vec<u32> {
    let types = &props.memory_types[..props.memory_type_count as usize];
    let mut out = Vec::new();
    for wanted in PREFERENCES {
        for (i, t) in types.iter().enumerate() {
            let i = i as u32;
            let allowed = type_bits & (1 << i) != 0;
            if allowed && t.property_flags.contains(wanted) && !out.contains(&i) {
                out.push(i);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use vk::MemoryPropertyFlags as F;

    fn props(flags: &[vk::MemoryPropertyFlags]) -> vk::PhysicalDeviceMemoryProperties {
        let mut p = vk::PhysicalDeviceMemoryProperties { memory_type_count: flags.len() as u32, ..Default::default() };
        for (i, &f) in flags.iter().enumerate() {
            p.memory_types[i] = vk::MemoryType { property_flags: f, heap_index: 0 };
        }
        p
    }

    #[test]
    fn lavapipe_single_type() {
        let p = props(&[F::DEVICE_LOCAL | F::HOST_VISIBLE | F::HOST_COHERENT | F::HOST_CACHED]);
        assert_eq!(candidates(&p, 0b1), vec![0]);
    }

    #[test]
    fn discrete_gpu_prefers_bar_then_cached_system_memory() {
        let p = props(&[
            F::DEVICE_LOCAL,
            F::HOST_VISIBLE | F::HOST_COHERENT,
            F::HOST_VISIBLE | F::HOST_COHERENT | F::HOST_CACHED,
            F::DEVICE_LOCAL | F::HOST_VISIBLE | F::HOST_COHERENT,
        ]);
        assert_eq!(candidates(&p, 0b1111), vec![3, 2, 1]);
        assert_eq!(candidates(&p, 0b0011), vec![1], "memoryTypeBits is respected");
        assert!(candidates(&p, 0b0001).is_empty(), "device-local only is never mapped");
    }
}
