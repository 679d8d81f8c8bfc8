//! How the cost grows (issue 17): the reference's BVH build and its per-pixel render, and
//! the rasterizer's flat, Gouraud and Phong frames, against triangles (icospheres of
//! subdivision 3 to 10: 1,280 to 20,971,520 triangles, at 1920×1080) and against pixels
//! (256² to 4096², at subdivision 5), with fitted exponents and their residuals, and the plot
//! `docs/images/growth.svg`.
//!
//! Each point is the median of 5 frames (3 from subdivision 9 up, where one frame takes
//! seconds): criterion's ten samples of a 21M-triangle frame would take minutes a point,
//! and a median of a few is what the fit needs. Fits are least squares on log t:
//! `log t = a + k·log x` (the exponent k), and for the reference's render against triangles
//! also `t = a + b·log₂ n` (the "log-like" model of a BVH traversal, fitted on the relative
//! error); residuals are the root mean square of log t about each power law, as a factor
//! (`exp(rms)`), and of the relative error about the log-like fit.
//!
//! Then the whole process (`growth/process.rs`): load, BVH build, render and time to the PNG
//! of `refshade render` on OBJ files of the same icospheres, without the cache, writing it and
//! hitting it, with peak memory per triangle, and `docs/images/growth-process.svg`.
//!
//! `cargo bench --bench growth` (both parts), `-- frames` or `-- process` (one). The frames
//! take about 4 minutes on 2 cores (8.4 GB at the largest mesh); the processes about 5.

use std::time::Instant;

// benches/growth/process.rs: not benches/process.rs, which cargo would take for a bench
#[path = "growth/process.rs"]
mod process;

use plotters::prelude::*;
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::{Interpolation, Scene, ShadingMode};

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

fn scene(subdivisions: u32, width: u32, height: u32) -> Scene {
    let text = format!(
        "[render]\nwidth = {width}\nheight = {height}\nmodel = \"phong\"\n\
         [camera]\neye = [0.0, 0.0, 3.0]\nfov_y_deg = 45.0\n\
         [ambient]\nintensity = [0.1, 0.1, 0.1]\n\
         [[light]]\nkind = \"point\"\nposition = [3.0, 4.0, 5.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nshape = \"icosphere\"\nsubdivisions = {subdivisions}\n\
         [object.material]\nka = [0.2, 0.2, 0.2]\nkd = [0.5, 0.6, 0.7]\nks = [0.5, 0.5, 0.5]\nn = 32.0\n"
    );
    Scene::parse(&text, "growth", std::path::Path::new(".")).expect("valid scene")
}

/// The measured series: reference build, reference render, and the three raster frames.
const SERIES: [&str; 5] = [
    "reference build",
    "reference render",
    "flat",
    "gouraud",
    "phong",
];

/// One timing of every series on `s` (seconds).
fn frame(s: &Scene) -> [f64; 5] {
    let o = raycast::render(s, &RayCastOptions::default());
    let mut out = [o.build_s, o.render_s, 0.0, 0.0, 0.0];
    drop(o);
    for (k, shading) in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong]
        .into_iter()
        .enumerate()
    {
        let t = Instant::now();
        let r = raster::render(
            s,
            &RasterOptions {
                shading,
                interpolation: Interpolation::Perspective,
                aovs: false,
                progress: false,
            },
        );
        out[2 + k] = t.elapsed().as_secs_f64();
        drop(r);
    }
    out
}

