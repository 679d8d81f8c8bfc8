//! `refshade experiments`: the seed's claims about illumination and shading, each measured
//! by a handful of renders of a scene from `scenes/experiments/` and given a computed
//! verdict ([`verdict`]).
//!
//! Every experiment states its claim in one sentence, renders, measures, and returns its
//! figures, a table, pictures and a plot; the verdict comes from [`verdict::Check`]s on the
//! figures with thresholds fixed in the code beside the claim. The scenes are compiled in
//! (the binary runs anywhere); `Ctx::width` scales every image, so tests run each
//! experiment on a tiny image.

mod geometry;
mod html;
mod lights;
mod models;
mod shading;
pub mod verdict;

use serde::Serialize;

use crate::image::heatmap::Picture;
use crate::image::{Aovs, Image};
use crate::metrics::{self, CompareInputs, Comparison};
use crate::raster::{self, RasterOptions};
use crate::raycast::{self, Precision, RayCastOptions, Space, Truth};
use crate::scene::{Interpolation, Scene, ShadingMode, Tone};

pub use html::page;
pub use verdict::{Check, Verdict};

/// The version of `experiments.json`'s layout.
pub const SCHEMA: &str = "refshade-experiments/1";

/// How big the experiments' images are.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Ctx {
    /// The width of the main images, pixels (heights keep each scene's aspect ratio).
    pub width: u32,
    /// Pixels per degree for FLIP and the per-degree measures.
    pub ppd: f64,
}

impl Ctx {
    /// The published run.
    pub fn full() -> Ctx {
        Ctx {
            width: 240,
            ppd: metrics::flip::DEFAULT_PPD,
        }
    }

    /// A tiny run (tests): every experiment still produces all its figures.
    pub fn tiny() -> Ctx {
        Ctx {
            width: 48,
            ppd: metrics::flip::DEFAULT_PPD,
        }
    }
}

/// A table of the figures, as text cells.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Table {
    /// Column headings.
    pub columns: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    fn new(columns: &[&str]) -> Table {
        Table {
            columns: columns.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }
}

/// A picture on the page.
#[derive(Clone, Debug)]
pub struct Figure {
    /// What it shows.
    pub caption: String,
    /// The image.
    pub picture: Picture,
}

/// What one experiment measured.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    /// Short name (`--only`).
    pub name: &'static str,
    /// The claim, one sentence.
    pub claim: &'static str,
    /// The seed's words it tests.
    pub seed: &'static str,
    /// Computed from `checks`.
    pub verdict: Verdict,
    /// The checks behind the verdict, with their values.
    pub checks: Vec<Check>,
    /// How it was measured, one or two sentences.
    pub method: String,
    /// The figures, machine-readable.
    pub figures: serde_json::Value,
    /// The figures, as a table.
    pub table: Table,
    /// Pictures.
    #[serde(skip)]
    pub pictures: Vec<Figure>,
    /// A plot (SVG), if any.
    #[serde(skip)]
    pub plot: Option<String>,
    /// Seconds it took.
    pub seconds: f64,
}

/// What an experiment function returns (the runner adds name, claim and verdict).
struct Measured {
    checks: Vec<Check>,
    method: String,
    figures: serde_json::Value,
    table: Table,
    pictures: Vec<Figure>,
    plot: Option<String>,
}

/// One experiment.
pub struct Experiment {
    /// Short name.
    pub name: &'static str,
    /// The claim, one sentence.
    pub claim: &'static str,
    /// The seed's words.
    pub seed: &'static str,
    run: fn(&Ctx) -> Measured,
}

/// The experiments' names, in the order of the page (what `--only` accepts).
pub const NAMES: [&str; 12] = [
    "blinn-4n",
    "blinn-ellipse",
    "mach-refinement",
    "gouraud-misses",
    "flat-pixel-sized",
    "flat-infinity",
    "screen-vs-perspective",
    "per-pixel-cost",
    "normal-transform",
    "vertex-normal-mean",
    "attenuation-separates",
    "attenuation-range",
];

