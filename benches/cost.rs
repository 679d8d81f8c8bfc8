//! Per-pixel against interpolated cost on the same scene, across triangle counts and
//! resolutions (issue 5): the reference (one ray and one evaluation per pixel) and the
//! rasterizer's flat, Gouraud and Phong (perspective-correct).
//!
//! Scene: one Phong icosphere filling most of the frame under a point light. Triangles:
//! subdivisions 3, 5, 7, 8 (1,280 to 1,310,720) at 1920×1080; pixels: 256², 512², 1024² and
//! 1920×1080 at subdivision 5 (20,480 triangles). After the run the log–log slopes of time
//! against triangles and against pixels are fitted per path from medians of 5 timed frames.

use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::{Interpolation, Scene, ShadingMode};

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

fn scene(subdivisions: u32, width: u32, height: u32) -> Scene {
    let text = format!(
        r#"
[render]
width = {width}
height = {height}
model = "phong"
[camera]
eye = [0.0, 0.0, 3.0]
fov_y_deg = 45.0
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [3.0, 4.0, 5.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = {subdivisions}
[object.material]
ka = [0.2, 0.2, 0.2]
kd = [0.5, 0.6, 0.7]
ks = [0.5, 0.5, 0.5]
n = 32.0
"#
    );
    Scene::parse(&text, "cost", std::path::Path::new(".")).unwrap()
}

const PATHS: [&str; 4] = ["reference", "flat", "gouraud", "phong"];

/// One frame of `path`: seconds, and the illumination evaluations.
fn frame(s: &Scene, path: &str) -> (f64, u64) {
    let shading = match path {
        "reference" => {
            let o = raycast::render(s, &RayCastOptions::default());
            return (o.build_s + o.render_s, o.counts.illumination_evaluations);
        }
        "flat" => ShadingMode::Flat,
        "gouraud" => ShadingMode::Gouraud,
        _ => ShadingMode::Phong,
    };
    let o = raster::render(
        s,
        &RasterOptions {
            shading,
            interpolation: Interpolation::Perspective,
            aovs: false,
            progress: false,
        },
    );
    (o.build_s + o.render_s, o.counts.illumination_evaluations)
}

/// Least-squares slope of log t against log x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.0.ln(), p.1.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

fn bench(c: &mut Criterion) {
    let triangles = [3u32, 5, 7, 8];
    let sizes = [(256u32, 256u32), (512, 512), (1024, 1024), (1920, 1080)];
    let mut g = c.benchmark_group("cost");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for &sub in &triangles {
        let s = scene(sub, 1920, 1080);
        for p in PATHS {
            let id = format!("{} tris 1920x1080", s.triangle_count());
            g.bench_function(BenchmarkId::new(p, id), |b| b.iter(|| frame(&s, p).0));
        }
    }
    // 20,480 triangles at 1920×1080 is already in the first sweep
    for &(w, h) in &sizes[..3] {
        let s = scene(5, w, h);
        for p in PATHS {
            g.bench_function(BenchmarkId::new(p, format!("20480 tris {w}x{h}")), |b| {
                b.iter(|| frame(&s, p).0)
            });
        }
    }
    g.finish();
    let median = |s: &Scene, p: &str| {
        let mut v: Vec<f64> = (0..5)
            .map(|_| {
                let t = Instant::now();
                frame(s, p);
                t.elapsed().as_secs_f64()
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v[2]
    };
    eprintln!("log-log growth (median of 5 frames per point):");
    for p in PATHS {
        let by_tris: Vec<(f64, f64)> = triangles
            .iter()
            .map(|&sub| {
                let s = scene(sub, 1920, 1080);
                (s.triangle_count() as f64, median(&s, p))
            })
            .collect();
        let by_pixels: Vec<(f64, f64)> = sizes
            .iter()
            .map(|&(w, h)| ((w * h) as f64, median(&scene(5, w, h), p)))
            .collect();
        let evals = frame(&scene(5, 1920, 1080), p).1;
        eprintln!(
            "{p:10} time ~ triangles^{:.2}, time ~ pixels^{:.2}; at 1080p/20480 tris: {:.1} ms, {} evaluations; times by triangles {:?} ms",
            slope(&by_tris),
            slope(&by_pixels),
            by_pixels[3].1 * 1e3,
            evals,
            by_tris
                .iter()
                .map(|x| (x.1 * 1e4).round() / 10.0)
                .collect::<Vec<_>>()
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
