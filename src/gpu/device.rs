//! Finding an adapter and opening a device on it, headless (no window, no surface).

use std::sync::{Arc, Mutex};

use serde::Serialize;

use super::pipeline::Target;

/// A graphics API wgpu can drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// Vulkan (Linux, Windows, Android; lavapipe on a machine without a GPU).
    Vulkan,
    /// OpenGL / OpenGL ES (through EGL).
    Gl,
    /// Metal (macOS, iOS).
    Metal,
    /// Direct3D 12 (Windows).
    Dx12,
}

impl BackendChoice {
    fn backends(self) -> wgpu::Backends {
        match self {
            BackendChoice::Vulkan => wgpu::Backends::VULKAN,
            BackendChoice::Gl => wgpu::Backends::GL,
            BackendChoice::Metal => wgpu::Backends::METAL,
            BackendChoice::Dx12 => wgpu::Backends::DX12,
        }
    }
}

/// What an adapter says about itself (`refshade gpu --list-adapters`, and the JSON).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct AdapterSummary {
    /// The adapter's name (e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub name: String,
    /// `vulkan`, `gl`, `metal` or `dx12`.
    pub backend: String,
    /// `discrete-gpu`, `integrated-gpu`, `virtual-gpu`, `cpu` or `other`.
    pub device_type: String,
    /// The driver's name.
    pub driver: String,
    /// The driver's version string.
    pub driver_info: String,
    /// The adapter supports timestamp queries (GPU time of a pass).
    pub timestamp_query: bool,
    /// The adapter supports pipeline-statistics queries (shader invocation counts).
    pub pipeline_statistics: bool,
    /// The adapter has `@builtin(primitive_index)` (then Gouraud and Phong are drawn
    /// indexed, one vertex invocation per vertex).
    pub primitive_index: bool,
    /// The formats among the frame's targets (32-bit float colour, 32-bit integer ids,
    /// 32-bit float depth) that the adapter cannot render to; an adapter with any is
    /// never opened (GL drivers without `EXT_color_buffer_float`, e.g.).
    pub unrenderable: Vec<String>,
    /// The limits that decide how a frame is drawn: the largest image side, colour
    /// attachments and their bytes per sample (the passes), and the storage buffer binding
    /// size (the draws).
    pub limits: LimitsSummary,
}

/// The adapter limits refshade's frames depend on.
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
pub struct LimitsSummary {
    /// `max_texture_dimension_2d`.
    pub max_texture_dimension_2d: u32,
    /// `max_color_attachments`.
    pub max_color_attachments: u32,
    /// `max_color_attachment_bytes_per_sample`.
    pub max_color_attachment_bytes_per_sample: u32,
    /// `max_storage_buffer_binding_size`.
    pub max_storage_buffer_binding_size: u64,
    /// `max_buffer_size`.
    pub max_buffer_size: u64,
}

impl LimitsSummary {
    fn of(l: &wgpu::Limits) -> Self {
        LimitsSummary {
            max_texture_dimension_2d: l.max_texture_dimension_2d,
            max_color_attachments: l.max_color_attachments,
            max_color_attachment_bytes_per_sample: l.max_color_attachment_bytes_per_sample,
            max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
            max_buffer_size: l.max_buffer_size,
        }
    }
}

impl AdapterSummary {
    fn of(adapter: &wgpu::Adapter) -> Self {
        let i = adapter.get_info();
        let f = adapter.features();
        AdapterSummary {
            name: i.name,
            backend: i.backend.to_str().to_string(),
            device_type: match i.device_type {
                wgpu::DeviceType::DiscreteGpu => "discrete-gpu",
                wgpu::DeviceType::IntegratedGpu => "integrated-gpu",
                wgpu::DeviceType::VirtualGpu => "virtual-gpu",
                wgpu::DeviceType::Cpu => "cpu",
                wgpu::DeviceType::Other => "other",
            }
            .into(),
            driver: i.driver,
            driver_info: i.driver_info,
            timestamp_query: f.contains(wgpu::Features::TIMESTAMP_QUERY),
            pipeline_statistics: f.contains(wgpu::Features::PIPELINE_STATISTICS_QUERY),
            primitive_index: f.contains(wgpu::Features::PRIMITIVE_INDEX),
            unrenderable: unrenderable(adapter)
                .iter()
                .map(|f| format!("{f:?}"))
                .collect(),
            limits: LimitsSummary::of(&adapter.limits()),
        }
    }

