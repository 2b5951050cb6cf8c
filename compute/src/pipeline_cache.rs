//! Pipelines cached by kernel and specialization constants (docs/architecture.md, "Lights and
//! specialization"), so every light with the same component set shares one pipeline and the
//! driver compiles each specialization once.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use ash::vk;

use crate::device::Device;
use crate::error::{Error, Result};
use crate::kernel::Kernel;
use crate::pipeline::Pipeline;
use crate::pipeline_disk::{self, DiskCache};
use crate::spec::SpecConstants;

/// New pipelines are saved to disk at most this often while a program runs (and at its end):
/// a server killed without warning loses at most this much compiling.
const SAVE_EVERY: Duration = Duration::from_secs(2);

/// Everything that makes two pipelines differ. The interface is part of the key so a
/// mis-described kernel never receives another description's pipeline; the map entries are, so
/// two constant structs with the same bytes but different ids stay apart.
#[derive(Clone, PartialEq, Eq, Hash)]
struct Key {
    kernel: &'static str,
    /// The module itself, by the address of its (static or interned: `Spirv::runtime`) words:
    /// a light shader loaded again under the same name is another module.
    module: (usize, usize),
    storage_buffers: u32,
    uniform_buffers: u32,
    push_constant_size: u32,
    /// (constant_id, offset, size) per entry.
    entries: Vec<(u32, u32, usize)>,
    spec_data: Vec<u8>,
}

pub(crate) struct PipelineCache {
    device: Arc<Device>,
    /// Driver-side cache shared by every pipeline this context creates, kept on disk between
    /// runs (pipeline_disk.rs) when the context has a cache folder.
    vk_cache: vk::PipelineCache,
    pipelines: Mutex<HashMap<Key, Arc<Pipeline>>>,
    disk: DiskCache,
    /// Pipelines created since the cache was last saved, and when that was.
    unsaved: AtomicUsize,
    saved_at: Mutex<Instant>,
}

impl PipelineCache {
    /// The cache, started from the file for this device in `dir` when there is a usable one.
    pub(crate) fn new(device: &Arc<Device>, dir: Option<PathBuf>) -> Result<Self> {
        let (mut disk, data) = match dir {
            None => (DiskCache::Off, Vec::new()),
            Some(dir) => {
                let path = dir.join(pipeline_disk::file_name(&device.properties));
                match pipeline_disk::read(&path, &device.properties) {
                    Ok(Some(data)) => (DiskCache::Loaded { bytes: data.len(), path }, data),
                    Ok(None) => (DiskCache::Fresh { path }, Vec::new()),
                    Err(reason) => {
                        tracing::warn!(path = %path.display(), %reason, "pipeline cache file ignored (it is replaced at the next save)");
                        (DiskCache::Ignored { path, reason }, Vec::new())
                    }
                }
            }
        };
        let info = vk::PipelineCacheCreateInfo::default().initial_data(&data);
        // SAFETY: valid device and create info; the data was checked to be this device's.
        let vk_cache = match unsafe { device.raw.create_pipeline_cache(&info, None) } {
            Ok(c) => c,
            Err(result) if !data.is_empty() => {
                let path = disk.path().map(PathBuf::from).unwrap_or_default();
                let reason = format!("the driver refused its data ({result})");
                tracing::warn!(path = %path.display(), %reason, "pipeline cache file ignored");
                disk = DiskCache::Ignored { path, reason };
                let empty = vk::PipelineCacheCreateInfo::default();
                // SAFETY: as above, with no initial data.
                unsafe { device.raw.create_pipeline_cache(&empty, None) }.map_err(Error::CreatePipelineCache)?
            }
            Err(result) => return Err(Error::CreatePipelineCache(result)),
        };
        Ok(Self {
            device: device.clone(),
            vk_cache,
            pipelines: Mutex::default(),
            disk,
            unsaved: AtomicUsize::new(0),
            saved_at: Mutex::new(Instant::now()),
        })
    }

    pub(crate) fn disk(&self) -> &DiskCache {
        &self.disk
    }

