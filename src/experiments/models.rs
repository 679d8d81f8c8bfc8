//! The illumination models: Blinn-Phong against Phong.

use glam::DVec3;

use super::{
    Check, Ctx, Experiment, Measured, Table, figure, g, line_plot, luminance, picture, reference,
    scene, set_shininess, sized,
};
use crate::math::V3;
use crate::raycast::Truth;
use crate::scene::Scene;
use crate::shading::Model;
use crate::shading::light::Emitter;

const SPHERE: &str = include_str!("../../scenes/experiments/blinn-phong-sphere.toml");
const GRAZING: &str = include_str!("../../scenes/experiments/grazing-plane.toml");

pub(super) fn experiments() -> Vec<Experiment> {
    vec![
        Experiment {
            name: "blinn-4n",
            claim: "Blinn-Phong with n_β = 4n matches Phong for front-lit surfaces.",
            seed: "for front-lit surfaces n_beta = 4 n matches Phong closely",
            run: blinn_4n,
        },
        Experiment {
            name: "blinn-ellipse",
            claim: "On a plane seen at a grazing angle, Blinn-Phong's highlight becomes an ellipse stretched by sec θ while Phong's stays round.",
            seed: "Phong highlights on a plane are round; Blinn-Phong highlights become elliptical when the surface is seen at a grazing angle",
            run: blinn_ellipse,
        },
    ]
}

fn set_model(s: &mut Scene, model: Model, n: f64) {
    s.render.model = model;
    set_shininess(s, n);
}

/// The specular term's luminance of the true surface.
fn specular(s: &Scene) -> Vec<f64> {
    luminance(&reference(s, Truth::Analytic).aovs.specular)
}

/// (RMSE of `b − a` over `max a`, `Σb/Σa`, `max b / max a`).
fn against(b: &[f64], a: &[f64]) -> (f64, f64, f64) {
    let peak = a.iter().fold(0.0f64, |m, &v| m.max(v));
    let mse = a.iter().zip(b).map(|(x, y)| (y - x).powi(2)).sum::<f64>() / a.len() as f64;
    let sa: f64 = a.iter().sum();
    let sb: f64 = b.iter().sum();
    let pb = b.iter().fold(0.0f64, |m, &v| m.max(v));
    (mse.sqrt() / peak, sb / sa, pb / peak)
}

fn blinn_4n(ctx: &Ctx) -> Measured {
    let base = sized(&scene("blinn-phong-sphere", SPHERE), ctx.width);
    let exponents = [10.0, 50.0, 200.0];
    let angles: [f64; 3] = [0.0, 30.0, 60.0];
    // k = n_β / n from 1 to 8 in steps of 1/4
    let ks: Vec<f64> = (4..=32).map(|i| i as f64 / 4.0).collect();
    let mut table = Table::new(&[
        "n",
        "light from the eye (deg)",
        "shape error at 4n (RMSE / Phong peak)",
        "energy ratio at 4n",
        "peak ratio at 4n",
        "best n_β / n",
        "its shape error",
    ]);
    let mut figures = Vec::new();
    let mut checks = Vec::new();
    let mut series = Vec::new();
    let mut pictures = Vec::new();
    for &a in &angles {
        let mut pts = Vec::new();
        for &n in &exponents {
            let mut s = base.clone();
            let r = a.to_radians();
            s.lights[0].emitter = Emitter::Directional {
                direction: V3::new(-r.sin(), 0.0, -r.cos()),
            };
            set_model(&mut s, Model::Phong, n);
            let phong = specular(&s);
            let errors: Vec<(f64, f64, f64)> = ks
                .iter()
                .map(|&k| {
                    set_model(&mut s, Model::BlinnPhong, k * n);
                    against(&specular(&s), &phong)
                })
                .collect();
            let at4 = errors[ks.iter().position(|&k| k == 4.0).expect("4 in the grid")];
            let (best, best_err) = ks.iter().zip(&errors).map(|(&k, e)| (k, e.0)).fold(
                (f64::NAN, f64::INFINITY),
                |b, (k, e)| if e < b.1 { (k, e) } else { b },
            );
            if a == 0.0 {
                checks.push(Check::within(
                    format!("best n_β/n, front-lit, n = {n}"),
                    best,
                    4.0,
                    0.5,
                ));
                checks.push(Check::at_most(
                    format!("shape error at 4n, front-lit, n = {n}"),
                    at4.0,
                    0.05,
                ));
                if n == 50.0 {
                    set_model(&mut s, Model::Phong, n);
                    let ph = reference(&s, Truth::Analytic);
                    set_model(&mut s, Model::BlinnPhong, 4.0 * n);
                    let bl = reference(&s, Truth::Analytic);
                    pictures.push(figure(
                        "front-lit sphere, n = 50: Phong (left) and Blinn-Phong with n_β = 200 (right)",
                        &[picture(&ph.image, 1.0), picture(&bl.image, 1.0)],
                    ));
                }
            }
            pts.push((n, best));
            table.push(vec![
                g(n, 3),
                g(a, 2),
                g(at4.0, 3),
                g(at4.1, 4),
                g(at4.2, 4),
                g(best, 3),
                g(best_err, 3),
            ]);
            figures.push(serde_json::json!({
                "n": n, "angle_deg": a, "shape_error_4n": at4.0, "energy_ratio_4n": at4.1,
                "peak_ratio_4n": at4.2, "best_k": best, "best_shape_error": best_err,
            }));
        }
        series.push((format!("light {a}° from the eye"), pts));
    }
    Measured {
        checks,
        method: format!(
            "The true unit sphere (analytic), specular term only, lit by a directional light at 0°, 30° and 60° from the view direction; for n = 10, 50, 200, Blinn-Phong with n_β = k·n for k = 1 … 8 in steps of 1/4 against Phong with n. Shape error = RMSE of the specular luminance difference over Phong's peak; {} px wide. Thresholds: best k within 4 ± 0.5 and shape error at 4n ≤ 0.05 when front-lit.",
            ctx.width
        ),
        figures: serde_json::json!(figures),
        table,
        pictures,
        plot: Some(line_plot(
            "best-fitting n_beta / n",
            "Phong exponent n",
            "n_beta / n",
            &series,
            false,
            false,
        )),
    }
}

