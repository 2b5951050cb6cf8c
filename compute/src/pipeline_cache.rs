//! Pipelines cached by kernel and specialization constants (docs/architecture.md, "Lights and
//! specialization"), so every light with the same component set shares one pipeline and the
//! driver compiles each specialization once.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

use ash::vk;

use crate::device::Device;
use crate::error::{Error, Result};
use crate::kernel::Kernel;
use crate::pipeline::Pipeline;
use crate::spec::SpecConstants;

/// Everything that makes two pipelines differ. The interface is part of the key so a
/// mis-described kernel never receives another description's pipeline; the map entries are, so
/// two constant structs with the same bytes but different ids stay apart.
#[derive(Clone, PartialEq, Eq, Hash)]
struct Key {
    kernel: &'static str,
    storage_buffers: u32,
    push_constant_size: u32,
    /// (constant_id, offset, size) per entry.
    entries: Vec<(u32, u32, usize)>,
    spec_data: Vec<u8>,
}

pub(crate) struct PipelineCache {
    device: Arc<Device>,
    /// Driver-side cache shared by every pipeline this context creates. Not persisted: Mesa keeps
    /// its own disk cache (MESA_SHADER_CACHE_DIR).
    vk_cache: vk::PipelineCache,
    pipelines: Mutex<HashMap<Key, Arc<Pipeline>>>,
}

impl PipelineCache {
    pub(crate) fn new(device: &Arc<Device>) -> Result<Self> {
        let info = vk::PipelineCacheCreateInfo::default();
        // SAFETY: valid device and create info.
        let vk_cache = unsafe { device.raw.create_pipeline_cache(&info, None) }.map_err(Error::CreatePipelineCache)?;
        Ok(Self { device: device.clone(), vk_cache, pipelines: Mutex::default() })
    }

    /// The pipeline for (`kernel`, `constants`), created on first use.
    pub(crate) fn get<S: SpecConstants>(&self, kernel: &Kernel, constants: &S) -> Result<Arc<Pipeline>> {
        let entries = S::map_entries();
        let key = Key {
            kernel: kernel.name(),
            storage_buffers: kernel.storage_buffers,
            push_constant_size: kernel.push_constant_size,
            entries: entries.iter().map(|e| (e.constant_id, e.offset, e.size)).collect(),
            spec_data: constants.bytes().to_vec(),
        };
        // A panic while holding the lock cannot leave the map half-updated (insert is the
        // only mutation), so a poisoned lock is still usable.
        let mut pipelines = self.pipelines.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(p) = pipelines.get(&key) {
            return Ok(p.clone());
        }
        // Created under the lock: two threads asking for the same new pipeline compile it once.
        let pipeline = Arc::new(Pipeline::create(&self.device, self.vk_cache, kernel, &entries, constants.bytes())?);
        pipelines.insert(key, pipeline.clone());
        Ok(pipeline)
    }

    pub(crate) fn len(&self) -> usize {
        self.pipelines.lock().unwrap_or_else(PoisonError::into_inner).len()
    }
}

impl Drop for PipelineCache {
    fn drop(&mut self) {
        // Pipelines still held elsewhere stay valid: they own their handles and the device, and a
        // pipeline does not depend on the VkPipelineCache it was created with.
        self.pipelines.get_mut().unwrap_or_else(PoisonError::into_inner).clear();
        // SAFETY: no pipeline creation is in progress (we have &mut self).
        unsafe { self.device.raw.destroy_pipeline_cache(self.vk_cache, None) };
    }
}
