//! The command line: argument parsing and the glue between library calls and files.
//! No rendering logic lives here.

mod compare;
mod experiments;
mod golden;
mod gpu;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Parser, Subcommand};

use crate::image::io::{self, OutputSet};
use crate::raster::{self, RasterOptions};
use crate::raycast::{self, Precision, RayCastOptions, Space};
use crate::scene::Scene;
use crate::summary::{self, RenderSummary, SceneInfo, Timings};

/// refshade: reference images for local illumination models, and what interpolated
/// shading costs against them.
#[derive(Parser, Debug)]
#[command(name = "refshade", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Ray-cast the reference image of a scene (no SCENE: the built-in default scene).
    Render(RenderArgs),
    /// Rasterize a scene with flat, Gouraud or Phong shading (the interpolated models the
    /// reference measures), in f32.
    Raster(RasterArgs),
    /// Draw a scene with flat, Gouraud or Phong shading through the GPU's own pipeline
    /// (wgpu: Vulkan, Metal, DX12 or GL; headless), with the same outputs as `raster`.
    Gpu(gpu::GpuArgs),
    /// Compare a test image (any renderer's: EXR, PFM, HDR, 8- or 16-bit PNG, …) with a
    /// reference: pixel statistics, SSIM, FLIP; with an AOV folder the Mach band and highlight
    /// measures (from the reference's alone for an image without AOVs: the highlight figures
    /// then estimates, labelled). Exit 1 if a --fail-above threshold is exceeded.
    Compare(compare::CompareArgs),
    /// Render the reference and flat, Gouraud and Phong (perspective and screen
    /// interpolation), compare each with the reference, and write DIR/index.html (images,
    /// heatmaps, a luminance profile, error beside cost), DIR/report.json and DIR/report.md.
    Report(ReportArgs),
    /// Measure the speed/accuracy trade: render every combination of tessellation level,
    /// shading method, interpolation and size; time, count and compare each with the truth;
    /// write DIR/sweep.csv (row by row), DIR/sweep.json and error-vs-time (Pareto frontier),
    /// vs-triangles and Mach-vs-level plots as SVG and PNG.
    Sweep(sweep::SweepArgs),
    /// Measure the seed's claims (Blinn-Phong's 4n, Mach bands, Gouraud's highlights, flat
    /// shading's conditions, normal transforms, attenuation, …), each with a computed
    /// verdict: DIR/index.html and DIR/experiments.json.
    Experiments(experiments::ExperimentsArgs),
    /// Render the reference set of a suite of scenes for other renderers' CI: per scene
    /// DIR/NAME/{reference.exr, reference.png, aov/, render.json}, and DIR/manifest.json
    /// (the SHA-256 of every scene and input, the version, the settings). Scenes whose
    /// inputs are unchanged are skipped; --shard K/N renders a deterministic part.
    References(golden::ReferencesArgs),
    /// Compare a folder of other renders (NAME.exr or NAME.png per scene) with a reference
    /// folder: thresholds for all scenes and per scene, DIR/junit.xml, DIR/verify.json and
    /// DIR/index.html. Exit 0: all pass; 1: some fail (or are missing); 2: bad input.
    Verify(golden::VerifyArgs),
    /// Load and validate a scene and print what would be evaluated, without rendering.
    Check {
        /// The scene file.
        scene: PathBuf,
    },
    /// Write one object's final triangles (world space, with the normals in use) as OBJ.
    Mesh {
        /// The scene file.
        scene: PathBuf,
        /// The object's index in file order (0-based).
        #[arg(long)]
        object: usize,
        /// The OBJ file to write.
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// What every frame command writes, and how big.
#[derive(Args, Debug)]
struct FrameArgs {
    /// The scene file (default: the built-in scene).
    scene: Option<PathBuf>,
    /// 8-bit PNG after tone mapping (default when no output is named: SCENE.png, or
    /// refshade.png for the built-in scene).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Linear float RGB EXR, before tone mapping.
    #[arg(long)]
    exr: Option<PathBuf>,
    /// A folder for the per-term, id, depth and normal EXRs (created if missing).
    #[arg(long)]
    aov: Option<PathBuf>,
    /// A JSON record of the run: settings, plan, counts, timings, checksum.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Override render.width.
    #[arg(long)]
    width: Option<u32>,
    /// Override render.height.
    #[arg(long)]
    height: Option<u32>,
    /// Worker threads (default: all cores). The image does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// Override render.spp.
    #[arg(long)]
    spp: Option<u32>,
    /// The space to evaluate in (world is for verifying that the choice does not matter).
    #[arg(long, value_enum, default_value = "view")]
    space: SpaceArg,
    /// The precision of the illumination model (f32: what single precision costs; the hit
    /// point is refined in f64 either way).
    #[arg(long, value_enum, default_value = "f64")]
    precision: Precision,
    /// The surface to shade: the triangles ("mesh") or, for procedural shapes, the true
    /// sphere, torus, plane, cube or cylinder with its exact normal ("analytic": tells
    /// tessellation error from shading error; an error for a mesh file).
    #[arg(long, value_enum, default_value = "mesh")]
    truth: crate::raycast::Truth,
}

#[derive(Args, Debug)]
struct RasterArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// Override render.shading.
    #[arg(long, value_enum)]
    shading: Option<crate::scene::ShadingMode>,
    /// Override render.interpolation.
    #[arg(long, value_enum)]
    interpolation: Option<crate::scene::Interpolation>,
}

