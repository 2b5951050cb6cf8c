//! What the runtime must know about a kernel beyond its SPIR-V: its resource interface.

use crate::spirv::Spirv;

/// Largest push-constant block a kernel may declare. Vulkan guarantees `maxPushConstantsSize` of
/// at least 128 bytes (Vulkan 1.2 specification, table "Required Limits"), and lavapipe offers
/// exactly that; kernels must run there, so larger devices' limits are not used.
pub const MAX_PUSH_CONSTANT_SIZE: u32 = 128;

/// A compute kernel and its interface: storage buffers at `set = 0, binding = 0..storage_buffers`,
/// then uniform buffers at the next `uniform_buffers` bindings (binding i is the i-th buffer of a
/// [`Dispatch`](crate::Dispatch)), one push-constant block of
/// `push_constant_size` bytes at offset 0, and any specialization constants (given when the
/// pipeline is made). The workgroup size is read from the SPIR-V; kernels index pixels with
/// `gl_GlobalInvocationID.xy` over a 2D grid and must ignore invocations outside the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kernel {
    pub spirv: Spirv,
    pub storage_buffers: u32,
    /// Uniform buffers after the storage buffers. On lavapipe a uniform-buffer value read at an
    /// index every invocation shares is one scalar load (a storage-buffer value is loaded lane by
    /// lane), which is why per-light data a whole dispatch reads goes there.
    pub uniform_buffers: u32,
    /// Bytes; a multiple of 4, at most [`MAX_PUSH_CONSTANT_SIZE`]. 0 for none.
    pub push_constant_size: u32,
}

impl Kernel {
    pub const fn new(spirv: Spirv, storage_buffers: u32, push_constant_size: u32) -> Self {
        Self { spirv, storage_buffers, uniform_buffers: 0, push_constant_size }
    }

    /// The same kernel with `n` uniform buffers after its storage buffers.
    pub const fn with_uniform_buffers(self, n: u32) -> Self {
        Self { uniform_buffers: n, ..self }
    }

    /// Every buffer a dispatch binds: storage, then uniform.
    pub const fn buffers(&self) -> u32 {
        self.storage_buffers + self.uniform_buffers
    }

    /// The descriptor type of `binding`.
    pub fn descriptor_type(&self, binding: u32) -> ash::vk::DescriptorType {
        if binding < self.storage_buffers {
            ash::vk::DescriptorType::STORAGE_BUFFER
        } else {
            ash::vk::DescriptorType::UNIFORM_BUFFER
        }
    }

    /// The kernel's name (its source path below `compute/kernels`, without extension).
    pub fn name(&self) -> &'static str {
        self.spirv.name
    }
}