/// Every experiment, in the order of the page.
pub fn all() -> Vec<Experiment> {
    let mut v = Vec::new();
    v.extend(models::experiments());
    v.extend(shading::experiments());
    v.extend(geometry::experiments());
    v.extend(lights::experiments());
    v
}

/// Runs one experiment.
pub fn run(e: &Experiment, ctx: &Ctx) -> Outcome {
    let t0 = std::time::Instant::now();
    let m = (e.run)(ctx);
    Outcome {
        name: e.name,
        claim: e.claim,
        seed: e.seed,
        verdict: verdict::verdict(&m.checks),
        checks: m.checks,
        method: m.method,
        figures: m.figures,
        table: m.table,
        pictures: m.pictures,
        plot: m.plot,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// One outcome's picture files with their captions, and its plot file.
pub type OutcomeFiles = (Vec<(String, String)>, Option<String>);

/// The files of a run: `index.html`, `experiments.json`, `images/NAME-K.png`,
/// `plots/NAME.svg`.
pub fn files(outcomes: &[Outcome], ctx: &Ctx) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut entries = Vec::new();
    for o in outcomes {
        let mut pics = Vec::new();
        for (k, f) in o.pictures.iter().enumerate() {
            let name = format!("images/{}-{k}.png", o.name);
            out.push((
                name.clone(),
                crate::image::io::encode_png(
                    f.picture.width,
                    f.picture.height,
                    &f.picture.pixels,
                    crate::image::io::PngEncoding::Linear,
                ),
            ));
            pics.push((name, f.caption.clone()));
        }
        let plot = o.plot.as_ref().map(|svg| {
            let name = format!("plots/{}.svg", o.name);
            out.push((name.clone(), svg.clone().into_bytes()));
            name
        });
        entries.push((pics, plot));
    }
    let json = serde_json::json!({
        "schema": SCHEMA,
        "refshade_version": env!("CARGO_PKG_VERSION"),
        "settings": ctx,
        "experiments": outcomes.iter().zip(&entries).map(|(o, (pics, plot))| {
            let mut v = serde_json::to_value(o).expect("serializable");
            v["pictures"] = pics.iter().map(|p| p.0.clone()).collect();
            v["plot"] = serde_json::json!(plot);
            v
        }).collect::<Vec<_>>(),
    });
    out.push((
        "experiments.json".into(),
        serde_json::to_vec_pretty(&json).expect("serializable"),
    ));
    out.push((
        "index.html".into(),
        html::page(outcomes, &entries, ctx).into_bytes(),
    ));
    out
}

// ---- helpers shared by the experiments ----

/// A compiled-in scene of `scenes/experiments/`.
fn scene(name: &str, text: &str) -> Scene {
    Scene::parse(
        text,
        &format!("scenes/experiments/{name}.toml"),
        std::path::Path::new("."),
    )
    .unwrap_or_else(|e| panic!("the experiment scene {name} is valid (tested): {e}"))
}

/// Every material's specular exponent `n` set to `n`.
fn set_shininess(scene: &mut Scene, n: f64) {
    for o in &mut scene.objects {
        for m in &mut o.materials {
            m.shininess = n;
        }
    }
}

/// `scene` at `width` (the height keeps the aspect ratio), one sample, no shadows.
fn sized(scene: &Scene, width: u32) -> Scene {
    let mut s = scene.clone();
    let r = &mut s.render;
    r.height = ((width as f64 * r.height as f64 / r.width as f64).round() as u32).max(1);
    r.width = width;
    r.spp = 1;
    r.shadows = false;
    s
}

/// An image with its AOVs.
struct Frame {
    image: Image,
    aovs: Aovs,
    evaluations: u64,
    seconds: f64,
}

/// The per-pixel reference (f64 ray cast) of the triangles, or of the true surfaces.
fn reference(scene: &Scene, truth: Truth) -> Frame {
    let o = raycast::render_truth(
        scene,
        &RayCastOptions {
            aovs: true,
            space: Space::View,
            progress: false,
            precision: Precision::F64,
        },
        truth,
    )
    .expect("experiment scenes are procedural where they ask for the analytic truth");
    Frame {
        image: o.image,
        aovs: o.aovs.expect("asked for AOVs"),
        evaluations: o.counts.illumination_evaluations,
        seconds: o.build_s + o.render_s,
    }
}

/// The rasterizer.
fn raster(scene: &Scene, shading: ShadingMode, interpolation: Interpolation) -> Frame {
    let o = raster::render(
        scene,
        &RasterOptions {
            shading,
            interpolation,
            aovs: true,
            progress: false,
        },
    );
    Frame {
        image: o.image,
        aovs: o.aovs.expect("asked for AOVs"),
        evaluations: o.counts.illumination_evaluations,
        seconds: o.build_s + o.render_s,
    }
}

/// Every measure of `test` against `truth`, displayed at the scene's tone on the truth.
fn compare(scene: &Scene, test: &Frame, truth: &Frame, ppd: f64) -> Comparison {
    metrics::compare(
        &test.image,
        &truth.image,
        &CompareInputs {
            test_aovs: Some(&test.aovs),
            test_lambert: None,
            reference_aovs: Some(&truth.aovs),
            display_scale: crate::report::display_scale(scene.render.tone, &truth.image),
            ppd,
            kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
        },
    )
    .expect("renders of one scene have one size")
}

/// The per-channel differences `test − truth` at the pixels where either frame shows a
/// surface (so a background that fills more or less of the image does not dilute them).
fn object_differences<'a>(test: &'a Frame, truth: &'a Frame) -> impl Iterator<Item = f64> + 'a {
    test.image
        .pixels
        .iter()
        .zip(&truth.image.pixels)
        .enumerate()
        .filter(|(i, _)| {
            test.aovs.object_id[*i] != u32::MAX || truth.aovs.object_id[*i] != u32::MAX
        })
        .flat_map(|(_, (a, b))| (0..3).map(move |c| a[c] as f64 - b[c] as f64))
}

/// RMSE over the object's pixels ([`object_differences`]).
fn object_rmse(test: &Frame, truth: &Frame) -> f64 {
    let (sum, n) =
        object_differences(test, truth).fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// The largest channel error over the object's pixels.
fn object_max_error(test: &Frame, truth: &Frame) -> f64 {
    object_differences(test, truth).fold(0.0, |m, d| m.max(d.abs()))
}

/// The view-space depth `−z` of every covered pixel of `f` (its depth AOV is the distance
/// from the eye along the pixel-centre ray).
fn view_depths(scene: &Scene, f: &Frame) -> Vec<f64> {
    let (w, h) = (f.image.width as usize, f.image.height as usize);
    let t = (0.5 * scene.camera.fov_y).tan();
    let aspect = w as f64 / h as f64;
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if f.aovs.object_id[i] == u32::MAX {
                continue;
            }
            let px = (2.0 * (x as f64 + 0.5) / w as f64 - 1.0) * t * aspect;
            let py = (1.0 - 2.0 * (y as f64 + 0.5) / h as f64) * t;
            // the unit ray (px, py, −1)/|…| has −z = 1/|…|
            out.push(f.aovs.depth[i] as f64 / (px * px + py * py + 1.0).sqrt());
        }
    }
    out
}

