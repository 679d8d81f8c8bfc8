//! The command line: argument parsing and the glue between library calls and files.
//! No rendering logic lives here.

mod compare;
mod experiments;
mod frame;
mod golden;
mod gpu;
mod inspect;
mod report;
mod signals;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use crate::scene::Scene;
// the frame steps every frame command shares (gpu, golden)
use frame::{Frame, FrameArgs, interpolated_overrides, run_frame};

/// refshade: reference images for local illumination models, and what interpolated
/// shading costs against them.
#[derive(Parser, Debug)]
#[command(name = "refshade", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The cache of prepared meshes and BVHs, for every command that loads a scene.
#[derive(clap::Args, Debug, Default, Clone, Copy)]
pub(super) struct CacheArgs {
    /// Neither read nor write the cache of prepared meshes and BVHs (docs/cache.md; its
    /// folder: REFSHADE_CACHE_DIR, else the platform's cache folder + refshade).
    #[arg(long)]
    pub(super) no_cache: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Ray-cast the reference image of a scene (no SCENE: the built-in default scene).
    Render(frame::RenderArgs),
    /// Rasterize a scene with flat, Gouraud or Phong shading (the interpolated models the
    /// reference measures), in f32.
    Raster(frame::RasterArgs),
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
    Report(report::ReportArgs),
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
        /// The scene file (an OBJ or glTF file is a scene too).
        scene: PathBuf,
        /// glTF scenes: the camera (its index, its or its node's name, or `frame`).
        #[arg(long)]
        camera: Option<String>,
        /// Change a field of the scene, by its path in the scene format (`render.width=320`,
        /// `object.material.ks=[0.4,0.4,0.4]`, `light[1].intensity=[2,2,2]`); repeatable, a
        /// later one wins. A bare word is a string (`render.model=lambert`).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<crate::scene::overrides::Override>,
        #[command(flatten)]
        cache: CacheArgs,
    },
    /// Write a glTF file's scene as the scene format (the TOML, and its meshes as OBJ in
    /// OUTPUT-STEM-meshes/ beside it) by the rules of docs/gltf.md; rendering what is written
    /// gives the glTF's image bit for bit.
    Convert {
        /// The glTF file (.gltf or .glb).
        scene: PathBuf,
        /// The scene file to write.
        #[arg(short, long)]
        output: PathBuf,
        /// The camera (its index, its or its node's name, or `frame`).
        #[arg(long)]
        camera: Option<String>,
        #[command(flatten)]
        cache: CacheArgs,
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
        #[command(flatten)]
        cache: CacheArgs,
    },
}

impl Command {
    /// The command's cache settings (none for the commands that load no scene).
    fn cache(&self) -> CacheArgs {
        match self {
            Command::Render(a) => a.frame.cache,
            Command::Raster(a) => a.frame.cache,
            Command::Gpu(a) => a.frame.cache,
            Command::Report(a) => a.cache,
            Command::Sweep(a) => a.cache,
            Command::References(a) => a.cache,
            Command::Check { cache, .. }
            | Command::Convert { cache, .. }
            | Command::Mesh { cache, .. } => *cache,
            Command::Compare(_) | Command::Verify(_) | Command::Experiments(_) => {
                CacheArgs::default()
            }
        }
    }

    /// Whether the command allocates and frees frame-sized buffers over and over (every
    /// comparison does), so that keeping freed memory (`alloc::keep_freed_memory`) saves
    /// the kernel re-zeroing it. The one-frame commands allocate each buffer once: for
    /// them, keeping what the loader and the BVH builder free only raised the peak (2.47
    /// against 2.07 GB on a 5.2M-triangle mesh) and slowed the load (docs/benchmarks.md).
    fn reuses_frame_buffers(&self) -> bool {
        match self {
            Command::Compare(_)
            | Command::Report(_)
            | Command::Sweep(_)
            | Command::Experiments(_)
            | Command::References(_)
            | Command::Verify(_) => true,
            Command::Render(_)
            | Command::Raster(_)
            | Command::Gpu(_)
            | Command::Check { .. }
            | Command::Convert { .. }
            | Command::Mesh { .. } => false,
        }
    }
}

