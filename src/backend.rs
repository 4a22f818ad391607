//! Where the kernels run: the GPU (WGSL through wgpu) or the CPU twins, and the rule of
//! `--backend auto`. A core type of the library, used by rectification and matching alike.

/// Where rectification runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// WGSL kernels on a wgpu adapter (lavapipe without a GPU).
    #[default]
    Gpu,
    /// Rust on all cores (rayon): the CPU twins.
    Cpu,
}

/// The backend `--backend auto` picks, with one line saying why: the GPU, unless the only
/// adapter is a software rasterizer (`DeviceType::Cpu`, e.g. lavapipe's llvmpipe), where the
/// CPU backend of the same binary is 3–5× faster (`bench`), or there is no adapter at all.
pub fn auto_backend() -> (Backend, String) {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    match pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())) {
        Ok(adapter) => {
            let info = adapter.get_info();
            if info.device_type == wgpu::DeviceType::Cpu {
                (
                    Backend::Cpu,
                    format!(
                        "backend: cpu ({} is a software rasterizer, where the CPU backend is faster; option `backend` gpu forces it)",
                        info.name
                    ),
                )
            } else {
                (Backend::Gpu, format!("backend: gpu ({})", info.name))
            }
        }
        Err(e) => (Backend::Cpu, format!("backend: cpu (no GPU adapter: {e})")),
    }
}
