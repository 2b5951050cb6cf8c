//! The Vulkan instance and logical device, shared by everything created from a context.
//!
//! Every GPU object (buffer, pipeline, the context itself) holds an `Arc<Device>`, so the
//! `VkDevice` and `VkInstance` are destroyed only after the last object made from them: objects
//! may be dropped in any order, including after their `Context`.

use std::ffi::CStr;
use std::mem::ManuallyDrop;
use std::sync::{Mutex, MutexGuard};

use ash::vk;

use crate::device_select::{self, DeviceSelector, PhysicalDeviceInfo};
use crate::error::{Error, Result};

pub(crate) struct Device {
    // Field order is irrelevant to destruction (Drop below does it explicitly), but `entry`
    // must live as long as the instance: it keeps libvulkan.so.1 loaded.
    _entry: ash::Entry,
    instance: ash::Instance,
    pub(crate) raw: ash::Device,
    pub(crate) info: PhysicalDeviceInfo,
    pub(crate) properties: vk::PhysicalDeviceProperties,
    pub(crate) memory_properties: vk::PhysicalDeviceMemoryProperties,
    /// The one queue family used: supports compute.
    pub(crate) queue_family: u32,
    /// `timestampValidBits` of that family; 0 means no timestamps.
    pub(crate) timestamp_valid_bits: u32,
    /// Robust buffer access: a read outside a bound buffer cannot reach other memory, and with
    /// `robust_zero` (VK_EXT_robustness2) it reads 0 (light shaders: docs/light-shaders.md).
    pub(crate) robust: bool,
    pub(crate) robust_zero: bool,
    /// Every buffer's memory, sub-allocated from large blocks (gpu-allocator): a rig of
    /// thousands of small buffers stays far under `maxMemoryAllocationCount` (4096 guaranteed).
    /// Dropped before the device.
    allocator: ManuallyDrop<Mutex<gpu_allocator::vulkan::Allocator>>,
}

/// Device memory in use, from the allocator: what buffers hold, what its blocks reserve, and
/// how many device allocations (blocks) that takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryReport {
    pub allocated_bytes: u64,
    pub reserved_bytes: u64,
    pub blocks: usize,
}

impl Device {
    pub(crate) fn allocator(&self) -> MutexGuard<'_, gpu_allocator::vulkan::Allocator> {
        // A panic while holding it leaves the allocator's books as they were: still usable.
        self.allocator.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(crate) fn memory_report(&self) -> MemoryReport {
        let r = self.allocator().generate_report();
        MemoryReport { allocated_bytes: r.total_allocated_bytes, reserved_bytes: r.total_capacity_bytes, blocks: r.blocks.len() }
    }

