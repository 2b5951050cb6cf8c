//! relit-compute: the Vulkan compute runtime (via `ash`) and the GLSL kernels it runs.
//!
//! Lights, the reduction and the display transform are compute kernels over per-pixel caches
//! held in storage buffers (docs/architecture.md). This crate owns the GPU side of that:
//!
//! - [`Context`]: a headless Vulkan 1.2 device with one compute queue ([`DeviceSelector`] and
//!   `RELIT_DEVICE` choose which device).
//! - [`Buffer`]: a persistently mapped storage buffer with typed ([`Pod`]) reads and writes.
//! - [`Kernel`] / [`Pipeline`]: a compute pipeline from embedded SPIR-V ([`kernels`]) with N storage
//!   buffers, push constants and specialization constants ([`SpecConstants`],
//!   [`spec_constants!`]); [`Context::pipeline`] caches them by kernel and specialization.
//! - [`Dispatch`]: one 2D dispatch; [`Context::dispatch`] / [`Context::submit`] run them and report
//!   GPU time from timestamp queries.
//! - [`display`]: the display transform (HDR planes -> RGBA8) and its CPU reference.
//!
//! Ownership: every GPU object holds a reference-counted handle to the device, so buffers,
//! pipelines and the context may be dropped in any order; the device is destroyed with the last
//! of them. Nothing is shared across threads without a lock: [`Context`] is `Sync` (submission is
//! serialised internally), [`Buffer`] is `Send` but not `Sync`, because a dispatch reads and writes
//! its memory while it borrows it.

mod buffer;
mod context;
mod device;
mod device_select;
mod dispatch;
pub mod display;
mod error;
pub mod frame;
mod kernel;
pub mod kernels;
pub mod light;
mod pipeline;
mod pipeline_cache;
pub mod pipeline_disk;
mod pod;
pub mod preview;
pub mod scheduler;
pub mod shader;
mod spec;
mod spirv;
pub mod sum_tree;

pub use buffer::Buffer;
pub use context::Context;
pub use device::MemoryReport;
pub use device_select::{DeviceKind, DeviceSelector, PhysicalDeviceInfo};
pub use dispatch::Dispatch;
pub use error::{Error, Result};
pub use kernel::{Kernel, MAX_PUSH_CONSTANT_SIZE};
pub use pipeline::Pipeline;
pub use pod::{bytes_of, cast_bytes, Pod};
pub use spec::{SpecConstants, SpecScalar};
pub use spirv::Spirv;

/// The Vulkan bindings this crate is built on, for [`SpecConstants`] implementations.
pub use ash::vk;

#[doc(hidden)]
pub use spec::field_size as __field_size;
