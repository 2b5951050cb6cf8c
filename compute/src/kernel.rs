//! What the runtime must know about a kernel beyond its SPIR-V: its resource interface.

use crate::spirv::Spirv;

/// Largest push-constant block a kernel may declare. Vulkan guarantees `maxPushConstantsSize` of
/// at least 128 bytes (Vulkan 1.2 specification, table "Required Limits"), and lavapipe offers
/// exactly that; kernels must run there, so larger devices' limits are not used.
pub const MAX_PUSH_CONSTANT_SIZE: u32 = 128;

/// A compute kernel and its interface: storage buffers at `set = 0, binding = 0..storage_buffers`
/// (binding i is the i-th buffer of a [`Dispatch`](crate::Dispatch)), one push-constant block of
/// `push_constant_size` bytes at offset 0, and any specialization constants (given when the
/// pipeline is made). The workgroup size is read from the SPIR-V; kernels index pixels with
/// `gl_GlobalInvocationID.xy` over a 2D grid and must ignore invocations outside the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kernel {
    pub spirv: Spirv,
    pub storage_buffers: u32,
    /// Bytes; a multiple of 4, at most [`MAX_PUSH_CONSTANT_SIZE`]. 0 for none.
    pub push_constant_size: u32,
}

impl Kernel {
    pub const fn new(spirv: Spirv, storage_buffers: u32, push_constant_size: u32) -> Self {
        Self { spirv, storage_buffers, push_constant_size }
    }

    /// The kernel's name (its source path below `compute/kernels`, without extension).
    pub fn name(&self) -> &'static str {
        self.spirv.name
    }
}
