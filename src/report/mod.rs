//! Reports: the heatmaps of a comparison, and `refshade report` (every shading model of a
//! scene against its reference, as HTML, JSON and Markdown).
//!
//! A report renders the reference (f64 ray cast) and the rasterizer with flat, Gouraud and
//! Phong shading, each with perspective-correct and screen-linear interpolation; compares
//! each with the reference ([`crate::metrics::compare`], with AOVs, so the Mach and
//! specular measures are there); and times every path again without AOVs for the cost
//! (the median of three runs).
//! The reference is rendered with `spp = 1` and without shadows: the rasterizer samples the
//! pixel centre and has no shadows, and the report measures shading, not those.

pub mod canvas;
pub mod heatmaps;
pub(crate) mod html;
mod profile;

use serde::Serialize;

use crate::image::{Aovs, Image};
use crate::metrics::{self, CompareInputs, Comparison};
use crate::raster::{self, RasterOptions};
use crate::raycast::{self, Precision, RayCastOptions, Space};
use crate::scene::{Interpolation, Scene, ShadingMode, Tone};
use crate::summary;

pub use html::markdown;
pub use profile::Profile;

/// The version of `report.json`'s layout (docs/report.md describes it).
pub const SCHEMA: &str = "refshade-report/1";

/// What a report is made with.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ReportOptions {
    /// Pixels per degree for FLIP and the per-degree figures.
    pub ppd: f64,
    /// Show a progress bar (on a terminal).
    #[serde(skip)]
    pub progress: bool,
}

/// One rendered path of the report.
#[derive(Clone, Debug, Serialize)]
pub struct Entry {
    /// `reference`, or `SHADING-INTERPOLATION` (e.g. `gouraud-perspective`).
    pub label: String,
    /// The renderer and its settings.
    pub path: summary::Path,
    /// Seconds to render without AOVs (what the path costs): the median of [`TIMED_RUNS`].
    pub render_s: f64,
    /// Seconds of geometry set-up (BVH or view/clip transform), without AOVs.
    pub build_s: f64,
    /// Illumination-model evaluations.
    pub evaluations: u64,
    /// The renderer's counts.
    pub counts: summary::Counts,
    /// Against the reference (None for the reference itself).
    pub comparison: Option<Comparison>,
    /// The image.
    #[serde(skip)]
    pub image: Image,
    /// Its AOVs.
    #[serde(skip)]
    pub aovs: Aovs,
}

/// A finished report, before it is written.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// The tool's version.
    pub refshade_version: &'static str,
    /// The scene file.
    pub scene: summary::SceneInfo,
    /// Image size.
    pub image_size: [u32; 2],
    /// Options.
    pub options: ReportOptions,
    /// The scene's render settings, as used for the reference (spp 1, no shadows).
    pub render: crate::scene::RenderSettings,
    /// The display scale applied to every image (the scene's tone, on the reference).
    pub display_scale: f32,
    /// Worker threads.
    pub threads: usize,
    /// Objects and triangle counts.
    pub objects: Vec<summary::ObjectInfo>,
    /// Number of lights.
    pub lights: usize,
    /// The reference first, then flat, Gouraud, Phong × perspective, screen.
    pub entries: Vec<Entry>,
    /// The luminance profile along one scanline.
    pub profile: Profile,
    /// With `--gpu`: the adapter that drew the `gpu-*` entries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<crate::gpu::AdapterSummary>,
}

/// The rasterizer configurations a report shows, in order.
pub const CONFIGS: [(ShadingMode, Interpolation); 6] = [
    (ShadingMode::Flat, Interpolation::Perspective),
    (ShadingMode::Flat, Interpolation::Screen),
    (ShadingMode::Gouraud, Interpolation::Perspective),
    (ShadingMode::Gouraud, Interpolation::Screen),
    (ShadingMode::Phong, Interpolation::Perspective),
    (ShadingMode::Phong, Interpolation::Screen),
];

