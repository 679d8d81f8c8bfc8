//! The frame commands, `render` and `raster` (and `gpu`'s through [`run_frame`]): one scene,
//! one computed frame, its image, EXR, AOV and JSON files written together.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;

use super::{check_folder, inputs_of, load, override_size, worker_pool};
use crate::image::io::{self, OutputSet};
use crate::raster::{self, RasterOptions};
use crate::raycast::{self, Precision, RayCastOptions, Space};
use crate::scene::Scene;
use crate::summary::{self, RenderSummary, SceneInfo, Timings};

/// What every frame command writes, and how big.
#[derive(Args, Debug)]
pub(super) struct FrameArgs {
    /// The scene file (default: the built-in scene); an OBJ or glTF file is a scene too.
    pub(super) scene: Option<PathBuf>,
    #[command(flatten)]
    pub(super) cache: super::CacheArgs,
    /// glTF scenes: the camera (its index, its or its node's name, or `frame` for
    /// refshade's framing rule; default: the first perspective camera).
    #[arg(long)]
    pub(super) camera: Option<String>,
    /// Change a field of the scene, by its path in the scene format (`render.width=320`,
    /// `object.material.ks=[0.4,0.4,0.4]`, `light[1].intensity=[2,2,2]`); repeatable, a
    /// later one wins. A bare word is a string (`render.model=lambert`).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(super) set: Vec<crate::scene::overrides::Override>,
    /// 8-bit PNG after tone mapping (default when no output is named: SCENE.png, or
    /// refshade.png for the built-in scene).
    #[arg(short, long)]
    pub(super) output: Option<PathBuf>,
    /// The PNG's values: linear (`255·clamp(I)`, tagged gAMA 1.0 and cICP linear; what
    /// `compare` reads by default) or srgb (`255·OETF(clamp(I))`, tagged sRGB: a
    /// display-referred preview, to look at rather than to measure).
    #[arg(long, value_enum, default_value = "linear")]
    pub(super) png_encoding: io::PngEncoding,
    /// Linear float RGB EXR, before tone mapping.
    #[arg(long)]
    pub(super) exr: Option<PathBuf>,
    /// A folder for the per-term, id, depth and normal EXRs (created if missing).
    #[arg(long)]
    pub(super) aov: Option<PathBuf>,
    /// A JSON record of the run: settings, plan, counts, timings, checksum.
    #[arg(long)]
    pub(super) json: Option<PathBuf>,
    /// Override render.width.
    #[arg(long)]
    pub(super) width: Option<u32>,
    /// Override render.height.
    #[arg(long)]
    pub(super) height: Option<u32>,
    /// Worker threads (default: all cores). The image does not depend on it.
    #[arg(long)]
    pub(super) threads: Option<usize>,
    /// How the EXR files (`--exr`, `--aov`) are compressed, both lossless: zip (OpenEXR's
    /// ZIP, the smaller files) or none (4 bytes a sample; no deflate to write or to read).
    #[arg(long, value_enum, default_value = "zip")]
    pub(super) exr_compression: io::ExrCompression,
}

#[derive(Args, Debug)]
pub(super) struct RenderArgs {
    #[command(flatten)]
    pub(super) frame: FrameArgs,
    /// Override render.spp.
    #[arg(long)]
    pub(super) spp: Option<u32>,
    /// The space to evaluate in (world is for verifying that the choice does not matter).
    #[arg(long, value_enum, default_value = "view")]
    pub(super) space: SpaceArg,
    /// The precision of the illumination model (f32: what single precision costs; the hit
    /// point is refined in f64 either way).
    #[arg(long, value_enum, default_value = "f64")]
    pub(super) precision: Precision,
    /// The surface to shade: the triangles ("mesh") or, for procedural shapes, the true
    /// sphere, torus, plane, cube or cylinder with its exact normal ("analytic": tells
    /// tessellation error from shading error; an error for a mesh file).
    #[arg(long, value_enum, default_value = "mesh")]
    pub(super) truth: crate::raycast::Truth,
}

