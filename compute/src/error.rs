//! The crate's one error type. Every `vk::Result` is wrapped where the call is made, in a variant
//! that names the call, so a log line says which step failed without a backtrace.

use ash::vk;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    // --- instance and device ---
    #[error("cannot load the Vulkan loader (libvulkan.so.1; install libvulkan1): {0}")]
    LoadVulkan(#[source] ash::LoadingError),
    #[error("vkCreateInstance (Vulkan 1.2) failed: {0}")]
    CreateInstance(vk::Result),
    #[error("vkEnumeratePhysicalDevices failed: {0}")]
    EnumeratePhysicalDevices(vk::Result),
    #[error("no usable Vulkan device (Vulkan 1.2 with a compute queue); devices seen: [{}]",
            .available.join("; "))]
    NoUsableDevice { available: Vec<String> },
    #[error("no usable Vulkan device matches {wanted:?} (RELIT_DEVICE takes an index or a \
             case-insensitive part of a name); devices: [{}]", .available.join("; "))]
    NoSuchDevice { wanted: String, available: Vec<String> },
    #[error("vkCreateDevice failed on {device}: {result}")]
    CreateDevice { device: String, result: vk::Result },
    #[error("vkCreateCommandPool failed: {0}")]
    CreateCommandPool(vk::Result),
    #[error("vkAllocateCommandBuffers failed: {0}")]
    AllocateCommandBuffers(vk::Result),
    #[error("vkCreateFence failed: {0}")]
    CreateFence(vk::Result),
    #[error("vkCreateQueryPool ({count} timestamps) failed: {result}")]
    CreateQueryPool { count: u32, result: vk::Result },
    #[error("vkCreateDescriptorPool ({sets} sets, {descriptors} descriptors) failed: {result}")]
    CreateDescriptorPool { sets: u32, descriptors: u32, result: vk::Result },

    // --- buffers ---
    #[error("a storage buffer must not be empty")]
    EmptyBuffer,
    #[error("buffer of {size} bytes exceeds the device's maxStorageBufferRange of {max} bytes")]
    BufferTooLarge { size: u64, max: u64 },
    #[error("vkCreateBuffer ({size} bytes) failed: {result}")]
    CreateBuffer { size: u64, result: vk::Result },
    #[error(
        "no host-visible, host-coherent memory type accepts this buffer \
             (memoryTypeBits {type_bits:#x})"
    )]
    NoHostVisibleMemory { type_bits: u32 },
    #[error("allocating {size} bytes of device memory failed: {reason}")]
    AllocateMemory { size: u64, reason: String },
    #[error("vkBindBufferMemory failed: {0}")]
    BindBufferMemory(vk::Result),
    #[error("access of {len} bytes at offset {offset} is outside a buffer of {size} bytes")]
    OutOfBounds { offset: u64, len: u64, size: u64 },
    #[error("buffer of {size} bytes does not hold a whole number of {element}-byte elements")]
    PartialElement { size: u64, element: usize },

    // --- kernels and pipelines ---
    #[error("kernel {kernel}: invalid SPIR-V: {reason}")]
    InvalidSpirv { kernel: &'static str, reason: &'static str },
    #[error(
        "kernel {kernel}: push constants of {size} bytes exceed the {max} bytes every \
             Vulkan device (lavapipe included) supports"
    )]
    PushConstantsTooLarge { kernel: &'static str, size: u32, max: u32 },
    #[error("kernel {kernel}: push-constant size {size} is not a multiple of 4 bytes")]
    PushConstantsMisaligned { kernel: &'static str, size: u32 },
    #[error(
        "kernel {kernel}: {count} storage buffers exceed the device's \
             maxPerStageDescriptorStorageBuffers of {max}"
    )]
    TooManyBuffers { kernel: &'static str, count: u32, max: u32 },
    #[error("kernel {kernel} binds {count} uniform buffers; the device allows {max} per stage")]
    TooManyUniformBuffers { kernel: &'static str, count: u32, max: u32 },
    #[error("light batch: {0}")]
    InvalidBatch(String),
    #[error(
        "{shader}: the light shader's loops ran to {limit} iterations at some pixel and were stopped \
         (docs/light-shaders.md, \"Limits\")"
    )]
    ShaderLoopLimit { shader: String, limit: u32 },
    #[error("the light kernel of this process is {kernel} already")]
    KernelChosen { kernel: &'static str },
    #[error("kernel {kernel}: binding {binding} is a uniform buffer of {size} bytes; the device reads at most {max}")]
    UniformBufferTooLarge { kernel: &'static str, binding: u32, size: u64, max: u32 },
    #[error(
        "kernel {kernel}: specialization entry for constant {constant_id} (offset {offset}, \
             {size} bytes) lies outside the {len} bytes of data"
    )]
    InvalidSpecConstants { kernel: &'static str, constant_id: u32, offset: u32, size: usize, len: usize },
    #[error("kernel {kernel}: vkCreateShaderModule failed: {result}")]
    CreateShaderModule { kernel: &'static str, result: vk::Result },
    #[error("kernel {kernel}: vkCreateDescriptorSetLayout failed: {result}")]
    CreateDescriptorSetLayout { kernel: &'static str, result: vk::Result },
    #[error("kernel {kernel}: vkCreatePipelineLayout failed: {result}")]
    CreatePipelineLayout { kernel: &'static str, result: vk::Result },
    #[error("kernel {kernel}: vkCreateComputePipelines failed: {result}")]
    CreatePipeline { kernel: &'static str, result: vk::Result },
    #[error("vkCreatePipelineCache failed: {0}")]
    CreatePipelineCache(vk::Result),
    #[error("vkGetPipelineCacheData failed: {0}")]
    PipelineCacheData(vk::Result),
    #[error("writing the pipeline cache {path:?} failed: {reason}")]
    PipelineCacheFile { path: std::path::PathBuf, reason: String },

    // --- dispatch ---
    #[error("{what} belongs to a different Context's device")]
    ForeignResource { what: &'static str },
    #[error("kernel {kernel} takes {expected} storage buffers, the dispatch binds {got}")]
    BufferCount { kernel: &'static str, expected: u32, got: usize },
    #[error("kernel {kernel} takes {expected} bytes of push constants, the dispatch gives {got}")]
    PushConstantsSize { kernel: &'static str, expected: u32, got: usize },
    #[error(
        "kernel {kernel}: {width}x{height} needs {groups:?} workgroups, more than the \
             device's maxComputeWorkGroupCount {max:?}"
    )]
    GridTooLarge { kernel: &'static str, width: u32, height: u32, groups: [u32; 2], max: [u32; 2] },
    #[error("vkResetDescriptorPool failed: {0}")]
    ResetDescriptorPool(vk::Result),
    #[error("vkAllocateDescriptorSets ({count} sets) failed: {result}")]
    AllocateDescriptorSets { count: u32, result: vk::Result },
    #[error("vkResetCommandBuffer failed: {0}")]
    ResetCommandBuffer(vk::Result),
    #[error("vkBeginCommandBuffer failed: {0}")]
    BeginCommandBuffer(vk::Result),
    #[error("vkEndCommandBuffer failed: {0}")]
    EndCommandBuffer(vk::Result),
    #[error("vkResetFences failed: {0}")]
    ResetFence(vk::Result),
    #[error("vkQueueSubmit failed: {0}")]
    QueueSubmit(vk::Result),
    #[error("vkWaitForFences failed (device lost?): {0}")]
    WaitForFence(vk::Result),
    #[error("vkGetQueryPoolResults (timestamps) failed: {0}")]
    GetQueryPoolResults(vk::Result),

    // --- the caller's own decisions ---
    #[error("cancelled: {0}")]
    Cancelled(&'static str),
    #[error("{0}")]
    InvalidOption(String),

    // --- kernels' own inputs ---
    #[error("invalid light: {0}")]
    InvalidLight(String),
    #[error("{0}")]
    InvalidCache(String),
    #[error("{what}: expected {expected} values for {width}x{height}, got {got}")]
    ImageSize { what: &'static str, width: u32, height: u32, expected: usize, got: usize },
}
