//! A compute pipeline: shader, descriptor-set layout, pipeline layout and the pipeline itself.

use std::sync::Arc;

use ash::vk;

use crate::context::Context;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::kernel::{Kernel, MAX_PUSH_CONSTANT_SIZE};
use crate::spec::{self, SpecConstants};

/// A kernel compiled for one set of specialization constants, ready to dispatch. Usually obtained
/// from [`Context::pipeline`], which caches them; [`Pipeline::new`] makes an uncached one.
pub struct Pipeline {
    device: Arc<Device>,
    kernel: Kernel,
    /// Workgroup size declared by the SPIR-V (`local_size_x/y/z`).
    local_size: [u32; 3],
    pub(crate) set_layout: vk::DescriptorSetLayout,
    pub(crate) layout: vk::PipelineLayout,
    pub(crate) raw: vk::Pipeline,
}

impl Pipeline {
    /// Creates the pipeline for `kernel` specialized with `constants`.
    pub fn new<S: SpecConstants>(ctx: &Context, kernel: &Kernel, constants: &S) -> Result<Self> {
        Self::create(ctx.device(), vk::PipelineCache::null(), kernel, &S::map_entries(), constants.bytes())
    }

    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    pub fn local_size(&self) -> [u32; 3] {
        self.local_size
    }

    pub(crate) fn device(&self) -> &Arc<Device> {
        &self.device
    }

    pub(crate) fn create(
        device: &Arc<Device>,
        cache: vk::PipelineCache,
        kernel: &Kernel,
        entries: &[vk::SpecializationMapEntry],
        spec_data: &[u8],
    ) -> Result<Self> {
        let name = kernel.name();
        check_interface(device, kernel)?;
        if let Some(e) = spec::find_out_of_range(entries, spec_data.len()) {
            return Err(Error::InvalidSpecConstants {
                kernel: name,
                constant_id: e.constant_id,
                offset: e.offset,
                size: e.size,
                len: spec_data.len(),
            });
        }
        let words = kernel.spirv.words()?;
        let local_size = kernel.spirv.local_size()?;

        // Each step's object is destroyed by `Partial` if a later step fails.
        let mut partial = Partial { device: Some(&device.raw), ..Default::default() };
        let vkd = &device.raw;

        let bindings: Vec<_> = (0..kernel.buffers())
            .map(|binding| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(binding)
                    .descriptor_type(kernel.descriptor_type(binding))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY (all unsafe calls below): valid device, create infos that outlive each call,
        // handles created here from this device.
        partial.set_layout = unsafe { vkd.create_descriptor_set_layout(&set_info, None) }
            .map_err(|result| Error::CreateDescriptorSetLayout { kernel: name, result })?;

        let push_ranges =
            [vk::PushConstantRange::default().stage_flags(vk::ShaderStageFlags::COMPUTE).offset(0).size(kernel.push_constant_size)];
        let set_layouts = [partial.set_layout];
        let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        if kernel.push_constant_size > 0 {
            layout_info = layout_info.push_constant_ranges(&push_ranges);
        }
        partial.layout = unsafe { vkd.create_pipeline_layout(&layout_info, None) }
            .map_err(|result| Error::CreatePipelineLayout { kernel: name, result })?;

        let module_info = vk::ShaderModuleCreateInfo::default().code(&words);
        partial.module =
            unsafe { vkd.create_shader_module(&module_info, None) }.map_err(|result| Error::CreateShaderModule { kernel: name, result })?;

        let specialization = vk::SpecializationInfo::default().map_entries(entries).data(spec_data);
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(partial.module)
            .name(c"main")
            .specialization_info(&specialization);
        let info = [vk::ComputePipelineCreateInfo::default().stage(stage).layout(partial.layout)];
        let raw = match unsafe { vkd.create_compute_pipelines(cache, &info, None) } {
            Ok(pipelines) => pipelines[0],
            Err((pipelines, result)) => {
                // A failed call may still have created some of the pipelines it was asked for.
                for p in pipelines.into_iter().filter(|p| *p != vk::Pipeline::null()) {
                    unsafe { vkd.destroy_pipeline(p, None) };
                }
                return Err(Error::CreatePipeline { kernel: name, result });
            }
        };
        let (set_layout, layout) = partial.finish();
        Ok(Self { device: device.clone(), kernel: *kernel, local_size, set_layout, layout, raw })
    }
}

/// Checks the interface against the limits before any Vulkan call, so a bad kernel description
/// is a named error rather than a validation failure or a driver crash.
fn check_interface(device: &Device, kernel: &Kernel) -> Result<()> {
    let name = kernel.name();
    let size = kernel.push_constant_size;
    if size > MAX_PUSH_CONSTANT_SIZE {
        return Err(Error::PushConstantsTooLarge { kernel: name, size, max: MAX_PUSH_CONSTANT_SIZE });
    }
    if !size.is_multiple_of(4) {
        return Err(Error::PushConstantsMisaligned { kernel: name, size });
    }
    let max = device.properties.limits.max_per_stage_descriptor_storage_buffers;
    if kernel.storage_buffers > max {
        return Err(Error::TooManyBuffers { kernel: name, count: kernel.storage_buffers, max });
    }
    let max = device.properties.limits.max_per_stage_descriptor_uniform_buffers;
    if kernel.uniform_buffers > max {
        return Err(Error::TooManyUniformBuffers { kernel: name, count: kernel.uniform_buffers, max });
    }
    Ok(())
}

/// Objects of a pipeline under construction. Dropping it destroys those it still holds; on
/// success `finish` hands the layouts over and destroys only the shader module, which a created
/// pipeline no longer needs.
#[derive(Default)]
struct Partial<'a> {
    device: Option<&'a ash::Device>,
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    module: vk::ShaderModule,
}

impl<'a> Partial<'a> {
    fn finish(mut self) -> (vk::DescriptorSetLayout, vk::PipelineLayout) {
        let set_layout = std::mem::take(&mut self.set_layout);
        let layout = std::mem::take(&mut self.layout);
        (set_layout, layout)
    }
}

impl Drop for Partial<'_> {
    fn drop(&mut self) {
        let Some(vkd) = self.device else { return };
        // SAFETY: each handle is null or was created from this device and is used by nothing
        // (a pipeline that was created keeps only the layouts, taken by finish()).
        unsafe {
            if self.module != vk::ShaderModule::null() {
                vkd.destroy_shader_module(self.module, None);
            }
            if self.layout != vk::PipelineLayout::null() {
                vkd.destroy_pipeline_layout(self.layout, None);
            }
            if self.set_layout != vk::DescriptorSetLayout::null() {
                vkd.destroy_descriptor_set_layout(self.set_layout, None);
            }
        }
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: dispatches complete before returning, so no command buffer still uses the
        // pipeline; the device outlives us through the Arc. Reverse creation order.
        unsafe {
            let vkd = &self.device.raw;
            vkd.destroy_pipeline(self.raw, None);
            vkd.destroy_pipeline_layout(self.layout, None);
            vkd.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline").field("kernel", &self.kernel.name()).field("local_size", &self.local_size).finish_non_exhaustive()
    }
}