/// An image as displayed with `scale` (`clamp(scale·I)`, 8-bit).
fn picture(image: &Image, scale: f64) -> Picture {
    Picture {
        width: image.width,
        height: image.height,
        pixels: image.to_8bit(Tone::Exposure { exposure: scale }),
    }
}

/// Pictures side by side, one caption.
fn figure(caption: impl Into<String>, pictures: &[Picture]) -> Figure {
    Figure {
        caption: caption.into(),
        picture: crate::image::heatmap::side_by_side(pictures),
    }
}

/// `Y = 0.2126 R + 0.7152 G + 0.0722 B` of every pixel, f64.
fn luminance(image: &Image) -> Vec<f64> {
    let k = metrics::filter::LUMINANCE;
    image
        .pixels
        .iter()
        .map(|p| (0..3).map(|c| k[c] as f64 * p[c] as f64).sum())
        .collect()
}

/// `v` with `d` significant digits, for tables.
fn g(v: f64, d: usize) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "—".into()
        } else {
            "∞".into()
        };
    }
    if v == 0.0 {
        return "0".into();
    }
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        let decimals = (d as i32 - 1 - e).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.*e}", d.saturating_sub(1))
    }
}

/// A line plot as SVG: one series per `(label, points)`, optional log axes.
/// An axis's range around `vals`: padded by 8% of the span (linear) or a factor 1.3 (log).
fn axis_range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if log {
        let hi = if hi > lo { hi } else { lo * 10.0 };
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = if hi > lo {
            0.08 * (hi - lo)
        } else {
            0.5 * lo.abs().max(1.0)
        };
        (lo - pad, hi + pad)
    }
}