    pub(crate) fn new(selector: &DeviceSelector) -> Result<Self> {
        // SAFETY: loading libvulkan runs its initialisers; the loader is designed for that.
        let entry = unsafe { ash::Entry::load() }.map_err(Error::LoadVulkan)?;

        // Headless compute: no surface or window-system extensions, no layers (enable the
        // validation layer from outside with VK_INSTANCE_LAYERS=VK_LAYER_KHRONOS_validation).
        let app = vk::ApplicationInfo::default().application_name(c"relit").engine_name(c"relit-compute").api_version(vk::API_VERSION_1_2);
        let create_info = vk::InstanceCreateInfo::default().application_info(&app);
        // SAFETY: create_info and what it points to outlive the call.
        let instance = unsafe { entry.create_instance(&create_info, None) }.map_err(Error::CreateInstance)?;

        let opened = match Self::open_device(&instance, selector) {
            Ok(opened) => opened,
            Err(e) => {
                // SAFETY: nothing was created from the instance (open_device cleans up after
                // itself), and it is not used again.
                unsafe { instance.destroy_instance(None) };
                return Err(e);
            }
        };
        // Blocks of 4 MiB (the allocator's smallest) for the buffers under 1 MiB (buffer.rs:
        // larger ones have memory of their own): thousands of small buffers in tens of blocks,
        // and the one block the allocator keeps when all are gone stays small. Buffers are persistently mapped and coherent,
        // so the host reads and writes them directly with no flush or invalidate: the
        // allocator's CpuToGpu memory, device-local + host-visible + coherent first (lavapipe's
        // only type, integrated GPUs, discrete GPUs with resizable BAR: the GPU reads it at
        // full speed), else host-visible + coherent system memory, which it also falls back
        // to when a small (256 MiB) BAR heap is full. Caches far larger than that, read by every
        // light, will want device-local memory filled through a staging copy: a later step.
        let desc = gpu_allocator::vulkan::AllocatorCreateDesc {
            instance: instance.clone(),
            device: opened.device.clone(),
            physical_device: opened.physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: gpu_allocator::AllocationSizes::new(4 << 20, 4 << 20),
        };
        let allocator = match gpu_allocator::vulkan::Allocator::new(&desc) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: nothing was created from the device or the instance yet.
                unsafe {
                    opened.device.destroy_device(None);
                    instance.destroy_instance(None);
                }
                return Err(Error::AllocateMemory { size: 0, reason: format!("the memory allocator cannot start: {e}") });
            }
        };
        Ok(Self {
            _entry: entry,
            instance,
            raw: opened.device,
            info: opened.info,
            properties: opened.properties,
            memory_properties: opened.memory_properties,
            queue_family: opened.queue_family,
            timestamp_valid_bits: opened.timestamp_valid_bits,
            robust: opened.robust,
            robust_zero: opened.robust_zero,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
        })
    }

    fn open_device(instance: &ash::Instance, selector: &DeviceSelector) -> Result<Opened> {
        // SAFETY: instance is a valid instance for every call below.
        let physicals = unsafe { instance.enumerate_physical_devices() }.map_err(Error::EnumeratePhysicalDevices)?;
        let infos: Vec<PhysicalDeviceInfo> = physicals
            .iter()
            .enumerate()
            .map(|(index, &pd)| {
                let properties = unsafe { instance.get_physical_device_properties(pd) };
                let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
                PhysicalDeviceInfo {
                    index,
                    name: device_name(&properties),
                    kind: properties.device_type.into(),
                    api_version: properties.api_version,
                    has_compute_queue: compute_family(&families).is_some(),
                }
            })
            .collect();
        let chosen = device_select::select(&infos, selector)?;
        let physical = physicals[chosen];
        let info = infos[chosen].clone();

        let properties = unsafe { instance.get_physical_device_properties(physical) };
        let memory_properties = unsafe { instance.get_physical_device_memory_properties(physical) };
        let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
        let queue_family = compute_family(&families).expect("select() only returns compute devices");
        let timestamp_valid_bits = families[queue_family as usize].timestamp_valid_bits;

        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default().queue_family_index(queue_family).queue_priorities(&priorities)];
        // Core Vulkan 1.2 storage and uniform buffers, and robust buffer access where the device
        // has it: a light shader written by a studio must not read outside its buffers
        // (robustBufferAccess), and with VK_EXT_robustness2 such a read is 0. lavapipe has both.
        let robust = unsafe { instance.get_physical_device_features(physical) }.robust_buffer_access == vk::TRUE;
        let extensions = unsafe { instance.enumerate_device_extension_properties(physical) }.unwrap_or_default();
        let has_robustness2 = extensions.iter().any(|e| e.extension_name_as_c_str() == Ok(ash::ext::robustness2::NAME));
        let mut robustness2_features = vk::PhysicalDeviceRobustness2FeaturesEXT::default();
        if robust && has_robustness2 {
            let mut features2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut robustness2_features);
            unsafe { instance.get_physical_device_features2(physical, &mut features2) };
        }
        let robust_zero = robust && has_robustness2 && robustness2_features.robust_buffer_access2 == vk::TRUE;
        let features = vk::PhysicalDeviceFeatures::default().robust_buffer_access(robust);
        let mut zero = vk::PhysicalDeviceRobustness2FeaturesEXT::default().robust_buffer_access2(true);
        let extension_names = [ash::ext::robustness2::NAME.as_ptr()];
        let mut device_info = vk::DeviceCreateInfo::default().queue_create_infos(&queue_info).enabled_features(&features);
        if robust_zero {
            device_info = device_info.enabled_extension_names(&extension_names).push_next(&mut zero);
        }
        let device = unsafe { instance.create_device(physical, &device_info, None) }
            .map_err(|result| Error::CreateDevice { device: info.describe(), result })?;

        tracing::info!(
            device = %info.describe(),
            choices = %infos.iter().map(|d| d.describe()).collect::<Vec<_>>().join("; "),
            "Vulkan device chosen (RELIT_DEVICE chooses among the others)"
        );
        Ok(Opened { device, physical, info, properties, memory_properties, queue_family, timestamp_valid_bits, robust, robust_zero })
    }
}

struct Opened {
    device: ash::Device,
    physical: vk::PhysicalDevice,
    info: PhysicalDeviceInfo,
    properties: vk::PhysicalDeviceProperties,
    memory_properties: vk::PhysicalDeviceMemoryProperties,
    queue_family: u32,
    timestamp_valid_bits: u32,
    robust: bool,
    robust_zero: bool,
}

/// The queue family to use: the first that supports compute, preferring one with timestamps.
/// On lavapipe there is one family (graphics | compute | transfer).
fn compute_family(families: &[vk::QueueFamilyProperties]) -> Option<u32> {
    let compute = |f: &vk::QueueFamilyProperties| f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.queue_count > 0;
    let with_timestamps = families.iter().position(|f| compute(f) && f.timestamp_valid_bits > 0);
    with_timestamps.or_else(|| families.iter().position(compute)).map(|i| i as u32)
}

fn device_name(properties: &vk::PhysicalDeviceProperties) -> String {
    properties.device_name_as_c_str().map(CStr::to_string_lossy).map(Into::into).unwrap_or_else(|_| "<unnamed device>".into())
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: this runs when the last Arc<Device> goes, so every object created from the
        // device (buffers, pipelines, pools) has already been destroyed by its owner.
        unsafe {
            // An error here (device lost) leaves nothing better to do than destroy anyway.
            let _ = self.raw.device_wait_idle();
            // The allocator's blocks are freed while the device still exists (every Buffer
            // holds the device, so none is left to give memory back to it).
            ManuallyDrop::drop(&mut self.allocator);
            self.raw.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}
