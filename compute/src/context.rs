//! The entry point: a headless Vulkan device with one compute queue.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use crate::device::{Device, MemoryReport};
use crate::device_select::{DeviceKind, DeviceSelector, PhysicalDeviceInfo};
use crate::dispatch::{Dispatch, Submitter};
use crate::error::Result;
use crate::kernel::Kernel;
use crate::pipeline::Pipeline;
use crate::pipeline_cache::PipelineCache;
use crate::spec::SpecConstants;

/// A Vulkan 1.2 device chosen by a [`DeviceSelector`], its compute queue, the submission state
/// (command buffer, fence, descriptor and query pools) and the pipeline cache.
///
/// `Context` is `Send + Sync`: submissions from several threads are serialised on one queue.
/// Dropping it waits for the device to go idle; buffers and pipelines made from it stay valid
/// (they keep the device alive) but can no longer be dispatched.
pub struct Context {
    // Fields drop in declaration order after Drop::drop ran: the submission state, then the
    // pipeline cache, then (with the last reference) the device: reverse creation order.
    submitter: Mutex<Submitter>,
    /// Foreground submissions waiting for the queue or running: background ones wait for none.
    foreground: AtomicUsize,
    pipelines: PipelineCache,
    device: Arc<Device>,
}

impl Context {
    /// Opens the device `selector` picks. Tests pass an explicit selector; programs usually pass
    /// [`DeviceSelector::from_env`] (see [`Context::from_env`]).
    /// Keeps no pipeline cache on disk (see [`Context::from_env`]).
    pub fn new(selector: DeviceSelector) -> Result<Self> {
        Self::with_pipeline_cache(selector, None)
    }

    /// [`Context::new`], its pipeline cache kept in a file for this device and driver in folder
    /// `dir` (None: none): read now if there is a usable one, written when the context ends and
    /// every few seconds while new pipelines are compiled (compute/src/pipeline_disk.rs).
    pub fn with_pipeline_cache(selector: DeviceSelector, dir: Option<std::path::PathBuf>) -> Result<Self> {
        let device = Arc::new(Device::new(&selector)?);
        let pipelines = PipelineCache::new(&device, dir)?;
        let submitter = Mutex::new(Submitter::new(&device)?);
        Ok(Self { submitter, foreground: AtomicUsize::new(0), pipelines, device })
    }

    /// Opens the device `RELIT_DEVICE` names (an index or part of a name), else the best one,
    /// with the pipeline cache on disk where `RELIT_PIPELINE_CACHE_DIR` says, else in the XDG
    /// cache folder (`$XDG_CACHE_HOME/relit`, `~/.cache/relit`; `RELIT_PIPELINE_CACHE_DIR=off`:
    /// none).
    pub fn from_env() -> Result<Self> {
        Self::with_pipeline_cache(DeviceSelector::from_env(), crate::pipeline_disk::location_from_env())
    }

    /// What became of the pipeline cache file when the context started.
    pub fn pipeline_disk_cache(&self) -> &crate::pipeline_disk::DiskCache {
        self.pipelines.disk()
    }

    /// Writes the pipeline cache to its file now; returns the file (None: the context keeps none).
    pub fn save_pipeline_cache(&self) -> Result<Option<std::path::PathBuf>> {
        self.pipelines.save()
    }

