//! The illumination model alone, per level of the equation and per light count: what each
//! term costs, and that a term the scene does not use costs nothing ("model only what a
//! scene requires").
//!
//! 65,536 surface points (normals in a cone around +z, positions on a 2×2 patch, V towards
//! an eye at z = 3), evaluated through `shading::illuminate` exactly as the renderers call
//! it, in f64 (the reference) and f32 (the rasterizer). Levels: emissive, +ambient,
//! +Lambert, +attenuation, +Phong, +Blinn-Phong with 1 light; Phong with 1, 4, 16, 64
//! lights; and the controls: model "phong" with every ks = 0 (the plan drops the specular
//! term) against model "lambert", and attenuation (1, 0, 0) switched off in the plan
//! against none. After the run the medians are printed as ratios to "+Lambert, 1 light".

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use refshade::math::{Lanes, Real, Rgb, V3};
use refshade::shading::{self, Emitter, Light, Material, Model, Plan, SurfacePoint};

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

const POINTS: usize = 65_536;

fn points<T: Real>() -> Vec<SurfacePoint<T>> {
    // a fixed low-discrepancy pattern: the same points every run
    (0..POINTS)
        .map(|i| {
            let (u, v) = (
                (i as f64 * 0.754_877_666).fract(),
                (i as f64 * 0.569_840_291).fract(),
            );
            let p = [2.0 * u - 1.0, 2.0 * v - 1.0, 0.0];
            let (th, ph) = (0.9 * v.acos() * 0.5, std::f64::consts::TAU * u);
            let n = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            let e = [-p[0], -p[1], 3.0 - p[2]];
            let l = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            let f = |x: f64| T::from_f64(x);
            SurfacePoint {
                p: V3::new(f(p[0]), f(p[1]), f(p[2])),
                n: V3::new(f(n[0]), f(n[1]), f(n[2])),
                v: V3::new(f(e[0] / l), f(e[1] / l), f(e[2] / l)),
            }
        })
        .collect()
}

fn lights(count: usize, attenuation: Option<[f64; 3]>) -> Vec<Light<f64>> {
    (0..count)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / count as f64;
            Light {
                intensity: Rgb::splat(1.0 / count as f64),
                attenuation,
                emitter: Emitter::Point {
                    position: V3::new(2.0 * a.cos(), 2.0 * a.sin(), 3.0),
                },
            }
        })
        .collect()
}

/// One configuration: its plan, material and lights.
struct Case {
    name: String,
    plan: Plan,
    material: Material<f64>,
    lights: Vec<Light<f64>>,
}

fn case(name: &str, model: Model, ks: f64, count: usize, att: Option<[f64; 3]>) -> Case {
    let material = Material {
        ke: Rgb::splat(0.05),
        ka: Rgb::splat(0.2),
        kd: Rgb::new(0.6, 0.5, 0.4),
        ks: Rgb::splat(ks),
        shininess: 32.0,
    };
    let lights = lights(count, att);
    let plan = Plan::new(model, &[material], Rgb::splat(0.1), &lights);
    Case {
        name: name.into(),
        plan,
        material,
        lights,
    }
}

fn cases() -> Vec<Case> {
    let att = Some([1.0, 0.1, 0.02]);
    let mut v = vec![
        case("emissive", Model::Emissive, 0.5, 1, None),
        case("+ambient", Model::Ambient, 0.5, 1, None),
        case("+lambert", Model::Lambert, 0.5, 1, None),
        case("+attenuation", Model::Lambert, 0.5, 1, att),
        case("+phong", Model::Phong, 0.5, 1, att),
        case("+blinn-phong", Model::BlinnPhong, 0.5, 1, att),
        case("control: phong model, ks = 0", Model::Phong, 0.0, 1, None),
    ];
    for n in [4, 16, 64] {
        v.push(case(
            &format!("+phong, {n} lights"),
            Model::Phong,
            0.5,
            n,
            att,
        ));
    }
    v
}

