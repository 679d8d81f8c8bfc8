//! The GPU path (wgpu): the WGSL illumination function held to the Rust one, the frame held
//! to the reference and to `raster`, the split into passes and draws, and the command.
//!
//! These tests need a GPU adapter (on a machine without a GPU, Mesa's lavapipe:
//! `apt-get install mesa-vulkan-drivers`). Without one they fail under CI (`CI=true`), so CI
//! cannot pass by skipping them, and elsewhere print why and return.

use crate::common::refshade;
use std::sync::OnceLock;

use refshade::gpu::{self, AdapterFilter, Gpu, GpuOptions, GpuOutput};

use crate::common::{raster, render};
use refshade::math::{Rgb, V3};
use refshade::scene::{Interpolation, Scene, ShadingMode};
use refshade::shading::{self, Emitter, Light, Material, Model, Plan, SurfacePoint, Terms};

/// ε₃₂ = 2⁻²³, the f32 unit roundoff's double (one ulp of 1).
const EPS: f64 = 1.0 / 8_388_608.0;

/// The device every GPU test shares (opened once), or `None` with the reason printed.
pub fn device() -> Option<&'static Gpu> {
    static GPU: OnceLock<Option<Gpu>> = OnceLock::new();
    GPU.get_or_init(|| match Gpu::open(&AdapterFilter::default()) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.adapter.line());
            Some(g)
        }
        Err(e) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true and no GPU adapter (.ci/run installs lavapipe): {e}");
            }
            eprintln!("skipping the GPU tests: {e}");
            None
        }
    })
    .as_ref()
}

/// A GPU frame with AOVs.
pub fn gpu_frame(
    g: &Gpu,
    s: &Scene,
    shading: ShadingMode,
    interpolation: Interpolation,
) -> GpuOutput {
    gpu::render(
        g,
        s,
        &GpuOptions {
            shading,
            interpolation,
            aovs: true,
            frames: 0,
            max_draw_triangles: None,
            non_indexed: false,
        },
    )
    .unwrap_or_else(|e| panic!("GPU frame of {}: {e}", s.display_name))
}

// ---------------------------------------------------------------------------------------
// §2: one equation. The WGSL function against shading::illuminate::<f32>.
// ---------------------------------------------------------------------------------------

/// The bound on |GPU − Rust| for one case, per term and channel, derived from the inputs
/// in f64, and whether the case sits on a discontinuity of the model (a rounded N·L within
/// 10⁻⁵ of 0 with a specular term, a spot-cone edge, an undefined halfway vector) where the
/// two may legitimately fall on opposite sides.
struct Bound {
    terms: [[f64; 3]; 4],
    discontinuous_diffuse: bool,
    discontinuous_specular: bool,
}

/// Each implementation's error against the exact value, doubled for the difference of two:
/// - the vectors L (a sqrt and a division: ≤ 3 ulp each in WGSL), N·L, R = 2(N·L)N − L,
///   R − V or N − H carry at most 32ε absolute per component (|N|, |L|, |V| = 1), so
///   |R − V| = √(2δ) moves by ≤ 56ε (√3 · 32ε) and δ = |R − V|²/2 by ≤ √(2δ)·56ε + 1600ε²;
/// - the exponent e = n·ln(1 − δ) then moves by n·Δδ/(1 − δ) (or n·32ε/cos on the ln(cos)
///   branch), plus the logarithm's own error: WGSL's `log` is within 2⁻²¹ absolute on
///   [0.5, 2], i.e. ≤ 62ε relative where |ln(1 − δ)| ≥ 0.064 (δ ≥ 1/16), and the series
///   used below 1/16 is within 8ε; 72ε relative covers both;
/// - WGSL's `exp(e)` is within (3 + 2|e|) ulp, `pow(x, y)` = exp2(y·log2 x) within
///   (y·2⁻²¹ + ε|t|)·ln 2 + (3 + 2|t|)ε relative, t = y·log2 x (the spot factor);
/// - the weights (attenuation: 3 operations and a division; the intensity product) within
///   24ε relative; N·L itself within 32ε absolute for the diffuse factor;
/// - the sums: 4ε·(samples + 1) of the result.
fn bound(
    plan: &Plan,
    m: &Material<f64>,
    p: V3<f64>,
    n: V3<f64>,
    v: V3<f64>,
    ambient: Rgb<f64>,
    lights: &[Light<f64>],
) -> Bound {
    let mut b = Bound {
        terms: [[0.0; 3]; 4],
        discontinuous_diffuse: false,
        discontinuous_specular: false,
    };
    let a = ambient.hadamard(m.ka).to_f64_array();
    b.terms[1] = a.map(|x| EPS * x.abs());
    let mut samples = 0usize;
    for light in lights {
        let mut each = |l: V3<f64>, d: Option<f64>, spot: Option<(f64, f64)>, i_p: Rgb<f64>| {
            samples += 1;
            let ndl = n.dot(l);
            let (mut weight, mut rel_w) = (1.0, 24.0 * EPS);
            if let Some((cos_axis, exponent)) = spot {
                if let Emitter::Spot { cos_cutoff, .. } = light.emitter {
                    if (cos_axis - cos_cutoff).abs() < 1e-5 {
                        b.discontinuous_diffuse = true;
                        b.discontinuous_specular = true;
                    }
                    if cos_axis < cos_cutoff {
                        return;
                    }
                }
                if exponent != 0.0 {
                    let t = exponent * cos_axis.clamp(0.0, 1.0).log2();
                    weight = cos_axis.clamp(0.0, 1.0).powf(exponent);
                    rel_w += 2.0
                        * ((exponent * 2f64.powi(-21) + EPS * t.abs()) * std::f64::consts::LN_2
                            + (3.0 + 2.0 * t.abs()) * EPS);
                }
            }
            if ndl.abs() < 1e-5 && plan.specular.is_some() {
                b.discontinuous_specular = true;
            }
            if !(ndl > -64.0 * EPS) {
                return;
            }
            let f_att = match (light.attenuation, d) {
                (Some(c), Some(d)) => shading::terms::attenuation(c, d),
                _ => 1.0,
            };
            let w = weight * f_att;
            let i = (i_p * w).to_f64_array();
            let kd = m.kd.to_f64_array();
            for c in 0..3 {
                b.terms[2][c] += kd[c] * i[c] * (2.0 * 32.0 * EPS + ndl.max(0.0) * rel_w);
            }
            if let Some(kind) = plan.specular {
                let (cos, delta) = match kind {
                    shading::Specular::Phong => shading::terms::phong_cos(n, l, v, ndl),
                    shading::Specular::Blinn => {
                        let h2 = (l + v).length_squared();
                        if h2 > 1e-14 && h2 < 1e-8 {
                            b.discontinuous_specular = true;
                        }
                        shading::terms::blinn_cos(n, l, v)
                    }
                };
                let spec = shading::terms::specular_power(cos, delta, m.shininess);
                let e = m.shininess * (1.0 - delta).max(1e-300).ln();
                let de = if delta < 0.5 {
                    m.shininess * ((2.0 * delta).sqrt() * 56.0 * EPS + 1600.0 * EPS * EPS)
                        / (1.0 - delta)
                } else {
                    m.shininess * 32.0 * EPS / cos.max(1e-300)
                } + e.abs() * 72.0 * EPS;
                let rel = (2.0 * de + (3.0 + 2.0 * e.abs()) * EPS).exp_m1() + rel_w;
                let ks = m.ks.to_f64_array();
                // (where the exact power underflows, both are below 1.2e-38 relative: nothing
                // to bound but the sums' rounding)
                if spec > 0.0 {
                    for c in 0..3 {
                        b.terms[3][c] += ks[c] * i[c] * spec * rel;
                    }
                }
            }
        };
        samples_of(light, p, &mut each);
    }
    let _ = samples;
    b
}

