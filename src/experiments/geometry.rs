//! Normals: under a non-uniform transform, and as means of face normals.

use glam::{DMat3, DMat4, DVec3};

use super::{
    Check, Ctx, Experiment, Measured, Table, figure, g, line_plot, object_rmse, picture, reference,
    scene, sized,
};
use crate::geometry::normals::{self, NormalOptions, NormalSource, Weighting};
use crate::geometry::{Mesh, Shape, SourceMesh};
use crate::raycast::Truth;

const ICOSPHERE: &str = include_str!("../../scenes/experiments/specular-icosphere.toml");

pub(super) fn experiments() -> Vec<Experiment> {
    vec![
        Experiment {
            name: "normal-transform",
            claim: "Normals must be transformed by (M⁻¹)ᵀ: transforming them by M shades a non-uniformly scaled object wrongly, more so the larger the ratio of the scales.",
            seed: "With non-uniform scale, M keeps tangents but a normal transformed by M is no longer perpendicular. The right matrix is G = (M^-1)^T",
            run: normal_transform,
        },
        Experiment {
            name: "vertex-normal-mean",
            claim: "The plain (normalized) mean of the adjacent face normals approximates the true vertex normal as well as area- or angle-weighted means.",
            seed: "vertex normals of the true surface (or the normalized mean of the adjacent face normals, n_v = sum n_i / |sum n_i|)",
            run: vertex_normal_mean,
        },
    ]
}