    /// One line: name, backend, type, driver and its version.
    pub fn line(&self) -> String {
        format!(
            "{} [{}, {}] driver {} {}",
            self.name, self.backend, self.device_type, self.driver, self.driver_info
        )
    }

    /// The optional features and the limits, for `--list-adapters`.
    pub fn details(&self) -> String {
        let l = &self.limits;
        let yn = |b: bool| if b { "yes" } else { "no" };
        let unusable = if self.unrenderable.is_empty() {
            String::new()
        } else {
            format!(
                "; unusable: cannot render to {}",
                self.unrenderable.join(", ")
            )
        };
        format!(
            "timestamps {}, pipeline statistics {}, primitive index {}; image side <= {}, {} colour attachments of <= {} bytes per sample, storage bindings <= {} MiB{unusable}",
            yn(self.timestamp_query),
            yn(self.pipeline_statistics),
            yn(self.primitive_index),
            l.max_texture_dimension_2d,
            l.max_color_attachments,
            l.max_color_attachment_bytes_per_sample,
            l.max_storage_buffer_binding_size >> 20
        )
    }
}

/// The formats a frame renders to ([`Target::ALL`]'s and the depth buffer's) that `adapter`
/// does not allow as render attachments.
fn unrenderable(adapter: &wgpu::Adapter) -> Vec<wgpu::TextureFormat> {
    let mut formats: Vec<wgpu::TextureFormat> = Target::ALL.iter().map(|t| t.format()).collect();
    formats.push(wgpu::TextureFormat::Depth32Float);
    formats.sort_by_key(|f| format!("{f:?}"));
    formats.dedup();
    formats
        .into_iter()
        .filter(|&f| {
            !adapter
                .get_texture_format_features(f)
                .allowed_usages
                .contains(wgpu::TextureUsages::RENDER_ATTACHMENT)
        })
        .collect()
}

/// Why no device could be opened, or a device failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter at all, or none that matches the filters.
    #[error("no GPU adapter{}: {}", filter_text(.wanted), found_text(.found))]
    NoAdapter {
        /// The `--adapter` / `--backend` filters given.
        wanted: Vec<String>,
        /// Every adapter found (one line each).
        found: Vec<String>,
    },
    /// The scene or the frame needs more than the adapter allows.
    #[error("{what} needs {needed} but the adapter's limit {limit} is {allowed}")]
    Limit {
        /// What was being drawn.
        what: String,
        /// The limit's wgpu name.
        limit: &'static str,
        /// What it would take.
        needed: u64,
        /// What the adapter allows.
        allowed: u64,
    },
    /// The driver refused to open a device, or reported an error.
    #[error("the GPU driver reported: {0}")]
    Driver(String),
    /// The adapter cannot render to a format the frame needs.
    #[error(
        "the GPU adapter {adapter} cannot render to {}, which refshade's frame writes (f32 \
         colour and depth, u32 ids); choose another with --adapter or --backend (refshade gpu \
         --list-adapters lists them)",
        .formats.join(", ")
    )]
    Unusable {
        /// The adapter's line ([`AdapterSummary::line`]).
        adapter: String,
        /// The formats it cannot render to.
        formats: Vec<String>,
    },
    /// The device was lost (reset, removed, or a timeout).
    #[error("the GPU device was lost: {0}")]
    Lost(String),
}

fn filter_text(wanted: &[String]) -> String {
    if wanted.is_empty() {
        String::new()
    } else {
        format!(" matching {}", wanted.join(" and "))
    }
}

fn found_text(found: &[String]) -> String {
    if found.is_empty() {
        "wgpu found none (on Linux without a GPU, install Mesa's lavapipe: apt-get install \
         mesa-vulkan-drivers)"
            .into()
    } else {
        format!("found {}", found.join("; "))
    }
}

