//! `refshade sweep`: the speed/accuracy trade, measured over a grid of tessellation levels,
//! shading methods, interpolations and image sizes.
//!
//! Every configuration is rendered once with AOVs (the image that is compared; it also
//! serves as the warm-up), then timed `repeat` more times without AOVs (median, min and max
//! of `build + render`: what it costs to make the frame from the scene, BVH or vertex
//! transform included), counted, and compared with the truth of its size by
//! [`metrics::compare`] (RMSE, FLIP, SSIM, the Mach measures, the specular measures).
//! The truth is the reference ray cast of the true surfaces ([`TruthChoice::Analytic`]) or
//! of the finest level's triangles ([`TruthChoice::Finest`]). As in `refshade report`, every
//! render takes one sample per pixel centre and no shadows (the rasterizer has neither):
//! what is measured is shading and tessellation.

pub mod plots;
mod table;

use std::time::Instant;

use serde::Serialize;

use crate::geometry::normals;
use crate::gpu::{Gpu, GpuError, GpuOptions};
use crate::image::{Aovs, Image};
use crate::metrics::{self, CompareInputs, Comparison};
use crate::raster::{self, RasterOptions};
use crate::raycast::{self, Precision, RayCastOptions, Space, Truth};
use crate::scene::{Interpolation, ObjectSource, Scene, ShadingMode};

pub use table::{COLUMNS, csv_header, csv_row};

/// The version of `sweep.json`'s layout.
pub const SCHEMA: &str = "refshade-sweep/1";

/// How a configuration shades.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The reference ray cast of the level's triangles: the model at every pixel with the
    /// interpolated normal, f64 (the seed's "simplest method").
    PerPixel,
    /// Rasterized, one evaluation per triangle.
    Flat,
    /// Rasterized, one evaluation per vertex, colours interpolated.
    Gouraud,
    /// Rasterized, normals interpolated, one evaluation per fragment.
    Phong,
    /// Flat shading through the GPU's pipeline ([`crate::gpu`]).
    GpuFlat,
    /// Gouraud shading through the GPU's pipeline.
    GpuGouraud,
    /// Phong shading through the GPU's pipeline.
    GpuPhong,
}

impl Method {
    /// The CPU's four, in the order of the plots' legends.
    pub const ALL: [Method; 4] = [
        Method::PerPixel,
        Method::Flat,
        Method::Gouraud,
        Method::Phong,
    ];
    /// The GPU's three (`sweep --gpu` adds them).
    pub const GPU: [Method; 3] = [Method::GpuFlat, Method::GpuGouraud, Method::GpuPhong];

    /// Drawn by the GPU.
    pub fn on_gpu(self) -> bool {
        Method::GPU.contains(&self)
    }

    /// The name used in files (`per-pixel`, `flat`, `gouraud`, `phong`).
    pub fn name(self) -> &'static str {
        match self {
            Method::PerPixel => "per-pixel",
            Method::Flat => "flat",
            Method::Gouraud => "gouraud",
            Method::Phong => "phong",
            Method::GpuFlat => "gpu-flat",
            Method::GpuGouraud => "gpu-gouraud",
            Method::GpuPhong => "gpu-phong",
        }
    }

    /// The interpolated model (`None`: per-pixel).
    pub fn shading(self) -> Option<ShadingMode> {
        match self {
            Method::PerPixel => None,
            Method::Flat | Method::GpuFlat => Some(ShadingMode::Flat),
            Method::Gouraud | Method::GpuGouraud => Some(ShadingMode::Gouraud),
            Method::Phong | Method::GpuPhong => Some(ShadingMode::Phong),
        }
    }
}

/// What the configurations are compared against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TruthChoice {
    /// The true surfaces with their exact normals (procedural shapes only).
    Analytic,
    /// The per-pixel reference of the finest level (the one with the most triangles).
    Finest,
}

/// One tessellation level: a scene to render.
#[derive(Clone, Debug)]
pub struct Level {
    /// 0, 1, 2, … in sweep order.
    pub index: u32,
    /// `s` for a subdivision level, the file name for a mesh.
    pub label: String,
    /// The scene at this level.
    pub scene: Scene,
}

