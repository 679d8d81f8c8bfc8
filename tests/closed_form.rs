//! Scenes whose every pixel is known in closed form.

use glam::DVec3;
use refshade::raycast::{Counts, Reference, Space};

use crate::assert_rgb_near;
use crate::common::{px, render, scene};

/// An icosphere of radius 1 at the origin, camera on +z, a directional light along the view
/// axis, `viewer = "infinite"`: `L = V = H = (0, 0, 1)` in view space, so with the true
/// sphere's normal `N` where the pixel's ray meets the true sphere (closed-form ray–sphere
/// intersection) and `c = max(0, N·L)`:
/// `I = I_a·ka + I_p·(kd·c + ks·spec)`, `spec = c^n` (Blinn) or `max(0, 2c² − 1)^n` (Phong).
///
/// Tolerance, derived from the tessellation: the icosphere's vertex normals are its vertex
/// positions, so the interpolated normal at the mesh hit P_m is P_m/|P_m|, and the true
/// normal is P_t/|P_t| at the sphere hit P_t on the same ray. The mesh is inscribed, so the
/// segment P_t P_m lies in the shell between a facet and the sphere, which is thinner than
/// the cap over a facet's circumcircle; a chord in that shell subtends at most twice the
/// facet's circumradius angle, which for these acute triangles is ≤ θ_e/√3, θ_e the largest
/// angle between the two normals of an edge. So |ΔN| ≤ 2θ_e/√3 < 1.2·θ_e, |Δc| ≤ |ΔN| and
/// |ΔI| ≤ I_p·(kd + ks·L_spec)·1.2·θ_e, with L_spec the Lipschitz constant of spec in c:
/// n (Blinn), 4n (Phong). The error is largest at the silhouette, where the ray is
/// tangent to the sphere.
#[test]
fn sphere_under_a_light_along_the_view_axis_matches_the_true_normal() {
    for (model, lip) in [("lambert", 0.0), ("blinn-phong", 1.0), ("phong", 4.0)] {
        let mut worst_by_level = Vec::new();
        for subdivisions in [2, 3, 4] {
            let s = scene(&format!(
                r#"
                [render]
                width = 96
                height = 96
                model = "{model}"
                viewer = "infinite"
                [camera]
                eye = [0.0, 0.0, 4.0]
                fov_y_deg = 35.0
                [ambient]
                intensity = [0.1, 0.2, 0.3]
                [[light]]
                kind = "directional"
                direction = [0.0, 0.0, -1.0]
                intensity = [0.9, 0.8, 0.7]
                [[object]]
                shape = "icosphere"
                subdivisions = {subdivisions}
                [object.material]
                ka = [0.5, 0.5, 0.5]
                kd = [0.6, 0.5, 0.4]
                ks = [0.3, 0.3, 0.3]
                n = 8.0
                "#
            ));
            let mesh = &s.objects[0].mesh;
            let theta_e = mesh
                .triangles
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
                .map(|(a, b)| mesh.normals[a as usize].angle_between(mesh.normals[b as usize]))
                .fold(0.0, f64::max);
            let (ia, ip) = ([0.1, 0.2, 0.3], [0.9, 0.8, 0.7]);
            let (ka, kd, ks, n) = ([0.5; 3], [0.6, 0.5, 0.4], 0.3, 8.0);
            let tol = (0..3)
                .map(|k| ip[k] * (kd[k] + ks * lip * n) * 1.2 * theta_e)
                .fold(0.0, f64::max)
                + 1e-12;
            let r = Reference::new(&s, Space::View);
            let centre = s.camera.view_from_world().transform_point3(DVec3::ZERO);
            let mut worst = 0.0f64;
            let mut hits = 0;
            let mut counts = Counts::default();
            for y in 0..96 {
                for x in 0..96 {
                    let Some(hit) = r.sample(x as f64 + 0.5, y as f64 + 0.5, &mut counts) else {
                        continue;
                    };
                    hits += 1;
                    // the true sphere along the same ray (origin at the eye, unit d)
                    let d = r.ray_dir(x as f64 + 0.5, y as f64 + 0.5);
                    let b = d.dot(centre);
                    let disc = b * b - centre.length_squared() + 1.0;
                    assert!(
                        disc >= 0.0,
                        "the mesh is inscribed: a mesh hit is a sphere hit"
                    );
                    let p_true = d * (b - disc.sqrt());
                    let c = (p_true - centre).normalize().z.max(0.0);
                    let spec = match model {
                        "lambert" => 0.0,
                        "blinn-phong" => c.powf(n),
                        _ => (2.0 * c * c - 1.0).max(0.0).powf(n),
                    };
                    let want: [f64; 3] =
                        std::array::from_fn(|k| ia[k] * ka[k] + ip[k] * (kd[k] * c + ks * spec));
                    let got = hit.terms.total().to_f64_array();
                    assert_rgb_near!(
                        got,
                        want,
                        tol,
                        "{model}, subdivisions {subdivisions}, pixel ({x}, {y})"
                    );
                    worst = (0..3)
                        .map(|k| (got[k] - want[k]).abs())
                        .fold(worst, f64::max);
                }
            }
            assert!(
                hits > 3000,
                "the sphere must fill much of the frame ({hits} hits)"
            );
            worst_by_level.push(worst);
        }
        eprintln!("{model}: worst error by subdivision level 2, 3, 4: {worst_by_level:?}");
        // finer tessellation, smaller error
        assert!(
            worst_by_level.windows(2).all(|w| w[1] < w[0]),
            "{model}: {worst_by_level:?}"
        );
    }
}