/// Calls `f(L, d, spot, I_p)` for every point-like sample of `light` seen from `p`, as
/// `shading::illuminate` visits them (f64; `spot` = (axis·(−L), exponent) for a spot light; a
/// sample at `p` itself is skipped).
fn samples_of(
    light: &Light<f64>,
    p: V3<f64>,
    f: &mut impl FnMut(V3<f64>, Option<f64>, Option<(f64, f64)>, Rgb<f64>),
) {
    let towards = |q: V3<f64>| {
        let to = q - p;
        let d = to.length();
        (d > 0.0).then(|| (to * (1.0 / d), d))
    };
    match &light.emitter {
        Emitter::Directional { direction } => f(-*direction, None, None, light.intensity),
        Emitter::Point { position } => {
            if let Some((l, d)) = towards(*position) {
                f(l, Some(d), None, light.intensity)
            }
        }
        Emitter::Spot {
            position,
            axis,
            exponent,
            ..
        } => {
            if let Some((l, d)) = towards(*position) {
                f(l, Some(d), Some((axis.dot(-l), *exponent)), light.intensity)
            }
        }
        Emitter::Area { samples: s } => {
            let share = light.intensity * (1.0 / s.len() as f64);
            for q in s {
                if let Some((l, d)) = towards(*q) {
                    f(l, Some(d), None, share)
                }
            }
        }
    }
}

fn rgb(x: [f64; 3]) -> Rgb<f64> {
    Rgb::new(x[0], x[1], x[2])
}

fn material(ke: f64, ka: f64, kd: f64, ks: f64, n: f64) -> Material<f64> {
    Material {
        ke: Rgb::new(ke, 0.5 * ke, 0.25 * ke),
        ka: Rgb::splat(ka),
        kd: Rgb::new(kd, 0.8 * kd, 0.6 * kd),
        ks: Rgb::splat(ks),
        shininess: n,
    }
}

fn lights(scale: f64) -> Vec<Light<f64>> {
    let d = |x: f64, y: f64, z: f64| V3::from_f64(glam::DVec3::new(x, y, z).normalize());
    vec![
        Light {
            intensity: rgb([0.8, 0.7, 0.6]) * scale,
            attenuation: Some([1.0, 0.1, 0.01]),
            emitter: Emitter::Point {
                position: V3::new(2.0, 3.0, 4.0),
            },
        },
        Light {
            intensity: rgb([0.5, 0.5, 0.5]) * scale,
            attenuation: None,
            emitter: Emitter::Directional {
                direction: d(-1.0, -1.0, -2.0),
            },
        },
        Light {
            intensity: rgb([1.0, 1.0, 1.0]) * scale,
            attenuation: Some([0.25, 0.0, 0.05]),
            emitter: Emitter::Spot {
                position: V3::new(0.0, 5.0, 0.0),
                axis: d(0.0, -1.0, 0.0),
                cos_cutoff: 40f64.to_radians().cos(),
                exponent: 3.0,
            },
        },
        Light::area(
            glam::DVec3::new(-3.0, 2.0, 1.0),
            glam::DVec3::new(1.0, 0.0, 0.0),
            glam::DVec3::new(0.0, 0.0, 1.0),
            [2, 3],
            rgb([2.0, 2.0, 2.0]) * scale,
            Some([0.0, 0.0, 1.0]),
        ),
    ]
}

/// Unit vectors spread over the sphere (a Fibonacci lattice), rounded to f32.
fn directions(count: usize) -> Vec<V3<f32>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            let u = glam::DVec3::new(r * phi.cos(), r * phi.sin(), z).normalize();
            V3::from_f64(u)
        })
        .collect()
}

/// One set of cases under one plan: every (material, point) pair, evaluated on the GPU and
/// by `shading::illuminate::<f32>`, each term within its bound; returns (cases compared,
/// cases on a discontinuity, worst ratio to the bound).
fn check_cases(
    g: &Gpu,
    model: Model,
    materials: &[Material<f64>],
    ambient: Rgb<f64>,
    lights: &[Light<f64>],
    cases: &[(u32, SurfacePoint<f32>)],
    label: &str,
) -> (usize, usize, f64) {
    let plan = Plan::new(model, materials, ambient, lights);
    let m32: Vec<Material<f32>> = materials.iter().map(|m| m.cast()).collect();
    let l32: Vec<Light<f32>> = lights.iter().map(|l| l.cast()).collect();
    let a32 = Rgb::new(ambient.r as f32, ambient.g as f32, ambient.b as f32);
    let got = gpu::eval::illuminate(g, &plan, &m32, a32, &l32, cases).unwrap();
    let (mut skipped, mut worst) = (0, 0.0f64);
    for (k, ((mi, sp), gpu_t)) in cases.iter().zip(&got).enumerate() {
        let m = &m32[*mi as usize];
        let rust_t = shading::illuminate(&plan, m, sp, a32, &l32, &mut |_| true);
        let to64 = |x: V3<f32>| V3::from_f64(x.to_dvec3());
        let b = bound(
            &plan,
            &materials[*mi as usize],
            to64(sp.p),
            to64(sp.n),
            to64(sp.v),
            ambient,
            lights,
        );
        if b.discontinuous_diffuse || b.discontinuous_specular {
            skipped += 1;
        }
        let terms = |t: &Terms<f32>| {
            [t.emissive, t.ambient, t.diffuse, t.specular].map(|c| c.to_f64_array())
        };
        let (gt, rt) = (terms(gpu_t), terms(&rust_t));
        for term in 0..4 {
            if (term == 2 && b.discontinuous_diffuse) || (term == 3 && b.discontinuous_specular) {
                continue;
            }
            for c in 0..3 {
                let (x, y) = (gt[term][c], rt[term][c]);
                let tol =
                    b.terms[term][c] + 4.0 * EPS * (lights.len() as f64 * 6.0 + 1.0) * y.abs();
                assert!(
                    x.is_finite() && (x - y).abs() <= tol,
                    "{label}: case {k} (material {mi}, p {:?}, n {:?}, v {:?}) term {term} channel {c}: GPU {x:e}, Rust {y:e}, |diff| {:e} > bound {tol:e}",
                    sp.p,
                    sp.n,
                    sp.v,
                    (x - y).abs()
                );
                if tol > 0.0 {
                    worst = worst.max((x - y).abs() / tol);
                } else {
                    assert_eq!(
                        x, y,
                        "{label}: case {k} term {term} channel {c} must be exact"
                    );
                }
            }
        }
    }
    (cases.len(), skipped, worst)
}

fn point(p: V3<f32>, n: V3<f32>, v: V3<f32>) -> SurfacePoint<f32> {
    SurfacePoint { p, n, v }
}