#[derive(Args, Debug)]
struct ReportArgs {
    /// The scene file (default: the built-in scene).
    scene: Option<PathBuf>,
    /// The folder to write (created if missing; existing report files are replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Pixels per degree of the viewing condition.
    #[arg(long, default_value_t = crate::metrics::flip::DEFAULT_PPD)]
    ppd: f64,
    /// Override render.width.
    #[arg(long)]
    width: Option<u32>,
    /// Override render.height.
    #[arg(long)]
    height: Option<u32>,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    gpu: gpu::GpuSelect,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SpaceArg {
    View,
    World,
}

/// Runs the binary: exit code 0 on success, 2 on any error (printed with its causes).
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Render(a) => render(a),
        Command::Raster(a) => raster(a),
        Command::Gpu(a) => gpu::gpu(a),
        Command::Compare(a) => compare::compare(&a),
        Command::Report(a) => report(&a),
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Experiments(a) => experiments::experiments(&a),
        Command::References(a) => golden::references(&a),
        Command::Verify(a) => golden::verify(&a),
        Command::Check { scene } => check(&scene),
        Command::Mesh {
            scene,
            object,
            output,
        } => mesh(&scene, object, &output),
    }
}

fn load(path: Option<&Path>) -> Result<Scene> {
    let scene = match path {
        Some(p) => Scene::load(p)?,
        None => Scene::default_scene(),
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn inputs_of(scene: &Scene) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = scene.path.iter().cloned().collect();
    for o in &scene.objects {
        if let crate::scene::ObjectSource::File(p) = &o.source {
            v.push(p.clone());
            v.push(p.with_extension("mtl"));
        }
    }
    v
}

/// One computed frame, whichever path made it.
struct Frame {
    image: crate::image::Image,
    aovs: Option<crate::image::Aovs>,
    plan: crate::shading::Plan,
    counts: summary::Counts,
    /// `"f64"` or `"f32"`: the illumination model's precision.
    precision: &'static str,
    build_s: f64,
    render_s: f64,
    /// The GPU path: its adapter and its own timings.
    adapter: Option<crate::gpu::AdapterSummary>,
    gpu_timings: Option<crate::gpu::GpuTimings>,
}

/// The JSON record of a computed frame.
fn summary_of(
    scene: &Scene,
    out: &Frame,
    path: summary::Path,
    threads: usize,
    timings: Timings,
    outputs: Vec<String>,
) -> RenderSummary {
    RenderSummary {
        refshade_version: env!("CARGO_PKG_VERSION"),
        scene: SceneInfo {
            path: scene.display_name.clone(),
            sha256: scene.content_hash.clone(),
        },
        path,
        render: scene.render,
        camera: scene.camera,
        precision: out.precision,
        adapter: out.adapter.clone(),
        threads,
        image_size: [scene.render.width, scene.render.height],
        objects: summary::objects(scene),
        lights: scene.lights.len(),
        light_samples: scene.lights.iter().map(|l| l.sample_count()).sum(),
        plan: out.plan.clone(),
        counts: out.counts,
        timings,
        image_sha256: out.image.checksum(),
        outputs,
        warnings: scene.warnings.clone(),
    }
}

/// The ray-cast frame of a scene (the reference with `truth` = mesh).
fn raycast_frame(
    scene: &Scene,
    opt: &RayCastOptions,
    truth: crate::raycast::Truth,
) -> Result<Frame> {
    let out = raycast::render_truth(scene, opt, truth)?;
    Ok(Frame {
        image: out.image,
        aovs: out.aovs,
        plan: out.plan,
        counts: summary::Counts::RayCast(out.counts),
        precision: match opt.precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        },
        build_s: out.build_s,
        render_s: out.render_s,
        adapter: None,
        gpu_timings: None,
    })
}

fn render(a: RenderArgs) -> Result<ExitCode> {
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
            raycast_frame(scene, &opt, truth)
        },
        |_| summary::Path::RayCast { space, truth },
    )
}

