//! `refshade gpu`: the scene through the GPU's pipeline, with `raster`'s outputs.

use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::{Frame, FrameArgs, run_frame};
use crate::gpu::{self, AdapterFilter, BackendChoice, Gpu, GpuError, GpuOptions};
use crate::summary;

/// `--gpu [--adapter S] [--backend B]` of `report` and `sweep`.
#[derive(Args, Debug)]
pub(super) struct GpuSelect {
    /// Add the GPU's flat, Gouraud and Phong (gpu-flat, gpu-gouraud, gpu-phong) beside the
    /// CPU methods, drawn through wgpu (see `refshade gpu`), the adapter named in the output.
    #[arg(long)]
    pub(super) gpu: bool,
    /// With --gpu: the adapter whose name contains this.
    #[arg(long, value_name = "SUBSTRING")]
    adapter: Option<String>,
    /// With --gpu: only this graphics API.
    #[arg(long, value_enum)]
    backend: Option<BackendChoice>,
}

impl GpuSelect {
    /// The device, opened (and named on stderr) when `needed`.
    pub(super) fn open_if(&self, needed: bool) -> Result<Option<Gpu>> {
        if !needed {
            return Ok(None);
        }
        let d = Gpu::open(&AdapterFilter {
            name: self.adapter.clone(),
            backend: self.backend,
        })?;
        eprintln!("adapter {}", d.adapter.line());
        Ok(Some(d))
    }
}

#[derive(Args, Debug)]
pub(super) struct GpuArgs {
    #[command(flatten)]
    pub(super) frame: FrameArgs,
    /// Override render.shading.
    #[arg(long, value_enum)]
    shading: Option<crate::scene::ShadingMode>,
    /// Override render.interpolation (WGSL's @interpolate(perspective) or
    /// @interpolate(linear)).
    #[arg(long, value_enum)]
    interpolation: Option<crate::scene::Interpolation>,
    /// Use the first adapter whose name contains this (case-insensitive); default: a real
    /// GPU before a CPU one.
    #[arg(long, value_name = "SUBSTRING")]
    adapter: Option<String>,
    /// Use only this graphics API.
    #[arg(long, value_enum)]
    backend: Option<BackendChoice>,
    /// After the frame written, draw N more (after one warm-up) and report their median
    /// as timings.frame_median_s.
    #[arg(long, default_value_t = 0, value_name = "N")]
    frames: u32,
    /// List every adapter found (name, backend, device type, driver and its version) and
    /// exit.
    #[arg(long)]
    list_adapters: bool,
}

pub(super) fn gpu(a: GpuArgs) -> Result<u8> {
    if a.list_adapters {
        let found = gpu::device::list_adapters(a.backend);
        if found.is_empty() {
            return Err(GpuError::NoAdapter {
                wanted: a
                    .backend
                    .map(|b| vec![format!("--backend {b:?}").to_lowercase()])
                    .unwrap_or_default(),
                found: Vec::new(),
            }
            .into());
        }
        for s in found {
            println!("{}\n    {}", s.line(), s.details());
        }
        return Ok(0);
    }
    const MAX_FRAMES: u32 = 100_000;
    if a.frames > MAX_FRAMES {
        anyhow::bail!("--frames {}: at most {MAX_FRAMES}", a.frames);
    }
    let (shading, interpolation) = (a.shading, a.interpolation);
    let filter = AdapterFilter {
        name: a.adapter.clone(),
        backend: a.backend,
    };
    let frames = a.frames;
    run_frame(
        &a.frame,
        |scene| {
            super::interpolated_overrides(scene, shading, interpolation, "the GPU path");
            Ok(())
        },
        |scene, aovs| {
            let t = Instant::now();
            let device = Gpu::open(&filter)?;
            let device_s = t.elapsed().as_secs_f64();
            let opt = GpuOptions {
                aovs,
                frames,
                ..GpuOptions::of(scene)
            };
            let out = gpu::render(&device, scene, &opt)?;
            let mut timings = out.timings;
            timings.device_s = device_s;
            eprintln!("adapter {}", device.adapter.line());
            if out.counts.non_finite_pixels > 0 {
                eprintln!(
                    "warning: {} pixel(s) of the image are NaN or infinite: the driver's {} interpolation (docs/gpu.md: some drivers break @interpolate(linear) on triangles they clip)",
                    out.counts.non_finite_pixels,
                    if opt.interpolation == crate::scene::Interpolation::Screen {
                        "screen-linear"
                    } else {
                        "perspective"
                    }
                );
            }
            Ok(Frame {
                image: out.image,
                aovs: out.aovs,
                plan: out.plan,
                counts: summary::Counts::Gpu(out.counts),
                precision: "f32",
                build_s: out.build_s,
                bvh_build_s: None,
                render_s: out.render_s,
                adapter: Some(device.adapter.clone()),
                gpu_timings: Some(timings),
            })
        },
        |scene| summary::Path::Gpu {
            shading: scene.render.shading,
            interpolation: scene.render.interpolation,
        },
    )
}