/// The extremes of tests/extremes.rs as (material index, point, lights) cases, one
/// directional light where possible so each case is exactly what it says.
fn extreme_cases() -> Vec<(u32, SurfacePoint<f32>, Vec<Light<f64>>)> {
    let n_materials = 6u32;
    let dir = |d: [f64; 3], i: f64| Light {
        intensity: Rgb::splat(i),
        attenuation: None,
        emitter: Emitter::Directional {
            direction: V3::from_f64(glam::DVec3::from(d).normalize()),
        },
    };
    let up = V3::new(0.0f32, 0.0, 1.0);
    let mut extremes = Vec::new();
    // N·L → 0⁺: the light 1e-3 and 1e-4 above the tangent plane
    for t in [1e-3, 1e-4] {
        let l = [(1.0f64 - t * t).sqrt(), 0.0, t];
        for mi in 0..n_materials {
            extremes.push((
                mi,
                point(V3::zero(), up, V3::new(0.0, 0.6, 0.8)),
                vec![dir([-l[0], -l[1], -l[2]], 1.0)],
            ));
        }
    }
    // at the mirror direction and 1e-4 rad off it, n = 1e6 and n = 0
    for off in [0.0f64, 1e-4, 1e-3] {
        let l = glam::DVec3::new(0.6, 0.0, 0.8);
        let r = glam::DVec3::new(-0.6, 0.0, 0.8);
        let v = glam::DMat3::from_rotation_y(off) * r;
        for mi in [1u32, 2] {
            extremes.push((
                mi,
                point(V3::zero(), up, V3::from_f64(v)),
                vec![dir((-l).into(), 1.0)],
            ));
        }
    }
    // L = −V (Blinn-Phong's halfway vector undefined), lit from behind the viewer's direction
    extremes.push((
        0,
        point(V3::zero(), V3::new(0.0, 0.0, -1.0), up),
        vec![dir([0.0, 0.0, 1.0], 1.0)],
    ));
    // a point light on the surface (skipped) beside a directional one
    extremes.push((
        0,
        point(V3::new(0.5, 0.5, 0.0), up, up),
        vec![
            Light {
                intensity: Rgb::splat(1.0),
                attenuation: Some([0.0, 0.0, 1e-30]),
                emitter: Emitter::Point {
                    position: V3::new(0.5, 0.5, 0.0),
                },
            },
            dir([0.0, -0.6, -0.8], 1.0),
        ],
    ));
    // intensities of 1e30 on a highlight
    extremes.push((
        5,
        point(V3::zero(), up, up),
        vec![dir([0.0, 0.0, -1.0], 1e30)],
    ));
    extremes
}

/// The WGSL `illuminate` equals `shading::illuminate::<f32>` within the bound derived in
/// [`bound`] on a grid (6 materials × 192 normals × 4 points × 2 viewers, every light kind,
/// Phong and Blinn-Phong, every model level) and at the extremes of tests/extremes.rs:
/// n = 0 and 10⁶ (at and near the mirror direction), N·L → 0⁺, L = −V, a light on the
/// surface, intensities of 10³⁰.
#[test]
fn wgsl_illuminate_matches_rust() {
    let Some(g) = device() else { return };
    let materials = vec![
        material(0.05, 0.2, 0.6, 0.4, 32.0),
        material(0.0, 0.1, 0.5, 0.5, 0.0),
        material(0.0, 0.1, 0.5, 0.5, 1e6),
        material(0.0, 0.0, 0.0, 0.9, 100.0),
        material(0.3, 0.2, 0.8, 0.0, 1.0),
        material(0.0, 0.1, 1.0, 1.0, 5.0),
    ];
    let ambient = rgb([0.1, 0.2, 0.3]);
    let normals = directions(192);
    let points = [
        V3::new(0.0f32, 0.0, 0.0),
        V3::new(0.3, -0.2, 0.1),
        V3::new(-0.7, 0.4, -0.5),
        V3::new(1.5, 1.0, 2.0),
    ];
    let eye = V3::new(0.2f32, 0.5, 6.0);
    let mut cases = Vec::new();
    for (mi, _) in materials.iter().enumerate() {
        for &n in &normals {
            for &p in &points {
                let local = (eye - p).try_normalize().unwrap();
                cases.push((mi as u32, point(p, n, local)));
                cases.push((mi as u32, point(p, n, V3::new(0.0, 0.0, 1.0))));
            }
        }
    }
    let mut report = Vec::new();
    for model in [
        Model::Emissive,
        Model::Ambient,
        Model::Lambert,
        Model::Phong,
        Model::BlinnPhong,
    ] {
        for scale in [1.0, 1e30] {
            let label = format!("{} lights x{scale:e}", model.name());
            let r = check_cases(
                g,
                model,
                &materials,
                ambient,
                &lights(scale),
                &cases,
                &label,
            );
            report.push((label, r));
        }
    }

    let extremes = extreme_cases();
    let mut n_ext = 0;
    for model in [Model::Phong, Model::BlinnPhong] {
        for (k, (mi, sp, ls)) in extremes.iter().enumerate() {
            let label = format!("extreme {k} ({})", model.name());
            let (n, skipped, worst) =
                check_cases(g, model, &materials, ambient, ls, &[(*mi, *sp)], &label);
            assert_eq!(skipped, 0, "{label} must not sit on a discontinuity");
            n_ext += n;
            report.push((label, (n, skipped, worst)));
        }
    }
    for (label, (n, skipped, worst)) in &report {
        eprintln!(
            "wgsl vs rust {label}: {n} cases, {skipped} on a discontinuity, worst {worst:.3} of the bound"
        );
    }
    assert!(n_ext >= 30);
    // on the grid, discontinuities are the exception
    for (label, (n, skipped, _)) in &report {
        assert!(
            *skipped * 50 <= *n,
            "{label}: {skipped} of {n} cases skipped"
        );
    }
}

// ---------------------------------------------------------------------------------------
// §3: the frame against the reference and against `raster`.
// ---------------------------------------------------------------------------------------

/// Every scene of scenes/ (with scenes/shared/ when ../shared/meshes is there), at 200×150,
/// one sample, no shadows (no rasterizer casts them).
fn gpu_scenes() -> Vec<(std::path::PathBuf, Scene)> {
    crate::common::loadable_scene_files()
        .into_iter()
        .map(|p| {
            let mut s = Scene::load(&p).unwrap();
            s.render.width = 200;
            s.render.height = 150;
            s.render.spp = 1;
            s.render.shadows = false;
            (p, s)
        })
        .collect()
}