/// `--shading` / `--interpolation` over the scene's, and the warnings of a path that takes
/// one sample per pixel centre and casts no shadows (`what`: "the rasterizer", …).
fn interpolated_overrides(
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

fn raster(a: RasterArgs) -> Result<ExitCode> {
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

/// `--width` / `--height` over the scene's, each in `1..=MAX_SIDE`.
fn override_size(scene: &mut Scene, width: Option<u32>, height: Option<u32>) -> Result<()> {
    for (v, flag, field) in [
        (width, "--width", &mut scene.render.width),
        (height, "--height", &mut scene.render.height),
    ] {
        if let Some(v) = v {
            if v == 0 || v > crate::scene::load::MAX_SIDE {
                bail!("{flag} {v} is outside 1..={}", crate::scene::load::MAX_SIDE);
            }
            *field = v;
        }
    }
    Ok(())
}

/// An output folder that may be created: not an existing file, and its parent exists.
fn check_folder(flag: &str, dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{flag} {}: exists and is not a folder", dir.display());
    }
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!(
            "{flag} {}: the folder {} does not exist",
            dir.display(),
            parent.display()
        );
    }
    Ok(())
}

/// A finite number > 0.
fn positive(flag: &str, v: f64) -> Result<()> {
    if !(v > 0.0 && v.is_finite()) {
        bail!("{flag} {v}: must be a positive number");
    }
    Ok(())
}