#[derive(Args, Debug)]
pub(super) struct RasterArgs {
    #[command(flatten)]
    pub(super) frame: FrameArgs,
    /// Override render.shading.
    #[arg(long, value_enum)]
    pub(super) shading: Option<crate::scene::ShadingMode>,
    /// Override render.interpolation.
    #[arg(long, value_enum)]
    pub(super) interpolation: Option<crate::scene::Interpolation>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(super) enum SpaceArg {
    View,
    World,
}

/// One computed frame, whichever path made it.
pub(super) struct Frame {
    pub(super) image: crate::image::Image,
    pub(super) aovs: Option<crate::image::Aovs>,
    pub(super) plan: crate::shading::Plan,
    pub(super) counts: summary::Counts,
    /// `"f64"` or `"f32"`: the illumination model's precision.
    pub(super) precision: &'static str,
    pub(super) build_s: f64,
    /// The reference's BVH build within `build_s`.
    pub(super) bvh_build_s: Option<f64>,
    pub(super) render_s: f64,
    /// The GPU path: its adapter and its own timings.
    pub(super) adapter: Option<crate::gpu::AdapterSummary>,
    pub(super) gpu_timings: Option<crate::gpu::GpuTimings>,
}

/// The JSON record of a computed frame.
pub(super) fn summary_of(
    scene: &Scene,
    objects: Vec<summary::ObjectInfo>,
    out: &Frame,
    path: summary::Path,
    threads: usize,
    timings: Timings,
    outputs: Vec<String>,
) -> RenderSummary {
    RenderSummary {
        refshade_version: env!("CARGO_PKG_VERSION"),
        simd: crate::simd::path_name(),
        scene: SceneInfo::of(scene),
        path,
        render: scene.render,
        camera: scene.camera,
        precision: out.precision,
        adapter: out.adapter.clone(),
        threads,
        image_size: [scene.render.width, scene.render.height],
        objects,
        lights: scene.lights.len(),
        light_samples: scene.lights.iter().map(|l| l.sample_count()).sum(),
        plan: out.plan.clone(),
        counts: out.counts,
        timings,
        image_sha256: out.image.checksum(),
        outputs,
        warnings: scene.warnings.clone(),
        cache: crate::cache::take_events_noted(),
    }
}

/// The ray-cast frame of a one-shot render: the scene's meshes are released once the
/// reference holds its own copy in the BVH's order
/// ([`raycast::render_truth_releasing_meshes`]).
pub(super) fn raycast_frame_releasing_meshes(
    scene: &mut Scene,
    opt: &RayCastOptions,
    truth: crate::raycast::Truth,
) -> Result<Frame> {
    let out = raycast::render_truth_releasing_meshes(scene, opt, truth)?;
    Ok(raycast_frame_of(out, opt))
}

fn raycast_frame_of(out: raycast::RenderOutput, opt: &RayCastOptions) -> Frame {
    Frame {
        image: out.image,
        aovs: out.aovs,
        plan: out.plan,
        counts: summary::Counts::RayCast(out.counts),
        precision: match opt.precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        },
        build_s: out.build_s,
        bvh_build_s: Some(out.bvh_build_s),
        render_s: out.render_s,
        adapter: None,
        gpu_timings: None,
    }
}

pub(super) fn render(a: RenderArgs) -> Result<u8> {
    let spp = a.spp;
    let precision = a.precision;
    let truth = a.truth;
    let space = match a.space {
        SpaceArg::View => Space::View,
        SpaceArg::World => Space::World,
    };
    run_frame(
        &a.frame,
        |scene| {
            if let Some(s) = spp {
                if s == 0 || s > crate::scene::load::MAX_SPP {
                    bail!("--spp {s} is outside 1..={}", crate::scene::load::MAX_SPP);
                }
                scene.render.spp = s;
            }
            if truth == crate::raycast::Truth::Analytic {
                // the same check render_truth makes, before any work
                crate::raycast::analytic::AnalyticScene::new(
                    scene,
                    &glam::DMat4::IDENTITY,
                    &vec![0; scene.objects.len()],
                )?;
            }
            Ok(())
        },
        |scene, aovs| {
            let opt = RayCastOptions {
                aovs,
                space,
                progress: true,
                precision,
            };
            raycast_frame_releasing_meshes(scene, &opt, truth)
        },
        |_| summary::Path::RayCast { space, truth },
    )
}

/// `--shading` / `--interpolation` over the scene's, and the warnings of a path that takes
/// one sample per pixel centre and casts no shadows (`what`: "the rasterizer", …).
pub(super) fn interpolated_overrides(
    scene: &mut Scene,
    shading: Option<crate::scene::ShadingMode>,
    interpolation: Option<crate::scene::Interpolation>,
    what: &str,
) {
    if let Some(m) = shading {
        scene.render.shading = m;
    }
    if let Some(i) = interpolation {
        scene.render.interpolation = i;
    }
    if scene.render.spp > 1 {
        scene.warnings.push(format!(
            "render.spp = {}: {what} takes one sample per pixel centre",
            scene.render.spp
        ));
    }
    if scene.render.shadows {
        scene
            .warnings
            .push(format!("render.shadows = true: {what} casts no shadows"));
    }
}

