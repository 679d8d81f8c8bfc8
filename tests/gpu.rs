//! The GPU path (wgpu): the WGSL illumination function held to the Rust one, the frame held
//! to the reference and to `raster`, the split into passes and draws, and the command.
//!
//! These tests need a GPU adapter (on a machine without a GPU, Mesa's lavapipe:
//! `apt-get install mesa-vulkan-drivers`). Without one they fail under CI (`CI=true`), so CI
//! cannot pass by skipping them, and elsewhere print why and return.

use std::sync::OnceLock;

use refshade::gpu::{self, AdapterFilter, Gpu, GpuOptions, GpuOutput};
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
pub fn gpu_frame(g: &Gpu, s: &Scene, shading: ShadingMode, interpolation: Interpolation) -> GpuOutput {
    gpu::render(
        g,
        s,
        &GpuOptions {
            shading,
            interpolation,
            aovs: true,
            frames: 0,
            max_draw_triangles: None,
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
        let towards = |q: V3<f64>| {
            let to = q - p;
            let d = to.length();
            (d > 0.0).then(|| (to * (1.0 / d), d))
        };
        match &light.emitter {
            Emitter::Directional { direction } => each(-*direction, None, None, light.intensity),
            Emitter::Point { position } => {
                if let Some((l, d)) = towards(*position) {
                    each(l, Some(d), None, light.intensity)
                }
            }
            Emitter::Spot {
                position,
                axis,
                exponent,
                ..
            } => {
                if let Some((l, d)) = towards(*position) {
                    each(l, Some(d), Some((axis.dot(-l), *exponent)), light.intensity)
                }
            }
            Emitter::Area { samples: s } => {
                let share = light.intensity * (1.0 / s.len() as f64);
                for q in s {
                    if let Some((l, d)) = towards(*q) {
                        each(l, Some(d), None, share)
                    }
                }
            }
        }
    }
    let _ = samples;
    b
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
                let tol = b.terms[term][c] + 4.0 * EPS * (lights.len() as f64 * 6.0 + 1.0) * y.abs();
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
                    assert_eq!(x, y, "{label}: case {k} term {term} channel {c} must be exact");
                }
            }
        }
    }
    (cases.len(), skipped, worst)
}

fn point(p: V3<f32>, n: V3<f32>, v: V3<f32>) -> SurfacePoint<f32> {
    SurfacePoint { p, n, v }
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
            let r = check_cases(g, model, &materials, ambient, &lights(scale), &cases, &label);
            report.push((label, r));
        }
    }

    // the extremes, one directional light so each case is exactly what it says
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
        for mi in 0..materials.len() as u32 {
            extremes.push((mi, point(V3::zero(), up, V3::new(0.0, 0.6, 0.8)), vec![dir([-l[0], -l[1], -l[2]], 1.0)]));
        }
    }
    // at the mirror direction and 1e-4 rad off it, n = 1e6 and n = 0
    for off in [0.0f64, 1e-4, 1e-3] {
        let l = glam::DVec3::new(0.6, 0.0, 0.8);
        let r = glam::DVec3::new(-0.6, 0.0, 0.8);
        let v = glam::DMat3::from_rotation_y(off) * r;
        for mi in [1u32, 2] {
            extremes.push((mi, point(V3::zero(), up, V3::from_f64(v)), vec![dir((-l).into(), 1.0)]));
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
    extremes.push((5, point(V3::zero(), up, up), vec![dir([0.0, 0.0, -1.0], 1e30)]));
    let mut n_ext = 0;
    for model in [Model::Phong, Model::BlinnPhong] {
        for (k, (mi, sp, ls)) in extremes.iter().enumerate() {
            let label = format!("extreme {k} ({})", model.name());
            let (n, skipped, worst) = check_cases(g, model, &materials, ambient, ls, &[(*mi, *sp)], &label);
            assert_eq!(skipped, 0, "{label} must not sit on a discontinuity");
            n_ext += n;
            report.push((label, (n, skipped, worst)));
        }
    }
    for (label, (n, skipped, worst)) in &report {
        eprintln!("wgsl vs rust {label}: {n} cases, {skipped} on a discontinuity, worst {worst:.3} of the bound");
    }
    assert!(n_ext >= 30);
    // on the grid, discontinuities are the exception
    for (label, (n, skipped, _)) in &report {
        assert!(*skipped * 50 <= *n, "{label}: {skipped} of {n} cases skipped");
    }
}