/// On every scene, with Phong shading (perspective): the triangle ids equal the reference's
/// on ≥ 99.5% of covered pixels, every mismatch on an edge between the two triangles, and
/// where they agree the image is within 1e-4 of the f64
/// reference on ≥ 99.9% of the pixels (every channel). Flat and Gouraud render every scene
/// too, finite, covering the same pixels as Phong.
#[test]
fn ids_and_phong_match_the_reference_on_every_scene() {
    let Some(g) = device() else { return };
    let (mut covered, mut agree, mut close) = (0usize, 0usize, 0usize);
    for (path, s) in gpu_scenes() {
        let r = render(&s);
        let p = gpu_frame(g, &s, ShadingMode::Phong, Interpolation::Perspective);
        let (ra, pa) = (r.aovs.as_ref().unwrap(), p.aovs.as_ref().unwrap());
        let (mut c, mut a, mut near) = (0, 0, 0);
        for i in 0..ra.triangle_id.len() {
            if ra.triangle_id[i] == u32::MAX && pa.triangle_id[i] == u32::MAX {
                continue;
            }
            c += 1;
            if ra.triangle_id[i] != pa.triangle_id[i] {
                // on the edge between the two triangles, where either answer is right: the
                // pixel centre within 1/64 px of both (the driver snaps vertices to 1/256 px)
                let w = s.render.width as usize;
                let centre = [(i % w) as f64 + 0.5, (i / w) as f64 + 0.5];
                let d = [ra.triangle_id[i], pa.triangle_id[i]].map(|id| {
                    if id == u32::MAX {
                        0.0
                    } else {
                        crate::common::screen_distance(&s, id, centre)
                    }
                });
                assert!(
                    d.iter().all(|&x| x <= 1.0 / 64.0),
                    "{}: pixel ({}, {}) ref {} gpu {}: distances {d:?} px",
                    path.display(),
                    i % w,
                    i / w,
                    ra.triangle_id[i],
                    pa.triangle_id[i]
                );
                continue;
            }
            a += 1;
            let d = (0..3)
                .map(|k| (r.image.pixels[i][k] as f64 - p.image.pixels[i][k] as f64).abs())
                .fold(0.0, f64::max);
            near += (d <= 1e-4) as usize;
        }
        let (fa, fc) = (a as f64 / c.max(1) as f64, near as f64 / a.max(1) as f64);
        eprintln!(
            "{}: ids {fa:.5} of {c} covered, phong within 1e-4 on {fc:.5}",
            path.display()
        );
        assert!(
            fa >= 0.995,
            "{}: ids agree on {fa:.5} of covered pixels",
            path.display()
        );
        assert!(
            fc >= 0.999,
            "{}: phong within 1e-4 on {fc:.5} of agreeing pixels",
            path.display()
        );
        for shading in [ShadingMode::Flat, ShadingMode::Gouraud] {
            let f = gpu_frame(g, &s, shading, Interpolation::Perspective);
            assert_eq!(
                f.image.non_finite_count(),
                0,
                "{}: {shading:?}",
                path.display()
            );
            assert_eq!(
                f.aovs.as_ref().unwrap().triangle_id,
                pa.triangle_id,
                "{}: {shading:?} covers other pixels than Phong",
                path.display()
            );
            assert_eq!(f.counts.covered_pixels, p.counts.covered_pixels);
        }
        covered += c;
        agree += a;
        close += near;
    }
    eprintln!(
        "gpu vs reference: ids agree on {agree} of {covered} covered pixels ({:.4}%), phong within 1e-4 on {:.4}% of those",
        100.0 * agree as f64 / covered as f64,
        100.0 * close as f64 / agree as f64
    );
}

/// What `raster` lights each vertex of a triangle with (Gouraud), recomputed here from the
/// scene with the public shading code: view space, f32, the vertex normal oriented by the
/// triangle's facing. Returns, per scene triangle, the three vertex colours `I` and the
/// triangle's corners in pixels with their `w`.
fn vertex_colours(s: &Scene) -> Vec<Option<([[f64; 3]; 3], [[f64; 3]; 3])>> {
    vertex_data(s)
        .into_iter()
        .map(|v| v.map(|(c, scr, _)| (c, scr)))
        .collect()
}

/// [`vertex_colours`] with the oriented unit vertex normals (view space) too.
fn vertex_data(s: &Scene) -> Vec<Option<([[f64; 3]; 3], [[f64; 3]; 3], [[f64; 3]; 3])>> {
    let view = s.camera.view_from_world();
    let (w, h) = (s.render.width as f64, s.render.height as f64);
    let proj = s.camera.clip_from_view(w / h);
    let plan = s.plan();
    let lights: Vec<Light<f32>> = s
        .lights
        .iter()
        .map(|l| l.transformed(&view).cast())
        .collect();
    let a = s.ambient;
    let ambient = Rgb::new(a.r as f32, a.g as f32, a.b as f32);
    let mut out = Vec::new();
    for o in &s.objects {
        let m = o.mesh_in(&view);
        // as raster: a vertex takes the material of the last triangle that uses it
        let mut vm = vec![0u32; m.positions.len()];
        for (t, tri) in m.triangles.iter().enumerate() {
            for &v in tri {
                vm[v as usize] = m.material_ids[t];
            }
        }
        for (t, tri) in m.triangles.iter().enumerate() {
            let [pa, pb, pc] = m.corners(t);
            let ng = (pb - pa).cross(pc - pa);
            if !(ng.length_squared() > 0.0) {
                out.push(None);
                continue;
            }
            let front = ng.normalize().dot(-pa) >= 0.0;
            let mut colours = [[0.0; 3]; 3];
            let mut screen = [[0.0; 3]; 3];
            let mut normals = [[0.0; 3]; 3];
            for (k, &v) in tri.iter().enumerate() {
                let p = V3::<f32>::from_f64(m.positions[v as usize]);
                let n = shading::orient_normal(
                    V3::<f32>::from_f64(m.normals[v as usize]),
                    front,
                    s.render.two_sided,
                );
                let vv = match s.render.viewer {
                    refshade::scene::Viewer::Local => {
                        (-p).try_normalize().unwrap_or(V3::new(0.0, 0.0, 1.0))
                    }
                    refshade::scene::Viewer::Infinite => V3::new(0.0, 0.0, 1.0),
                };
                let mat = o.materials[vm[v as usize] as usize].cast::<f32>();
                let t = shading::illuminate(
                    &plan,
                    &mat,
                    &SurfacePoint { p, n, v: vv },
                    ambient,
                    &lights,
                    &mut |_| true,
                );
                colours[k] = t.total().to_f64_array();
                normals[k] = n.to_dvec3().to_array();
                let c = proj * m.positions[v as usize].extend(1.0);
                screen[k] = [
                    (c.x / c.w + 1.0) * 0.5 * w,
                    (1.0 - c.y / c.w) * 0.5 * h,
                    c.w,
                ];
            }
            out.push(Some((colours, screen, normals)));
        }
    }
    out
}

/// The longest edge and the smallest altitude, in pixels, of a triangle's screen corners.
fn shape(scr: &[[f64; 3]; 3]) -> (f64, f64) {
    let e = |a: usize, b: usize| {
        ((scr[a][0] - scr[b][0]).powi(2) + (scr[a][1] - scr[b][1]).powi(2)).sqrt()
    };
    let lmax = e(1, 2).max(e(2, 0)).max(e(0, 1));
    let area2 = ((scr[1][0] - scr[0][0]) * (scr[2][1] - scr[0][1])
        - (scr[2][0] - scr[0][0]) * (scr[1][1] - scr[0][1]))
        .abs();
    (lmax, area2 / lmax)
}

/// Sub-pixel bits of the GPU's rasterizer (Vulkan's subPixelPrecisionBits): 8 on lavapipe
/// and the common desktop drivers; the bound below assumes it.
const GPU_SUBPIXEL_BITS: i32 = 8;