/// A 100×100 plane seen obliquely under one directional light, Lambert: every hit pixel
/// is `I_a·ka + I_p·kd·(N·L)` and they are all the same value, bit for bit.
#[test]
fn a_large_quad_under_a_directional_light_gives_exactly_one_value() {
    let s = scene(
        r#"
        [render]
        width = 80
        height = 60
        model = "lambert"
        [camera]
        eye = [0.0, 3.0, 6.0]
        target = [0.0, 0.0, 0.0]
        [ambient]
        intensity = [0.1, 0.1, 0.1]
        [[light]]
        kind = "directional"
        direction = [1.0, -2.0, -0.5]
        intensity = [0.8, 0.7, 0.6]
        [[object]]
        shape = "plane"
        size = 100.0
        [object.material]
        ka = [0.3, 0.3, 0.3]
        kd = [0.9, 0.6, 0.3]
        "#,
    );
    let out = render(&s);
    let ids = &out.aovs.as_ref().unwrap().triangle_id;
    let hit: Vec<[f32; 3]> = out
        .image
        .pixels
        .iter()
        .zip(ids)
        .filter(|(_, id)| **id != u32::MAX)
        .map(|(p, _)| *p)
        .collect();
    assert!(hit.len() > 2000);
    assert!(
        hit.iter().all(|p| *p == hit[0]),
        "more than one value on a flat, directionally lit quad"
    );
    let cos = DVec3::new(-1.0, 2.0, 0.5).normalize().y; // N = +y, L = −direction
    let want: [f64; 3] =
        std::array::from_fn(|k| 0.1 * 0.3 + [0.8, 0.7, 0.6][k] * [0.9, 0.6, 0.3][k] * cos);
    // f32 output: half an ulp of values below 1 is ≤ 6e-8
    assert_rgb_near!(hit[0].map(|v| v as f64), want, 1e-7, "plane value");
}

/// The centre pixel of a Phong sphere whose pole faces the eye, with a directional light
/// along the view axis: N = L = V = R there, so I = ke + I_a·ka + I_p·(kd + ks).
#[test]
fn phong_sphere_centre_pixel_with_n_l_v_aligned() {
    for model in ["phong", "blinn-phong"] {
        let s = scene(&format!(
            r#"
            [render]
            width = 65
            height = 65
            model = "{model}"
            [camera]
            eye = [0.0, 0.0, 4.0]
            [ambient]
            intensity = [0.2, 0.3, 0.4]
            [[light]]
            kind = "directional"
            direction = [0.0, 0.0, -1.0]
            intensity = [0.7, 0.8, 0.9]
            [[object]]
            shape = "uv-sphere"
            segments = 24
            rings = 12
            transform = {{ rotate_deg = [90.0, 0.0, 0.0] }}
            [object.material]
            ke = [0.01, 0.02, 0.03]
            ka = [0.3, 0.2, 0.1]
            kd = [0.5, 0.4, 0.3]
            ks = [0.25, 0.25, 0.25]
            n = 50.0
            "#
        ));
        let want: [f64; 3] = std::array::from_fn(|k| {
            [0.01, 0.02, 0.03][k]
                + [0.2, 0.3, 0.4][k] * [0.3, 0.2, 0.1][k]
                + [0.7, 0.8, 0.9][k] * ([0.5, 0.4, 0.3][k] + 0.25)
        });
        let r = Reference::new(&s, Space::View);
        let hit = r
            .sample(32.5, 32.5, &mut Counts::default())
            .expect("centre ray hits the pole");
        // the pole normal is (0, cos 90°, 1)·…: off the axis by 6e-17 only
        assert_rgb_near!(
            hit.terms.total().to_f64_array(),
            want,
            1e-12,
            "{model} centre (f64)"
        );
        assert_rgb_near!(
            px(&render(&s).image, 32, 32),
            want,
            1e-7,
            "{model} centre (f32 image)"
        );
    }
}