fn blinn_ellipse(ctx: &Ctx) -> Measured {
    let base = sized(&scene("grazing-plane", GRAZING), ctx.width);
    let angles: [f64; 5] = [0.0, 30.0, 45.0, 60.0, 70.0];
    let distance = 20.0;
    let mut table = Table::new(&[
        "angle of incidence θ (deg)",
        "Phong aspect",
        "Blinn-Phong aspect",
        "sec θ",
    ]);
    let mut figures = Vec::new();
    let mut checks = Vec::new();
    let (mut ph_pts, mut bl_pts, mut sec_pts) = (Vec::new(), Vec::new(), Vec::new());
    let mut pictures = Vec::new();
    for &a in &angles {
        let t = a.to_radians();
        let mut s = base.clone();
        // eye and light mirror images of each other about the plane's normal at the origin:
        // the highlight sits at the origin, seen at incidence θ
        s.camera.eye = DVec3::new(0.0, distance * t.cos(), distance * t.sin());
        s.camera.target = DVec3::ZERO;
        s.camera.up = if a == 0.0 { DVec3::NEG_Z } else { DVec3::Y };
        s.lights[0].emitter = Emitter::Point {
            position: V3::new(0.0, distance * t.cos(), -distance * t.sin()),
        };
        let n = s.objects[0].materials[0].shininess;
        let mut aspect = |model| {
            set_model(&mut s, model, n);
            let f = reference(&s, Truth::Analytic);
            let h = crate::metrics::specular::specular(&f.aovs.specular, &f.aovs.specular, ctx.ppd);
            let biggest = h
                .highlights
                .iter()
                .max_by(|x, y| x.reference_energy.total_cmp(&y.reference_energy))
                .map(|h| h.reference.aspect)
                .unwrap_or(f64::NAN);
            (biggest, f)
        };
        let (ap, fp) = aspect(Model::Phong);
        let (ab, fb) = aspect(Model::BlinnPhong);
        if a == 60.0 {
            let scale = 1.0;
            pictures.push(figure(
                "θ = 60°: Phong (left), Blinn-Phong (right), specular term",
                &[
                    picture(&fp.aovs.specular, scale),
                    picture(&fb.aovs.specular, scale),
                ],
            ));
        }
        let sec = 1.0 / t.cos();
        checks.push(Check::relative(
            format!("Phong aspect at θ = {a}°"),
            ap,
            1.0,
            0.15,
        ));
        checks.push(Check::relative(
            format!("Blinn-Phong aspect at θ = {a}° against sec θ"),
            ab,
            sec,
            0.15,
        ));
        table.push(vec![g(a, 2), g(ap, 3), g(ab, 3), g(sec, 3)]);
        figures.push(serde_json::json!({
            "angle_deg": a, "phong_aspect": ap, "blinn_phong_aspect": ab, "sec": sec,
        }));
        ph_pts.push((a, ap));
        bl_pts.push((a, ab));
        sec_pts.push((a, sec));
    }
    Measured {
        checks,
        method: format!(
            "A glossy plane (n = {}) seen at incidence θ by an eye and a point light {distance} units away, mirror images of each other, so the highlight sits at the centre; its aspect ratio √(λ1/λ2) from the image moments of the specular term (region above 10% of its peak), {} px wide. A small-angle analysis predicts the image aspect: moving a distance u along the view direction on the plane turns R·V by 2u·cos θ/D and N·H by u·cos θ/D, across by 2u/D and u/(D·cos θ); foreshortening shrinks the along axis by cos θ, so Phong's highlight is round (1) and Blinn-Phong's is sec θ times longer than wide. Thresholds: within 15%.",
            base.objects[0].materials[0].shininess, ctx.width
        ),
        figures: serde_json::json!(figures),
        table,
        pictures,
        plot: Some(line_plot(
            "highlight aspect ratio vs angle of incidence",
            "theta (deg)",
            "aspect ratio",
            &[
                ("Phong".into(), ph_pts),
                ("Blinn-Phong".into(), bl_pts),
                ("sec theta".into(), sec_pts),
            ],
            false,
            false,
        )),
    }
}