/// The worker threads: `--threads` (at least 1) or all cores.
fn worker_pool(threads: Option<usize>) -> Result<(rayon::ThreadPool, usize)> {
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if threads == 0 {
        bail!("--threads 0: need at least one thread");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the worker threads")?;
    Ok((pool, threads))
}

/// Loads the scene, applies the overrides, checks every output path, computes the frame on
/// the requested threads, then writes all files atomically (and the JSON last).
fn run_frame(
    a: &FrameArgs,
    adjust: impl FnOnce(&mut Scene) -> Result<()>,
    compute: impl FnOnce(&Scene, bool) -> Result<Frame> + Send,
    path: impl FnOnce(&Scene) -> summary::Path,
) -> Result<ExitCode> {
    let t_load = Instant::now();
    let mut scene = load(a.scene.as_deref())?;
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
    let mut outputs = OutputSet::new(inputs_of(&scene));
    for p in png.iter().chain(&a.exr).chain(&a.json) {
        outputs.check(p)?;
    }
    if let Some(dir) = &a.aov {
        check_folder("--aov", dir)?;
    }
    let (pool, threads) = worker_pool(a.threads)?;
    let out = pool.install(|| compute(&scene, a.aov.is_some()))?;

    let t_write = Instant::now();
    let (w, h) = (scene.render.width, scene.render.height);
    if let Some(p) = &png {
        outputs.add(
            p,
            io::encode_png(w, h, &out.image.to_8bit(scene.render.tone)),
        )?;
    }
    if let Some(p) = &a.exr {
        outputs.add(p, io::encode_exr(w, h, io::rgb_channels(&out.image)))?;
    }
    let mut created_dir = None;
    if let (Some(dir), Some(aovs)) = (&a.aov, &out.aovs) {
        if !dir.is_dir() {
            std::fs::create_dir(dir)
                .with_context(|| format!("cannot create --aov folder {}", dir.display()))?;
            created_dir = Some(dir.clone());
        }
        let files = io::encode_aovs(aovs)
            .into_iter()
            .map(|(name, bytes)| (dir.join(name), bytes));
        for (p, bytes) in files {
            outputs.add(&p, bytes)?;
        }
    }
    let written: Vec<String> = outputs.paths().map(|p| p.display().to_string()).collect();
    if let Err(e) = outputs.commit() {
        if let Some(d) = created_dir {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    let write_s = t_write.elapsed().as_secs_f64();
    if let Some(p) = &a.json {
        let t = Timings {
            load_s,
            build_s: out.build_s,
            render_s: out.render_s,
            write_s,
            gpu: out.gpu_timings.clone(),
        };
        let s = summary_of(&scene, &out, path, threads, t, written.clone());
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
    Ok(ExitCode::SUCCESS)
}

fn report(a: &ReportArgs) -> Result<ExitCode> {
    positive("--ppd", a.ppd)?;
    let mut scene = load(a.scene.as_deref())?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    override_size(&mut scene, a.width, a.height)?;
    let dir = &a.output;
    check_folder("--output", dir)?;
    let (pool, _) = worker_pool(a.threads)?;
    let opt = crate::report::ReportOptions {
        ppd: a.ppd,
        progress: true,
    };
    let device = a.gpu.open_if(a.gpu.gpu)?;
    let (report, files) = pool.install(|| -> Result<_> {
        let r = crate::report::run(&scene, &opt, device.as_ref())?;
        let f = crate::report::files(&r);
        Ok((r, f))
    })?;
    // folders first (remembered, to remove them again if the files cannot be written)
    let mut created = Vec::new();
    for d in [dir.clone(), dir.join("images"), dir.join("heatmaps")] {
        if !d.is_dir() {
            std::fs::create_dir(&d).with_context(|| format!("cannot create {}", d.display()))?;
            created.push(d);
        }
    }
    let mut outputs = OutputSet::new(inputs_of(&scene));
    let mut result = Ok(());
    for (name, bytes) in files {
        if let Err(e) = outputs.add(&dir.join(name), bytes) {
            result = Err(e);
            break;
        }
    }
    let result = result.and_then(|_| outputs.commit());
    if let Err(e) = result {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    println!("{}", crate::report::markdown(&report));
    eprintln!("wrote {}", dir.join("index.html").display());
    Ok(ExitCode::SUCCESS)
}

/// A value as the scene format spells it: a keyword as its string (`local`), a table as
/// `key = value` pairs (`shape = "icosphere", radius = 1.0, subdivisions = 4`), a keyword
/// inside a table quoted as in the file.
fn scene_words(v: &impl serde::Serialize) -> String {
    use serde_json::Value;
    fn value(v: &Value) -> String {
        match v {
            Value::Array(a) => format!("[{}]", a.iter().map(value).collect::<Vec<_>>().join(", ")),
            Value::Number(n) if n.is_f64() => format!("{:?}", n.as_f64().unwrap_or(f64::NAN)),
            other => other.to_string(),
        }
    }
    match serde_json::to_value(v).expect("serializable") {
        Value::String(s) => s,
        Value::Object(m) => {
            // the tag first (`shape = …`), then the parameters
            let mut pairs: Vec<(String, String)> =
                m.iter().map(|(k, v)| (k.clone(), value(v))).collect();
            pairs.sort_by_key(|(k, _)| k != "shape");
            pairs
                .into_iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
        other => value(&other),
    }
}

fn check(path: &Path) -> Result<ExitCode> {
    let scene = load(Some(path))?;
    let r = &scene.render;
    println!(
        "scene {} (sha256 {})",
        scene.display_name,
        &scene.content_hash[..16]
    );
    println!(
        "image {}x{}, spp {}, model {}, viewer {}, shadows {}, two-sided {}",
        r.width,
        r.height,
        r.spp,
        r.model.name(),
        scene_words(&r.viewer),
        r.shadows,
        r.two_sided
    );
    println!(
        "objects: {} ({} triangles)",
        scene.objects.len(),
        scene.triangle_count()
    );
    for (i, o) in summary::objects(&scene).iter().enumerate() {
        let src = match &o.source {
            crate::scene::ObjectSource::Shape(s) => scene_words(s),
            crate::scene::ObjectSource::File(p) => format!("mesh = {:?}", p.display().to_string()),
        };
        let n = &o.normals;
        let normals = match n.source {
            crate::geometry::NormalSource::Smooth => format!(
                "normals = \"smooth\", weighting = \"{}\", crease_deg = {:?}, weld = {}",
                scene_words(&n.weighting),
                n.crease_deg,
                n.weld
            ),
            other => format!("normals = \"{}\"", scene_words(&other)),
        };
        println!(
            "  [{i}] {}: {} triangles, {} vertices; {src}; {normals}",
            o.name, o.triangles, o.vertices
        );
    }
    println!("lights: {}", scene.lights.len());
    for (i, l) in scene.lights.iter().enumerate() {
        println!(
            "  [{i}] {} ({} sample(s)), attenuation {}",
            l.kind_name(),
            l.sample_count(),
            if l.attenuation.is_some() { "yes" } else { "no" }
        );
    }
    println!("shading plan:");
    for reason in &scene.plan().reasons {
        println!("  {reason}");
    }
    Ok(ExitCode::SUCCESS)
}

fn mesh(path: &Path, index: usize, output: &Path) -> Result<ExitCode> {
    let scene = load(Some(path))?;
    let o = scene.objects.get(index).ok_or_else(|| {
        anyhow!(
            "--object {index}: the scene has {} object(s)",
            scene.objects.len()
        )
    })?;
    let mut out = OutputSet::new(inputs_of(&scene));
    out.check(output)?;
    let world = o.mesh_in(&glam::DMat4::IDENTITY);
    let first: usize = scene.objects[..index]
        .iter()
        .map(|o| o.mesh.triangle_count())
        .sum();
    let comment = format!(
        "refshade mesh: object {index} ({}) of {}\nworld space; triangle k here is scene triangle id {first} + k",
        o.name, scene.display_name
    );
    out.add(
        output,
        crate::geometry::obj::write(&world, &comment).into_bytes(),
    )?;
    out.commit()?;
    eprintln!(
        "wrote {} ({} triangles)",
        output.display(),
        world.triangle_count()
    );
    Ok(ExitCode::SUCCESS)
}
