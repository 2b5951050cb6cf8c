//! A storage buffer in persistently mapped, host-coherent memory.

use std::ptr::NonNull;
use std::sync::Arc;

use ash::vk;

use crate::context::Context;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::pod::{cast_bytes, cast_bytes_mut, Pod};

/// Buffers of at least this many bytes get a device allocation of their own; smaller ones are
/// sub-allocated from the allocator's blocks. A block the allocator keeps after its last
/// buffer went stays resident (its pages touched); large buffers in one would keep a closed
/// session's memory from the system (service_limits.rs: memory_is_returned_when_sessions_close).
/// A thousand lights at 720x301 then take a thousand allocations for their contributions and a
/// few blocks for the rest, under the 4096 Vulkan guarantees; thousands of lights at small sizes
/// take a few blocks.
const DEDICATED_BYTES: u64 = 1 << 20;

/// A `VkBuffer` usable as a storage buffer by any kernel, its memory a part of one of the
/// device allocator's blocks (crate::device), mapped for the buffer's whole life. Contents
/// start zeroed.
///
/// The host reads and writes it through `&self` / `&mut self`; a dispatch uses it while holding a
/// shared borrow and waits for the GPU before returning, so the host and the GPU never touch it at
/// the same time. It is `Send` but not `Sync` for the same reason.
pub struct Buffer {
    device: Arc<Device>,
    pub(crate) raw: vk::Buffer,
    /// Given back to the allocator in Drop (always Some until then).
    allocation: Option<gpu_allocator::vulkan::Allocation>,
    /// Start of the mapping; valid for `size` bytes until Drop unmaps it.
    mapped: NonNull<u8>,
    size: u64,
}

// SAFETY: the mapping is owned by this Buffer alone (no aliasing handle exists) and Vulkan
// buffer and memory handles may be used from any thread. Not Sync: see the type's docs.
unsafe impl Send for Buffer {}

impl Buffer {
    /// A zeroed buffer of `size` bytes. Fails with [`Error::BufferTooLarge`] above the device's
    /// `maxStorageBufferRange` (lavapipe: 128 MiB), since such a buffer could not be bound whole.
    pub fn new(ctx: &Context, size: u64) -> Result<Self> {
        Self::create(ctx.device(), size)
    }

    /// A zeroed buffer holding `len` values of `T`.
    pub fn zeroed<T: Pod>(ctx: &Context, len: usize) -> Result<Self> {
        Self::new(ctx, (len as u64).saturating_mul(size_of::<T>() as u64))
    }

    /// A buffer holding a copy of `data`.
    pub fn from_slice<T: Pod>(ctx: &Context, data: &[T]) -> Result<Self> {
        let mut buffer = Self::zeroed::<T>(ctx, data.len())?;
        buffer.write(data)?;
        Ok(buffer)
    }

    /// Size in bytes.
    pub fn size(&self) -> u64 {
        self.size
    }

    /// Number of whole `T` values the buffer holds.
    #[allow(clippy::len_without_is_empty)] // a buffer is never empty (EmptyBuffer)
    pub fn len<T: Pod>(&self) -> usize {
        (self.size / size_of::<T>() as u64) as usize
    }

    /// Copies `data` to the start of the buffer.
    pub fn write<T: Pod>(&mut self, data: &[T]) -> Result<()> {
        self.write_at(0, data)
    }