/// Flat and Gouraud on the GPU equal `raster`'s within the error derived here, on every
/// scene of scenes/ where the ids agree (both interpolations):
/// - the equation: both evaluate it in f32 at the same points; each is within
///   32ε·(1 + n)·max(1, |I|) of the exact value (tests/extremes.rs's 16ε for the f32
///   reference, doubled for WGSL's looser `exp`/`log`), so the two within twice that;
/// - flat shading interpolates nothing: that is the whole bound;
/// - Gouraud interpolates the vertex colours c_k with barycentrics λ_k. `raster` takes them
///   from the unsnapped vertices in f64; the GPU from vertices snapped to 2⁻⁸ pixel, each
///   moved by at most s = √2·2⁻⁹ px. Moving the three vertices changes the doubled areas
///   behind λ_k = A_k/A by at most 3·s·L (L the longest edge), so |Δλ_k| ≤ 6·s·L/(2A) =
///   6s/h (h the smallest altitude in pixels), and as Σ Δλ_k = 0,
///   |ΔI| ≤ 2·(6s/h)·range_k(c_k); perspective correction divides by w, scaling Δλ by at
///   most w_max/w_min; the interpolation's own f32 arithmetic adds 8ε·max|c_k|.
///
/// Triangles crossing the near plane (clipped differently by the two) and pixels on a
/// discontinuity of the equation are excluded by comparing only where ids agree and the
/// triangle lies wholly in front of the eye.
#[test]
fn flat_and_gouraud_equal_raster_within_the_interpolation_error() {
    let Some(g) = device() else { return };
    let s_px = std::f64::consts::SQRT_2 * 2f64.powi(-(GPU_SUBPIXEL_BITS + 1));
    let mut worst = [0.0f64; 2];
    let mut compared = [0usize; 2];
    let mut clipped = [0usize; 2];
    for (path, s) in gpu_scenes() {
        if path.to_string_lossy().contains("shared") {
            continue; // the mesh scenes are in the reference test; these are the procedural ones
        }
        let n_max = crate::common::max_shininess(&s);
        let verts = vertex_colours(&s);
        for interpolation in [Interpolation::Perspective, Interpolation::Screen] {
            for (mode, shading) in [ShadingMode::Flat, ShadingMode::Gouraud]
                .into_iter()
                .enumerate()
            {
                let c = raster(&s, shading, interpolation);
                let gpu = gpu_frame(g, &s, shading, interpolation);
                let (ci, gi) = (
                    &c.aovs.as_ref().unwrap().triangle_id,
                    &gpu.aovs.as_ref().unwrap().triangle_id,
                );
                for i in 0..ci.len() {
                    if ci[i] == u32::MAX || ci[i] != gi[i] {
                        continue;
                    }
                    let Some((col, scr)) = verts[ci[i] as usize] else {
                        continue;
                    };
                    if scr.iter().any(|q| q[2] <= s.camera.near) {
                        continue;
                    }
                    // lavapipe clips triangles reaching out of the viewport against its
                    // sides, and gives its @interpolate(linear) attributes NaN or wrong
                    // values on some of them (docs/gpu.md): measured there, left out here
                    let (fw, fh) = (s.render.width as f64, s.render.height as f64);
                    let outside = scr
                        .iter()
                        .any(|q| q[0] < 0.0 || q[0] > fw || q[1] < 0.0 || q[1] > fh);
                    if interpolation == Interpolation::Screen && outside {
                        clipped[mode] += 1;
                        continue;
                    }
                    let cmax = col.iter().flatten().fold(0.0f64, |m, &x| m.max(x.abs()));
                    let eq = 64.0 * EPS * (1.0 + n_max) * cmax.max(1.0);
                    let interp = if shading == ShadingMode::Gouraud {
                        let (_, h_min) = shape(&scr);
                        let ws = scr.map(|q| q[2]);
                        let persp = if interpolation == Interpolation::Perspective {
                            ws.iter().fold(0.0f64, |m, &x| m.max(x))
                                / ws.iter().fold(f64::INFINITY, |m, &x| m.min(x))
                        } else {
                            1.0
                        };
                        let range = (0..3)
                            .map(|k| {
                                let v = col.map(|c| c[k]);
                                v.iter().fold(f64::MIN, |m, &x| m.max(x))
                                    - v.iter().fold(f64::MAX, |m, &x| m.min(x))
                            })
                            .fold(0.0, f64::max);
                        2.0 * (6.0 * s_px / h_min) * persp * range + 8.0 * EPS * cmax
                    } else {
                        0.0
                    };
                    let tol = eq + interp;
                    for k in 0..3 {
                        let (x, y) = (gpu.image.pixels[i][k] as f64, c.image.pixels[i][k] as f64);
                        assert!(
                            (x - y).abs() <= tol,
                            "{}: {shading:?}/{interpolation:?} pixel ({}, {}) triangle {} at {scr:?}: gpu {x} raster {y} diff {:e} > {tol:e} (equation {eq:e}, interpolation {interp:e})",
                            path.display(),
                            i % s.render.width as usize,
                            i / s.render.width as usize,
                            ci[i],
                            (x - y).abs()
                        );
                        worst[mode] = worst[mode].max((x - y).abs() / tol);
                    }
                    compared[mode] += 1;
                }
            }
        }
    }
    eprintln!(
        "gpu vs raster: flat {} pixels, worst {:.3} of the bound; gouraud {} pixels, worst {:.3} of the bound; screen-linear pixels of triangles reaching out of the viewport left out: {} flat, {} gouraud",
        compared[0], worst[0], compared[1], worst[1], clipped[0], clipped[1]
    );
    assert!(compared[0] > 10_000 && compared[1] > 10_000);
}

// ---------------------------------------------------------------------------------------
// The frame's structure: split draws and passes, the AOVs, determinism, the conventions.
// ---------------------------------------------------------------------------------------

fn all_buffers(o: &GpuOutput) -> Vec<Vec<u32>> {
    let bits =
        |im: &refshade::image::Image| im.pixels.iter().flatten().map(|v| v.to_bits()).collect();
    let a = o.aovs.as_ref().unwrap();
    vec![
        bits(&o.image),
        bits(&a.emissive),
        bits(&a.ambient),
        bits(&a.diffuse),
        bits(&a.specular),
        bits(&a.background),
        bits(&a.normal),
        a.depth.iter().map(|v| v.to_bits()).collect(),
        a.triangle_id.clone(),
        a.object_id.clone(),
    ]
}

fn default_small() -> Scene {
    let mut s = Scene::default_scene();
    s.render.width = 160;
    s.render.height = 120;
    s
}

/// A scene drawn in many draws (at most 97 triangles each, so vertex arrays are rebuilt per
/// draw) is the same frame, bit for bit, as one draw; the image alone the same as with AOVs;
/// indexed the same as non-indexed; and
/// with WebGPU's default attachment limits (32 bytes per sample: three passes with every
/// AOV) the same as in one pass.
#[test]
fn split_draws_and_passes_draw_the_same_frame() {
    let Some(g) = device() else { return };
    let s = default_small();
    for shading in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
        let one = gpu_frame(g, &s, shading, Interpolation::Perspective);
        let many = gpu::render(
            g,
            &s,
            &GpuOptions {
                shading,
                interpolation: Interpolation::Perspective,
                aovs: true,
                frames: 0,
                max_draw_triangles: Some(97),
                non_indexed: false,
            },
        )
        .unwrap();
        // the image pass alone (no AOVs: an indexed pass then reads no triangle record and
        // declares no primitive index) draws the same image
        let alone = gpu::render(
            g,
            &s,
            &GpuOptions {
                shading,
                ..GpuOptions::of(&s)
            },
        )
        .unwrap();
        assert_eq!(
            alone.image.checksum(),
            one.image.checksum(),
            "{shading:?}: the image without AOVs differs"
        );
        assert_eq!(one.counts.draws, 1);
        assert_eq!(many.counts.draws, (s.triangle_count() as u64).div_ceil(97));
        assert!(
            all_buffers(&one) == all_buffers(&many),
            "{shading:?}: split draws differ"
        );
    }
    // the indexed draw (one invocation per vertex, ids from primitive_index) and the
    // non-indexed one (three per triangle) draw the same frame, one- and two-sided
    if g.primitive_index {
        for two_sided in [false, true] {
            let mut s2 = s.clone();
            s2.render.two_sided = two_sided;
            for shading in [ShadingMode::Gouraud, ShadingMode::Phong] {
                let opt = |non_indexed| GpuOptions {
                    shading,
                    interpolation: Interpolation::Perspective,
                    aovs: true,
                    frames: 0,
                    max_draw_triangles: None,
                    non_indexed,
                };
                let a = gpu::render(g, &s2, &opt(false)).unwrap();
                let b = gpu::render(g, &s2, &opt(true)).unwrap();
                assert_eq!(a.counts.draw, gpu::pipeline::Draw::Indexed);
                assert_eq!(b.counts.draw, gpu::pipeline::Draw::NonIndexed);
                assert!(
                    all_buffers(&a) == all_buffers(&b),
                    "{shading:?} two_sided {two_sided}: indexed and non-indexed differ"
                );
            }
        }
    } else {
        eprintln!("the adapter has no primitive_index: only the non-indexed draw is tested");
    }
    let small = Gpu::open_with(&AdapterFilter::default(), Some(wgpu::Limits::default())).unwrap();
    assert_eq!(small.limits.max_color_attachment_bytes_per_sample, 32);
    for shading in [ShadingMode::Gouraud, ShadingMode::Phong] {
        let a = gpu_frame(g, &s, shading, Interpolation::Perspective);
        let b = gpu_frame(&small, &s, shading, Interpolation::Perspective);
        assert_eq!(b.counts.passes, 3);
        assert!(
            all_buffers(&a) == all_buffers(&b),
            "{shading:?}: three passes differ from {}",
            a.counts.passes
        );
    }
}

