//! Normals under non-uniform scale go through (M⁻¹)ᵀ (computed as the cofactor matrix).

use glam::{DMat3, DMat4, DVec3};
use refshade::geometry::model_matrix;
use refshade::raycast::{Counts, Reference, Space};

use crate::common::scene;

fn ellipsoid(scale: [f64; 3], eye: [f64; 3]) -> refshade::scene::Scene {
    scene(&format!(
        r#"
        [render]
        width = 48
        height = 48
        [camera]
        eye = [{}, {}, {}]
        [[light]]
        kind = "directional"
        direction = [-1.0, -1.0, -1.0]
        intensity = [1.0, 1.0, 1.0]
        [[object]]
        shape = "icosphere"
        subdivisions = 3
        normals = "file"
        transform = {{ scale = [{}, {}, {}], rotate_deg = [20.0, 30.0, 40.0], translate = [0.1, -0.2, 0.3] }}
        "#,
        eye[0], eye[1], eye[2], scale[0], scale[1], scale[2]
    ))
}

/// The analytic normal of the ellipsoid {x : |S⁻¹Rᵀ(x − t)| = 1}, in world space, at the
/// point whose object-space (unit-sphere) coordinates are `p_obj`: the gradient
/// ∇|S⁻¹Rᵀ(x − t)|² ∝ R·S⁻²·Rᵀ·(x − t) = R·S⁻¹·p_obj, normalized — from the implicit
/// surface, not from any normal transform. (Evaluated from `p_obj`, not from `x`: going
/// through `x` would amplify the rounding of `x` by the 10⁸ of S⁻².)
fn analytic(scale: DVec3, p_obj: DVec3) -> DVec3 {
    let r = DMat3::from_mat4(model_matrix(
        DVec3::ONE,
        DVec3::new(20.0, 30.0, 40.0),
        DVec3::ZERO,
    ));
    (r * (p_obj / scale)).normalize()
}

#[test]
fn vertex_normals_of_scaled_spheres_are_the_analytic_ellipsoid_normals() {
    for scale in [[1.0, 1.0, 1e-4], [1e4, 1.0, 1.0]] {
        let s = ellipsoid(scale, [0.0, 0.0, 4.0]);
        let o = &s.objects[0];
        let view = s.camera.view_from_world();
        let world = o.mesh_in(&DMat4::IDENTITY);
        let in_view = o.mesh_in(&view);
        let sc = DVec3::from_array(scale);
        let mut naive_worst = 0.0f64;
        for (i, n) in world.normals.iter().enumerate() {
            let want = analytic(sc, o.mesh.positions[i]);
            // |Δn| ≤ 1e-14: a few f64 roundings of a product of three matrices
            assert!(
                (*n - want).length() < 1e-14,
                "{scale:?} vertex {i}: {n} vs {want}"
            );
            let want_view = view.transform_vector3(want);
            assert!(
                (in_view.normals[i] - want_view).length() < 1e-14,
                "view space"
            );
            // the naive transform of the object normal by M itself
            let m = o.world_from_object;
            let naive = m.transform_vector3(o.mesh.normals[i]).normalize();
            naive_worst = naive_worst.max(naive.angle_between(want));
        }
        assert!(
            naive_worst > 1.0,
            "{scale:?}: transforming normals by M would be off by {naive_worst} rad at worst"
        );
    }
}

/// Per pixel: the interpolated, renormalized normal and the analytic normal at the hit both
/// lie in the spherical triangle of the hit triangle's three vertex normals (the map
/// n ↦ normalize(A·n) sends great circles to great circles), so they differ by at most that
/// triangle's largest chord.
#[test]
fn shaded_normals_of_scaled_spheres_stay_within_their_triangle_of_analytic_normals() {
    for (scale, eye) in [
        ([1.0, 1.0, 1e-4], [1.5, 1.0, 3.0]),
        ([1e4, 1.0, 1.0], [0.0, 0.3, 4.0]),
    ] {
        let s = ellipsoid(scale, eye);
        let o = &s.objects[0];
        let view = s.camera.view_from_world();
        let world_from_view = view.inverse();
        let m = o.mesh_in(&view);
        let r = Reference::new(&s, Space::View);
        let mut hits = 0;
        for y in 0..48 {
            for x in 0..48 {
                let Some(h) = r.sample(x as f64 + 0.5, y as f64 + 0.5, &mut Counts::default())
                else {
                    continue;
                };
                hits += 1;
                let t = m.triangles[h.triangle as usize].map(|i| m.normals[i as usize]);
                let chord = (t[0] - t[1])
                    .length()
                    .max((t[1] - t[2]).length())
                    .max((t[2] - t[0]).length());
                // the analytic normal at the radial projection of the hit onto the ellipsoid
                let p_obj = o
                    .world_from_object
                    .inverse()
                    .transform_point3(world_from_view.transform_point3(h.p));
                let want =
                    view.transform_vector3(analytic(DVec3::from_array(scale), p_obj.normalize()));
                // a front-facing hit: the shading normal is N itself (one-sided)
                assert!(
                    (h.n - want).length() <= chord + 1e-9,
                    "{scale:?} ({x}, {y}): {} vs {want}, chord {chord}",
                    h.n
                );
            }
        }
        assert!(hits > 100, "{scale:?}: {hits} hits");
    }
}
