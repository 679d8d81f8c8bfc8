//! The GPU path on the adapter it finds (`refshade gpu`'s choice: a real GPU before a CPU
//! one), 1920×1080, side by side in one run:
//! - `gpu-frame`: flat, Gouraud and Phong on the benchmark scenes (the 1.3M-triangle
//!   icosphere; the Stanford bunny where ../shared/meshes exists);
//! - `gpu-terms`: Phong shading of the icosphere with each level of the model, and with the
//!   specular term *asked for but unused* (`model = "phong"`, every ks = 0): the plan compiles
//!   it out, so it must cost what `lambert` costs; the printed ratios say whether it does.
//!
//! Each iteration is one frame's draws (every pass, no read-back), timed on the adapter's
//! clock (timestamp queries; wall time where it has none) after a warm-up: criterion's
//! `iter_custom` is given the sum of `iters` frames. Without an adapter the bench says so
//! and measures nothing.

use std::time::Duration;

#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use refshade::gpu::{self, AdapterFilter, Gpu, GpuOptions};
use refshade::scene::{Interpolation, Scene, ShadingMode};

#[path = "common/scenes.rs"]
mod scenes;
use scenes::scenes;

/// `iters` frames of `s` on `g`, after a warm-up: their total GPU time.
fn frames(g: &Gpu, s: &Scene, shading: ShadingMode, iters: u64) -> Duration {
    let opt = GpuOptions {
        shading,
        interpolation: Interpolation::Perspective,
        aovs: false,
        frames: iters as u32,
        max_draw_triangles: None,
        non_indexed: false,
    };
    let out = gpu::render(g, s, &opt).expect("a GPU frame");
    Duration::from_secs_f64(out.timings.frames_s.iter().sum())
}

/// The median frame of `n` frames.
fn median_frame(g: &Gpu, s: &Scene, shading: ShadingMode, n: u32) -> f64 {
    let opt = GpuOptions {
        shading,
        interpolation: Interpolation::Perspective,
        aovs: false,
        frames: n,
        max_draw_triangles: None,
        non_indexed: false,
    };
    let out = gpu::render(g, s, &opt).expect("a GPU frame");
    out.timings.frame_median_s.expect("frames were drawn")
}

fn with_model(s: &Scene, model: &str, ks_zero: bool) -> Scene {
    let mut s = s.clone();
    s.render.model = match model {
        "emissive" => refshade::shading::Model::Emissive,
        "ambient" => refshade::shading::Model::Ambient,
        "lambert" => refshade::shading::Model::Lambert,
        "phong" => refshade::shading::Model::Phong,
        _ => refshade::shading::Model::BlinnPhong,
    };
    if ks_zero {
        for o in &mut s.objects {
            for m in &mut o.materials {
                m.ks = refshade::math::Rgb::zero();
            }
        }
    }
    s
}

fn bench(c: &mut Criterion) {
    let g = match Gpu::open(&AdapterFilter::default()) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("benches/gpu: no GPU adapter, nothing measured: {e}");
            return;
        }
    };
    eprintln!("benches/gpu on {}", g.adapter.line());
    let all = scenes();
    for (name, s) in &all {
        let mut grp = c.benchmark_group("gpu-frame");
        grp.sample_size(10)
            .measurement_time(Duration::from_secs(8))
            .warm_up_time(Duration::from_secs(1));
        for (label, shading) in [
            ("flat", ShadingMode::Flat),
            ("gouraud", ShadingMode::Gouraud),
            ("phong", ShadingMode::Phong),
        ] {
            grp.bench_function(BenchmarkId::new(label, name), |b| {
                b.iter_custom(|iters| frames(&g, s, shading, iters))
            });
        }
        grp.finish();
    }
    let (_, ico) = &all[0];
    let variants = [
        ("emissive", "emissive", false),
        ("ambient", "ambient", false),
        ("lambert", "lambert", false),
        ("phong-ks0", "phong", true),
        ("phong", "phong", false),
        ("blinn-phong", "blinn-phong", false),
    ];
    let mut grp = c.benchmark_group("gpu-terms");
    grp.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for (label, model, ks0) in variants {
        let s = with_model(ico, model, ks0);
        grp.bench_function(BenchmarkId::new(label, "icosphere"), |b| {
            b.iter_custom(|iters| frames(&g, &s, ShadingMode::Phong, iters))
        });
    }
    grp.finish();
    // the ratios, alternating the variants in one spell (this machine is noisy)
    let mut medians: Vec<(&str, Vec<f64>)> = variants.iter().map(|v| (v.0, Vec::new())).collect();
    for _ in 0..5 {
        for (k, (_, model, ks0)) in variants.iter().enumerate() {
            let s = with_model(ico, model, *ks0);
            medians[k]
                .1
                .push(median_frame(&g, &s, ShadingMode::Phong, 5));
        }
    }
    let med = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let lambert = med(&medians[2].1);
    for (label, v) in &medians {
        eprintln!(
            "gpu-terms {label}: median frame {:.1} ms, {:.3}x lambert",
            med(v) * 1e3,
            med(v) / lambert
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
