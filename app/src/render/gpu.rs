//! The wgpu device every front-end shares: a real GPU when there is one, else Mesa's
//! llvmpipe (GL/EGL) or lavapipe (Vulkan).

use std::fmt;

/// Which wgpu backend to ask for (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Vulkan, then GL (wgpu's order), honouring WGPU_BACKEND when set.
    Auto,
    /// Vulkan only (Mesa's lavapipe without a GPU).
    Vulkan,
    /// OpenGL through EGL only (Mesa's llvmpipe without a GPU).
    Gl,
}

impl Backend {
    fn backends(self) -> wgpu::Backends {
        match self {
            Backend::Auto => wgpu::Backends::VULKAN | wgpu::Backends::GL,
            Backend::Vulkan => wgpu::Backends::VULKAN,
            Backend::Gl => wgpu::Backends::GL,
        }
    }

    /// The Debian package that provides an adapter for this backend on a machine
    /// without a GPU.
    fn package_hint(self) -> &'static str {
        match self {
            Backend::Vulkan => "install Mesa's lavapipe: apt-get install mesa-vulkan-drivers",
            Backend::Gl => "install Mesa's llvmpipe: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri",
            Backend::Auto => "install Mesa's software drivers: apt-get install mesa-vulkan-drivers libegl-mesa0 libgl1-mesa-dri",
        }
    }
}

/// What was found, for run.json and the HUD.
#[derive(Clone, Debug)]
pub struct AdapterInfo {
    pub backend: String,
    pub name: String,
    pub driver: String,
}

impl fmt::Display for AdapterInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} on {} ({})", self.name, self.backend, self.driver)
    }
}

/// The adapter and device (the instance that found them may be dropped: wgpu's objects
/// keep what they need alive).
pub struct Gpu {
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: AdapterInfo,
}

impl Gpu {
    /// An instance for `backend`; `display` (a window's display handle) is needed by GL
    /// in a window.
    pub fn instance<D>(backend: Backend, display: Option<D>) -> wgpu::Instance
    where
        D: wgpu::rwh::HasDisplayHandle + fmt::Debug + Send + Sync + 'static,
    {
        // Mesa's Vulkan device-select layer connects to Wayland to find the default GPU and
        // prints "XDG_RUNTIME_DIR is invalid" where there is none; without a Wayland
        // session it has nothing to choose by (wgpu chooses by power preference).
        if std::env::var_os("WAYLAND_DISPLAY").is_none() && std::env::var_os("NODEVICE_SELECT").is_none() {
            std::env::set_var("NODEVICE_SELECT", "1");
        }
        let mut desc = match display {
            Some(d) => wgpu::InstanceDescriptor::new_with_display_handle(Box::new(d)),
            None => wgpu::InstanceDescriptor::new_without_display_handle(),
        };
        desc.backends = backend.backends();
        if backend == Backend::Auto {
            desc = desc.with_env();
        }
        wgpu::Instance::new(desc)
    }

    /// Finds an adapter (compatible with `surface` when given) and opens a device.
    pub fn new(backend: Backend, instance: wgpu::Instance, surface: Option<&wgpu::Surface<'_>>) -> Result<Self, String> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: surface,
            ..Default::default()
        }))
        .map_err(|e| format!("no graphics adapter for backend {backend:?} ({e}); {}", backend.package_hint()))?;
        let ai = adapter.get_info();
        let info = AdapterInfo { backend: format!("{:?}", ai.backend).to_lowercase(), name: ai.name.clone(), driver: ai.driver_info.clone() };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("qlmpvic"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| format!("{info}: cannot open the device: {e}"))?;
        Ok(Gpu { adapter, device, queue, info })
    }

    /// A device for offscreen work. `Auto` tries Vulkan alone first and GL only when that
    /// finds nothing (probing GL's EGL platforms prints warnings on machines without
    /// Wayland), unless WGPU_BACKEND chooses.
    pub fn headless(backend: Backend) -> Result<Self, String> {
        let make = |b| Self::new(b, Self::instance::<winit::event_loop::OwnedDisplayHandle>(b, None), None);
        match backend {
            Backend::Auto if std::env::var_os("WGPU_BACKEND").is_none() => make(Backend::Vulkan)
                .or_else(|_| make(Backend::Gl))
                .map_err(|_| format!("no graphics adapter for backend Auto; {}", Backend::Auto.package_hint())),
            b => make(b),
        }
    }
}
