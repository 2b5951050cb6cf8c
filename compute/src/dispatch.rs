//! Recording and submitting dispatches: one command buffer, one fence, descriptor sets and
//! timestamp queries, reused by every submission of a context.

use std::sync::Arc;

use ash::vk;

use crate::buffer::Buffer;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::pipeline::Pipeline;
use crate::pod::{bytes_of, Pod};

/// One dispatch of a pipeline over a `width` x `height` grid of invocations (pixels), rounded up
/// to whole workgroups. `buffers[i]` is bound at `binding = i`.
#[derive(Clone, Copy, Debug)]
pub struct Dispatch<'a> {
    pub pipeline: &'a Pipeline,
    pub buffers: &'a [&'a Buffer],
    /// Exactly the kernel's `push_constant_size` bytes.
    pub push_constants: &'a [u8],
    pub width: u32,
    pub height: u32,
}

impl<'a> Dispatch<'a> {
    pub fn new(pipeline: &'a Pipeline, buffers: &'a [&'a Buffer], width: u32, height: u32) -> Self {
        Self { pipeline, buffers, push_constants: &[], width, height }
    }

    /// Sets the push constants from a `#[repr(C)]` value laid out like the GLSL block.
    pub fn push<P: Pod>(mut self, constants: &'a P) -> Self {
        self.push_constants = bytes_of(constants);
        self
    }
}

/// Per-context submission state; the context keeps it behind a mutex.
pub(crate) struct Submitter {
    device: Arc<Device>,
    queue: vk::Queue,
    command_pool: vk::CommandPool,
    command_buffer: vk::CommandBuffer,
    fence: vk::Fence,
    descriptor_pool: vk::DescriptorPool,
    set_capacity: u32,
    /// Storage and uniform descriptors the pool holds.
    descriptor_capacity: [u32; 2],
    /// Null when the queue has no timestamps.
    query_pool: vk::QueryPool,
    query_capacity: u32,
    /// Nanoseconds per timestamp tick and the mask of valid bits; None without timestamps.
    timestamps: Option<(f64, u64)>,
    /// Set when waiting failed: the command buffer may still be pending, so it must not be reused.
    lost: bool,
}

impl Submitter {
    pub(crate) fn new(device: &Arc<Device>) -> Result<Self> {
        let vkd = &device.raw;
        let timestamps = timestamp_scale(device);
        // Every handle starts null; if a step fails, Drop destroys those already made.
        let mut s = Self {
            device: device.clone(),
            // SAFETY: the family and index 0 were requested at device creation.
            queue: unsafe { vkd.get_device_queue(device.queue_family, 0) },
            command_pool: vk::CommandPool::null(),
            command_buffer: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            descriptor_pool: vk::DescriptorPool::null(),
            set_capacity: 0,
            descriptor_capacity: [0, 0],
            query_pool: vk::QueryPool::null(),
            query_capacity: 0,
            timestamps,
            lost: false,
        };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER)
            .queue_family_index(device.queue_family);
        // SAFETY (all calls below): valid device and create infos.
        s.command_pool = unsafe { vkd.create_command_pool(&pool_info, None) }.map_err(Error::CreateCommandPool)?;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(s.command_pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        s.command_buffer = unsafe { vkd.allocate_command_buffers(&alloc) }.map_err(Error::AllocateCommandBuffers)?[0];
        s.fence = unsafe { vkd.create_fence(&vk::FenceCreateInfo::default(), None) }.map_err(Error::CreateFence)?;
        // Room for a frame's worth of light dispatches; grows on demand.
        s.reserve(16, [16 * 8, 16])?;
        Ok(s)
    }

    pub(crate) fn timestamps_supported(&self) -> bool {
        self.timestamps.is_some()
    }

