//! Getting a GPU: the adapter, its device and queue, and what it is.

use std::sync::Arc;

/// Which adapters may be taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterChoice {
    /// A hardware GPU only (what `--backend auto` wants: the software
    /// rasteriser is slower than the CPU kernel).
    Hardware,
    /// Any adapter, the software one (Mesa's llvmpipe) included (`--backend gpu`, the tests).
    Any,
}

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found{}: install a Vulkan driver (Mesa's software one: `apt-get install mesa-vulkan-drivers`) or use `--backend cpu`",
        if *.0 == AdapterChoice::Hardware { " other than a software one" } else { "" }
    )]
    NoAdapter(AdapterChoice),
    #[error("the GPU adapter `{adapter}` refused a device: {err}")]
    Device { adapter: String, err: String },
    #[error("the GPU cannot hold this model: {0}")]
    TooLarge(String),
    #[error("GPU error: {0}")]
    Other(String),
}

/// A device ready for the simulation and the renderer.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

impl Gpu {
    /// Open a device on the best adapter allowed (`WGPU_BACKEND` and
    /// `WGPU_ADAPTER_NAME` narrow the search, as in every wgpu program).
    pub fn new(choice: AdapterChoice) -> Result<Arc<Gpu>, GpuError> {
        Gpu::new_on(choice, wgpu::Backends::all())
    }

    /// [`Gpu::new`] among the adapters of some graphics APIs only (the
    /// tests hold the GL backend to the same bits as Vulkan).
    pub fn new_on(choice: AdapterChoice, backends: wgpu::Backends) -> Result<Arc<Gpu>, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapters = pollster::block_on(instance.enumerate_adapters(backends));
        let software = |a: &wgpu::Adapter| a.get_info().device_type == wgpu::DeviceType::Cpu;
        // the kind of device first, then the native compute APIs before GL
        // (one choice every run, whatever order the drivers enumerate in)
        let rank = |a: &wgpu::Adapter| {
            let info = a.get_info();
            let kind = match info.device_type {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                wgpu::DeviceType::Other => 3,
                wgpu::DeviceType::Cpu => 4,
            };
            let api = match info.backend {
                wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
                _ => 1,
            };
            (kind, api)
        };
        let name_filter = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
        let adapter = adapters
            .into_iter()
            .filter(|a| choice == AdapterChoice::Any || !software(a))
            .filter(|a| name_filter.as_ref().is_none_or(|n| a.get_info().name.to_lowercase().contains(n)))
            .filter(|a| a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS))
            .min_by_key(rank)
            .ok_or(GpuError::NoAdapter(choice))?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("phyxel"),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device { adapter: info.name.clone(), err: e.to_string() })?;
        Ok(Arc::new(Gpu { device, queue, info, limits }))
    }

    /// Whether this is a software rasteriser (llvmpipe, WARP, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// "NVIDIA H100 (Vulkan, discrete)".
    pub fn describe(&self) -> String {
        format!("{} ({:?}, {:?})", self.info.name, self.info.backend, self.info.device_type)
    }
}