/// A point light at the eye above a plane facing it: at the centre pixel N·L = 1 and
/// f_att = 1/(c1 + c2·d + c3·d²) with d the eye's distance.
#[test]
fn point_light_attenuation_at_the_centre_pixel() {
    let s = scene(
        r#"
        [render]
        width = 33
        height = 33
        model = "lambert"
        [camera]
        eye = [0.0, 0.0, 3.0]
        [[light]]
        kind = "point"
        position = [0.0, 0.0, 3.0]
        intensity = [1.0, 1.0, 1.0]
        attenuation = [0.5, 0.25, 0.125]
        [[object]]
        shape = "plane"
        transform = { rotate_deg = [90.0, 0.0, 0.0] }
        [object.material]
        ka = [0.0, 0.0, 0.0]
        kd = [0.8, 0.8, 0.8]
        "#,
    );
    let f_att = 1.0 / (0.5 + 0.25 * 3.0 + 0.125 * 9.0);
    let hit = Reference::new(&s, Space::View)
        .sample(16.5, 16.5, &mut Counts::default())
        .unwrap();
    assert_rgb_near!(
        hit.terms.total().to_f64_array(),
        [0.8 * f_att; 3],
        1e-12,
        "attenuated centre"
    );
}

/// A spot light straight above a floor, hard-edged: a floor point is lit iff its angle to
/// the axis is within the cutoff, i.e. iff its distance r from the axis' foot satisfies
/// r < h·tan(cutoff). Pixels within 1e-6 (relative) of the boundary are skipped.
#[test]
fn spot_cone_has_a_hard_edge_at_the_cutoff() {
    let s = scene(
        r#"
        [render]
        width = 64
        height = 64
        model = "lambert"
        [camera]
        eye = [0.0, 6.0, 0.001]
        target = [0.0, 0.0, 0.0]
        fov_y_deg = 60.0
        [[light]]
        kind = "spot"
        position = [0.0, 2.0, 0.0]
        direction = [0.0, -1.0, 0.0]
        cutoff_deg = 30.0
        intensity = [1.0, 1.0, 1.0]
        [[object]]
        shape = "plane"
        size = 10.0
        [object.material]
        ka = [0.0, 0.0, 0.0]
        "#,
    );
    let r = Reference::new(&s, Space::View);
    let view = s.camera.view_from_world();
    let world_from_view = view.inverse();
    let radius = 2.0 * 30f64.to_radians().tan();
    let (mut lit, mut dark) = (0, 0);
    for y in 0..64 {
        for x in 0..64 {
            let Some(h) = r.sample(x as f64 + 0.5, y as f64 + 0.5, &mut Counts::default()) else {
                continue;
            };
            let pw = world_from_view.transform_point3(h.p);
            let rr = (pw.x * pw.x + pw.z * pw.z).sqrt();
            if (rr - radius).abs() < 1e-6 * radius {
                continue;
            }
            let on = h.terms.diffuse.r > 0.0;
            assert_eq!(
                on,
                rr < radius,
                "pixel ({x}, {y}) at r = {rr}, cone radius {radius}"
            );
            if on { lit += 1 } else { dark += 1 }
        }
    }
    assert!(lit > 200 && dark > 200, "{lit} lit, {dark} dark");
}

/// An area light of 1 × 1 samples is a point light at its centre (the sample carries the
/// whole intensity), and an n × n grid is the mean of n² point lights of I/n² each.
#[test]
fn area_light_is_its_grid_of_point_samples() {
    let base = |light: &str| {
        scene(&format!(
            r#"
            [render]
            width = 40
            height = 30
            [camera]
            eye = [0.0, 2.0, 5.0]
            [[object]]
            shape = "icosphere"
            [object.material]
            ks = [0.5, 0.5, 0.5]
            n = 20.0
            {light}
            "#
        ))
    };
    let area1 = render(&base(
        r#"[[light]]
        kind = "area"
        position = [1.0, 3.0, 2.0]
        u = [1.0, 0.0, 0.0]
        v = [0.0, 0.0, 1.0]
        samples = [1, 1]
        intensity = [1.0, 0.5, 0.25]
        attenuation = [1.0, 0.0, 0.1]"#,
    ));
    let point = render(&base(
        r#"[[light]]
        kind = "point"
        position = [1.0, 3.0, 2.0]
        intensity = [1.0, 0.5, 0.25]
        attenuation = [1.0, 0.0, 0.1]"#,
    ));
    assert_eq!(area1.image, point.image);
    let area2 = render(&base(
        r#"[[light]]
        kind = "area"
        position = [1.0, 3.0, 2.0]
        u = [1.0, 0.0, 0.0]
        v = [0.0, 0.0, 1.0]
        samples = [2, 1]
        intensity = [1.0, 0.5, 0.25]"#,
    ));
    let mut two = String::new();
    for x in [0.75, 1.25] {
        two += &format!(
            "[[light]]\nkind = \"point\"\nposition = [{x}, 3.0, 2.0]\nintensity = [0.5, 0.25, 0.125]\n"
        );
    }
    let points2 = render(&base(&two));
    for (a, b) in area2.image.pixels.iter().zip(&points2.image.pixels) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() <= 1e-7, "{a:?} vs {b:?}");
        }
    }
}