/// Runs the binary: exit code 0 on success, 2 on any error (printed with its causes).
pub fn main() -> ExitCode {
    signals::install();
    let code = match Cli::try_parse() {
        Ok(cli) => match run(cli) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Err(e) => {
            let _ = e.print();
            if e.use_stderr() { 2 } else { 0 }
        }
    };
    exit(code)
}

/// The process's exit with `code`. Once the GL driver has been loaded (a `gpu` run that
/// probed or used wgpu's GL backend), the C library's exit handlers are skipped: Mesa's EGL
/// behind libglvnd (Mesa 22.3, Debian 12) corrupts the C heap in its library destructors in
/// about one exit in sixty on a loaded machine, turning a finished run's 0 or 2 into an
/// abort (134). Every file is complete by now (written whole and renamed into place), so
/// only the standard streams need flushing.
fn exit(code: u8) -> ExitCode {
    #[cfg(unix)]
    if crate::gpu::device::gl_loaded() {
        use std::io::Write;
        let _ = std::io::stdout().flush();
        let _ = std::io::stderr().flush();
        // SAFETY: `_exit` ends the process; nothing runs after it
        unsafe { libc::_exit(i32::from(code)) }
    }
    ExitCode::from(code)
}

fn run(cli: Cli) -> Result<u8> {
    crate::cache::configure(if cli.command.cache().no_cache {
        None
    } else {
        crate::cache::Config::from_env().map_err(anyhow::Error::msg)?
    });
    if cli.command.reuses_frame_buffers() {
        crate::alloc::keep_freed_memory();
    }
    match cli.command {
        Command::Render(a) => frame::render(a),
        Command::Raster(a) => frame::raster(a),
        Command::Gpu(a) => gpu::gpu(a),
        Command::Compare(a) => compare::compare(&a),
        Command::Report(a) => report::report(&a),
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Experiments(a) => experiments::experiments(&a),
        Command::References(a) => golden::references(&a),
        Command::Verify(a) => golden::verify(&a),
        Command::Check {
            scene, camera, set, ..
        } => inspect::check(&scene, camera.as_deref(), &set),
        Command::Convert {
            scene,
            output,
            camera,
            ..
        } => inspect::convert(&scene, &output, camera.as_deref()),
        Command::Mesh {
            scene,
            object,
            output,
            ..
        } => inspect::mesh(&scene, object, &output),
    }
}

/// The scene SCENE names: a scene file, a bare OBJ, or a glTF file seen through `camera`
/// (`--camera`, which only a glTF scene takes).
fn load(
    path: Option<&Path>,
    camera: Option<&str>,
    set: &[crate::scene::overrides::Override],
) -> Result<Scene> {
    use crate::scene::gltf::{CameraChoice, is_gltf};
    if let (Some(c), false) = (camera, path.is_some_and(is_gltf)) {
        bail!("--camera {c}: only a glTF scene (.gltf, .glb) chooses among cameras");
    }
    let scene = Scene::open_with(
        path,
        &camera.map(CameraChoice::parse).unwrap_or_default(),
        set,
    )?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

/// The files a run reads, which no output may overwrite: the scene, every file its load
/// read, every object's mesh.
fn inputs_of(scene: &Scene) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = scene.path.iter().cloned().collect();
    v.extend(scene.inputs.files().iter().map(|f| f.path.clone()));
    for o in &scene.objects {
        match &o.source {
            crate::scene::ObjectSource::File(p) => v.push(p.clone()),
            crate::scene::ObjectSource::Gltf { path, .. } => v.push(path.clone()),
            crate::scene::ObjectSource::Shape(_) => {}
        }
    }
    v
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
    let r = &scene.render;
    if let Some(aspect) = scene.camera_aspect {
        // the height nearest to width / aspect is the camera's own image
        if (r.width as f64 / aspect).round() as u32 != r.height {
            eprintln!(
                "warning: the image is {}x{} (aspect {:.4}) but the camera was made for aspect \
                 {aspect:.4}: the vertical field of view is kept, the horizontal one differs",
                r.width,
                r.height,
                r.width as f64 / r.height as f64
            );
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
