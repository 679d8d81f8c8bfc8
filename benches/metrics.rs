//! Every metric of one comparison on 1920×1080 images, beside one reference render of the
//! same frame (the target: all metrics together take less than that render).
//!
//! Images: the default scene at 1920×1080, the reference (f64 ray cast, with AOVs) against
//! Gouraud (with AOVs), so the Mach and specular measures have real edges and highlights.

use std::time::{Duration, Instant};

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

use criterion::{Criterion, criterion_group, criterion_main};
use refshade::image::Image;
use refshade::metrics::{self, CompareInputs, filter::Plane, flip, mach, specular, ssim};
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, Precision, RayCastOptions, Space};
use refshade::scene::{Interpolation, Scene, ShadingMode};

fn bench(c: &mut Criterion) {
    // freed memory kept for reuse, as the CLI does (src/main.rs)
    refshade::alloc::keep_freed_memory();
    let mut scene = Scene::default_scene();
    scene.render.width = 1920;
    scene.render.height = 1080;
    let (reference, test) = frames(&scene);
    let (r, t) = (&reference.image, &test.image);
    let (ra, ta) = (
        reference.aovs.as_ref().unwrap(),
        test.aovs.as_ref().unwrap(),
    );
    let inputs = CompareInputs {
        test_aovs: Some(ta),
        test_lambert: None,
        reference_aovs: Some(ra),
        display_scale: 1.0,
        ppd: flip::DEFAULT_PPD,
        kink_threshold: mach::DEFAULT_KINK_THRESHOLD,
    };
    let mut g = c.benchmark_group("metrics-1080p");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("reference render (no AOVs)", |b| {
        b.iter(|| raycast::render(&scene, &ropt(false)).render_s)
    });
    g.bench_function("compare (all metrics)", |b| {
        b.iter(|| metrics::compare(t, r, &inputs).unwrap().pixel.rmse)
    });
    g.bench_function("pixel statistics", |b| {
        b.iter(|| metrics::pixel_stats(t, r).unwrap().rmse)
    });
    let (yt, yr) = (Plane::luminance(t), Plane::luminance(r));
    let shown = |p: &Plane| p.map(|v| v.clamp(0.0, 1.0));
    let (st, sr) = (shown(&yt), shown(&yr));
    g.bench_function("ssim", |b| b.iter(|| ssim::ssim(&st, &sr).mssim));
    g.bench_function("flip (refshade)", |b| {
        b.iter(|| flip::flip(t, r, 1.0, flip::DEFAULT_PPD).pooled.mean)
    });
    g.bench_function("flip (nv-flip, parallel strips)", |b| {
        b.iter(|| flip::flip_nvidia(t, r, 1.0, flip::DEFAULT_PPD).pooled.mean)
    });
    let settings = mach::MachSettings::new(flip::DEFAULT_PPD);
    let edges = mach::EdgeAovs {
        width: 1920,
        height: 1080,
        triangle_id: &ta.triangle_id,
        object_id: &ta.object_id,
        depth: &ta.depth,
        normal: &ra.normal.pixels,
    };
    g.bench_function("mach crossings", |b| {
        b.iter(|| mach::crossings(&edges, &settings).len())
    });
    let crossings = mach::crossings(&edges, &settings);
    g.bench_function("mach geometric", |b| {
        b.iter(|| mach::geometric(&yt, &yr, &ta.triangle_id, &crossings, &settings).crossings)
    });
    g.bench_function("mach perceptual", |b| {
        b.iter(|| mach::perceptual(&yt, &yr, 1.0, &crossings, &settings).crossings)
    });
    g.bench_function("specular", |b| {
        b.iter(|| specular::specular(&ta.specular, &ra.specular, flip::DEFAULT_PPD).missed)
    });
    g.finish();
    // The ratio: renders and comparisons alternate (so a slow spell of this shared host
    // falls on both), the medians of each, and the median of the pairs' ratios; at 1080p,
    // then at each size of REFSHADE_RATIO_SIZES (e.g. "640x480,3840x2160").
    let pairs: usize = std::env::var("REFSHADE_RATIO_PAIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(9);
    ratio_check(&scene, &inputs, r, t, pairs);
    let sizes = std::env::var("REFSHADE_RATIO_SIZES").unwrap_or_default();
    for size in sizes.split(',').filter(|s| !s.is_empty()) {
        let Some((w, h)) = size
            .split_once('x')
            .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        else {
            eprintln!("REFSHADE_RATIO_SIZES: {size:?} is not WxH");
            continue;
        };
        let mut scene = scene.clone();
        (scene.render.width, scene.render.height) = (w, h);
        let (reference, test) = frames(&scene);
        let inputs = CompareInputs {
            test_aovs: test.aovs.as_ref(),
            reference_aovs: reference.aovs.as_ref(),
            ..inputs
        };
        ratio_check(&scene, &inputs, &reference.image, &test.image, pairs);
    }
}

/// The reference (f64 ray cast) and Gouraud frames of `scene`, both with AOVs.
fn frames(scene: &Scene) -> (raycast::RenderOutput, raster::RasterOutput) {
    let reference = raycast::render(scene, &ropt(true));
    let test = raster::render(
        scene,
        &RasterOptions {
            shading: ShadingMode::Gouraud,
            interpolation: Interpolation::Perspective,
            aovs: true,
            progress: false,
        },
    );
    (reference, test)
}

fn ropt(aovs: bool) -> RayCastOptions {
    RayCastOptions {
        aovs,
        space: Space::View,
        progress: false,
        precision: Precision::F64,
    }
}

/// `pairs` alternating reference renders (no AOVs) and comparisons of `t` against `r`.
fn ratio_check(scene: &Scene, inputs: &CompareInputs, r: &Image, t: &Image, pairs: usize) {
    let time = |f: &dyn Fn()| {
        let s = Instant::now();
        f();
        s.elapsed().as_secs_f64()
    };
    let (mut render, mut all, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..pairs.max(1) {
        render.push(time(&|| {
            raycast::render(scene, &ropt(false));
        }));
        all.push(time(&|| {
            metrics::compare(t, r, inputs).unwrap();
        }));
        ratio.push(all.last().unwrap() / render.last().unwrap());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // the minima too: contention on this shared host only ever adds time
    let least = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let (render_min, all_min) = (least(&render), least(&all));
    let (render, all, ratio) = (median(&mut render), median(&mut all), median(&mut ratio));
    eprintln!(
        "{}x{}, {pairs} alternating pairs: reference render {:.1} ms, all metrics {:.1} ms \
         (medians), ratio of medians {:.2}, median ratio {ratio:.2}; minima {:.1} and {:.1} ms, \
         ratio {:.2}",
        r.width,
        r.height,
        render * 1e3,
        all * 1e3,
        all / render,
        render_min * 1e3,
        all_min * 1e3,
        all_min / render_min
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
