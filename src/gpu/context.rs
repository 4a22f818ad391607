//! A headless wgpu device (lavapipe on a machine without a GPU).

use crate::error::{Error, Result};

/// A device and queue with the adapter they came from.
#[derive(Debug, Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// Open the default adapter without a window (any backend wgpu finds; on a machine
    /// without a GPU, Mesa's lavapipe: `apt-get install mesa-vulkan-drivers`).
    pub fn headless() -> Result<Self> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())).map_err(|e| {
                Error::NoAdapter(format!(
                    "{e}; install a Vulkan driver (on Debian: apt-get install mesa-vulkan-drivers libvulkan1)"
                ))
            })?;
        let adapter_info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("fisheye-stereo"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| Error::NoAdapter(format!("{}: cannot open a device: {e}", adapter_info.name)))?;
        Ok(GpuContext { device, queue, adapter_info })
    }

    /// One line naming the adapter, for logs.
    pub fn describe(&self) -> String {
        let i = &self.adapter_info;
        format!("{} ({:?}, {:?}, driver {} {})", i.name, i.device_type, i.backend, i.driver, i.driver_info)
    }
}

/// Wait for all submitted work.
pub(crate) fn wait(device: &wgpu::Device) -> Result<()> {
    device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| Error::Gpu(format!("poll: {e}")))
}

/// Copy a GPU buffer's first `size` bytes back to the CPU.
pub(crate) fn read_buffer(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u8>> {
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("fisheye-stereo readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
    encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
    queue.submit([encoder.finish()]);
    map_and_read(device, &staging)
}

pub(crate) fn map_and_read(device: &wgpu::Device, staging: &wgpu::Buffer) -> Result<Vec<u8>> {
    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    wait(device)?;
    rx.recv()
        .map_err(|_| Error::Gpu("buffer map callback was dropped".into()))?
        .map_err(|e| Error::Gpu(format!("map: {e}")))?;
    let bytes = staging.slice(..).get_mapped_range().map_err(|e| Error::Gpu(format!("mapped range: {e:?}")))?.to_vec();
    staging.unmap();
    Ok(bytes)
}