/// The angle between two directions, degrees.
fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize()
        .dot(b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

fn normal_transform(ctx: &Ctx) -> Measured {
    let base = sized(&scene("specular-icosphere", ICOSPHERE), ctx.width);
    let ratios = [1.0, 1.5, 2.0, 4.0, 8.0];
    let mut table = Table::new(&[
        "scale ratio",
        "RMSE, normals by M",
        "mean normal error (deg)",
        "max normal error (deg)",
    ]);
    let mut figures = Vec::new();
    let mut rmses = Vec::new();
    let mut angles = Vec::new();
    let mut pts = Vec::new();
    let mut pictures = Vec::new();
    for &r in &ratios {
        let mut s = base.clone();
        // an ellipsoid of axes (a, a·r, a), framed to the same height on screen
        let a = 1.0 / f64::sqrt(r);
        let m = DMat4::from_scale(DVec3::new(a, a * r, a));
        let o = &mut s.objects[0];
        let right = o.mesh.transformed(&m);
        let m3 = DMat3::from_mat4(m);
        let wrong = Mesh {
            normals: o
                .mesh
                .normals
                .iter()
                .map(|n| (m3 * *n).normalize())
                .collect(),
            ..right.clone()
        };
        let errs: Vec<f64> = right
            .normals
            .iter()
            .zip(&wrong.normals)
            .map(|(x, y)| angle_deg(*x, *y))
            .collect();
        let mean_err = errs.iter().sum::<f64>() / errs.len() as f64;
        let max_err = errs.iter().copied().fold(0.0, f64::max);
        o.world_from_object = DMat4::IDENTITY;
        let half = 1.15 * r.sqrt();
        s.camera.fov_y = 2.0 * (half / (s.camera.eye - s.camera.target).length()).atan();
        s.objects[0].mesh = right;
        let good = reference(&s, Truth::Mesh);
        s.objects[0].mesh = wrong;
        let bad = reference(&s, Truth::Mesh);
        let e = object_rmse(&bad, &good);
        if r == 4.0 {
            pictures.push(figure(
                "scale ratio 4: normals by M (left), by (M⁻¹)ᵀ (right)",
                &[picture(&bad.image, 1.0), picture(&good.image, 1.0)],
            ));
        }
        rmses.push(e);
        angles.push(mean_err);
        pts.push((r, e));
        table.push(vec![g(r, 2), g(e, 3), g(mean_err, 3), g(max_err, 3)]);
        figures.push(
            serde_json::json!({"ratio": r, "rmse": e, "mean_normal_error_deg": mean_err,
            "max_normal_error_deg": max_err}),
        );
    }
    let checks = vec![
        // uniform scale: M and (M⁻¹)ᵀ differ by a factor, so the normalized normals agree
        // to rounding
        Check::at_most("RMSE at ratio 1 (uniform scale)", rmses[0], 1e-9),
        Check::monotonic("mean normal error with the scale ratio", &angles, true),
        Check::monotonic("RMSE over the object with the scale ratio", &rmses, true),
        Check::at_least("RMSE at ratio 2", rmses[2], 0.01),
    ];
    Measured {
        checks,
        method: format!(
            "A glossy icosphere (level 3) scaled to an ellipsoid of axes (a, a·r, a); its normals transformed once by (M⁻¹)ᵀ (the cofactor, what refshade does) and once by M, renormalized; both rendered by the per-pixel reference ({} px wide) and compared over the object's pixels; the normal error is the angle between the two at each vertex. Thresholds: identical (≤ 1e-9) at r = 1, normal error and RMSE rising with r, RMSE ≥ 0.01 at r = 2.",
            ctx.width
        ),
        figures: serde_json::json!(figures),
        table,
        pictures,
        plot: Some(line_plot(
            "error of normals transformed by M",
            "scale ratio r",
            "RMSE",
            &[("normals by M vs (M^-1)^T".into(), pts)],
            true,
            true,
        )),
    }
}

/// An icosphere whose every triangle is split in three at its centroid (lifted to the
/// sphere): valences 3 and 10–12 side by side, long thin triangles.
fn irregular_sphere() -> SourceMesh {
    let base = Shape::Icosphere {
        radius: 1.0,
        subdivisions: 2,
    }
    .mesh();
    let mut positions = base.positions.clone();
    let mut triangles = Vec::new();
    for t in &base.triangles {
        let c = t
            .iter()
            .map(|&i| base.positions[i as usize])
            .sum::<DVec3>()
            .normalize();
        let m = positions.len() as u32;
        positions.push(c);
        triangles.extend([[t[0], t[1], m], [t[1], t[2], m], [t[2], t[0], m]]);
    }
    SourceMesh {
        material_ids: vec![0; triangles.len()],
        normals: None,
        normal_triangles: None,
        positions,
        triangles,
    }
}

/// Mean and max angle (degrees) between `mesh`'s vertex normals and `truth` at each vertex.
fn normal_error(mesh: &Mesh, truth: impl Fn(DVec3) -> DVec3) -> (f64, f64) {
    let e: Vec<f64> = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .map(|(p, n)| angle_deg(*n, truth(*p)))
        .collect();
    (
        e.iter().sum::<f64>() / e.len() as f64,
        e.iter().copied().fold(0.0, f64::max),
    )
}

fn smooth(src: &SourceMesh, weighting: Weighting) -> Mesh {
    normals::build(
        src,
        &NormalOptions {
            source: NormalSource::Smooth,
            weighting,
            crease_deg: 180.0,
            weld: true,
        },
    )
    .expect("smooth normals need no file normals")
}

fn vertex_normal_mean(_ctx: &Ctx) -> Measured {
    let weightings = [
        (Weighting::Uniform, "uniform (plain mean)"),
        (Weighting::Area, "area"),
        (Weighting::Angle, "angle"),
    ];
    let shapes: Vec<(&str, SourceMesh, Shape)> = {
        let ico = Shape::Icosphere {
            radius: 1.0,
            subdivisions: 3,
        };
        let uv = Shape::UvSphere {
            radius: 1.0,
            segments: 24,
            rings: 12,
        };
        let torus = Shape::Torus {
            major_radius: 1.0,
            minor_radius: 0.35,
            segments: 32,
            rings: 16,
        };
        vec![
            ("icosphere, level 3 (regular)", ico.mesh(), ico),
            ("uv-sphere 24×12 (poles: fans)", uv.mesh(), uv),
            ("torus 32×16", torus.mesh(), torus),
            (
                "icosphere split at centroids (irregular)",
                irregular_sphere(),
                ico,
            ),
        ]
    };
    let mut table = Table::new(&["mesh", "uniform: mean / max error (deg)", "area", "angle"]);
    let mut figures = Vec::new();
    let mut checks = Vec::new();
    for (name, src, shape) in &shapes {
        let mut row = vec![name.to_string()];
        let mut means = Vec::new();
        let mut f = serde_json::json!({"mesh": name});
        for (w, wname) in weightings {
            let (mean, max) = normal_error(&smooth(src, w), |p| shape.exact_normal(p));
            row.push(format!("{} / {}", g(mean, 3), g(max, 3)));
            means.push(mean);
            f[wname] = serde_json::json!({"mean_deg": mean, "max_deg": max});
        }
        checks.push(Check::at_most(
            format!("{name}: uniform's mean error over the better weighting's"),
            means[0] / means[1].min(means[2]),
            1.25,
        ));
        table.push(row);
        figures.push(f);
    }
    // real meshes have no true surface: how much the choice matters, not which is right
    let meshes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    for file in ["stanford-bunny.obj", "teapot.obj"] {
        let Ok(data) = crate::geometry::obj::load(&meshes.join(file)) else {
            continue;
        };
        let uniform = smooth(&data.mesh, Weighting::Uniform);
        let angle = smooth(&data.mesh, Weighting::Angle);
        let d: Vec<f64> = uniform
            .normals
            .iter()
            .zip(&angle.normals)
            .filter(|(a, b)| a.length_squared() > 0.0 && b.length_squared() > 0.0)
            .map(|(a, b)| angle_deg(*a, *b))
            .collect();
        let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
        let max = d.iter().copied().fold(0.0, f64::max);
        table.push(vec![
            format!("{file} (no true surface: uniform vs angle)"),
            format!("{} / {}", g(mean, 3), g(max, 3)),
            "—".into(),
            "—".into(),
        ]);
        figures.push(
            serde_json::json!({"mesh": file, "uniform_vs_angle_mean_deg": mean,
            "uniform_vs_angle_max_deg": max}),
        );
    }
    Measured {
        checks,
        method: "Smooth vertex normals (no creases) of procedural meshes with uniform, area and angle weighting, against the exact normal of the true surface at each vertex (angles in degrees). The claim holds on a mesh if the plain mean's mean error is within 1.25× of the better weighted mean's. The bunny and the teapot (from ../shared/meshes, when present) have no true surface; for them the table gives how far uniform and angle weighting disagree.".into(),
        figures: serde_json::json!(figures),
        table,
        pictures: Vec::new(),
        plot: None,
    }
}