fn run<T: Real>(c: &Case, pts: &[SurfacePoint<T>]) -> T {
    let m = c.material.cast::<T>();
    let lights: Vec<Light<T>> = c.lights.iter().map(|l| l.cast()).collect();
    let ambient = Rgb::splat(T::from_f64(0.1));
    let mut acc = T::ZERO;
    for p in pts {
        let t = shading::illuminate(&c.plan, &m, p, ambient, &lights, &mut |_| true);
        acc += t.total().r;
    }
    acc
}

/// The points `N` at a time, as lanes.
fn lanes<T: Real, const N: usize>(pts: &[SurfacePoint<T>]) -> Vec<SurfacePoint<Lanes<T, N>>> {
    pts.chunks_exact(N)
        .map(|c| SurfacePoint {
            p: V3::from_lanes(&std::array::from_fn(|j| c[j].p)),
            n: V3::from_lanes(&std::array::from_fn(|j| c[j].n)),
            v: V3::from_lanes(&std::array::from_fn(|j| c[j].v)),
        })
        .collect()
}

/// [`run`] with the points `N` at a time through `shading::illuminate_lanes`, as the
/// rasterizer's Phong shading calls it.
fn run_lanes<T: Real, const N: usize>(c: &Case, pts: &[SurfacePoint<Lanes<T, N>>]) -> T {
    let m = Material::splat(&c.material.cast::<T>());
    let lights: Vec<Light<Lanes<T, N>>> = c.lights.iter().map(|l| l.cast::<T>().splat()).collect();
    let ambient = Rgb::splat_lanes(Rgb::splat(T::from_f64(0.1)));
    let mut acc = T::ZERO;
    for p in pts {
        let t = shading::illuminate_lanes(&c.plan, &m, p, ambient, &lights, &mut |_, l| l);
        acc += t.total().r.lane(0);
    }
    acc
}

fn bench(cr: &mut Criterion) {
    let (p64, p32) = (points::<f64>(), points::<f32>());
    let (l64, l32) = (lanes::<f64, 4>(&p64), lanes::<f32, 8>(&p32));
    let cases = cases();
    let mut g = cr.benchmark_group("shading");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500))
        .throughput(Throughput::Elements(POINTS as u64));
    for c in &cases {
        g.bench_function(BenchmarkId::new("f64", &c.name), |b| {
            b.iter(|| black_box(run(c, black_box(&p64))))
        });
        g.bench_function(BenchmarkId::new("f32", &c.name), |b| {
            b.iter(|| black_box(run(c, black_box(&p32))))
        });
    }
    g.finish();
    // ratios, from medians of 21 timed runs each, taken here side by side
    let median = |f: &dyn Fn()| {
        let mut v: Vec<f64> = (0..21)
            .map(|_| {
                let s = Instant::now();
                f();
                s.elapsed().as_secs_f64()
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v[10]
    };
    let base64 = median(&|| {
        black_box(run(&cases[2], &p64));
    });
    let base32 = median(&|| {
        black_box(run(&cases[2], &p32));
    });
    eprintln!("per evaluation, and relative to +lambert with 1 light:");
    for c in &cases {
        let t64 = median(&|| {
            black_box(run(c, &p64));
        });
        let t32 = median(&|| {
            black_box(run(c, &p32));
        });
        let t32_lanes = median(&|| {
            black_box(run_lanes(c, &l32));
        });
        let t64_lanes = median(&|| {
            black_box(run_lanes(c, &l64));
        });
        eprintln!(
            "{:32} f64 {:6.2} ns ({:5.2}x)   f32 {:6.2} ns ({:5.2}x)   lanes: f64x4 {:5.2}x of f64, f32x8 {:5.2}x of f32",
            c.name,
            t64 * 1e9 / POINTS as f64,
            t64 / base64,
            t32 * 1e9 / POINTS as f64,
            t32 / base32,
            t64_lanes / t64,
            t32_lanes / t32,
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