/// Errors that stop a sweep before it starts.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// `--subdivisions` on a scene without procedural shapes.
    #[error("the scene has no procedural shape to subdivide (give a list of meshes instead)")]
    NothingToSubdivide,
    /// A level too large for the loader's limit.
    #[error("level {level}: {triangles} triangles is more than {max}")]
    TooManyTriangles {
        /// The level.
        level: u32,
        /// Its triangle count.
        triangles: u64,
        /// The limit.
        max: u64,
    },
    /// A shape's normals cannot be built at a level.
    #[error("level {level}, object {object}: {source}")]
    Normals {
        /// The level.
        level: u32,
        /// The object's name.
        object: String,
        /// Why.
        source: normals::NormalError,
    },
    /// `--truth analytic` with a mesh from a file.
    #[error(transparent)]
    NoAnalytic(#[from] raycast::analytic::NoAnalyticSurface),
    /// Nothing to do.
    #[error("{0}: the list is empty")]
    Empty(&'static str),
}

/// `scene` with every procedural shape tessellated at level `s` ([`crate::geometry::Shape::at_level`]),
/// its normals rebuilt with the object's own settings; objects from files stay as they are.
pub fn subdivided(scene: &Scene, s: u32) -> Result<Scene, SweepError> {
    let mut out = scene.clone();
    let mut total = 0u64;
    let mut any = false;
    for o in &mut out.objects {
        if let ObjectSource::Shape(shape) = o.source {
            any = true;
            let shape = shape.at_level(s);
            total += shape.triangle_count();
            if total > crate::scene::load::MAX_TRIANGLES {
                return Err(SweepError::TooManyTriangles {
                    level: s,
                    triangles: total,
                    max: crate::scene::load::MAX_TRIANGLES,
                });
            }
            o.mesh = normals::build(&shape.mesh(), &o.normal_options).map_err(|source| {
                SweepError::Normals {
                    level: s,
                    object: o.name.clone(),
                    source,
                }
            })?;
            o.source = ObjectSource::Shape(shape);
        } else {
            total += o.mesh.triangle_count() as u64;
        }
    }
    if !any {
        return Err(SweepError::NothingToSubdivide);
    }
    Ok(out)
}

/// The levels `subdivisions` of `scene` (labels `"0"`, `"1"`, …).
pub fn subdivision_levels(scene: &Scene, subdivisions: &[u32]) -> Result<Vec<Level>, SweepError> {
    subdivisions
        .iter()
        .map(|&s| {
            Ok(Level {
                index: s,
                label: s.to_string(),
                scene: subdivided(scene, s)?,
            })
        })
        .collect()
}

/// What a sweep is made with.
#[derive(Clone, Debug, Serialize)]
pub struct SweepOptions {
    /// Shading methods.
    pub methods: Vec<Method>,
    /// Interpolations of the rasterized methods (per-pixel has none).
    pub interpolations: Vec<Interpolation>,
    /// Image sizes `[width, height]`.
    pub sizes: Vec<[u32; 2]>,
    /// Timed runs per configuration, after the warm-up.
    pub repeat: usize,
    /// The truth.
    pub truth: TruthChoice,
    /// Pixels per degree for FLIP and the per-degree measures.
    pub ppd: f64,
    /// Show a progress bar (on a terminal).
    #[serde(skip)]
    pub progress: bool,
}

/// One finished configuration.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Level index.
    pub level: u32,
    /// Level label.
    pub level_label: String,
    /// Triangles in the scene at this level.
    pub triangles: u64,
    /// Vertices in the scene at this level (after splitting for normals).
    pub vertices: u64,
    /// Triangles drawn (rasterizer: with a piece on the pixel grid; per-pixel: in the BVH,
    /// i.e. not degenerate).
    pub triangles_drawn: u64,
    /// Vertices of the drawn triangles (per-pixel: all).
    pub vertices_drawn: u64,
    /// The method.
    pub method: Method,
    /// The interpolation (`None` for per-pixel).
    pub interpolation: Option<Interpolation>,
    /// Timed runs.
    pub repeat: usize,
    /// Seconds of each timed run (`build + render`).
    pub times_s: Vec<f64>,
    /// Median of `times_s`.
    pub time_median_s: f64,
    /// Fastest run.
    pub time_min_s: f64,
    /// Slowest run.
    pub time_max_s: f64,
    /// Median of the set-up seconds (BVH build, or the vertex transform and clip).
    pub build_median_s: f64,
    /// Median of the drawing seconds.
    pub render_median_s: f64,
    /// Illumination-model evaluations.
    pub evaluations: u64,
    /// Fragments (rasterizer: pixel centres inside a triangle, before the depth test;
    /// per-pixel: primary rays).
    pub fragments: u64,
    /// Pixels with a visible surface.
    pub covered_pixels: u64,
    /// The comparison with the truth.
    pub comparison: Comparison,
}