/// Per series, the median over `n` frames.
fn medians(s: &Scene, n: usize) -> [f64; 5] {
    let runs: Vec<[f64; 5]> = (0..n).map(|_| frame(s)).collect();
    std::array::from_fn(|k| {
        let mut v: Vec<f64> = runs.iter().map(|r| r[k]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

/// Least squares of `y` on `x`: (intercept, slope, rms residual).
fn fit(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let k = sxy / sxx;
    let a = my - k * mx;
    let rms = (x
        .iter()
        .zip(y)
        .map(|(u, v)| (v - a - k * u).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    (a, k, rms)
}

/// The exponent of `t ~ x^k` and the residual factor.
fn power_law(points: &[(f64, f64)]) -> (f64, f64) {
    let x: Vec<f64> = points.iter().map(|p| p.0.ln()).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let (_, k, rms) = fit(&x, &y);
    (k, rms.exp())
}

/// `t = a + b·log₂ n`, fitted by least squares of the relative error `(t − a − b·log₂ n)/t`
/// (weights `1/t²`, so that the small times count as much as the large): (a, b, the rms
/// relative residual).
fn log_like(points: &[(f64, f64)]) -> (f64, f64, f64) {
    // weighted normal equations for y = a + b x with weights w = 1/t²
    let (mut sw, mut swx, mut swy, mut swxx, mut swxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(n, t) in points {
        let (x, w) = (n.log2(), 1.0 / (t * t));
        sw += w;
        swx += w * x;
        swy += w * t;
        swxx += w * x * x;
        swxy += w * x * t;
    }
    let b = (sw * swxy - swx * swy) / (sw * swxx - swx * swx);
    let a = (swy - b * swx) / sw;
    let rms = (points
        .iter()
        .map(|&(n, t)| ((t - a - b * n.log2()) / t).powi(2))
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    (a, b, rms)
}

type Series = Vec<Vec<(f64, f64)>>;

/// One log–log panel of `data` (a series per label, each `(x, seconds)`).
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    data: &Series,
    labels: &[&str],
    xlabel: &str,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let colours = [
        BLACK,
        RGBColor(120, 120, 120),
        BLUE,
        RED,
        RGBColor(0, 140, 0),
        RGBColor(200, 120, 0),
    ];
    let xs: Vec<f64> = data[0].iter().map(|p| p.0).collect();
    let ys: Vec<f64> = data.iter().flatten().map(|p| p.1).collect();
    let (x0, x1) = (xs[0] / 1.5, xs[xs.len() - 1] * 1.5);
    let (y0, y1) = (
        ys.iter().copied().fold(f64::MAX, f64::min) / 1.5,
        ys.iter().copied().fold(0.0, f64::max) * 1.5,
    );
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        // 1, 2 and 5 times powers of ten, as 1e4 rather than 10000.0
        .x_label_formatter(&|v| refshade::sweep::plots::log_tick(*v))
        .y_label_formatter(&|v| refshade::sweep::plots::log_tick(*v))
        .x_desc(xlabel)
        .y_desc("seconds (median)")
        .draw()?;
    for (k, series) in data.iter().enumerate() {
        let c = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(series.iter().copied(), c.stroke_width(2)))?
            .label(labels[k])
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        chart.draw_series(series.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn plot(
    by_tris: &Series,
    by_pixels: &Series,
    path: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1100, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(550);
    panel(&left, by_tris, &SERIES, "triangles (1920x1080)")?;
    panel(&right, by_pixels, &SERIES, "pixels (20,480 triangles)")?;
    root.present()?;
    Ok(())
}

/// The whole-process series of [`process_growth`].
const PROCESS_SERIES: [&str; 6] = [
    "load (load_s)",
    "BVH build (bvh_build_s)",
    "render (render_s)",
    "to the PNG, --no-cache",
    "to the PNG, first (writes the cache)",
    "to the PNG, second (cache hit)",
];

/// The [`PROCESS_SERIES`] of one mesh, from its median runs without the cache, writing it
/// and hitting it.
fn figures(cold: &process::Run, first: &process::Run, hit: &process::Run) -> [f64; 6] {
    [
        cold.load,
        cold.bvh,
        cold.render,
        cold.wall,
        first.wall,
        hit.wall,
    ]
}

/// Load, build, render and time to the PNG of whole `refshade render` processes against
/// triangles (subdivisions 5 to 10), with peak memory per triangle; the table, the fits and
/// `docs/images/growth-process.svg`.
fn process_growth() {
    use process::{Mode, median, run, write_case};
    let dir = tempfile::tempdir().expect("a temporary folder");
    let cache = dir.path().join("cache");
    let mut series: Series = vec![Vec::new(); PROCESS_SERIES.len()];
    let mut rows = Vec::new();
    for sub in 5..=10u32 {
        let (scene, n, bytes) = write_case(dir.path(), sub);
        let reps = if n >= 1 << 20 { 3 } else { 5 };
        let mut runs: [Vec<process::Run>; 3] = Default::default();
        for _ in 0..reps {
            for (k, mode) in [Mode::NoCache, Mode::FirstWrite, Mode::Hit]
                .into_iter()
                .enumerate()
            {
                runs[k].push(run(&scene, dir.path(), &cache, mode));
            }
        }
        let [cold, first, hit] = runs.map(|r| median(&r));
        let n = n as f64;
        let f = figures(&cold, &first, &hit);
        for (k, t) in f.into_iter().enumerate() {
            series[k].push((n, t));
        }
        eprintln!(
            "{n:>10} triangles: load {:.3} build {:.3} render {:.3} | no cache {:.3} first {:.3} hit {:.3} s",
            f[0], f[1], f[2], f[3], f[4], f[5]
        );
        rows.push((n, bytes, cold, first, hit));
        // the OBJ and the entries of this size are not needed by the next
        let _ = std::fs::remove_dir_all(&cache);
        let _ = std::fs::remove_file(dir.path().join(format!("icosphere-{sub}.obj")));
    }
    let per_tri = |r: &process::Run, n: f64| {
        r.peak
            .map(|p| format!("{:.0}", p / n))
            .unwrap_or_else(|| "–".into())
    };
    println!(
        "\n| triangles | OBJ MB | load | BVH build | render | to the PNG, no cache | first (writes) | hit | peak B/triangle, no cache | peak B/triangle, hit |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (n, bytes, cold, first, hit) in &rows {
        let f = figures(cold, first, hit).map(|t| format!("{t:.3}"));
        println!(
            "| {n} | {:.0} | {} | {} | {} |",
            *bytes as f64 / 1e6,
            f.join(" | "),
            per_tri(cold, *n),
            per_tri(hit, *n)
        );
    }
    // the small meshes measure the process's fixed cost, not the growth: fit from 3e5 up
    println!("\n| series | exponent vs triangles, 327,680 to 20,971,520 | residual |");
    println!("|---|---|---|");
    for (k, s) in series.iter().enumerate() {
        let big: Vec<(f64, f64)> = s.iter().copied().filter(|p| p.0 >= 3e5).collect();
        let (e, r) = power_law(&big);
        println!("| {} | {e:.3} | ×{r:.3} |", PROCESS_SERIES[k]);
    }
    let out = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/images/growth-process.svg"
    );
    let drawn = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::new(out, (700, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        panel(
            &root,
            &series,
            &PROCESS_SERIES,
            "triangles (OBJ, 1920x1080)",
        )?;
        root.present()?;
        Ok(())
    })();
    match drawn {
        Ok(()) => eprintln!("wrote {out}"),
        Err(e) => eprintln!("plot: {e}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list" || a == "--test") {
        // `cargo test --benches` and criterion's listing: nothing to do
        return;
    }
    // `cargo bench --bench growth -- frames` or `-- process`: one part; no word, both
    let words: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let wants = |part: &str| words.is_empty() || words.iter().any(|w| *w == part);
    if wants("frames") {
        frames_growth();
    }
    if wants("process") {
        process_growth();
    }
}

/// The frames against triangles and pixels (issue 17): tables, fits and `docs/images/growth.svg`.
fn frames_growth() {
    // the fits, checked on exact data first: t = 3·x^1.5 and t = 2 + 0.5·log2 x
    let exact: Vec<(f64, f64)> = [1e3, 1e4, 1e5]
        .iter()
        .map(|&x: &f64| (x, 3.0 * x.powf(1.5)))
        .collect();
    let (k, r) = power_law(&exact);
    assert!(
        (k - 1.5).abs() < 1e-12 && (r - 1.0).abs() < 1e-12,
        "{k} {r}"
    );
    let exact: Vec<(f64, f64)> = [1e3, 1e4, 1e5]
        .iter()
        .map(|&x: &f64| (x, 2.0 + 0.5 * x.log2()))
        .collect();
    let (a, b, r) = log_like(&exact);
    assert!(
        (a - 2.0).abs() < 1e-9 && (b - 0.5).abs() < 1e-12 && r < 1e-12,
        "{a} {b} {r}"
    );
    // one frame first, so that the first point does not carry the process's first page
    // faults and thread start-up (the previous run's first reference render: 0.23 s, against
    // 0.13 s at four times the triangles)
    medians(&scene(4, 1920, 1080), 1);
    let subdivisions = 3..=10u32;
    let sizes = [256u32, 512, 1024, 2048, 4096];
    let mut by_tris: Series = vec![Vec::new(); 5];
    for sub in subdivisions {
        let s = scene(sub, 1920, 1080);
        let n = s.triangle_count() as f64;
        let m = medians(&s, if sub >= 9 { 3 } else { 5 });
        eprintln!("{n:>10} triangles: {m:.4?} s");
        for k in 0..5 {
            by_tris[k].push((n, m[k]));
        }
    }
    let mut by_pixels: Series = vec![Vec::new(); 5];
    for side in sizes {
        let s = scene(5, side, side);
        let m = medians(&s, 5);
        eprintln!("{side:>5}² pixels: {m:.4?} s");
        for k in 0..5 {
            by_pixels[k].push(((side * side) as f64, m[k]));
        }
    }
    println!("| series | exponent vs triangles | residual | exponent vs pixels | residual |");
    println!("|---|---|---|---|---|");
    for k in 0..5 {
        let (kt, rt) = power_law(&by_tris[k]);
        let (kp, rp) = power_law(&by_pixels[k]);
        println!(
            "| {} | {kt:.3} | ×{rt:.3} | {kp:.3} | ×{rp:.3} |",
            SERIES[k]
        );
    }
    for (label, upto) in [("all", f64::INFINITY), ("up to 10^6", 1e6)] {
        let pts: Vec<(f64, f64)> = by_tris[1].iter().copied().filter(|p| p.0 <= upto).collect();
        let (a, b, r) = log_like(&pts);
        println!(
            "\nreference render ({label}) = {a:.4} s + {b:.5} s · log2(triangles), rms relative residual {:.1}%",
            r * 100.0
        );
    }
    println!("\n| triangles | {} |", SERIES.join(" | "));
    println!("|---|---|---|---|---|---|");
    for i in 0..by_tris[0].len() {
        let row: Vec<String> = (0..5).map(|k| format!("{:.4}", by_tris[k][i].1)).collect();
        println!("| {} | {} |", by_tris[0][i].0, row.join(" | "));
    }
    println!("\n| pixels | {} |", SERIES.join(" | "));
    println!("|---|---|---|---|---|---|");
    for i in 0..by_pixels[0].len() {
        let row: Vec<String> = (0..5)
            .map(|k| format!("{:.4}", by_pixels[k][i].1))
            .collect();
        let side = (by_pixels[0][i].0.sqrt()) as u32;
        println!("| {side}² | {} |", row.join(" | "));
    }
    let out = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/images/growth.svg");
    match plot(&by_tris, &by_pixels, out) {
        Ok(()) => eprintln!("wrote {out}"),
        Err(e) => eprintln!("plot: {e}"),
    }
}