    /// Records `dispatches` into one command buffer, runs it and waits for it. Returns each
    /// dispatch's GPU time in nanoseconds, or None when the queue has no timestamps.
    pub(crate) fn submit(&mut self, dispatches: &[Dispatch]) -> Result<Option<Vec<u64>>> {
        if self.lost {
            return Err(Error::WaitForFence(vk::Result::ERROR_DEVICE_LOST));
        }
        let groups = dispatches.iter().map(|d| validate(&self.device, d)).collect::<Result<Vec<_>>>()?;
        if dispatches.is_empty() {
            return Ok(self.timestamps.map(|_| Vec::new()));
        }
        let count = dispatches.len() as u32;
        let kernels = || dispatches.iter().map(|d| d.pipeline.kernel());
        let descriptors = [kernels().map(|k| k.storage_buffers).sum(), kernels().map(|k| k.uniform_buffers).sum()];
        self.reserve(count, descriptors)?;

        let sets = self.write_descriptor_sets(dispatches)?;
        self.record(dispatches, &groups, &sets)?;
        self.run()?;
        self.read_timestamps(count)
    }

    /// Makes the descriptor pool and query pool big enough for `sets` dispatches binding
    /// `descriptors` buffers in all (storage, uniform).
    fn reserve(&mut self, sets: u32, descriptors: [u32; 2]) -> Result<()> {
        let vkd = &self.device.raw;
        let [storage, uniform] = descriptors;
        let [have_storage, have_uniform] = self.descriptor_capacity;
        if sets > self.set_capacity || storage > have_storage || uniform > have_uniform {
            let sets = sets.max(self.set_capacity * 2);
            let storage = storage.max(have_storage * 2).max(1);
            let uniform = uniform.max(have_uniform * 2).max(1);
            let descriptors = storage + uniform;
            let sizes = [
                vk::DescriptorPoolSize { ty: vk::DescriptorType::STORAGE_BUFFER, descriptor_count: storage },
                vk::DescriptorPoolSize { ty: vk::DescriptorType::UNIFORM_BUFFER, descriptor_count: uniform },
            ];
            let info = vk::DescriptorPoolCreateInfo::default().max_sets(sets).pool_sizes(&sizes);
            // SAFETY: the old pool's sets belong to no pending command buffer (every submission
            // is waited for), so the pool may go.
            let pool = unsafe { vkd.create_descriptor_pool(&info, None) }.map_err(|result| Error::CreateDescriptorPool {
                sets,
                descriptors,
                result,
            })?;
            unsafe { vkd.destroy_descriptor_pool(self.descriptor_pool, None) };
            self.descriptor_pool = pool;
            self.set_capacity = sets;
            self.descriptor_capacity = [storage, uniform];
        }
        if self.timestamps.is_some() && sets > self.query_capacity {
            let capacity = sets.max(self.query_capacity * 2);
            let count = 2 * capacity;
            let info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(count);
            // SAFETY: as above, no pending command buffer uses the old query pool.
            let pool = unsafe { vkd.create_query_pool(&info, None) }.map_err(|result| Error::CreateQueryPool { count, result })?;
            unsafe { vkd.destroy_query_pool(self.query_pool, None) };
            self.query_pool = pool;
            self.query_capacity = capacity;
        }
        Ok(())
    }

    fn write_descriptor_sets(&mut self, dispatches: &[Dispatch]) -> Result<Vec<vk::DescriptorSet>> {
        let vkd = &self.device.raw;
        // SAFETY: the pool's sets are used by no pending command buffer.
        unsafe { vkd.reset_descriptor_pool(self.descriptor_pool, vk::DescriptorPoolResetFlags::empty()) }
            .map_err(Error::ResetDescriptorPool)?;
        let layouts: Vec<_> = dispatches.iter().map(|d| d.pipeline.set_layout).collect();
        let alloc = vk::DescriptorSetAllocateInfo::default().descriptor_pool(self.descriptor_pool).set_layouts(&layouts);
        let sets = unsafe { vkd.allocate_descriptor_sets(&alloc) }
            .map_err(|result| Error::AllocateDescriptorSets { count: layouts.len() as u32, result })?;

        // All buffer infos first, so the writes can point into a vector that no longer moves.
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = dispatches
            .iter()
            .flat_map(|d| d.buffers.iter())
            .map(|b| [vk::DescriptorBufferInfo { buffer: b.raw, offset: 0, range: vk::WHOLE_SIZE }])
            .collect();
        let mut writes = Vec::with_capacity(infos.len());
        let mut next = infos.iter();
        for (d, &set) in dispatches.iter().zip(&sets) {
            let kernel = d.pipeline.kernel();
            for binding in 0..d.buffers.len() as u32 {
                let info = next.next().expect("one info per bound buffer");
                writes.push(
                    vk::WriteDescriptorSet::default()
                        .dst_set(set)
                        .dst_binding(binding)
                        .descriptor_type(kernel.descriptor_type(binding))
                        .buffer_info(info),
                );
            }
        }
        // SAFETY: sets, buffers and infos are valid and outlive the call.
        unsafe { vkd.update_descriptor_sets(&writes, &[]) };
        Ok(sets)
    }