fn name<T: Serialize>(v: T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The display scale of `tone` for images shown beside `reference`: clamp 1, exposure
/// `e`, normalize `1 / max(reference)` (the same for every image, so they compare).
pub fn display_scale(tone: Tone, reference: &Image) -> f32 {
    match tone {
        Tone::Clamp => 1.0,
        Tone::Exposure { exposure } => exposure as f32,
        Tone::Normalize => {
            let m = reference.max_channel();
            if m > 0.0 && m.is_finite() {
                1.0 / m
            } else {
                1.0
            }
        }
    }
}

/// How many times each path is timed without AOVs (the median run is reported).
pub const TIMED_RUNS: usize = 3;

/// The run with the median time of [`TIMED_RUNS`] runs of `f` (which returns its seconds).
fn median_run<T>(mut f: impl FnMut() -> (f64, T)) -> T {
    let mut runs: Vec<(f64, T)> = (0..TIMED_RUNS).map(|_| f()).collect();
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    runs.swap_remove(TIMED_RUNS / 2).1
}

/// The GPU's configurations with `--gpu` (perspective-correct: what a GPU is asked for).
pub const GPU_CONFIGS: [ShadingMode; 3] =
    [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong];

/// Renders and compares everything (see the module documentation); with `gpu`, also the
/// GPU's flat, Gouraud and Phong (`gpu-flat`, `gpu-gouraud`, `gpu-phong`), timed by the
/// median of [`TIMED_RUNS`] draws after a warm-up (the draw alone, on the adapter's clock).
pub fn run(
    scene: &Scene,
    opt: &ReportOptions,
    gpu: Option<&crate::gpu::Gpu>,
) -> Result<Report, crate::gpu::GpuError> {
    let mut scene = scene.clone();
    scene.render.spp = 1;
    scene.render.shadows = false;
    let gpu_configs = if gpu.is_some() {
        GPU_CONFIGS.len() as u64
    } else {
        0
    };
    let steps = (1 + TIMED_RUNS as u64) * (1 + CONFIGS.len() as u64)
        + CONFIGS.len() as u64
        + 3 * gpu_configs;
    let bar = crate::progress::Progress::new(steps, "report", opt.progress);
    let ray = |aovs| RayCastOptions {
        aovs,
        space: Space::View,
        progress: false,
        precision: Precision::F64,
    };
    let reference = raycast::render(&scene, &ray(true));
    bar.inc(1);
    let timed = median_run(|| {
        let o = raycast::render(&scene, &ray(false));
        bar.inc(1);
        (o.render_s, o)
    });
    let scale = display_scale(scene.render.tone, &reference.image);
    let ref_aovs = reference.aovs.expect("asked for AOVs");
    let mut entries = vec![Entry {
        label: "reference".into(),
        path: summary::Path::RayCast {
            space: Space::View,
            truth: crate::raycast::Truth::Mesh,
        },
        render_s: timed.render_s,
        build_s: timed.build_s,
        evaluations: timed.counts.illumination_evaluations,
        counts: summary::Counts::RayCast(timed.counts),
        comparison: None,
        image: reference.image,
        aovs: ref_aovs,
    }];
    for (shading, interpolation) in CONFIGS {
        let ropt = |aovs| RasterOptions {
            shading,
            interpolation,
            aovs,
            progress: false,
        };
        let out = raster::render(&scene, &ropt(true));
        bar.inc(1);
        let timed = median_run(|| {
            let o = raster::render(&scene, &ropt(false));
            bar.inc(1);
            (o.render_s, o)
        });
        let aovs = out.aovs.expect("asked for AOVs");
        let comparison = against(&entries[0], &out.image, &aovs, scale, opt.ppd);
        bar.inc(1);
        entries.push(Entry {
            label: format!("{}-{}", name(shading), name(interpolation)),
            path: summary::Path::Raster {
                shading,
                interpolation,
            },
            render_s: timed.render_s,
            build_s: timed.build_s,
            evaluations: timed.counts.illumination_evaluations,
            counts: summary::Counts::Raster(timed.counts),
            comparison: Some(comparison),
            image: out.image,
            aovs,
        });
    }
    if let Some(g) = gpu {
        for shading in GPU_CONFIGS {
            let e = gpu_entry(g, &scene, shading, &entries[0], scale, opt.ppd, &bar)?;
            entries.push(e);
        }
    }
    bar.finish();
    let profile = Profile::choose(&entries, scale);
    Ok(Report {
        schema: SCHEMA,
        refshade_version: env!("CARGO_PKG_VERSION"),
        scene: summary::SceneInfo::of(&scene),
        image_size: [scene.render.width, scene.render.height],
        options: *opt,
        render: scene.render,
        display_scale: scale,
        threads: rayon::current_num_threads(),
        objects: summary::objects(&scene),
        lights: scene.lights.len(),
        entries,
        profile,
        adapter: gpu.map(|g| g.adapter.clone()),
    })
}

/// The GPU's `shading` as a report entry: one frame with AOVs compared with the reference,
/// and the median of [`TIMED_RUNS`] draws after a warm-up (on the adapter's clock) for cost.
fn gpu_entry(
    g: &crate::gpu::Gpu,
    scene: &Scene,
    shading: ShadingMode,
    reference: &Entry,
    scale: f32,
    ppd: f64,
    bar: &crate::progress::Progress,
) -> Result<Entry, crate::gpu::GpuError> {
    let gopt = |aovs, frames| crate::gpu::GpuOptions {
        shading,
        interpolation: Interpolation::Perspective,
        aovs,
        frames,
        max_draw_triangles: None,
        non_indexed: false,
    };
    let out = crate::gpu::render(g, scene, &gopt(true, 0))?;
    bar.inc(1);
    let timed = crate::gpu::render(g, scene, &gopt(false, TIMED_RUNS as u32))?;
    bar.inc(1);
    let aovs = out.aovs.expect("asked for AOVs");
    let comparison = against(reference, &out.image, &aovs, scale, ppd);
    bar.inc(1);
    let c = timed.counts;
    Ok(Entry {
        label: format!("gpu-{}", name(shading)),
        path: summary::Path::Gpu {
            shading,
            interpolation: Interpolation::Perspective,
        },
        render_s: timed.timings.frame_median_s.unwrap_or(timed.timings.draw_s),
        build_s: timed.build_s,
        // Phong without pipeline statistics: the covered pixels, a lower bound
        evaluations: c.illumination_evaluations.unwrap_or(c.covered_pixels),
        counts: summary::Counts::Gpu(c),
        comparison: Some(comparison),
        image: out.image,
        aovs,
    })
}

/// `test` (with its AOVs) against the report's reference entry.
fn against(reference: &Entry, test: &Image, aovs: &Aovs, scale: f32, ppd: f64) -> Comparison {
    metrics::compare(
        test,
        &reference.image,
        &CompareInputs {
            test_aovs: Some(aovs),
            test_lambert: None,
            reference_aovs: Some(&reference.aovs),
            display_scale: scale,
            ppd,
            kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
        },
    )
    .expect("renders of one scene have one size and finite values")
}

/// The viewer's page of entry `e` against the report's reference (`entries[0]`): every
/// named figure (no limits: a report judges nothing), the maps, the largest errors.
fn viewer_case(r: &Report, e: &Entry, c: &Comparison) -> crate::viewer::Case {
    use crate::viewer::{Case, Figure, Images, Nav};
    let mut figures: Vec<Figure> = crate::metrics::named::METRICS
        .iter()
        .filter_map(|(n, _, _)| Some(Figure::plain(*n, crate::metrics::named::value(c, n)?)))
        .collect();
    figures.push(Figure::plain("psnr_db", c.pixel.psnr_db));
    figures.push(Figure::plain("render_ms", 1e3 * e.render_s));
    let reference = &r.entries[0];
    Case {
        name: e.label.clone(),
        status: None,
        title: format!("refshade report: {} against the reference", e.label),
        about: format!(
            "{} ({}×{}): {} against the f64 ray-cast reference, both rendered by refshade report",
            r.scene.path, r.image_size[0], r.image_size[1], e.label
        ),
        figures,
        notes: Vec::new(),
        commands: Vec::new(),
        images: Some(Images::new(&e.image, &reference.image, c, Vec::new())),
        nav: Nav {
            index: Some("../index.html".into()),
            previous: None,
            next: None,
        },
    }
}

/// Every file of a report, by path relative to its folder: `index.html`, `report.json`,
/// `report.md`, `profile.svg`, `images/LABEL.png`, `heatmaps/LABEL-MAP.png`, the viewer's
/// `view/LABEL.html` per compared entry.
pub fn files(r: &Report) -> Vec<(String, Vec<u8>)> {
    let [w, h] = r.image_size;
    let mut out = Vec::new();
    let tone = Tone::Exposure {
        exposure: r.display_scale as f64,
    };
    let mut maps = Vec::new();
    for e in &r.entries {
        out.push((
            format!("images/{}.png", e.label),
            crate::image::io::encode_png(
                w,
                h,
                &e.image.to_8bit(tone),
                crate::image::io::PngEncoding::Linear,
            ),
        ));
        if let Some(c) = &e.comparison {
            let list = heatmaps::heatmaps(c);
            for m in &list {
                out.push((
                    format!("heatmaps/{}-{}.png", e.label, m.name),
                    crate::image::io::encode_png(
                        m.picture.width,
                        m.picture.height,
                        &m.picture.pixels,
                        crate::image::io::PngEncoding::Srgb,
                    ),
                ));
            }
            maps.push((
                e.label.clone(),
                list.iter().map(|m| (m.name, m.caption)).collect::<Vec<_>>(),
            ));
            out.push((
                format!("view/{}.html", e.label),
                crate::viewer::page::case_page(&viewer_case(r, e, c)).into_bytes(),
            ));
        }
    }
    out.push(("profile.svg".into(), r.profile.svg().into_bytes()));
    out.push((
        "report.json".into(),
        serde_json::to_vec_pretty(r).expect("serializable"),
    ));
    out.push(("report.md".into(), html::markdown(r).into_bytes()));
    out.push(("index.html".into(), html::page(r, &maps).into_bytes()));
    out
}
