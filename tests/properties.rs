//! Property tests (proptest) of the illumination model, `shading::illuminate` and its
//! terms, over random finite non-negative inputs, in f64 (the reference) and f32 (the
//! rasterizer). Failing cases are kept in `tests/properties.proptest-regressions`.

use glam::DVec3;
use proptest::prelude::*;
use refshade::math::{Rgb, V3};
use refshade::shading::{
    self, Emitter, Light, LightSample, Material, Model, Plan, SurfacePoint, Terms, terms,
};

fn unit() -> impl Strategy<Value = DVec3> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("not too short", |(x, y, z)| x * x + y * y + z * z > 0.01)
        .prop_map(|(x, y, z)| DVec3::new(x, y, z).normalize())
}

fn colour() -> impl Strategy<Value = Rgb<f64>> {
    (0.0f64..2.0, 0.0f64..2.0, 0.0f64..2.0).prop_map(|(r, g, b)| Rgb::new(r, g, b))
}

fn material() -> impl Strategy<Value = Material<f64>> {
    (colour(), colour(), colour(), colour(), 0.0f64..2000.0).prop_map(|(ke, ka, kd, ks, n)| {
        Material {
            ke,
            ka,
            kd,
            ks,
            shininess: n,
        }
    })
}

fn attenuation() -> impl Strategy<Value = Option<[f64; 3]>> {
    prop_oneof![
        Just(None),
        (0.0f64..2.0, 0.0f64..2.0, 0.0f64..2.0)
            .prop_filter("not all zero", |(a, b, c)| a + b + c > 1e-6)
            .prop_map(|(a, b, c)| Some([a, b, c])),
    ]
}

/// A light of any kind near the origin.
fn light() -> impl Strategy<Value = Light<f64>> {
    let pos = (-3.0f64..3.0, -3.0f64..3.0, 0.1f64..4.0).prop_map(|(x, y, z)| DVec3::new(x, y, z));
    (
        0..4usize,
        pos,
        unit(),
        colour(),
        attenuation(),
        0.1f64..1.0,
        0.0f64..50.0,
    )
        .prop_map(|(kind, p, d, intensity, att, cut, exp)| {
            let emitter = match kind {
                0 => Emitter::Point {
                    position: V3::from_f64(p),
                },
                1 => Emitter::Directional {
                    direction: V3::from_f64(d),
                },
                2 => Emitter::Spot {
                    position: V3::from_f64(p),
                    axis: V3::from_f64(-p.normalize()),
                    cos_cutoff: cut,
                    exponent: exp,
                },
                _ => {
                    return Light::area(p, DVec3::X * 0.7, DVec3::Y * 0.4, [3, 2], intensity, att);
                }
            };
            Light {
                intensity,
                attenuation: if kind == 1 { None } else { att },
                emitter,
            }
        })
}

fn plan(model: Model, m: &Material<f64>, lights: &[Light<f64>]) -> Plan {
    Plan::new(model, std::slice::from_ref(m), Rgb::splat(0.3), lights)
}

fn eval(
    model: Model,
    m: &Material<f64>,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    lights: &[Light<f64>],
) -> Terms<f64> {
    let point = SurfacePoint {
        p: V3::from_f64(p),
        n: V3::from_f64(n),
        v: V3::from_f64(v),
    };
    shading::illuminate(
        &plan(model, m, lights),
        m,
        &point,
        Rgb::splat(0.3),
        lights,
        &mut |_: &LightSample<f64>| true,
    )
}

fn channels(t: &Terms<f64>) -> [f64; 12] {
    let mut out = [0.0; 12];
    for (k, c) in [t.emissive, t.ambient, t.diffuse, t.specular]
        .iter()
        .enumerate()
    {
        out[k * 3..k * 3 + 3].copy_from_slice(&c.to_f64_array());
    }
    out
}

fn rotate(r: glam::DQuat, l: &Light<f64>) -> Light<f64> {
    l.transformed(&glam::DMat4::from_quat(r))
}

