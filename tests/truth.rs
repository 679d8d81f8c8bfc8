//! `--truth analytic`: the true surfaces against closed forms, against their exact meshes
//! (cube, plane), and the icosphere's mesh reference converging to the true sphere at the
//! rate the tessellation predicts.

use refshade::raycast::{self, Precision, RayCastOptions, Reference, Space, Truth};

use crate::common::scene;

fn opts() -> RayCastOptions {
    RayCastOptions {
        aovs: true,
        space: Space::View,
        progress: false,
        precision: Precision::F64,
    }
}

fn sphere_scene(subdivisions: u32, size: u32) -> String {
    format!(
        r#"
[render]
width = {size}
height = {size}
model = "phong"
[camera]
eye = [0.0, 0.0, 4.0]
fov_y_deg = 36.0
[ambient]
intensity = [0.2, 0.2, 0.2]
[[light]]
kind = "directional"
direction = [0.0, 0.0, -1.0]
intensity = [1.0, 1.0, 1.0]
[[light]]
kind = "point"
position = [2.0, 3.0, 4.0]
intensity = [0.5, 0.5, 0.5]
[[object]]
shape = "icosphere"
radius = 1.2
subdivisions = {subdivisions}
[object.material]
ke = [0.01, 0.02, 0.03]
ka = [0.2, 0.2, 0.2]
kd = [0.5, 0.4, 0.3]
ks = [0.4, 0.4, 0.4]
n = 10.0
"#
    )
}

#[test]
fn the_true_sphere_at_its_centre_pixel_is_the_closed_form() {
    // N = V = L₁ = +z at the pole facing the eye: I = ke + Ia·ka + I₁(kd + ks) + (point light)
    let s = scene(&sphere_scene(0, 101));
    let r = Reference::with_truth(&s, Space::View, Precision::F64, Truth::Analytic).unwrap();
    let mut counts = Default::default();
    let hit = r.sample(50.5, 50.5, &mut counts).unwrap();
    // the hit: the pole, 4 − 1.2 from the eye, exactly
    assert!((hit.t - 2.8).abs() < 1e-12, "{}", hit.t);
    assert!((hit.n.z - 1.0).abs() < 1e-12);
    // the point light from (2, 3, 4) at P = (0, 0, 1.2), in world space (the view is a
    // translation along z here, so the same numbers)
    let p = glam::DVec3::new(0.0, 0.0, 1.2);
    let l = (glam::DVec3::new(2.0, 3.0, 4.0) - p).normalize();
    let n_dot_l = l.z;
    let rv = (2.0 * n_dot_l * glam::DVec3::Z - l).z; // R·V with V = +z
    let kd = [0.5, 0.4, 0.3];
    let ke = [0.01, 0.02, 0.03];
    let total = hit.terms.total();
    for (k, got) in [total.r, total.g, total.b].into_iter().enumerate() {
        let want = ke[k]
            + 0.2 * 0.2
            + (kd[k] + 0.4)
            + 0.5 * (kd[k] * n_dot_l + 0.4 * rv.max(0.0).powf(10.0));
        assert!((got - want).abs() < 1e-12, "channel {k}: {got} vs {want}");
    }
}

#[test]
fn a_plane_under_a_directional_light_is_one_value_everywhere() {
    let text = r#"
[render]
width = 64
height = 48
model = "lambert"
[camera]
eye = [0.3, 2.0, 3.0]
target = [0.0, 0.0, 0.0]
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "directional"
direction = [0.3, -1.0, -0.2]
intensity = [1.0, 0.9, 0.8]
[[object]]
shape = "plane"
size = 3.0
[object.material]
ka = [0.3, 0.3, 0.3]
kd = [0.6, 0.6, 0.6]
"#;
    let s = scene(text);
    let out = raycast::render_truth(&s, &opts(), Truth::Analytic).unwrap();
    let d = glam::DVec3::new(0.3, -1.0, -0.2).normalize();
    let n_dot_l = -d.y;
    let want = [
        0.03 + 0.6 * n_dot_l,
        0.03 + 0.54 * n_dot_l,
        0.03 + 0.48 * n_dot_l,
    ];
    let ids = &out.aovs.as_ref().unwrap().object_id;
    let mut hits = 0;
    for (p, &id) in out.image.pixels.iter().zip(ids) {
        if id == 0 {
            hits += 1;
            for k in 0..3 {
                // f32 storage of an f64 value: half an ulp
                assert!(
                    (p[k] as f64 - want[k]).abs() <= want[k] * 6e-8,
                    "{p:?} vs {want:?}"
                );
            }
        }
    }
    assert!(hits > 500, "{hits}");
}

