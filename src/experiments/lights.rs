//! Light attenuation: what f_att is for, and which form of it.

use super::{
    Check, Ctx, Experiment, Frame, Measured, Table, figure, g, line_plot, luminance, picture,
    reference, scene, sized,
};
use crate::raycast::Truth;

const PLANES: &str = include_str!("../../scenes/experiments/overlapping-planes.toml");
const FLOOR: &str = include_str!("../../scenes/experiments/plane-near-light.toml");

pub(super) fn experiments() -> Vec<Experiment> {
    vec![
        Experiment {
            name: "attenuation-separates",
            claim: "Attenuation separates two parallel, overlapping surfaces of one material that would otherwise be indistinguishable.",
            seed: "It separates two parallel, overlapping surfaces of one material that would otherwise be indistinguishable",
            run: attenuation_separates,
        },
        Experiment {
            name: "attenuation-range",
            claim: "f_att = 1/d² varies too much near the light; the empirical min(1, 1/(c1 + c2 d + c3 d²)) does not.",
            seed: "f_att = 1/d_L^2 is physically right for a point source but varies too much near it; the usual empirical form is f_att = min(1, 1/(c1 + c2 d_L + c3 d_L^2))",
            run: attenuation_range,
        },
    ]
}

/// Mean luminance of the pixels showing object `id`.
fn object_mean(f: &Frame, id: u32) -> f64 {
    let y = luminance(&f.image);
    let (s, n) = y
        .iter()
        .zip(&f.aovs.object_id)
        .filter(|(_, o)| **o == id)
        .fold((0.0, 0usize), |(s, n), (v, _)| (s + v, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn attenuation_separates(ctx: &Ctx) -> Measured {
    let with = sized(&scene("overlapping-planes", PLANES), ctx.width);
    let mut without = with.clone();
    for l in &mut without.lights {
        l.attenuation = None;
    }
    let mut table = Table::new(&["f_att", "near square Y", "far square Y", "Weber contrast"]);
    let mut figures = Vec::new();
    let mut contrast = Vec::new();
    let mut pics = Vec::new();
    for (s, name) in [
        (&without, "none (f_att = 1)"),
        (&with, "min(1, 1/(0.04 d²))"),
    ] {
        let f = reference(s, Truth::Mesh);
        let (near, far) = (object_mean(&f, 0), object_mean(&f, 1));
        let c = (near - far).abs() / near.max(far);
        contrast.push(c);
        pics.push(picture(&f.image, 1.0));
        table.push(vec![name.into(), g(near, 4), g(far, 4), g(c, 3)]);
        figures.push(
            serde_json::json!({"attenuation": name, "near_y": near, "far_y": far,
            "weber_contrast": c}),
        );
    }
    let checks = vec![
        // about the smallest luminance contrast people see (Weber fraction ~1–2%)
        Check::at_most("contrast without attenuation", contrast[0], 0.02),
        Check::at_least("contrast with attenuation", contrast[1], 0.10),
    ];
    Measured {
        checks,
        method: format!(
            "Two parallel squares of one Lambert material, 2 units apart in depth, overlapping on screen, lit head-on by a point light at the eye; the mean luminance of each square's pixels, per-pixel reference ({} px wide), without and with attenuation. Weber contrast |Y_near − Y_far| / max. Thresholds: ≤ 2% (at the visibility threshold) without, ≥ 10% with.",
            ctx.width
        ),
        figures: serde_json::json!(figures),
        table,
        pictures: vec![figure(
            "without attenuation (left), with attenuation (right)",
            &pics,
        )],
        plot: None,
    }
}

fn attenuation_range(ctx: &Ctx) -> Measured {
    let empirical = sized(&scene("plane-near-light", FLOOR), ctx.width);
    let c = empirical.lights[0]
        .attenuation
        .expect("the scene's light has the empirical coefficients");
    let mut inverse_square = empirical.clone();
    inverse_square.lights[0].attenuation = Some([0.0, 0.0, 1.0]);
    let mut table = Table::new(&["f_att", "max Y", "min Y", "dynamic range max/min", "stops"]);
    let mut figures = Vec::new();
    let mut ranges = Vec::new();
    let mut pics = Vec::new();
    let mut profiles = Vec::new();
    for (s, name) in [
        (&inverse_square, "1/d²".to_string()),
        (
            &empirical,
            format!("min(1, 1/({} + {} d + {} d²))", c[0], c[1], c[2]),
        ),
    ] {
        let f = reference(s, Truth::Mesh);
        let y = luminance(&f.image);
        let on: Vec<f64> = y
            .iter()
            .zip(&f.aovs.object_id)
            .filter(|(_, o)| **o != u32::MAX)
            .map(|(v, _)| *v)
            .collect();
        let max = on.iter().copied().fold(0.0, f64::max);
        let min = on.iter().copied().fold(f64::INFINITY, f64::min);
        let dr = max / min;
        ranges.push(dr);
        let scale = 1.0 / max;
        pics.push(picture(&f.image, scale));
        // the middle row, normalized to its peak
        let (w, h) = (f.image.width as usize, f.image.height as usize);
        let row: Vec<(f64, f64)> = (0..w)
            .map(|x| (x as f64, y[(h / 2) * w + x] / max))
            .collect();
        profiles.push((name.clone(), row));
        table.push(vec![
            name.clone(),
            g(max, 3),
            g(min, 3),
            g(dr, 3),
            g(dr.log2(), 3),
        ]);
        figures.push(
            serde_json::json!({"attenuation": name, "max_y": max, "min_y": min,
            "dynamic_range": dr, "stops": dr.log2()}),
        );
    }
    let checks = vec![Check::at_least(
        "dynamic range with 1/d² over the empirical form's",
        ranges[0] / ranges[1],
        2.0,
    )];
    Measured {
        checks,
        method: format!(
            "A matte 8 × 8 floor with a point light 1 unit above its centre (distances 1 to 5.7), seen from above ({} px wide, each image normalized to its own peak); the dynamic range of the floor's luminance (which includes N·L) with each attenuation. The claim holds if 1/d² spans at least twice the range of the empirical form.",
            ctx.width
        ),
        figures: serde_json::json!(figures),
        table,
        pictures: vec![figure(
            "1/d² (left), the empirical form (right), each normalized to its peak",
            &pics,
        )],
        plot: Some(line_plot(
            "luminance along the middle row, over its peak",
            "column (px)",
            "Y / max Y",
            &profiles,
            false,
            true,
        )),
    }
}
