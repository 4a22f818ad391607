//! Runs the WGSL trigonometry of `shaders/trig.wgsl` (through `shaders/trig_test.wgsl`),
//! so tests can hold it against f64.

use crate::error::Result;
use crate::gpu::context::{read_buffer, wait, GpuContext};
use crate::gpu::rectifier::storage_pipeline;
use crate::gpu::shaders::Kernel;
use wgpu::util::DeviceExt;

/// For each (x, y): (fs_atan2(y, x), fs_sin(x), fs_cos(x), fs_atan(x)) evaluated on the GPU.
pub fn evaluate_trig(ctx: &GpuContext, args: &[[f32; 2]]) -> Result<Vec<[f32; 4]>> {
    let device = &ctx.device;
    let (pipeline, layout) = storage_pipeline(device, Kernel::TrigTest, "trig_test", &[true, false]);
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("trig args"),
        contents: bytemuck::cast_slice(args),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (args.len() * 16) as u64;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("trig results"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("trig"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: input.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: output.as_entire_binding() },
        ],
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((args.len() as u32).div_ceil(64), 1, 1);
    }
    ctx.queue.submit([encoder.finish()]);
    wait(device)?;
    let bytes = read_buffer(device, &ctx.queue, &output, size)?;
    Ok(bytemuck::cast_slice(&bytes).to_vec())
}
