//! The rasterizer at 1920×1080 beside the reference, same scenes, same run: flat, Gouraud
//! and Phong (perspective-correct), and the ray-cast reference of the same scene.
//!
//! Scenes: the 1,310,720-triangle icosphere filling the frame (procedural) and the Stanford
//! bunny (needs ../shared/meshes, skipped without it), as in `benches/raycast.rs` and the
//! Mesa peer's timing scenes. Each iteration is one whole frame (`raster::render`,
//! `raycast::render`), including moving the geometry to view space.

use std::time::Duration;

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions, Space};
use refshade::scene::{Interpolation, ShadingMode};

#[path = "common/scenes.rs"]
mod scenes;
use scenes::scenes;

fn bench(c: &mut Criterion) {
    for (name, s) in scenes() {
        let mut g = c.benchmark_group("raster");
        g.sample_size(10)
            .measurement_time(Duration::from_secs(6))
            .warm_up_time(Duration::from_secs(1));
        for (label, shading) in [
            ("flat", ShadingMode::Flat),
            ("gouraud", ShadingMode::Gouraud),
            ("phong", ShadingMode::Phong),
        ] {
            let opt = RasterOptions {
                shading,
                interpolation: Interpolation::Perspective,
                aovs: false,
                progress: false,
            };
            let out = raster::render(&s, &opt);
            let secs = out.render_s;
            eprintln!(
                "{name} {label}: {} triangles, {} fragments, {} shaded pixels, {} evaluations; \
                 one frame render_s {:.1} ms = {:.1} Mtri/s, {:.1} Mfrag/s",
                out.counts.triangles,
                out.counts.fragments,
                out.counts.covered_pixels,
                out.counts.illumination_evaluations,
                secs * 1e3,
                out.counts.triangles as f64 / secs / 1e6,
                out.counts.fragments as f64 / secs / 1e6
            );
            g.bench_function(BenchmarkId::new(label, name), |b| {
                b.iter(|| raster::render(&s, &opt).render_s)
            });
        }
        let opt = RayCastOptions {
            aovs: false,
            space: Space::View,
            progress: false,
            precision: refshade::raycast::Precision::F64,
        };
        g.bench_function(BenchmarkId::new("reference", name), |b| {
            b.iter(|| raycast::render(&s, &opt).render_s)
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