#[test]
fn the_true_cube_equals_its_exact_mesh_under_a_non_uniform_transform() {
    // a cube's mesh is its true surface: both paths must agree, through rotation and
    // non-uniform scale (the normals' cofactor transform), except where a pixel centre falls
    // on an edge between faces
    let text = r#"
[render]
width = 96
height = 72
model = "blinn-phong"
[camera]
eye = [2.5, 2.0, 3.5]
target = [0.0, 0.0, 0.0]
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [3.0, 4.0, 2.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "cube"
transform = { rotate_deg = [20.0, 35.0, 10.0], scale = [1.5, 0.6, 1.0] }
[object.material]
kd = [0.6, 0.5, 0.4]
ks = [0.5, 0.5, 0.5]
n = 20.0
"#;
    let s = scene(text);
    let mesh = raycast::render_truth(&s, &opts(), Truth::Mesh).unwrap();
    let exact = raycast::render_truth(&s, &opts(), Truth::Analytic).unwrap();
    let (ma, ea) = (mesh.aovs.unwrap(), exact.aovs.unwrap());
    let (mut same, mut both) = (0, 0);
    for i in 0..mesh.image.pixels.len() {
        if ma.object_id[i] == 0 && ea.object_id[i] == 0 {
            both += 1;
            let d = (0..3)
                .map(|k| (mesh.image.pixels[i][k] - exact.image.pixels[i][k]).abs())
                .fold(0.0f32, f32::max);
            // the mesh's hit point is refined in f64 too: agreement to f32 storage
            if d <= 1e-6 {
                same += 1;
            }
        }
        assert_eq!(
            ma.object_id[i] == 0,
            ea.object_id[i] == 0,
            "coverage at {i}"
        );
    }
    assert!(both > 1500, "{both}");
    assert_eq!(same, both, "{} of {both} pixels differ", both - same);
}

#[test]
fn the_icosphere_reference_converges_to_the_true_sphere_at_the_predicted_rate() {
    // with exact vertex normals, the interpolated normal and the chord's depth are both
    // off by O(h²); h halves per subdivision, so the error falls by about 4 per level
    let size = 160;
    let truth =
        raycast::render_truth(&scene(&sphere_scene(0, size)), &opts(), Truth::Analytic).unwrap();
    let ta = truth.aovs.unwrap();
    let mut errors = Vec::new();
    for sub in 1..=5 {
        let out = raycast::render(&scene(&sphere_scene(sub, size)), &opts());
        let oa = out.aovs.unwrap();
        let (mut se, mut n) = (0.0f64, 0usize);
        for i in 0..out.image.pixels.len() {
            if oa.object_id[i] == 0 && ta.object_id[i] == 0 {
                for k in 0..3 {
                    let d = out.image.pixels[i][k] as f64 - truth.image.pixels[i][k] as f64;
                    se += d * d;
                }
                n += 3;
            }
        }
        errors.push((se / n as f64).sqrt());
    }
    eprintln!("RMSE by subdivision 1..5: {errors:?}");
    // measured 2026-12-13: 3.04, 3.52, 3.45, 4.02 — falling at every level, and 4 in the
    // limit (the coarse levels, 80 and 320 triangles, are not yet asymptotic)
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 2.5, "{errors:?}");
    }
    let last = errors[3] / errors[4];
    assert!((last - 4.0).abs() < 0.5, "last ratio {last} in {errors:?}");
}
