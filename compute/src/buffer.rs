//! A storage buffer in persistently mapped, host-coherent memory.

use std::ptr::NonNull;
use std::sync::Arc;

use ash::vk;

use crate::context::Context;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::memory;
use crate::pod::{cast_bytes, cast_bytes_mut, Pod};

/// A `VkBuffer` usable as a storage buffer by any kernel, with its own memory, mapped for the
/// buffer's whole life. Contents start zeroed.
///
/// The host reads and writes it through `&self` / `&mut self`; a dispatch uses it while holding a
/// shared borrow and waits for the GPU before returning, so the host and the GPU never touch it at
/// the same time. It is `Send` but not `Sync` for the same reason.
pub struct Buffer {
    device: Arc<Device>,
    pub(crate) raw: vk::Buffer,
    memory: vk::DeviceMemory,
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
        // TRANSFER_* so the same buffers can later be filled or read through staging copies.
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info.
        let raw = unsafe { vkd.create_buffer(&info, None) }.map_err(|result| Error::CreateBuffer { size, result })?;
        match Self::allocate_and_map(device, raw, size) {
            Ok((memory, mapped)) => {
                let mut buffer = Self { device: device.clone(), raw, memory, mapped, size };
                buffer.zero();
                Ok(buffer)
            }
            Err(e) => {
                // SAFETY: the buffer is unused and has no memory bound (allocate_and_map frees
                // what it allocated before failing).
                unsafe { vkd.destroy_buffer(raw, None) };
                Err(e)
            }
        }
    }

    /// Allocates, binds and maps memory for `raw`; on failure frees whatever it allocated.
    fn allocate_and_map(device: &Device, raw: vk::Buffer, size: u64) -> Result<(vk::DeviceMemory, NonNull<u8>)> {
        let vkd = &device.raw;
        // SAFETY: raw is a valid buffer of this device.
        let req = unsafe { vkd.get_buffer_memory_requirements(raw) };
        let types = memory::candidates(&device.memory_properties, req.memory_type_bits);
        if types.is_empty() {
            return Err(Error::NoHostVisibleMemory { type_bits: req.memory_type_bits });
        }
        let mut last_error = vk::Result::ERROR_OUT_OF_DEVICE_MEMORY;
        for memory_type in types {
            let info = vk::MemoryAllocateInfo::default().allocation_size(req.size).memory_type_index(memory_type);
            // SAFETY: valid device; the type index comes from this device's properties.
            let memory = match unsafe { vkd.allocate_memory(&info, None) } {
                Ok(memory) => memory,
                // A small BAR heap may be full: try the next-best memory type.
                Err(result @ (vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | vk::Result::ERROR_OUT_OF_HOST_MEMORY)) => {
                    last_error = result;
                    continue;
                }
                Err(result) => return Err(Error::AllocateMemory { size: req.size, result }),
            };
            // SAFETY: memory is fresh, unbound and unmapped; on error it is freed and never used.
            let mapped = unsafe {
                if let Err(result) = vkd.bind_buffer_memory(raw, memory, 0) {
                    vkd.free_memory(memory, None);
                    return Err(Error::BindBufferMemory(result));
                }
                match vkd.map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty()) {
                    Ok(ptr) => ptr,
                    Err(result) => {
                        vkd.free_memory(memory, None);
                        return Err(Error::MapMemory { size, result });
                    }
                }
            };
            let Some(mapped) = NonNull::new(mapped.cast::<u8>()) else {
                // SAFETY: as above; a null mapping is a driver bug, but must not leak.
                unsafe { vkd.free_memory(memory, None) };
                return Err(Error::MapMemory { size, result: vk::Result::ERROR_MEMORY_MAP_FAILED });
            };
            return Ok((memory, mapped));
        }
        Err(Error::AllocateMemory { size: req.size, result: last_error })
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
        // SAFETY: no dispatch uses the buffer (they complete before returning); the memory is
        // unmapped before it is freed, and the device outlives us through the Arc.
        unsafe {
            let vkd = &self.device.raw;
            vkd.unmap_memory(self.memory);
            vkd.destroy_buffer(self.raw, None);
            vkd.free_memory(self.memory, None);
        }
    }
}

impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Buffer").field("size", &self.size).finish_non_exhaustive()
    }
}