    /// Writes the driver's cache to this device's file (None: the context keeps none).
    pub(crate) fn save(&self) -> Result<Option<PathBuf>> {
        let Some(path) = self.disk.path() else { return Ok(None) };
        // SAFETY: valid cache of this device; the driver synchronises access to it.
        let data = unsafe { self.device.raw.get_pipeline_cache_data(self.vk_cache) }.map_err(Error::PipelineCacheData)?;
        pipeline_disk::write(path, &data).map_err(|e| Error::PipelineCacheFile { path: path.to_path_buf(), reason: e.to_string() })?;
        self.unsaved.store(0, Ordering::Relaxed);
        *self.saved_at.lock().unwrap_or_else(PoisonError::into_inner) = Instant::now();
        Ok(Some(path.to_path_buf()))
    }

    /// Saves when pipelines were created and the last save is [`SAVE_EVERY`] old; a failure
    /// is a warning (the cache is an optimisation).
    fn save_now_and_then(&self) {
        if self.unsaved.load(Ordering::Relaxed) == 0 || self.disk == DiskCache::Off {
            return;
        }
        if self.saved_at.lock().unwrap_or_else(PoisonError::into_inner).elapsed() < SAVE_EVERY {
            return;
        }
        if let Err(e) = self.save() {
            tracing::warn!(error = %e, "saving the pipeline cache failed");
        }
    }

    fn key<S: SpecConstants>(kernel: &Kernel, constants: &S) -> Key {
        Key {
            kernel: kernel.name(),
            module: (kernel.spirv.bytes.as_ptr() as usize, kernel.spirv.bytes.len()),
            storage_buffers: kernel.storage_buffers,
            uniform_buffers: kernel.uniform_buffers,
            push_constant_size: kernel.push_constant_size,
            entries: S::map_entries().iter().map(|e| (e.constant_id, e.offset, e.size)).collect(),
            spec_data: constants.bytes().to_vec(),
        }
    }

    /// Whether the pipeline for (`kernel`, `constants`) was created already.
    pub(crate) fn contains<S: SpecConstants>(&self, kernel: &Kernel, constants: &S) -> bool {
        self.pipelines.lock().unwrap_or_else(PoisonError::into_inner).contains_key(&Self::key(kernel, constants))
    }

    /// The pipeline for (`kernel`, `constants`), created on first use.
    pub(crate) fn get<S: SpecConstants>(&self, kernel: &Kernel, constants: &S) -> Result<Arc<Pipeline>> {
        let entries = S::map_entries();
        let key = Self::key(kernel, constants);
        // A panic while holding the lock cannot leave the map half-updated (insert is the
        // only mutation), so a poisoned lock is still usable.
        let mut pipelines = self.pipelines.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(p) = pipelines.get(&key) {
            return Ok(p.clone());
        }
        // Created under the lock: two threads asking for the same new pipeline compile it once.
        let pipeline = Arc::new(Pipeline::create(&self.device, self.vk_cache, kernel, &entries, constants.bytes())?);
        pipelines.insert(key, pipeline.clone());
        drop(pipelines);
        self.unsaved.fetch_add(1, Ordering::Relaxed);
        self.save_now_and_then();
        Ok(pipeline)
    }

    pub(crate) fn len(&self) -> usize {
        self.pipelines.lock().unwrap_or_else(PoisonError::into_inner).len()
    }
}

impl Drop for PipelineCache {
    fn drop(&mut self) {
        if self.unsaved.load(Ordering::Relaxed) > 0 {
            if let Err(e) = self.save() {
                tracing::warn!(error = %e, "saving the pipeline cache failed");
            }
        }
        // Pipelines still held elsewhere stay valid: they own their handles and the device, and a
        // pipeline does not depend on the VkPipelineCache it was created with.
        self.pipelines.get_mut().unwrap_or_else(PoisonError::into_inner).clear();
        // SAFETY: no pipeline creation is in progress (we have &mut self).
        unsafe { self.device.raw.destroy_pipeline_cache(self.vk_cache, None) };
    }
}