    fn record(&mut self, dispatches: &[Dispatch], groups: &[[u32; 2]], sets: &[vk::DescriptorSet]) -> Result<()> {
        let vkd = &self.device.raw;
        let cb = self.command_buffer;
        let timestamps = self.timestamps.is_some();
        // Writes of one dispatch must be visible to the next (a light's output read by the
        // reduction), and all of them to the host once the fence signals: a fence alone makes
        // device writes available to the device, not to host reads (Vulkan 1.2, 7.9 "Host Write
        // Ordering Guarantees" / 7.1 memory dependencies), hence the final barrier to HOST.
        let between = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::SHADER_WRITE)
            .dst_access_mask(vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE)];
        let to_host =
            [vk::MemoryBarrier::default().src_access_mask(vk::AccessFlags::SHADER_WRITE).dst_access_mask(vk::AccessFlags::HOST_READ)];
        // SAFETY: the command buffer is not pending (the previous submission was waited for);
        // every handle recorded is valid and outlives the submission, which completes before
        // submit() returns while the caller's borrows keep pipelines and buffers alive.
        unsafe {
            vkd.reset_command_buffer(cb, vk::CommandBufferResetFlags::empty()).map_err(Error::ResetCommandBuffer)?;
            let begin = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            vkd.begin_command_buffer(cb, &begin).map_err(Error::BeginCommandBuffer)?;
            if timestamps {
                vkd.cmd_reset_query_pool(cb, self.query_pool, 0, 2 * dispatches.len() as u32);
            }
            for (i, ((d, g), &set)) in dispatches.iter().zip(groups).zip(sets).enumerate() {
                if i > 0 {
                    vkd.cmd_pipeline_barrier(
                        cb,
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::DependencyFlags::empty(),
                        &between,
                        &[],
                        &[],
                    );
                }
                let layout = d.pipeline.layout;
                vkd.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, d.pipeline.raw);
                vkd.cmd_bind_descriptor_sets(cb, vk::PipelineBindPoint::COMPUTE, layout, 0, &[set], &[]);
                if !d.push_constants.is_empty() {
                    vkd.cmd_push_constants(cb, layout, vk::ShaderStageFlags::COMPUTE, 0, d.push_constants);
                }
                // COMPUTE_SHADER for both stamps: the first is written once earlier dispatches
                // have finished their compute work, so consecutive intervals do not overlap.
                let q = 2 * i as u32;
                if timestamps {
                    vkd.cmd_write_timestamp(cb, vk::PipelineStageFlags::COMPUTE_SHADER, self.query_pool, q);
                }
                vkd.cmd_dispatch(cb, g[0], g[1], 1);
                if timestamps {
                    vkd.cmd_write_timestamp(cb, vk::PipelineStageFlags::COMPUTE_SHADER, self.query_pool, q + 1);
                }
            }
            vkd.cmd_pipeline_barrier(
                cb,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &to_host,
                &[],
                &[],
            );
            vkd.end_command_buffer(cb).map_err(Error::EndCommandBuffer)?;
        }
        Ok(())
    }

    /// Submits the recorded command buffer and waits for it. Host writes to the (coherent) buffers
    /// made before this are visible to the GPU: vkQueueSubmit is a host-to-device memory
    /// dependency by itself.
    fn run(&mut self) -> Result<()> {
        let vkd = &self.device.raw;
        let command_buffers = [self.command_buffer];
        let submit = [vk::SubmitInfo::default().command_buffers(&command_buffers)];
        // SAFETY: the fence is not in use by a pending submission; the queue is externally
        // synchronised by the context's mutex around this Submitter.
        unsafe {
            vkd.reset_fences(&[self.fence]).map_err(Error::ResetFence)?;
            if let Err(result) = vkd.queue_submit(self.queue, &submit, self.fence) {
                // Other failures leave the command buffer and fence untouched (Vulkan 1.2,
                // vkQueueSubmit); a lost device leaves them pending forever.
                self.lost = result == vk::Result::ERROR_DEVICE_LOST;
                return Err(Error::QueueSubmit(result));
            }
            // No timeout: a hung GPU is reported by the driver as VK_ERROR_DEVICE_LOST.
            if let Err(result) = vkd.wait_for_fences(&[self.fence], true, u64::MAX) {
                self.lost = true;
                return Err(Error::WaitForFence(result));
            }
        }
        Ok(())
    }

    fn read_timestamps(&self, count: u32) -> Result<Option<Vec<u64>>> {
        let Some((ns_per_tick, mask)) = self.timestamps else {
            return Ok(None);
        };
        let mut stamps = vec![0u64; 2 * count as usize];
        // SAFETY: the queries were written by the completed submission.
        unsafe {
            self.device.raw.get_query_pool_results(
                self.query_pool,
                0,
                &mut stamps,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(Error::GetQueryPoolResults)?;
        let times = stamps
            .chunks_exact(2)
            // Only timestampValidBits bits count; the subtraction wraps with them.
            .map(|pair| (pair[1].wrapping_sub(pair[0]) & mask) as f64 * ns_per_tick)
            .map(|ns| ns.round() as u64)
            .collect();
        Ok(Some(times))
    }
}

/// Nanoseconds per tick (`timestampPeriod`) and the valid-bit mask, when the queue family has
/// timestamps (`timestampValidBits` > 0; `timestampComputeAndGraphics` only promises that every
/// graphics and compute family has them).
fn timestamp_scale(device: &Device) -> Option<(f64, u64)> {
    let bits = device.timestamp_valid_bits;
    let period = device.properties.limits.timestamp_period;
    if bits == 0 || period <= 0.0 {
        return None;
    }
    let mask = if bits >= 64 { u64::MAX } else { (1u64 << bits) - 1 };
    Some((f64::from(period), mask))
}

/// Checks one dispatch against its kernel and the device; returns its workgroup counts.
fn validate(device: &Arc<Device>, d: &Dispatch) -> Result<[u32; 2]> {
    let kernel = d.pipeline.kernel();
    let name = kernel.name();
    if !Arc::ptr_eq(d.pipeline.device(), device) {
        return Err(Error::ForeignResource { what: "pipeline" });
    }
    if d.buffers.iter().any(|b| !Arc::ptr_eq(b.device(), device)) {
        return Err(Error::ForeignResource { what: "buffer" });
    }
    if d.buffers.len() != kernel.buffers() as usize {
        return Err(Error::BufferCount { kernel: name, expected: kernel.buffers(), got: d.buffers.len() });
    }
    // A uniform buffer is bound whole, and a device reads at most maxUniformBufferRange of it.
    let max = device.properties.limits.max_uniform_buffer_range;
    for (binding, b) in d.buffers.iter().enumerate().skip(kernel.storage_buffers as usize) {
        if b.size() > u64::from(max) {
            return Err(Error::UniformBufferTooLarge { kernel: name, binding: binding as u32, size: b.size(), max });
        }
    }
    if d.push_constants.len() != kernel.push_constant_size as usize {
        return Err(Error::PushConstantsSize { kernel: name, expected: kernel.push_constant_size, got: d.push_constants.len() });
    }
    let [lx, ly, _] = d.pipeline.local_size();
    let groups = [d.width.div_ceil(lx), d.height.div_ceil(ly)];
    let limit = device.properties.limits.max_compute_work_group_count;
    let max = [limit[0], limit[1]];
    if groups[0] > max[0] || groups[1] > max[1] {
        return Err(Error::GridTooLarge { kernel: name, width: d.width, height: d.height, groups, max });
    }
    Ok(groups)
}

impl Drop for Submitter {
    fn drop(&mut self) {
        // SAFETY: the context waited for the device to go idle before dropping us, so nothing
        // is pending; null handles are ignored by vkDestroy*. The command buffer goes with its
        // pool. Reverse creation order.
        unsafe {
            let vkd = &self.device.raw;
            vkd.destroy_query_pool(self.query_pool, None);
            vkd.destroy_descriptor_pool(self.descriptor_pool, None);
            vkd.destroy_fence(self.fence, None);
            vkd.destroy_command_pool(self.command_pool, None);
        }
    }
}