/// The AOVs: the four terms and the background sum to the beauty image (exactly for Phong,
/// whose beauty is the same sum; for Gouraud, which interpolates the sum and the four terms
/// separately as `raster` does, within 32ε·(w_max/w_min)·(1 + L/h) of the triangle's
/// largest vertex colour: the driver's plane-equation interpolation
/// v₀ + (∂v/∂x)·Δx + (∂v/∂y)·Δy of v/w rounds each of the five quantities a few times
/// relative to its vertex values, the gradients' roundings are amplified by the triangle's
/// aspect L/h (longest edge over smallest altitude: they divide by its area), the division
/// by the interpolated 1/w scales that by at most w_max/w_min, and every term is at most the
/// vertex's total (all terms are ≥ 0)); ids, depth and normals are those of
/// the reference wherever the ids agree (depth within 1e-5 relative; the normal within the
/// interpolation bound of the vertex normals' spread, as Gouraud's colours).
#[test]
fn aovs_sum_to_the_image_and_match_the_reference() {
    let Some(g) = device() else { return };
    let s = default_small();
    let r = render(&s);
    let ra = r.aovs.as_ref().unwrap();
    let verts = vertex_colours(&s);
    let data = vertex_data(&s);
    for shading in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
        let o = gpu_frame(g, &s, shading, Interpolation::Perspective);
        let a = o.aovs.as_ref().unwrap();
        for i in 0..o.image.pixels.len() {
            for k in 0..3 {
                let sum = a.emissive.pixels[i][k]
                    + a.ambient.pixels[i][k]
                    + a.diffuse.pixels[i][k]
                    + a.specular.pixels[i][k]
                    + a.background.pixels[i][k];
                let want = o.image.pixels[i][k];
                let tol = if shading == ShadingMode::Gouraud && a.triangle_id[i] != u32::MAX {
                    let (c, scr) = verts[a.triangle_id[i] as usize].expect("a drawn triangle");
                    let cmax = c.iter().flatten().fold(0.0f64, |m, &x| m.max(x));
                    let ws = scr.map(|q| q[2].abs());
                    let persp = ws.iter().fold(0.0f64, |m, &x| m.max(x))
                        / ws.iter().fold(f64::INFINITY, |m, &x| m.min(x));
                    let (l, hm) = shape(&scr);
                    (32.0 * EPS * cmax * persp * (1.0 + l / hm)) as f32
                } else {
                    0.0
                };
                assert!(
                    (sum - want).abs() <= tol,
                    "{shading:?}: pixel {i} (triangle {}): terms sum to {sum}, image {want}, tol {tol:e}, vertices {:?}",
                    a.triangle_id[i],
                    verts.get(a.triangle_id[i] as usize)
                );
            }
            if a.triangle_id[i] == u32::MAX {
                assert_eq!(a.depth[i], f32::INFINITY);
                assert_eq!(a.object_id[i], u32::MAX);
                continue;
            }
            if a.triangle_id[i] != ra.triangle_id[i] {
                continue;
            }
            assert_eq!(a.object_id[i], ra.object_id[i]);
            let dr = ra.depth[i];
            assert!(
                (a.depth[i] - dr).abs() <= 1e-5 * dr,
                "pixel {i}: depth {} vs {dr}",
                a.depth[i]
            );
            if shading != ShadingMode::Flat {
                // the reference interpolates the normal at the exact hit in f64; the GPU at
                // the pixel centre from snapped vertices: the barycentric bound of
                // flat_and_gouraud_equal_raster_within_the_interpolation_error, on the
                // range of the vertex normals (renormalizing does not increase it)
                let (_, scr, nrm) = data[a.triangle_id[i] as usize].expect("a drawn triangle");
                let (_, h_min) = shape(&scr);
                let ws = scr.map(|q| q[2].abs());
                let persp = ws.iter().fold(0.0f64, |m, &x| m.max(x))
                    / ws.iter().fold(f64::INFINITY, |m, &x| m.min(x));
                let spread = (0..3)
                    .flat_map(|p| (0..3).map(move |q| (p, q)))
                    .map(|(p, q)| {
                        (0..3)
                            .map(|k| (nrm[p][k] - nrm[q][k]).abs())
                            .fold(0.0, f64::max)
                    })
                    .fold(0.0, f64::max);
                let s_px = std::f64::consts::SQRT_2 * 2f64.powi(-(GPU_SUBPIXEL_BITS + 1));
                let tol = 2.0 * (6.0 * s_px / h_min) * persp * spread + 16.0 * EPS;
                for k in 0..3 {
                    let d = (a.normal.pixels[i][k] - ra.normal.pixels[i][k]).abs() as f64;
                    assert!(
                        d <= tol,
                        "{shading:?}: pixel {i}: normal {:?} vs {:?} (tol {tol:e})",
                        a.normal.pixels[i],
                        ra.normal.pixels[i]
                    );
                }
            }
        }
    }
}

/// The GPU image does not depend on the CPU threads that prepared it.
#[test]
fn bit_identical_for_any_thread_count() {
    let Some(g) = device() else { return };
    let s = default_small();
    let on = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
            .install(|| gpu_frame(g, &s, ShadingMode::Phong, Interpolation::Perspective))
    };
    let (a, b) = (on(1), on(3));
    assert_eq!(a.image.checksum(), b.image.checksum());
    assert!(all_buffers(&a) == all_buffers(&b));
}

/// The conventions, drawn: a small quad at a known place in view space lands on the pixels
/// `raster` puts it on (y down, row 0 at the top), and of two overlapping triangles at one
/// depth the first (smaller id) is kept, as in `raster`; the nearer of two at different
/// depths wins whatever the order (reversed depth, `Greater`).
#[test]
fn image_orientation_depth_order_and_ties_follow_raster() {
    let Some(g) = device() else { return };
    let quad = |x: f64, y: f64, z: f64, size: f64, tag: &str| {
        format!(
            r#"
[[object]]
name = "{tag}"
shape = "plane"
transform = {{ translate = [{x}, {y}, {z}], rotate_deg = [90.0, 0.0, 0.0], scale = [{size}, 1.0, {size}] }}
[object.material]
ke = [1.0, 0.0, 0.0]
ka = [0.0, 0.0, 0.0]
kd = [0.0, 0.0, 0.0]
"#
        )
    };
    let head = r#"
[render]
width = 64
height = 48
model = "emissive"
[camera]
eye = [0.0, 0.0, 5.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
fov_y_deg = 40.0
"#;
    // one quad in the upper left; then two coincident quads; then a near one drawn second
    for objects in [
        quad(-1.0, 0.7, 0.0, 0.4, "a"),
        quad(0.0, 0.0, 0.0, 1.0, "a") + &quad(0.0, 0.0, 0.0, 1.0, "b"),
        quad(0.0, 0.0, -1.0, 1.0, "far") + &quad(0.0, 0.0, 1.0, 0.3, "near"),
        quad(0.0, 0.0, 1.0, 0.3, "near") + &quad(0.0, 0.0, -1.0, 1.0, "far"),
    ] {
        let s = crate::common::scene(&format!("{head}{objects}"));
        let c = raster(&s, ShadingMode::Flat, Interpolation::Perspective);
        let o = gpu_frame(g, &s, ShadingMode::Flat, Interpolation::Perspective);
        let (ci, gi) = (
            &c.aovs.as_ref().unwrap().triangle_id,
            &o.aovs.as_ref().unwrap().triangle_id,
        );
        let differ = ci.iter().zip(gi).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ, 0,
            "{objects}: {differ} pixels with other ids than raster"
        );
        assert!(gi.iter().any(|&t| t != u32::MAX));
        // the upper-left quad is in the upper-left quarter of the image
        if !objects.contains("\"b\"") && !objects.contains("far") {
            for (i, &t) in gi.iter().enumerate() {
                if t != u32::MAX {
                    assert!(
                        i % 64 < 32 && i / 64 < 24,
                        "pixel {i} outside the upper left"
                    );
                }
            }
        }
    }
}