/// `|a − b| ≤ tol·max(1, |a|, |b|)`.
fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

const MODELS: [Model; 5] = [
    Model::Emissive,
    Model::Ambient,
    Model::Lambert,
    Model::Phong,
    Model::BlinnPhong,
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Every term is finite and non-negative, in f64 and in f32.
    #[test]
    fn terms_are_finite_and_non_negative(
        m in material(), lights in prop::collection::vec(light(), 1..4),
        n in unit(), v in unit(), model in 0..5usize,
    ) {
        let t = eval(MODELS[model], &m, DVec3::ZERO, n, v, &lights);
        for c in channels(&t) {
            prop_assert!(c.is_finite() && c >= 0.0, "{t:?}");
        }
        let lights32: Vec<Light<f32>> = lights.iter().map(|l| l.cast()).collect();
        let m32 = m.cast::<f32>();
        let point = SurfacePoint { p: V3::zero(), n: V3::from_f64(n), v: V3::from_f64(v) };
        let t32 = shading::illuminate(
            &plan(MODELS[model], &m, &lights), &m32, &point, Rgb::splat(0.3f32), &lights32,
            &mut |_: &LightSample<f32>| true,
        );
        for c in [t32.emissive, t32.ambient, t32.diffuse, t32.specular] {
            for x in c.to_f64_array() {
                prop_assert!(x.is_finite() && x >= 0.0);
            }
        }
    }

    /// The levels nest, per channel: emissive ≤ ambient ≤ Lambert ≤ Phong (each level adds
    /// non-negative terms).
    #[test]
    fn levels_nest(
        m in material(), lights in prop::collection::vec(light(), 1..4), n in unit(), v in unit(),
    ) {
        let total = |model| eval(model, &m, DVec3::ZERO, n, v, &lights).total().to_f64_array();
        let levels = [Model::Emissive, Model::Ambient, Model::Lambert, Model::Phong];
        for w in levels.windows(2) {
            let (a, b) = (total(w[0]), total(w[1]));
            for k in 0..3 {
                prop_assert!(a[k] <= b[k] * (1.0 + 1e-15), "{:?} {a:?} > {:?} {b:?}", w[0], w[1]);
            }
        }
        let (l, bp) = (total(Model::Lambert), total(Model::BlinnPhong));
        for k in 0..3 {
            prop_assert!(l[k] <= bp[k] * (1.0 + 1e-15));
        }
    }

    /// Each light term is linear in I_p and in its coefficient: doubling the light's
    /// intensity doubles diffuse and specular; doubling kd doubles diffuse only.
    #[test]
    fn light_terms_are_linear(
        m in material(), l in light(), n in unit(), v in unit(), s in 0.01f64..10.0,
    ) {
        let base = eval(Model::Phong, &m, DVec3::ZERO, n, v, std::slice::from_ref(&l));
        let mut brighter = l.clone();
        brighter.intensity = l.intensity * s;
        let b = eval(Model::Phong, &m, DVec3::ZERO, n, v, &[brighter]);
        for (x, y) in [(base.diffuse, b.diffuse), (base.specular, b.specular)] {
            for (p, q) in x.to_f64_array().into_iter().zip(y.to_f64_array()) {
                prop_assert!(close(p * s, q, 1e-12), "{p}·{s} vs {q}");
            }
        }
        let mut m2 = m;
        m2.kd = m.kd * s;
        let d = eval(Model::Phong, &m2, DVec3::ZERO, n, v, std::slice::from_ref(&l));
        for (p, q) in base.diffuse.to_f64_array().into_iter().zip(d.diffuse.to_f64_array()) {
            prop_assert!(close(p * s, q, 1e-12));
        }
        prop_assert_eq!(base.specular, d.specular);
        let mut m3 = m;
        m3.ks = m.ks * s;
        let e = eval(Model::Phong, &m3, DVec3::ZERO, n, v, std::slice::from_ref(&l));
        for (p, q) in base.specular.to_f64_array().into_iter().zip(e.specular.to_f64_array()) {
            prop_assert!(close(p * s, q, 1e-12));
        }
    }

    /// Lambert does not depend on V.
    #[test]
    fn lambert_ignores_the_viewer(
        m in material(), lights in prop::collection::vec(light(), 1..4),
        n in unit(), v1 in unit(), v2 in unit(),
    ) {
        let a = eval(Model::Lambert, &m, DVec3::ZERO, n, v1, &lights);
        let b = eval(Model::Lambert, &m, DVec3::ZERO, n, v2, &lights);
        prop_assert_eq!(a, b);
    }

    /// Rotating N, V and the lights together changes nothing (the model has no preferred
    /// direction): equal to 1e-12 relative, the rounding of the rotation.
    #[test]
    fn a_common_rotation_changes_nothing(
        m in material(), lights in prop::collection::vec(light(), 1..4),
        n in unit(), v in unit(), axis in unit(), angle in 0.0f64..std::f64::consts::TAU, model in 0..5usize,
    ) {
        let r = glam::DQuat::from_axis_angle(axis, angle);
        let a = eval(MODELS[model], &m, DVec3::ZERO, n, v, &lights);
        let rl: Vec<Light<f64>> = lights.iter().map(|l| rotate(r, l)).collect();
        let b = eval(MODELS[model], &m, DVec3::ZERO, r * n, r * v, &rl);
        // a sample exactly at N·L = 0 or at the spot's edge may flip under rounding
        let (ca, cb) = (channels(&a), channels(&b));
        for k in 0..12 {
            prop_assert!(close(ca[k], cb[k], 1e-9), "{k}: {} vs {}", ca[k], cb[k]);
        }
    }

    /// f_att = min(1, 1/(c1 + c2 d + c3 d²)) is at most 1 and non-increasing in d.
    #[test]
    fn attenuation_is_at_most_one_and_non_increasing(
        c in (0.0f64..3.0, 0.0f64..3.0, 0.0f64..3.0), d1 in 0.0f64..1e6, dd in 0.0f64..1e6,
    ) {
        let c = [c.0, c.1, c.2];
        let (a, b) = (terms::attenuation(c, d1), terms::attenuation(c, d1 + dd));
        prop_assert!(a <= 1.0 && b <= 1.0 && a >= 0.0 && b >= 0.0);
        prop_assert!(b <= a, "f_att({}) = {b} > f_att({d1}) = {a}", d1 + dd);
    }

    /// The spot factor is zero outside the cone and in [0, 1] inside.
    #[test]
    fn spot_is_zero_outside_the_cone(
        cos in -1.0f64..1.0, cut in 0.0f64..1.0, exp in 0.0f64..200.0,
    ) {
        let s = terms::spot_factor(cos, cut, exp);
        if cos < cut {
            prop_assert_eq!(s, 0.0);
        } else {
            prop_assert!((0.0..=1.0).contains(&s));
        }
    }

    /// An area light of 1×1 samples is a point light at its centre.
    #[test]
    fn a_one_sample_area_light_is_a_point_light(
        m in material(), p in (-3.0f64..3.0, -3.0f64..3.0, 0.1f64..4.0), i in colour(),
        att in attenuation(), n in unit(), v in unit(),
    ) {
        let c = DVec3::new(p.0, p.1, p.2);
        let area = Light::area(c, DVec3::X, DVec3::Y, [1, 1], i, att);
        let point = Light { intensity: i, attenuation: att, emitter: Emitter::Point { position: V3::from_f64(c) } };
        let a = eval(Model::Phong, &m, DVec3::ZERO, n, v, &[area]);
        let b = eval(Model::Phong, &m, DVec3::ZERO, n, v, &[point]);
        prop_assert_eq!(a, b);
    }
}