    /// The device's name as the driver reports it (`llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub fn device_name(&self) -> &str {
        &self.device.info.name
    }

    /// Index, name, kind and Vulkan version in one line, for logs and benchmark reports.
    pub fn describe(&self) -> String {
        self.device.info.describe()
    }

    pub fn device_info(&self) -> &PhysicalDeviceInfo {
        &self.device.info
    }

    pub fn device_kind(&self) -> DeviceKind {
        self.device.info.kind
    }

    /// Nanoseconds per timestamp tick, or None when the compute queue has no timestamps (then
    /// dispatches report no GPU time).
    pub fn timestamp_period_ns(&self) -> Option<f32> {
        self.lock_submitter().timestamps_supported().then_some(self.device.properties.limits.timestamp_period)
    }

    /// Bytes of the device's largest device-local memory heap (on a CPU device, what the driver
    /// reports, which it need not enforce).
    pub fn device_local_bytes(&self) -> u64 {
        let m = &self.device.memory_properties;
        m.memory_heaps[..m.memory_heap_count as usize]
            .iter()
            .filter(|h| h.flags.contains(ash::vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|h| h.size)
            .max()
            .unwrap_or(0)
    }

    /// Device memory in use by every buffer of this device, and the device allocations
    /// (blocks) holding it.
    pub fn memory(&self) -> MemoryReport {
        self.device.memory_report()
    }

    /// `maxMemoryAllocationCount`: device allocations the driver allows at once (4096 at
    /// least); buffers are sub-allocated from blocks (`memory().blocks`), far fewer.
    pub fn max_memory_allocations(&self) -> u32 {
        self.device.properties.limits.max_memory_allocation_count
    }

    /// Largest storage buffer a kernel can bind, in bytes (`maxStorageBufferRange`).
    pub fn max_storage_buffer_range(&self) -> u64 {
        u64::from(self.device.properties.limits.max_storage_buffer_range)
    }

    /// Most storage buffers one kernel can bind (`maxPerStageDescriptorStorageBuffers`).
    pub fn max_storage_buffers_per_kernel(&self) -> u32 {
        self.device.properties.limits.max_per_stage_descriptor_storage_buffers
    }

    /// The pipeline for `kernel` specialized with `constants`, created on first use and shared
    /// afterwards: the same (kernel, constants) always returns the same `Arc`.
    pub fn pipeline<S: SpecConstants>(&self, kernel: &Kernel, constants: &S) -> Result<Arc<Pipeline>> {
        self.pipelines.get(kernel, constants)
    }

    /// Whether [`Context::pipeline`] has created the pipeline for (`kernel`, `constants`) already
    /// (it would not compile it again).
    /// Whether reads outside a bound buffer are confined to it (robustBufferAccess) and read 0
    /// (VK_EXT_robustness2): both on lavapipe.
    pub fn robust_buffer_access(&self) -> (bool, bool) {
        (self.device.robust, self.device.robust_zero)
    }

    pub fn has_pipeline<S: SpecConstants>(&self, kernel: &Kernel, constants: &S) -> bool {
        self.pipelines.contains(kernel, constants)
    }

    /// Number of distinct pipelines in the cache.
    pub fn cached_pipelines(&self) -> usize {
        self.pipelines.len()
    }

    /// Runs one dispatch and waits for it. Returns its GPU time in nanoseconds (timestamp delta
    /// times `timestampPeriod`), or None without timestamp support.
    pub fn dispatch(&self, dispatch: &Dispatch) -> Result<Option<u64>> {
        let times = self.submit(std::slice::from_ref(dispatch))?;
        Ok(times.map(|t| t[0]))
    }

    /// Runs dispatches in order in one submission, with a memory barrier between consecutive
    /// ones (each sees the writes of those before it), and waits for all of them. Returns each
    /// one's GPU time in nanoseconds, or None without timestamp support.
    pub fn submit(&self, dispatches: &[Dispatch]) -> Result<Option<Vec<u64>>> {
        self.foreground.fetch_add(1, Ordering::AcqRel);
        let result = self.lock_submitter().submit(dispatches);
        self.foreground.fetch_sub(1, Ordering::AcqRel);
        result
    }

    /// [`Context::submit`] for background work (a render-farm job): it waits while any
    /// foreground submission (an interactive edit's) is waiting for the queue or running, so
    /// background work submitted in short slices gives way to edits between slices.
    pub fn submit_background(&self, dispatches: &[Dispatch]) -> Result<Option<Vec<u64>>> {
        loop {
            while self.foreground.load(Ordering::Acquire) > 0 {
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
            let submitter = self.lock_submitter();
            // A foreground submission may have queued up while this one took the lock.
            if self.foreground.load(Ordering::Acquire) == 0 {
                let mut submitter = submitter;
                return submitter.submit(dispatches);
            }
        }
    }

    pub(crate) fn device(&self) -> &Arc<Device> {
        &self.device
    }

    fn lock_submitter(&self) -> std::sync::MutexGuard<'_, Submitter> {
        // Submitter marks itself lost when a submission fails half-way; a panic elsewhere while
        // holding the lock leaves it consistent, so poisoning is ignored.
        self.submitter.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: the device is valid (we hold an Arc); waiting makes destroying the submission
        // state and the pipeline cache safe even if a thread panicked mid-submission.
        // An error (device lost) leaves nothing better to do than to destroy anyway.
        let _ = unsafe { self.device.raw.device_wait_idle() };
    }
}

impl std::fmt::Debug for Context {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Context").field("device", &self.describe()).finish_non_exhaustive()
    }
}