/// Which adapter to take.
#[derive(Clone, Debug, Default)]
pub struct AdapterFilter {
    /// A case-insensitive substring of the adapter's name.
    pub name: Option<String>,
    /// Only this API.
    pub backend: Option<BackendChoice>,
}

fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    // validation layers are for development; they need the Vulkan SDK and slow every call
    desc.flags = wgpu::InstanceFlags::empty();
    if backends.contains(wgpu::Backends::GL) {
        GL_LOADED.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    wgpu::Instance::new(desc)
}

static GL_LOADED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether this process has made a wgpu instance with the GL backend (which loads the GL
/// driver, whose library destructors the `refshade` binary then skips at exit).
pub fn gl_loaded() -> bool {
    GL_LOADED.load(std::sync::atomic::Ordering::Relaxed)
}

/// Every adapter wgpu finds, on every API compiled in (or the one named).
pub fn list_adapters(backend: Option<BackendChoice>) -> Vec<AdapterSummary> {
    let backends = backend.map_or(wgpu::Backends::all(), |b| b.backends());
    let inst = instance(backends);
    pollster::block_on(inst.enumerate_adapters(backends))
        .iter()
        .map(AdapterSummary::of)
        .collect()
}

/// An open device: the adapter, its device and queue, and what it can do.
pub struct Gpu {
    /// What the adapter says about itself.
    pub adapter: AdapterSummary,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The limits the device was opened with (the adapter's own: the scene decides what it
    /// needs, and a frame is split or refused against these).
    pub limits: wgpu::Limits,
    /// Timestamp queries are enabled.
    pub timestamps: bool,
    /// Pipeline-statistics queries are enabled.
    pub statistics: bool,
    /// `@builtin(primitive_index)` is enabled.
    pub primitive_index: bool,
    /// The first device-lost or uncaptured error the driver reported.
    fault: Arc<Mutex<Option<GpuError>>>,
}

impl Gpu {
    /// Opens the first adapter that passes `filter`, preferring real GPUs (discrete, then
    /// integrated, virtual, other) over CPU adapters and Vulkan/Metal/DX12 over GL.
    pub fn open(filter: &AdapterFilter) -> Result<Gpu, GpuError> {
        Self::open_with(filter, None)
    }

    /// [`Gpu::open`], with the device's limits lowered to `limits` where given (to check
    /// that a frame split for smaller limits is the same frame).
    pub fn open_with(
        filter: &AdapterFilter,
        limits: Option<wgpu::Limits>,
    ) -> Result<Gpu, GpuError> {
        // GL only when asked for or when nothing else is there: it is the least direct
        // path, and probing EGL prints warnings of its own on headless machines
        let tiers = match filter.backend {
            Some(b) => vec![b.backends()],
            None => vec![wgpu::Backends::PRIMARY, wgpu::Backends::GL],
        };
        let mut adapters = Vec::new();
        // every adapter of every tier searched, for the message when none matches (not only
        // the last tier's)
        let mut found: Vec<String> = Vec::new();
        for backends in tiers {
            let inst = instance(backends);
            adapters = pollster::block_on(inst.enumerate_adapters(backends));
            found.extend(adapters.iter().map(|a| AdapterSummary::of(a).line()));
            // a tier whose adapters cannot render the frame gives way to the next
            let any =
                adapters.iter().any(|a| {
                    filter.name.as_ref().is_none_or(|n| {
                        a.get_info().name.to_lowercase().contains(&n.to_lowercase())
                    }) && unrenderable(a).is_empty()
                });
            if any {
                break;
            }
        }
        if adapters.is_empty() && filter.backend.is_none() {
            adapters = pollster::block_on(
                instance(wgpu::Backends::all()).enumerate_adapters(wgpu::Backends::all()),
            );
        }
        if found.is_empty() {
            found.extend(adapters.iter().map(|a| AdapterSummary::of(a).line()));
        }
        let needle = filter.name.as_ref().map(|s| s.to_lowercase());
        let rank = |a: &wgpu::Adapter| {
            let i = a.get_info();
            let ty = match i.device_type {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                wgpu::DeviceType::Other => 3,
                wgpu::DeviceType::Cpu => 4,
            };
            // one that cannot render the frame's targets last (then refused, by name)
            let unusable = !unrenderable(a).is_empty();
            (unusable, ty, (i.backend == wgpu::Backend::Gl) as u8)
        };
        let chosen = adapters
            .into_iter()
            .filter(|a| {
                needle
                    .as_ref()
                    .is_none_or(|n| a.get_info().name.to_lowercase().contains(n))
            })
            .min_by_key(rank);
        let Some(adapter) = chosen else {
            let mut wanted = Vec::new();
            if let Some(n) = &filter.name {
                wanted.push(format!("--adapter {n:?}"));
            }
            if let Some(b) = filter.backend {
                wanted.push(format!("--backend {:?}", b).to_lowercase());
            }
            return Err(GpuError::NoAdapter { wanted, found });
        };
        Self::open_adapter(adapter, limits)
    }

    fn open_adapter(adapter: wgpu::Adapter, lower: Option<wgpu::Limits>) -> Result<Gpu, GpuError> {
        let summary = AdapterSummary::of(&adapter);
        if !summary.unrenderable.is_empty() {
            return Err(GpuError::Unusable {
                adapter: summary.line(),
                formats: summary.unrenderable,
            });
        }
        let optional = wgpu::Features::TIMESTAMP_QUERY
            | wgpu::Features::PIPELINE_STATISTICS_QUERY
            | wgpu::Features::PRIMITIVE_INDEX;
        let features = adapter.features() & optional;
        let limits = match lower {
            Some(l) => l.or_worse_values_from(&adapter.limits()),
            None => adapter.limits(),
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("refshade"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Driver(format!("{} ({}): {e}", summary.name, summary.backend)))?;
        let fault = Arc::new(Mutex::new(None));
        let f = fault.clone();
        device.set_device_lost_callback(move |reason, message| {
            // the device is dropped at exit too; only an unexpected loss is a fault
            if reason != wgpu::DeviceLostReason::Destroyed {
                let mut g = f.lock().unwrap();
                g.get_or_insert(GpuError::Lost(format!("{reason:?}: {message}")));
            }
        });
        let f = fault.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut g = f.lock().unwrap();
            g.get_or_insert(GpuError::Driver(e.to_string()));
        }));
        Ok(Gpu {
            adapter: summary,
            device,
            queue,
            limits,
            timestamps: features.contains(wgpu::Features::TIMESTAMP_QUERY),
            statistics: features.contains(wgpu::Features::PIPELINE_STATISTICS_QUERY),
            primitive_index: features.contains(wgpu::Features::PRIMITIVE_INDEX),
            fault,
        })
    }

    /// The first fault reported since the device was opened, if any (then nothing computed
    /// on the device since can be trusted).
    pub fn check(&self) -> Result<(), GpuError> {
        match self.fault.lock().unwrap().take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Blocks until all submitted work is done; a lost device or timeout is an error.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Lost(e.to_string()))?;
        self.check()
    }

    /// Reads `size` bytes of a `MAP_READ` buffer back to the CPU (blocking).
    pub fn read_buffer(&self, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        let slice = buffer.slice(0..size);
        let status = Arc::new(Mutex::new(None));
        let s = status.clone();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            *s.lock().unwrap() = Some(r);
        });
        // A poll waits for the latest submission and runs the callbacks that are due, but
        // another thread's poll of the same device may be the one that runs ours: wait
        // until it has run (each poll returns once the work submitted before it is done).
        let mut polls = 0;
        let result = loop {
            self.wait()?;
            if let Some(r) = status.lock().unwrap().take() {
                break r;
            }
            polls += 1;
            if polls == 10_000 {
                return Err(GpuError::Driver("a buffer was never mapped".into()));
            }
            std::thread::yield_now();
        };
        result.map_err(|e| GpuError::Driver(format!("mapping a buffer: {e}")))?;
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Driver(format!("mapping a buffer: {e}")))?
            .to_vec();
        buffer.unmap();
        Ok(bytes)
    }
}