fn line_plot(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
    log_x: bool,
    log_y: bool,
) -> String {
    use plotters::prelude::*;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (640, 360)).into_drawing_area();
        root.fill(&WHITE).ok();
        let ok = |v: f64, log: bool| v.is_finite() && (!log || v > 0.0);
        let pts: Vec<(f64, f64)> = series
            .iter()
            .flat_map(|s| s.1.iter().copied())
            .filter(|&(x, y)| ok(x, log_x) && ok(y, log_y))
            .collect();
        if pts.is_empty() {
            root.titled(&format!("{title}: no data"), ("sans-serif", 16))
                .ok();
            root.present().ok();
            drop(root);
            return text;
        }
        let (x0, x1) = axis_range(pts.iter().map(|p| p.0), log_x);
        let (y0, y1) = axis_range(pts.iter().map(|p| p.1), log_y);
        let colours = [
            RGBColor(30, 90, 220),
            RGBColor(220, 110, 10),
            RGBColor(20, 150, 60),
            RGBColor(0, 0, 0),
            RGBColor(170, 40, 160),
            RGBColor(120, 120, 120),
        ];
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(x_desc)
                    .y_desc(y_desc)
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()
                    .ok();
                for (i, (label, p)) in series.iter().enumerate() {
                    let c = colours[i % colours.len()];
                    let p: Vec<(f64, f64)> = p
                        .iter()
                        .copied()
                        .filter(|&(x, y)| ok(x, log_x) && ok(y, log_y))
                        .collect();
                    if let Ok(s) = chart.draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))
                    {
                        s.label(label.as_str()).legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2))
                        });
                    }
                    chart
                        .draw_series(p.iter().map(|&q| Circle::new(q, 3, c.filled())))
                        .ok();
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(200, 200, 200))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .ok();
            }};
        }
        macro_rules! builder {
            () => {
                ChartBuilder::on(&root)
                    .caption(title, ("sans-serif", 16))
                    .margin(10)
                    .x_label_area_size(36)
                    .y_label_area_size(60)
            };
        }
        match (log_x, log_y) {
            (false, false) => draw!(builder!().build_cartesian_2d(x0..x1, y0..y1).unwrap()),
            (true, false) => {
                draw!(
                    builder!()
                        .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                        .unwrap()
                )
            }
            (false, true) => {
                draw!(
                    builder!()
                        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                        .unwrap()
                )
            }
            (true, true) => draw!(
                builder!()
                    .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                    .unwrap()
            ),
        }
        root.present().ok();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_with_their_significant_digits() {
        assert_eq!(g(0.012345, 3), "0.0123");
        assert_eq!(g(123.456, 3), "123");
        assert_eq!(g(1.5e-6, 2), "1.5e-6");
        assert_eq!(g(f64::NAN, 3), "—");
        assert_eq!(g(0.0, 3), "0");
    }

    #[test]
    fn names_are_unique_and_every_scene_loads() {
        let all = all();
        let mut names: Vec<&str> = all.iter().map(|e| e.name).collect();
        assert_eq!(names, NAMES, "NAMES lists every experiment in order");
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len());
        assert_eq!(all.len(), 12);
    }
}
