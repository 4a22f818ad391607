//! Lower bounds of the sampling kernel on the device at hand (`shaders/bench_floor.wgsl`),
//! for `fisheye-stereo bench`: the same dispatch and output as the RGBA sampling kernel with
//! less work per pixel. Measures only; the output is read back only by a test.

use crate::error::Result;
use crate::gpu::context::{read_buffer, wait};
use crate::gpu::params::FloorParams;
use crate::gpu::rectifier::{pipeline, storage_entry, texture_entry, uniform_entry, WORKGROUP};
use crate::gpu::shaders::Kernel;
use wgpu::util::DeviceExt;

/// Which reduced kernel to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloorKernel {
    /// One packed word per output pixel and nothing else.
    Store,
    /// Four `textureLoad`s at a position computed from the pixel, the bilinear blend, the store.
    Bilinear,
}

/// The reduced kernels bound to a pair of RGBA input textures.
pub struct SamplingFloor {
    device: wgpu::Device,
    queue: wgpu::Queue,
    store: wgpu::ComputePipeline,
    bilinear: wgpu::ComputePipeline,
    binds: Vec<wgpu::BindGroup>,
    groups: [u32; 2],
    outputs: Vec<wgpu::Buffer>,
}

impl SamplingFloor {
    /// For a pair of inputs and an output of `size` pixels per camera.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, inputs: [&wgpu::Texture; 2], size: [u32; 2]) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("bench_floor layout"),
            entries: &[uniform_entry(0), texture_entry(1), storage_entry(2, false)],
        });
        let store = pipeline(device, Kernel::BenchFloor, "floor_store", &layout, &[]);
        let bilinear = pipeline(device, Kernel::BenchFloor, "floor_bilinear", &layout, &[]);
        let mut binds = Vec::new();
        let mut outputs = Vec::new();
        for input in inputs {
            let params =
                FloorParams { width: size[0], height: size[1], src_width: input.width(), src_height: input.height() };
            let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("bench_floor params"),
                contents: bytemuck::bytes_of(&params),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            let out = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("bench_floor output"),
                size: size[0] as u64 * size[1] as u64 * 4,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let view = input.create_view(&wgpu::TextureViewDescriptor::default());
            binds.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("bench_floor bind group"),
                layout: &layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&view) },
                    wgpu::BindGroupEntry { binding: 2, resource: out.as_entire_binding() },
                ],
            }));
            outputs.push(out);
        }
        SamplingFloor {
            device: device.clone(),
            queue: queue.clone(),
            store,
            bilinear,
            binds,
            groups: [size[0].div_ceil(WORKGROUP[0]), size[1].div_ceil(WORKGROUP[1])],
            outputs,
        }
    }

    /// The words the last run wrote for camera `index` (0 left, 1 right), for tests.
    pub fn read_output(&self, index: usize) -> Result<Vec<u32>> {
        let buffer = &self.outputs[index];
        let bytes = read_buffer(&self.device, &self.queue, buffer, buffer.size())?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }

    /// Run the kernel on both cameras in one submission and wait.
    pub fn run(&self, kernel: FloorKernel) -> Result<()> {
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("floor") });
        {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("floor"), timestamp_writes: None });
            pass.set_pipeline(match kernel {
                FloorKernel::Store => &self.store,
                FloorKernel::Bilinear => &self.bilinear,
            });
            for bind in &self.binds {
                pass.set_bind_group(0, bind, &[]);
                pass.dispatch_workgroups(self.groups[0], self.groups[1], 1);
            }
        }
        self.queue.submit([encoder.finish()]);
        wait(&self.device)
    }
}