    /// Copies `data` into the buffer starting `byte_offset` bytes in.
    pub fn write_at<T: Pod>(&mut self, byte_offset: u64, data: &[T]) -> Result<()> {
        let bytes = cast_bytes(data);
        let start = self.check_range(byte_offset, bytes.len())?;
        // SAFETY: check_range proved start..start+len lies inside the mapping; `data` is host
        // memory, so the two cannot overlap; &mut self excludes other host access, and no
        // dispatch is running (dispatches complete before returning).
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), self.mapped.as_ptr().add(start), bytes.len());
        }
        Ok(())
    }

    /// The whole buffer as `T` values. Fails with [`Error::PartialElement`] when the size is not
    /// a multiple of `size_of::<T>()`.
    pub fn read<T: Pod>(&self) -> Result<Vec<T>> {
        let element = size_of::<T>();
        if !self.size.is_multiple_of(element as u64) {
            return Err(Error::PartialElement { size: self.size, element });
        }
        let mut out = vec![zeroed::<T>(); self.len::<T>()];
        self.read_into(0, &mut out)?;
        Ok(out)
    }

    /// Fills `out` from the buffer starting `byte_offset` bytes in.
    pub fn read_into<T: Pod>(&self, byte_offset: u64, out: &mut [T]) -> Result<()> {
        let bytes = cast_bytes_mut(out);
        let start = self.check_range(byte_offset, bytes.len())?;
        // SAFETY: as in write_at; the GPU is not writing (no dispatch in flight, see type docs).
        unsafe {
            std::ptr::copy_nonoverlapping(self.mapped.as_ptr().add(start), bytes.as_mut_ptr(), bytes.len());
        }
        Ok(())
    }

    pub(crate) fn device(&self) -> &Arc<Device> {
        &self.device
    }

    fn check_range(&self, offset: u64, len: usize) -> Result<usize> {
        let len = len as u64;
        match offset.checked_add(len) {
            Some(end) if end <= self.size => Ok(offset as usize),
            _ => Err(Error::OutOfBounds { offset, len, size: self.size }),
        }
    }

    fn create(device: &Arc<Device>, size: u64) -> Result<Self> {
        if size == 0 {
            return Err(Error::EmptyBuffer);
        }
        let max = u64::from(device.properties.limits.max_storage_buffer_range);
        if size > max {
            return Err(Error::BufferTooLarge { size, max });
        }
        let vkd = &device.raw;
        // TRANSFER_* so the same buffers can later be filled or read through staging copies;
        // UNIFORM_BUFFER so a small one can carry what a whole dispatch reads (Kernel::uniform_buffers).
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::UNIFORM_BUFFER
            | vk::BufferUsageFlags::TRANSFER_SRC
            | vk::BufferUsageFlags::TRANSFER_DST;
        let info = vk::BufferCreateInfo::default().size(size).usage(usage).sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info.
        let raw = unsafe { vkd.create_buffer(&info, None) }.map_err(|result| Error::CreateBuffer { size, result })?;
        match Self::allocate_and_map(device, raw) {
            Ok((allocation, mapped)) => {
                let mut buffer = Self { device: device.clone(), raw, allocation: Some(allocation), mapped, size };
                buffer.zero();
                Ok(buffer)
            }
            Err(e) => {
                // SAFETY: the buffer is unused and has no memory bound (allocate_and_map gives
                // back what it allocated before failing).
                unsafe { vkd.destroy_buffer(raw, None) };
                Err(e)
            }
        }
    }

    /// Sub-allocates host-visible, coherent memory for `raw` (gpu-allocator's CpuToGpu: device
    /// local first, see crate::device), binds and finds its mapping; on failure gives back what it
    /// allocated.
    fn allocate_and_map(device: &Device, raw: vk::Buffer) -> Result<(gpu_allocator::vulkan::Allocation, NonNull<u8>)> {
        use gpu_allocator::vulkan::{AllocationCreateDesc, AllocationScheme};
        let vkd = &device.raw;
        // SAFETY: raw is a valid buffer of this device.
        let requirements = unsafe { vkd.get_buffer_memory_requirements(raw) };
        // Large buffers (a light's contribution at a production resolution, a cache plane) get
        // memory of their own, given back to the system when they go; the many small ones (a
        // light's parameters, blockers, links, masks at small sizes) share blocks.
        let scheme = if requirements.size >= DEDICATED_BYTES {
            AllocationScheme::DedicatedBuffer(raw)
        } else {
            AllocationScheme::GpuAllocatorManaged
        };
        let desc = AllocationCreateDesc {
            name: "relit buffer",
            requirements,
            location: gpu_allocator::MemoryLocation::CpuToGpu,
            linear: true,
            allocation_scheme: scheme,
        };
        let allocation = device.allocator().allocate(&desc).map_err(|e| match e {
            gpu_allocator::AllocationError::NoCompatibleMemoryTypeFound => {
                Error::NoHostVisibleMemory { type_bits: requirements.memory_type_bits }
            }
            e => Error::AllocateMemory { size: requirements.size, reason: e.to_string() },
        })?;
        let give_back = |allocation| {
            let _ = device.allocator().free(allocation);
        };
        // SAFETY: the allocation is this device's memory, unused by any other buffer at this
        // offset, and large enough for the buffer's requirements.
        if let Err(result) = unsafe { vkd.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) } {
            give_back(allocation);
            return Err(Error::BindBufferMemory(result));
        }
        let Some(mapped) = allocation.mapped_ptr() else {
            // The allocator maps every host-visible block: not reached.
            give_back(allocation);
            return Err(Error::NoHostVisibleMemory { type_bits: requirements.memory_type_bits });
        };
        Ok((allocation, mapped.cast::<u8>()))
    }

    /// Vulkan leaves new memory undefined; zeroing makes every read deterministic.
    fn zero(&mut self) {
        // SAFETY: the mapping covers `size` bytes, exclusively ours.
        unsafe { std::ptr::write_bytes(self.mapped.as_ptr(), 0, self.size as usize) };
    }
}

/// A T of all-zero bytes (valid: T is Pod).
fn zeroed<T: Pod>() -> T {
    // SAFETY: Pod types are valid for every bit pattern, zero included.
    unsafe { std::mem::zeroed() }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: no dispatch uses the buffer (they complete before returning), and the device
        // outlives us through the Arc. The buffer goes before its memory is given back.
        unsafe { self.device.raw.destroy_buffer(self.raw, None) };
        if let Some(allocation) = self.allocation.take() {
            if let Err(e) = self.device.allocator().free(allocation) {
                tracing::error!(error = %e, "giving a buffer's memory back to the allocator failed");
            }
        }
    }
}

impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Buffer").field("size", &self.size).finish_non_exhaustive()
    }
}
