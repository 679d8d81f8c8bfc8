//! The reference ray caster at 1920×1080, 1 spp, one point light, Phong: BVH build, obvhs's
//! bare traversal with its own (Möller–Trumbore) triangle test, our closest-hit query
//! alone (conservative traversal + watertight test), and the full render (hit refinement in
//! f64 and f64 shading), side by side on the same primary rays.
//!
//! Scenes: a 1,310,720-triangle icosphere filling the frame (procedural) and the Stanford
//! bunny (69,451 triangles; needs ../shared/meshes, skipped without it). Both match the
//! Embree peer's bench scenes (`../shared/peers/embree/scenes/bench_*_1080p.toml`).

use std::time::Duration;

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use glam::{Vec3, Vec3A};
use rayon::prelude::*;
use refshade::raycast::accel::{Accel, Ray};
use refshade::raycast::{RayCastOptions, Space};
use refshade::scene::Scene;

#[path = "common/scenes.rs"]
mod scenes;
use scenes::scenes;

/// View-space f32 triangles and the primary rays through the pixel centres, as the renderer
/// makes them.
fn rays_and_tris(s: &Scene) -> (Vec<[Vec3; 3]>, Vec<Vec3>) {
    let view = s.camera.view_from_world();
    let mut tris = Vec::new();
    for o in &s.objects {
        let m = o.mesh_in(&view);
        tris.extend(
            m.triangles
                .iter()
                .map(|t| t.map(|i| m.positions[i as usize].as_vec3())),
        );
    }
    let grid = s.camera.pixel_grid(s.render.width, s.render.height);
    let mut dirs = Vec::with_capacity((s.render.width * s.render.height) as usize);
    for y in 0..s.render.height {
        for x in 0..s.render.width {
            dirs.push(grid.view_ray(x as f64 + 0.5, y as f64 + 0.5).as_vec3());
        }
    }
    (tris, dirs)
}

fn bench(c: &mut Criterion) {
    for (name, s) in scenes() {
        let (tris, dirs) = rays_and_tris(&s);
        let mut g = c.benchmark_group("raycast");
        g.sample_size(10)
            .measurement_time(Duration::from_secs(8))
            .warm_up_time(Duration::from_secs(2));

        g.bench_function(BenchmarkId::new("bvh_build_ours", name), |b| {
            b.iter(|| Accel::build(&tris))
        });

        let otris: Vec<obvhs::triangle::Triangle> = tris
            .iter()
            .map(|t| obvhs::triangle::Triangle {
                v0: t[0].into(),
                v1: t[1].into(),
                v2: t[2].into(),
            })
            .collect();
        let mut core = Duration::ZERO;
        let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(
            &otris,
            obvhs::BvhBuildParams::medium_build(),
            &mut core,
        );
        let ordered: Vec<_> = bvh
            .primitive_indices
            .iter()
            .map(|&i| otris[i as usize])
            .collect();
        g.bench_function(BenchmarkId::new("closest_hit_obvhs_bare", name), |b| {
            b.iter(|| {
                dirs.par_iter()
                    .map(|d| {
                        let ray = obvhs::ray::Ray::new_inf(Vec3A::ZERO, (*d).into());
                        let mut hit = obvhs::ray::RayHit::none();
                        bvh.ray_traverse(ray, &mut hit, |r, id| ordered[id].intersect(r));
                        hit.primitive_id
                    })
                    .filter(|&id| id != u32::MAX)
                    .count()
            })
        });

        let cw = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &otris,
            obvhs::BvhBuildParams::medium_build(),
            &mut core,
        );
        let cw_ordered: Vec<_> = cw
            .primitive_indices
            .iter()
            .map(|&i| otris[i as usize])
            .collect();
        g.bench_function(
            BenchmarkId::new("closest_hit_obvhs_cwbvh_bare", name),
            |b| {
                b.iter(|| {
                    dirs.par_iter()
                        .map(|d| {
                            let ray = obvhs::ray::Ray::new_inf(Vec3A::ZERO, (*d).into());
                            let mut hit = obvhs::ray::RayHit::none();
                            cw.ray_traverse(ray, &mut hit, |r, id| cw_ordered[id].intersect(r));
                            hit.primitive_id
                        })
                        .filter(|&id| id != u32::MAX)
                        .count()
                })
            },
        );

        let (accel, _) = Accel::build(&tris);
        g.bench_function(BenchmarkId::new("closest_hit_ours", name), |b| {
            b.iter(|| {
                dirs.par_iter()
                    .filter_map(|d| {
                        accel.intersect(
                            &Ray {
                                origin: Vec3::ZERO,
                                dir: *d,
                            },
                            f32::INFINITY,
                        )
                    })
                    .count()
            })
        });

        g.bench_function(BenchmarkId::new("closest_hit_ours_packets", name), |b| {
            b.iter(|| {
                dirs.par_chunks(refshade::raycast::accel::PACKET)
                    .map(|p| {
                        accel
                            .intersect_packet(Vec3::ZERO, p, f32::INFINITY)
                            .iter()
                            .filter(|h| h.is_some())
                            .count()
                    })
                    .sum::<usize>()
            })
        });

        let opt = RayCastOptions {
            aovs: false,
            space: Space::View,
            progress: false,
            precision: refshade::raycast::Precision::F64,
        };
        g.bench_function(BenchmarkId::new("full_render", name), |b| {
            b.iter(|| refshade::raycast::render(&s, &opt).render_s)
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