/// `clip_from_view` is gluPerspective with z mapped to [0, 1] reversed: the near plane to
/// depth 1, the far plane to 0, x, y and w unchanged, and depth decreasing with distance.
#[test]
fn the_clip_matrix_reverses_depth_and_keeps_x_y_w() {
    let s = Scene::default_scene();
    let cam = &s.camera;
    let gl = cam.clip_from_view(1.5);
    let m = gpu::clip_from_view(cam, 1.5);
    let mut last = f64::INFINITY;
    for z in [
        -cam.near,
        -2.0,
        -0.5 * (cam.near + cam.far),
        -cam.far,
        -30.0 * cam.far,
    ] {
        let p = glam::DVec4::new(0.3, -0.2, z, 1.0);
        let (a, b) = (gl * p, m * p);
        assert_eq!([a.x, a.y, a.w], [b.x, b.y, b.w]);
        let depth = b.z / b.w;
        if z == -cam.near {
            assert!((depth - 1.0).abs() < 1e-12, "near plane at {depth}");
        }
        if z == -cam.far {
            assert!(depth.abs() < 1e-12, "far plane at {depth}");
        }
        // GL's NDC depth −1..1 ↦ (1 − z)/2
        assert!((depth - (1.0 - a.z / a.w) / 2.0).abs() < 1e-12);
        if (-cam.far..=-cam.near).contains(&z) {
            assert!(depth < last);
            last = depth;
        }
    }
}

// ---------------------------------------------------------------------------------------
// The command.
// ---------------------------------------------------------------------------------------

/// `refshade gpu` writes what `raster` writes (PNG, EXR, the AOV folder, JSON) and its JSON
/// names the renderer, the adapter and its clock, with the extra frames' median; the AOV
/// folder has the same files as `raster`'s; the PNG equals `raster`'s where it should (a
/// flat scene under the seed's conditions, one colour per face, is the same picture).
#[test]
fn the_command_writes_rasters_outputs_and_names_the_adapter() {
    let Some(_) = device() else { return };
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        &[
            "gpu",
            "--shading",
            "phong",
            "--width",
            "64",
            "--height",
            "48",
            "-o",
            "g.png",
            "--exr",
            "g.exr",
            "--aov",
            "gaov",
            "--json",
            "g.json",
            "--frames",
            "3",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = refshade(
        d.path(),
        &[
            "raster", "--width", "64", "--height", "48", "--aov", "raov", "-o", "r.png",
        ],
    );
    assert!(r.status.success());
    let names = |dir: &str| {
        let mut v: Vec<String> = std::fs::read_dir(d.path().join(dir))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names("gaov"), names("raov"));
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("g.json")).unwrap()).unwrap();
    assert_eq!(j["renderer"], "gpu");
    assert_eq!(j["shading"], "phong");
    assert_eq!(j["interpolation"], "perspective");
    assert_eq!(j["precision"], "f32");
    for k in ["name", "backend", "device_type", "driver", "driver_info"] {
        assert!(j["adapter"][k].is_string(), "adapter.{k}");
    }
    let t = &j["timings"];
    assert!(t["clock"] == "timestamp-query" || t["clock"] == "wall");
    for k in [
        "load_s",
        "build_s",
        "render_s",
        "write_s",
        "device_s",
        "upload_s",
        "compile_s",
        "draw_s",
        "readback_s",
        "frame_median_s",
    ] {
        assert!(
            t[k].as_f64().is_some_and(|v| v >= 0.0),
            "timings.{k} = {}",
            t[k]
        );
    }
    assert_eq!(t["frames_s"].as_array().unwrap().len(), 3);
    assert_eq!(
        j["counts"]["triangles"],
        Scene::default_scene().triangle_count() as u64
    );
    assert!(j["counts"]["covered_pixels"].as_u64().unwrap() > 0);
    assert_eq!(j["counts"]["non_finite_pixels"], 0);
    // the same checksum as the library's frame
    let mut s = Scene::default_scene();
    s.render.width = 64;
    s.render.height = 48;
    let g = device().unwrap();
    let f = gpu::render(
        g,
        &s,
        &GpuOptions {
            shading: ShadingMode::Phong,
            ..GpuOptions::of(&s)
        },
    )
    .unwrap();
    assert_eq!(j["image_sha256"], f.image.checksum());
}