/// A finished (or interrupted) sweep.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// The tool's version.
    pub refshade_version: &'static str,
    /// The scene.
    pub scene: crate::summary::SceneInfo,
    /// Options.
    pub options: SweepOptions,
    /// Level labels and triangle counts, in order.
    pub levels: Vec<(u32, String, u64)>,
    /// Worker threads.
    pub threads: usize,
    /// Seconds from the start to the last row.
    pub wall_s: f64,
    /// Stopped before every configuration was done (Ctrl-C or a failure).
    pub interrupted: bool,
    /// The rows, in the order they were measured.
    pub rows: Vec<Row>,
    /// The adapter that drew the `gpu-*` rows (with GPU methods only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<crate::gpu::AdapterSummary>,
}

/// The configurations of a sweep in the order they run: by size, level, method, then
/// interpolation (per-pixel once per level and size).
pub fn configurations(
    levels: usize,
    opt: &SweepOptions,
) -> Vec<([u32; 2], usize, Method, Option<Interpolation>)> {
    let mut v = Vec::new();
    for &size in &opt.sizes {
        for l in 0..levels {
            for &m in &opt.methods {
                if m == Method::PerPixel {
                    v.push((size, l, m, None));
                } else {
                    for &i in &opt.interpolations {
                        v.push((size, l, m, Some(i)));
                    }
                }
            }
        }
    }
    v
}

/// `scene` at `size`, one sample per pixel, no shadows.
fn sized(scene: &Scene, [w, h]: [u32; 2]) -> Scene {
    let mut s = scene.clone();
    s.render.width = w;
    s.render.height = h;
    s.render.spp = 1;
    s.render.shadows = false;
    s
}

/// A frame and what it cost.
struct Frame {
    triangles_drawn: u64,
    vertices_drawn: Option<u64>,
    image: Image,
    aovs: Option<Aovs>,
    build_s: f64,
    render_s: f64,
    evaluations: u64,
    fragments: u64,
    covered: u64,
}

fn ray_options(aovs: bool) -> RayCastOptions {
    RayCastOptions {
        aovs,
        space: Space::View,
        progress: false,
        precision: Precision::F64,
    }
}