pub(super) fn raster(a: RasterArgs) -> Result<u8> {
    let (shading, interpolation) = (a.shading, a.interpolation);
    run_frame(
        &a.frame,
        |scene| {
            interpolated_overrides(scene, shading, interpolation, "the rasterizer");
            Ok(())
        },
        |scene, aovs| {
            let opt = RasterOptions {
                aovs,
                progress: true,
                ..RasterOptions::of(scene)
            };
            let out = raster::render(scene, &opt);
            Ok(Frame {
                image: out.image,
                aovs: out.aovs,
                plan: out.plan,
                counts: summary::Counts::Raster(out.counts),
                precision: "f32",
                build_s: out.build_s,
                bvh_build_s: None,
                render_s: out.render_s,
                adapter: None,
                gpu_timings: None,
            })
        },
        |scene| summary::Path::Raster {
            shading: scene.render.shading,
            interpolation: scene.render.interpolation,
        },
    )
}

/// Loads the scene, applies the overrides, checks every output path, computes the frame on
/// the requested threads, then writes all files atomically (and the JSON last).
pub(super) fn run_frame(
    a: &FrameArgs,
    adjust: impl FnOnce(&mut Scene) -> Result<()>,
    compute: impl FnOnce(&mut Scene, bool) -> Result<Frame> + Send,
    path: impl FnOnce(&Scene) -> summary::Path,
) -> Result<u8> {
    let t_load = Instant::now();
    let mut scene = load(a.scene.as_deref(), a.camera.as_deref(), &a.set)?;
    let load_s = t_load.elapsed().as_secs_f64();
    override_size(&mut scene, a.width, a.height)?;
    let warned = scene.warnings.len();
    adjust(&mut scene)?;
    for w in &scene.warnings[warned..] {
        eprintln!("warning: {w}");
    }
    let path = path(&scene);
    let png = match (&a.output, &a.exr, &a.aov, &a.json) {
        (None, None, None, None) => Some(match &a.scene {
            Some(p) => PathBuf::from(format!(
                "{}.png",
                p.file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or("refshade".into())
            )),
            None => PathBuf::from("refshade.png"),
        }),
        _ => a.output.clone(),
    };
    // Refuse bad output paths before any work is done.
    let outputs = OutputSet::new(inputs_of(&scene));
    for p in png.iter().chain(&a.exr).chain(&a.json) {
        outputs.check(p)?;
    }
    for (flag, p, w) in [
        ("-o", &png, io::Written::Png),
        ("--exr", &a.exr, io::Written::Exr),
        ("--json", &a.json, io::Written::Json),
    ] {
        if let Some(p) = p {
            io::check_extension(flag, p, w)?;
        }
    }
    if let Some(dir) = &a.aov {
        check_folder("--aov", dir)?;
    }
    let (pool, threads) = worker_pool(a.threads)?;
    // what the JSON says of the objects, before `compute` may release their meshes
    let objects = summary::objects(&scene);
    // the frame's cache entry is written after the images, so they do not wait for it
    let deferred = crate::cache::Deferred::begin();
    let out = pool.install(|| compute(&mut scene, a.aov.is_some()))?;

    let t_write = Instant::now();
    let mut pending = Vec::new();
    if let Some(p) = &png {
        pending.push(io::pending_png(
            p,
            &out.image,
            scene.render.tone,
            a.png_encoding,
        ));
    }
    if let Some(p) = &a.exr {
        pending.push(io::pending_rgb_exr(p, &out.image, a.exr_compression));
    }
    let mut created_dir = None;
    if let (Some(dir), Some(aovs)) = (&a.aov, &out.aovs) {
        if !dir.is_dir() {
            std::fs::create_dir(dir)
                .with_context(|| format!("cannot create --aov folder {}", dir.display()))?;
            created_dir = Some(dir.clone());
        }
        pending.extend(io::pending_aovs(dir, aovs, a.exr_compression));
    }
    let written: Vec<String> = pending
        .iter()
        .map(|p| p.path().display().to_string())
        .collect();
    // the files are encoded and written on the run's workers (--threads holds for them too)
    if let Err(e) = pool.install(|| outputs.commit_with(pending)) {
        if let Some(d) = created_dir {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    let write_s = t_write.elapsed().as_secs_f64();
    // before the JSON, which records what the cache did
    pool.install(|| deferred.flush());
    if let Some(p) = &a.json {
        let t = Timings {
            load_s,
            build_s: out.build_s,
            bvh_build_s: out.bvh_build_s,
            render_s: out.render_s,
            write_s,
            gpu: out.gpu_timings.clone(),
        };
        let s = summary_of(&scene, objects, &out, path, threads, t, written.clone());
        let mut set = OutputSet::new(inputs_of(&scene));
        set.add(p, serde_json::to_vec_pretty(&s).expect("serializable"))?;
        set.commit()?;
    }
    for f in &written {
        eprintln!("wrote {f}");
    }
    if let Some(p) = &a.json {
        eprintln!("wrote {}", p.display());
    }
    Ok(0)
}