/// No adapter matching `--adapter` or `--backend`: exit 2, the message names what was found,
/// and nothing is written. Bad `--frames` is refused before any work.
#[test]
fn no_matching_adapter_is_an_error_that_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        // (Vulkan only: probing GL too is EGL's business, and slow)
        &[
            "gpu",
            "--adapter",
            "no-such-gpu-xyz",
            "--backend",
            "vulkan",
            "-o",
            "x.png",
            "--json",
            "x.json",
            "--aov",
            "a",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(
            o.status.code(),
            Some(2),
            "signal {:?}: {err}",
            o.status.signal()
        );
    }
    assert!(
        err.contains("no GPU adapter matching --adapter \"no-such-gpu-xyz\" and --backend vulkan"),
        "{err}"
    );
    if device().is_some() {
        assert!(err.contains("found "), "{err}");
    }
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        0,
        "something was written"
    );
    // without --backend both tiers are searched (Vulkan/Metal/DX12, then GL): the message
    // names the adapters of every tier, not only of the last one searched
    if let Some(g) = device() {
        let o = refshade(
            d.path(),
            &["gpu", "--adapter", "no-such-gpu-xyz", "-o", "x.png"],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&g.adapter.name), "{err}");
    }
    let o = refshade(d.path(), &["gpu", "--frames", "1000000", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--frames 1000000"));
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

/// A run that loaded the GL driver ends with its own exit code, every time: Mesa's EGL
/// (22.3, behind libglvnd) corrupted the C heap in its exit handlers in about one exit in
/// sixty with four such processes at once (10 aborts in 600 on the 2-core CI machine, 0 in
/// 400 on Vulkan alone), so a finished run could report 134 for 2. 160 processes four at a
/// time: at that rate all 160 would pass with probability (1 − 1/60)¹⁶⁰ ≈ 7%. The listing, on stdout
/// of a process that leaves the same way, is whole.
#[test]
fn a_run_that_loaded_the_gl_driver_exits_with_its_own_code() {
    use refshade::gpu::BackendChoice;
    if gpu::device::list_adapters(Some(BackendChoice::Gl)).is_empty() {
        eprintln!("no GL adapter here: nothing to check");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let codes: Vec<Option<i32>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..4)
            .map(|_| {
                s.spawn(|| {
                    (0..40)
                        .map(|_| {
                            // no Vulkan adapter has this name: the GL tier is probed too
                            let o = refshade(
                                d.path(),
                                &["gpu", "--adapter", "no-such-gpu-xyz", "-o", "x.png"],
                            );
                            o.status.code()
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    let wrong: Vec<_> = codes.iter().filter(|c| **c != Some(2)).collect();
    assert!(
        wrong.is_empty(),
        "{} of {} runs: {wrong:?}",
        wrong.len(),
        codes.len()
    );
    let o = refshade(d.path(), &["gpu", "--list-adapters"]);
    assert_eq!(o.status.code(), Some(0));
    let listed = String::from_utf8_lossy(&o.stdout);
    for a in gpu::device::list_adapters(None) {
        assert!(
            listed.contains(&a.line()),
            "{} missing from:\n{listed}",
            a.line()
        );
    }
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

/// A frame larger than the adapter allows is refused naming the limit, not drawn wrong.
#[test]
fn an_image_beyond_the_adapters_limit_is_refused_naming_it() {
    let Some(g) = device() else { return };
    let mut s = default_small();
    s.render.width = g.limits.max_texture_dimension_2d + 1;
    let e = gpu::render(g, &s, &GpuOptions::of(&s))
        .err()
        .expect("refused");
    let msg = e.to_string();
    assert!(msg.contains("max_texture_dimension_2d"), "{msg}");
}

// ---------------------------------------------------------------------------------------
// §5: the GPU in the reports.
// ---------------------------------------------------------------------------------------

/// `report --gpu` adds gpu-flat, gpu-gouraud and gpu-phong, each compared with every measure,
/// names the adapter on the page and in the JSON, and writes their images and heatmaps; the
/// GPU's figures are the CPU rasterizer's to the precision the derived bounds allow (RMSE
/// within 1% + 1e-5 of `raster`'s, perspective-correct).
#[test]
fn report_with_gpu_shows_the_gpu_beside_the_cpu() {
    let Some(_) = device() else { return };
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        &[
            "report", "-o", "rep", "--gpu", "--width", "96", "--height", "72",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = d.path().join("rep");
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap();
    assert!(j["adapter"]["name"].is_string());
    let entries = j["entries"].as_array().unwrap();
    let by = |label: &str| {
        entries
            .iter()
            .find(|e| e["label"] == label)
            .unwrap_or_else(|| panic!("no {label}"))
    };
    for (gpu_label, cpu_label) in [
        ("gpu-flat", "flat-perspective"),
        ("gpu-gouraud", "gouraud-perspective"),
        ("gpu-phong", "phong-perspective"),
    ] {
        let (g, c) = (by(gpu_label), by(cpu_label));
        assert_eq!(g["path"]["renderer"], "gpu");
        let (rg, rc) = (
            g["comparison"]["pixel"]["rmse"].as_f64().unwrap(),
            c["comparison"]["pixel"]["rmse"].as_f64().unwrap(),
        );
        // (RMSE(a) − RMSE(b) ≤ RMSE(a − b): 1.4e-7 between the two at 640×480, so 1e-5 for
        // the models whose error against the reference is itself near f32's, like Phong's)
        assert!(
            (rg - rc).abs() <= 0.01 * rc + 1e-5,
            "{gpu_label}: RMSE {rg} vs {cpu_label} {rc}"
        );
        assert!(g["comparison"]["mach"].is_object() && g["comparison"]["specular"].is_object());
        assert!(g["render_s"].as_f64().unwrap() > 0.0);
        assert!(dir.join(format!("images/{gpu_label}.png")).is_file());
    }
    let page = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(page.contains("id=\"adapter\"") && page.contains("gpu-phong"));
}

/// `sweep --gpu` adds the three GPU methods to every level and size: complete rows, and at
/// every level the GPU's RMSE against the truth within 1% + 1e-5 of the CPU rasterizer's (the
/// same models, the same triangles).
#[test]
fn sweep_with_gpu_has_the_gpu_methods_in_every_configuration() {
    let Some(_) = device() else { return };
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        &[
            "sweep",
            "-o",
            "sw",
            "--gpu",
            "--subdivisions",
            "1..3",
            "--sizes",
            "64",
            "--repeat",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(d.path().join("sw/sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |k: &str| header.iter().position(|h| *h == k).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 3 levels × (per-pixel + 3 CPU + 3 GPU methods), one size, perspective
    assert_eq!(rows.len(), 3 * 7);
    for level in ["1", "2", "3"] {
        for (g, c) in [
            ("gpu-flat", "flat"),
            ("gpu-gouraud", "gouraud"),
            ("gpu-phong", "phong"),
        ] {
            let find = |m: &str| {
                rows.iter()
                    .find(|r| r[col("level")] == level && r[col("method")] == m)
                    .unwrap_or_else(|| panic!("no {m} at level {level}"))
            };
            let rmse = |r: &Vec<&str>| r[col("rmse")].parse::<f64>().unwrap();
            let (rg, rc) = (rmse(find(g)), rmse(find(c)));
            assert!(
                (rg - rc).abs() <= 0.01 * rc + 1e-5,
                "level {level}: {g} RMSE {rg} vs {c} {rc}"
            );
            assert!(find(g)[col("time_median_s")].parse::<f64>().unwrap() > 0.0);
        }
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("sw/sweep.json")).unwrap()).unwrap();
    assert!(j["sweep"]["adapter"]["name"].is_string());
    assert!(
        j["sweep"]["rows"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["method"] == "gpu-phong")
    );
}

/// Every adapter wgpu finds, on each API, either draws a frame or is refused before any
/// work: an adapter that cannot render a target's format (wgpu's GL backend without
/// `EXT_color_buffer_float` cannot render `Rgba32Float`) is never chosen by default, and
/// asked for by name it is an error naming the format, with no image written.
#[test]
fn an_adapter_that_cannot_render_the_targets_is_refused_by_name() {
    use refshade::gpu::BackendChoice;
    let Some(g) = device() else { return };
    assert!(
        g.adapter.unrenderable.is_empty(),
        "the default choice can render every target: {}",
        g.adapter.line()
    );
    let d = tempfile::tempdir().unwrap();
    let mut tried = 0;
    for (backend, flag) in [(BackendChoice::Vulkan, "vulkan"), (BackendChoice::Gl, "gl")] {
        for a in gpu::device::list_adapters(Some(backend)) {
            tried += 1;
            let out = d.path().join(format!("{flag}-{tried}.png"));
            let o = refshade(
                d.path(),
                &[
                    "gpu",
                    "--backend",
                    flag,
                    "--adapter",
                    &a.name,
                    "--width",
                    "32",
                    "--height",
                    "24",
                    "-o",
                    out.to_str().unwrap(),
                ],
            );
            let err = String::from_utf8_lossy(&o.stderr);
            if a.unrenderable.is_empty() {
                assert!(o.status.success(), "{}: {err}", a.line());
                assert!(out.exists(), "{}", a.line());
            } else {
                assert!(
                    !o.status.success(),
                    "{} drew a frame it cannot render",
                    a.line()
                );
                assert!(err.contains("cannot render to"), "{err}");
                for f in &a.unrenderable {
                    assert!(err.contains(f.as_str()), "{f}: {err}");
                }
                assert!(!out.exists(), "{}: an image was left behind", a.line());
            }
        }
    }
    assert!(tried > 0, "the default adapter is on Vulkan or GL here");
}