/// One frame of `method`: with AOVs (the compared frame), or timed without them, `repeat`
/// times. A CPU frame is timed by running it again; a GPU frame by drawing `repeat` more
/// frames after a warm-up (the draw alone, on the adapter's clock: upload, compile and
/// read-back are a per-scene cost, not a per-frame one), each beside the CPU set-up time.
fn frame(
    scene: &Scene,
    method: Method,
    interpolation: Option<Interpolation>,
    aovs: bool,
    gpu: Option<&Gpu>,
    repeat: usize,
) -> Result<(Frame, Vec<(f64, f64)>), GpuError> {
    let timed = |f: &mut dyn FnMut() -> Frame| -> Vec<(f64, f64)> {
        (0..repeat)
            .map(|_| {
                let o = f();
                (o.build_s, o.render_s)
            })
            .collect()
    };
    let interpolation_or = interpolation.unwrap_or(Interpolation::Perspective);
    match (method.shading(), method.on_gpu()) {
        (None, _) => {
            let f = |aovs| {
                let o = raycast::render(scene, &ray_options(aovs));
                Frame {
                    triangles_drawn: o.counts.triangles - o.counts.degenerate_triangles,
                    vertices_drawn: None,
                    image: o.image,
                    aovs: o.aovs,
                    build_s: o.build_s,
                    render_s: o.render_s,
                    evaluations: o.counts.illumination_evaluations,
                    fragments: o.counts.primary_rays,
                    covered: o.counts.hit_pixels,
                }
            };
            let shown = f(aovs);
            let times = timed(&mut || f(false));
            Ok((shown, times))
        }
        (Some(shading), false) => {
            let f = |aovs| {
                let o = raster::render(
                    scene,
                    &RasterOptions {
                        shading,
                        interpolation: interpolation_or,
                        aovs,
                        progress: false,
                    },
                );
                Frame {
                    triangles_drawn: o.counts.drawn_triangles,
                    vertices_drawn: Some(o.counts.drawn_vertices),
                    image: o.image,
                    aovs: o.aovs,
                    build_s: o.build_s,
                    render_s: o.render_s,
                    evaluations: o.counts.illumination_evaluations,
                    fragments: o.counts.fragments,
                    covered: o.counts.covered_pixels,
                }
            };
            let shown = f(aovs);
            let times = timed(&mut || f(false));
            Ok((shown, times))
        }
        (Some(shading), true) => {
            let g = gpu.expect("a device is opened for GPU methods");
            let opt = |aovs, frames| GpuOptions {
                shading,
                interpolation: interpolation_or,
                aovs,
                frames,
                max_draw_triangles: None,
                non_indexed: false,
            };
            let o = crate::gpu::render(g, scene, &opt(aovs, 0))?;
            let t = crate::gpu::render(g, scene, &opt(false, repeat as u32))?;
            let times = t.timings.frames_s.iter().map(|&d| (t.build_s, d)).collect();
            let c = o.counts;
            Ok((
                Frame {
                    triangles_drawn: c.triangles - c.degenerate_triangles,
                    vertices_drawn: None,
                    image: o.image,
                    aovs: o.aovs,
                    build_s: o.build_s,
                    render_s: o.timings.draw_s,
                    evaluations: c.illumination_evaluations.unwrap_or(c.covered_pixels),
                    fragments: c
                        .statistics
                        .map_or(c.covered_pixels, |s| s.fragment_shader_invocations),
                    covered: c.covered_pixels,
                },
                times,
            ))
        }
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The truth at one size: its image and AOVs.
struct TruthFrame {
    image: Image,
    aovs: Aovs,
}

fn truth_frame(levels: &[Level], truth: TruthChoice, size: [u32; 2]) -> TruthFrame {
    let (scene, t) = match truth {
        TruthChoice::Analytic => (&levels[0].scene, Truth::Analytic),
        TruthChoice::Finest => (&finest(levels).scene, Truth::Mesh),
    };
    let o = raycast::render_truth(&sized(scene, size), &ray_options(true), t)
        .expect("checked before the sweep started");
    TruthFrame {
        image: o.image,
        aovs: o.aovs.expect("asked for AOVs"),
    }
}

/// The level with the most triangles (the first of equals).
pub fn finest(levels: &[Level]) -> &Level {
    levels
        .iter()
        .rev()
        .max_by_key(|l| l.scene.triangle_count())
        .expect("at least one level")
}

/// Runs the sweep. `on_row` is called with every finished row (the CLI appends it to the CSV;
/// an error from it stops the sweep and is returned); `stop` is asked before every
/// configuration (Ctrl-C); `gpu` draws the GPU methods (it must be given when `opt` has
/// one). Returns the sweep so far, and `on_row`'s error (or the GPU's) if one failed.
pub fn run<E: From<GpuError>>(
    scene: &Scene,
    levels: &[Level],
    opt: &SweepOptions,
    gpu: Option<&Gpu>,
    mut on_row: impl FnMut(&Row) -> Result<(), E>,
    stop: impl Fn() -> bool,
) -> (Sweep, Result<(), E>) {
    let t0 = Instant::now();
    let configs = configurations(levels.len(), opt);
    let mut sweep = Sweep {
        schema: SCHEMA,
        refshade_version: env!("CARGO_PKG_VERSION"),
        scene: crate::summary::SceneInfo::of(scene),
        options: opt.clone(),
        levels: levels
            .iter()
            .map(|l| (l.index, l.label.clone(), l.scene.triangle_count() as u64))
            .collect(),
        threads: rayon::current_num_threads(),
        wall_s: 0.0,
        interrupted: false,
        rows: Vec::new(),
        adapter: gpu.map(|g| g.adapter.clone()),
    };
    let bar = crate::progress::Progress::new(
        (configs.len() + opt.sizes.len()) as u64,
        "sweep",
        opt.progress,
    );
    let mut truth: Option<([u32; 2], TruthFrame)> = None;
    for (size, l, method, interpolation) in configs {
        if stop() {
            sweep.interrupted = true;
            break;
        }
        if truth.as_ref().is_none_or(|t| t.0 != size) {
            truth = Some((size, truth_frame(levels, opt.truth, size)));
            bar.inc(1);
        }
        let t = &truth.as_ref().expect("just set").1;
        let level = &levels[l];
        let scene = sized(&level.scene, size);
        let (shown, runs) = match frame(&scene, method, interpolation, true, gpu, opt.repeat) {
            Ok(f) => f,
            Err(e) => {
                sweep.interrupted = true;
                bar.finish();
                return (sweep, Err(e.into()));
            }
        };
        let times: Vec<f64> = runs.iter().map(|(b, r)| b + r).collect();
        let builds: Vec<f64> = runs.iter().map(|r| r.0).collect();
        let renders: Vec<f64> = runs.iter().map(|r| r.1).collect();
        let scale = crate::report::display_scale(scene.render.tone, &t.image);
        let comparison = metrics::compare(
            &shown.image,
            &t.image,
            &CompareInputs {
                test_aovs: shown.aovs.as_ref(),
                test_lambert: None,
                reference_aovs: Some(&t.aovs),
                display_scale: scale,
                ppd: opt.ppd,
                kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
            },
        )
        .expect("renders of one size with finite values");
        let vertices = level
            .scene
            .objects
            .iter()
            .map(|o| o.mesh.positions.len() as u64)
            .sum();
        let row = Row {
            width: size[0],
            height: size[1],
            level: level.index,
            level_label: level.label.clone(),
            triangles: level.scene.triangle_count() as u64,
            vertices,
            triangles_drawn: shown.triangles_drawn,
            vertices_drawn: shown.vertices_drawn.unwrap_or(vertices),
            method,
            interpolation,
            repeat: opt.repeat,
            time_median_s: median(&times),
            time_min_s: times.iter().copied().fold(f64::INFINITY, f64::min),
            time_max_s: times.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            times_s: times,
            build_median_s: median(&builds),
            render_median_s: median(&renders),
            evaluations: shown.evaluations,
            fragments: shown.fragments,
            covered_pixels: shown.covered,
            comparison,
        };
        bar.inc(1);
        let written = on_row(&row);
        sweep.rows.push(row);
        sweep.wall_s = t0.elapsed().as_secs_f64();
        if let Err(e) = written {
            sweep.interrupted = true;
            bar.finish();
            return (sweep, Err(e));
        }
    }
    bar.finish();
    sweep.wall_s = t0.elapsed().as_secs_f64();
    (sweep, Ok(()))
}

/// The indices of `rows` on the Pareto frontier of (`time_median_s`, `error`): no other
/// row is at least as fast and at least as accurate and better in one of the two. Rows
/// whose error is not finite are left out. Sorted by time.
pub fn pareto(rows: &[&Row], error: impl Fn(&Row) -> f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rows.len())
        .filter(|&i| error(rows[i]).is_finite())
        .collect();
    idx.sort_by(|&a, &b| {
        rows[a]
            .time_median_s
            .total_cmp(&rows[b].time_median_s)
            .then(error(rows[a]).total_cmp(&error(rows[b])))
    });
    let mut best = f64::INFINITY;
    let mut out = Vec::new();
    for i in idx {
        let e = error(rows[i]);
        if e < best {
            best = e;
            out.push(i);
        }
    }
    out
}

/// The Pareto frontier of one size and one error measure, for `sweep.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Frontier {
    /// Image size.
    pub size: [u32; 2],
    /// `rmse` or `flip`.
    pub error: &'static str,
    /// Row indices into [`Sweep::rows`], fastest first.
    pub rows: Vec<usize>,
}

/// A figure of a row.
pub type Figure = fn(&Row) -> f64;

/// The error measures the plots and frontiers use: RMSE (linear) and mean FLIP.
pub const ERRORS: [(&str, Figure); 2] = [
    ("rmse", |r| r.comparison.pixel.rmse),
    ("flip", |r| r.comparison.flip.pooled.mean),
];

/// Every size's frontier for each of [`ERRORS`].
pub fn frontiers(sweep: &Sweep) -> Vec<Frontier> {
    let mut out = Vec::new();
    for &size in &sweep.options.sizes {
        let idx: Vec<usize> = (0..sweep.rows.len())
            .filter(|&i| [sweep.rows[i].width, sweep.rows[i].height] == size)
            .collect();
        let rows: Vec<&Row> = idx.iter().map(|&i| &sweep.rows[i]).collect();
        for (name, f) in ERRORS {
            out.push(Frontier {
                size,
                error: name,
                rows: pareto(&rows, f).into_iter().map(|k| idx[k]).collect(),
            });
        }
    }
    out
}
