//! The ray caster against brute force, for cracks, for thread-count independence, and for
//! independence of the evaluation space.

use glam::{DMat4, DVec3, Vec3};
use rand::{Rng, SeedableRng, rngs::StdRng};
use refshade::raycast::triangle::ShearedRay;
use refshade::raycast::{Counts, Reference, Space};
use refshade::scene::Scene;

use crate::common::{render, render_on, scene, scene_in};

/// Random overlapping triangles: the BVH's closest hit must be exactly the brute-force
/// closest hit over all triangles with the same f32 watertight test (ties at equal t to
/// the smaller id, as the BVH resolves them), pixel for pixel.
#[test]
fn triangle_ids_agree_with_brute_force_closest_hit() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = StdRng::seed_from_u64(7);
    for case in 0..6 {
        let mut obj = String::new();
        let n = rng.random_range(5..60);
        for _ in 0..n {
            let c = DVec3::new(
                rng.random_range(-1.5..1.5),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            for _ in 0..3 {
                let p = c + DVec3::new(
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                );
                obj += &format!("v {} {} {}\n", p.x, p.y, p.z);
            }
        }
        for t in 0..n {
            obj += &format!("f {} {} {}\n", 3 * t + 1, 3 * t + 2, 3 * t + 3);
        }
        std::fs::write(dir.path().join("tris.obj"), &obj).unwrap();
        let s = scene_in(
            r#"
            [render]
            width = 72
            height = 54
            [camera]
            eye = [0.3, 0.5, 4.0]
            [[light]]
            kind = "directional"
            direction = [0.0, 0.0, -1.0]
            intensity = [1.0, 1.0, 1.0]
            [[object]]
            mesh = "tris.obj"
            normals = "faceted"
            "#,
            dir.path(),
        );
        let view = s.camera.view_from_world();
        let m = s.objects[0].mesh_in(&view);
        let tris: Vec<[Vec3; 3]> = m
            .triangles
            .iter()
            .map(|t| t.map(|i| m.positions[i as usize].as_vec3()))
            .collect();
        let r = Reference::new(&s, Space::View);
        let ids = render(&s).aovs.unwrap().triangle_id;
        let mut hits = 0;
        for y in 0..54 {
            for x in 0..72 {
                let d = r.ray_dir(x as f64 + 0.5, y as f64 + 0.5).as_vec3();
                let ray = ShearedRay::new(Vec3::ZERO, d);
                let mut best: Option<(f32, u32)> = None;
                for (i, t) in tris.iter().enumerate() {
                    if let Some(h) = ray.intersect(t[0], t[1], t[2], f32::INFINITY) {
                        if best.is_none_or(|(bt, _)| h.t < bt) {
                            best = Some((h.t, i as u32));
                        }
                    }
                }
                let want = best.map(|b| b.1).unwrap_or(u32::MAX);
                assert_eq!(ids[y * 72 + x], want, "case {case}, pixel ({x}, {y})");
                hits += (want != u32::MAX) as u32;
            }
        }
        assert!(hits > 100, "case {case}: only {hits} hits");
    }
}

fn random_view(rng: &mut StdRng, offset: f64) -> (DVec3, DVec3, DVec3) {
    let dir = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize();
    let eye = dir * rng.random_range(2.5..5.0) + DVec3::splat(offset);
    let target = DVec3::new(
        rng.random_range(-0.2..0.2),
        rng.random_range(-0.2..0.2),
        rng.random_range(-0.2..0.2),
    ) + DVec3::splat(offset);
    let mut up = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    if up.normalize().cross(dir).length() < 0.1 {
        up = dir.any_orthogonal_vector();
    }
    (eye, target, up)
}

/// f64 check of one ray against the renderer's own f32 geometry: does the line come within
/// a relative 1e-6 of any triangle (barycentrics ≥ −1e-6)? Used to tell a leak (a real
/// surface was missed) from a true gap in the silhouette (the torus's hole seen edge-on).
fn near_hit(origin: DVec3, d: DVec3, tris: &[[Vec3; 3]]) -> bool {
    tris.iter().any(|t| {
        let [a, b, c] = t.map(|p| p.as_dvec3());
        refshade::raycast::triangle::barycentric_f64(origin, d, a, b, c)
            .is_some_and(|(w, tt)| tt > 0.0 && w.iter().all(|x| *x >= -1e-6))
    })
}

/// Closed meshes from 50 random viewpoints, near the origin and translated by 10⁵, in view
/// and in world space: no background pixel whose four neighbours all hit the mesh, unless
/// an f64 test on the renderer's own f32 triangles confirms the ray really passes between
/// them (possible only through the torus's hole).
#[test]
fn closed_meshes_are_watertight_from_random_viewpoints() {
    let mut rng = StdRng::seed_from_u64(42);
    let mut checked = 0;
    for shape in [
        "shape = \"icosphere\"\nsubdivisions = 3",
        "shape = \"torus\"\nsegments = 48\nrings = 24",
    ] {
        for offset in [0.0, 1e5] {
            for _ in 0..50 {
                let (eye, target, up) = random_view(&mut rng, offset);
                let s = scene(&format!(
                    r#"
                    [render]
                    width = 64
                    height = 64
                    model = "emissive"
                    [camera]
                    eye = [{}, {}, {}]
                    target = [{}, {}, {}]
                    up = [{}, {}, {}]
                    fov_y_deg = 45.0
                    [[object]]
                    {shape}
                    transform = {{ translate = [{offset}, {offset}, {offset}] }}
                    "#,
                    eye.x, eye.y, eye.z, target.x, target.y, target.z, up.x, up.y, up.z
                ));
                for space in [Space::View, Space::World] {
                    let out = refshade::raycast::render(
                        &s,
                        &refshade::raycast::RayCastOptions {
                            aovs: true,
                            space,
                            progress: false,
                            precision: refshade::raycast::Precision::F64,
                        },
                    );
                    let ids = out.aovs.unwrap().triangle_id;
                    let frame = match space {
                        Space::View => s.camera.view_from_world(),
                        Space::World => DMat4::IDENTITY,
                    };
                    let m = s.objects[0].mesh_in(&frame);
                    let tris: Vec<[Vec3; 3]> = m
                        .triangles
                        .iter()
                        .map(|t| t.map(|i| m.positions[i as usize].as_vec3()))
                        .collect();
                    let r = Reference::new(&s, space);
                    let origin = frame.transform_point3(s.camera.eye).as_vec3().as_dvec3();
                    let hit = |x: i32, y: i32| ids[(y * 64 + x) as usize] != u32::MAX;
                    for y in 1..63 {
                        for x in 1..63 {
                            if !hit(x, y)
                                && hit(x - 1, y)
                                && hit(x + 1, y)
                                && hit(x, y - 1)
                                && hit(x, y + 1)
                            {
                                let d = r
                                    .ray_dir(x as f64 + 0.5, y as f64 + 0.5)
                                    .as_vec3()
                                    .as_dvec3();
                                assert!(
                                    !near_hit(origin, d, &tris),
                                    "leak: {shape:?} offset {offset} {space:?} pixel ({x}, {y}), eye {eye}"
                                );
                            }
                        }
                    }
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 400);
}

fn busy_scene() -> Scene {
    scene(
        r#"
        [render]
        width = 61
        height = 47
        spp = 2
        shadows = true
        [camera]
        eye = [1.0, 2.0, 5.0]
        target = [0.0, 0.3, 0.0]
        [ambient]
        intensity = [0.1, 0.1, 0.1]
        [[light]]
        kind = "point"
        position = [2.0, 4.0, 3.0]
        intensity = [1.0, 1.0, 1.0]
        attenuation = [1.0, 0.1, 0.01]
        [[light]]
        kind = "spot"
        position = [-1.0, 3.0, 1.0]
        direction = [0.3, -1.0, -0.2]
        cutoff_deg = 35.0
        exponent = 2.0
        intensity = [0.5, 0.4, 0.3]
        [[light]]
        kind = "area"
        position = [0.0, 4.0, 0.0]
        u = [1.0, 0.0, 0.0]
        v = [0.0, 0.0, 1.0]
        samples = [2, 3]
        intensity = [0.4, 0.4, 0.5]
        [[object]]
        shape = "torus"
        transform = { rotate_deg = [70.0, 10.0, 0.0], translate = [0.0, 0.6, 0.0] }
        [object.material]
        ks = [0.5, 0.5, 0.5]
        n = 30.0
        [[object]]
        shape = "plane"
        size = 6.0
        "#,
    )
}

/// The image and every AOV are bit-identical with 1, 2 and 8 threads.
#[test]
fn images_are_bit_identical_for_any_thread_count() {
    let s = busy_scene();
    let base = render_on(&s, 1);
    let a0 = base.aovs.as_ref().unwrap();
    for threads in [2, 8] {
        let o = render_on(&s, threads);
        let a = o.aovs.as_ref().unwrap();
        assert_eq!(o.image, base.image, "{threads} threads");
        assert_eq!(o.image.checksum(), base.image.checksum());
        for (x, y) in [
            (&a.emissive, &a0.emissive),
            (&a.ambient, &a0.ambient),
            (&a.diffuse, &a0.diffuse),
            (&a.specular, &a0.specular),
            (&a.background, &a0.background),
            (&a.normal, &a0.normal),
        ] {
            assert_eq!(x, y);
        }
        assert_eq!(a.triangle_id, a0.triangle_id);
        assert_eq!(a.object_id, a0.object_id);
        assert_eq!(
            a.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            a0.depth.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(o.counts, base.counts);
    }
}

/// Releasing the meshes once the reference holds them in the BVH's order changes no bit of
/// the image or the AOVs, and leaves the scene without triangles but with everything else.
#[test]
fn releasing_the_meshes_changes_nothing_in_the_frame() {
    let opt = refshade::raycast::RayCastOptions {
        aovs: true,
        ..Default::default()
    };
    let kept = busy_scene();
    let want = refshade::raycast::render(&kept, &opt);
    let mut s = busy_scene();
    let got = refshade::raycast::render_truth_releasing_meshes(
        &mut s,
        &opt,
        refshade::raycast::Truth::Mesh,
    )
    .expect("a mesh");
    assert_eq!(got.image, want.image);
    assert_eq!(got.counts, want.counts);
    let (a, b) = (got.aovs.unwrap(), want.aovs.unwrap());
    assert_eq!(a.diffuse, b.diffuse);
    assert_eq!(a.specular, b.specular);
    assert_eq!(a.triangle_id, b.triangle_id);
    assert_eq!(a.normal, b.normal);
    assert!(kept.objects.iter().all(|o| o.mesh.triangle_count() > 0));
    for (o, k) in s.objects.iter().zip(&kept.objects) {
        assert_eq!(o.mesh.triangle_count(), 0, "{}", o.name);
        assert!(o.mesh.positions.is_empty() && o.mesh.normals.is_empty());
        assert_eq!((&o.name, &o.materials), (&k.name, &k.materials));
    }
    assert_eq!(s.lights.len(), kept.lights.len());
}

/// Evaluating in world space instead of view space changes nothing beyond f64 rounding:
/// the view transform is rigid. Compared where both found the same triangle (they may
/// differ only where a ray passes within f32 rounding of an edge).
#[test]
fn view_and_world_space_evaluation_agree() {
    let mut s = busy_scene();
    s.render.shadows = false;
    let (rv, rw) = (
        Reference::new(&s, Space::View),
        Reference::new(&s, Space::World),
    );
    let (mut same, mut differ) = (0, 0);
    let mut worst = 0.0f64;
    for y in 0..47 {
        for x in 0..61 {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            match (
                rv.sample(px, py, &mut Counts::default()),
                rw.sample(px, py, &mut Counts::default()),
            ) {
                (Some(a), Some(b)) if a.triangle == b.triangle => {
                    let (ta, tb) = (
                        a.terms.total().to_f64_array(),
                        b.terms.total().to_f64_array(),
                    );
                    for k in 0..3 {
                        worst = worst.max((ta[k] - tb[k]).abs());
                        assert!(
                            (ta[k] - tb[k]).abs() <= 1e-9,
                            "pixel ({x}, {y}): {ta:?} vs {tb:?}"
                        );
                    }
                    assert!((a.t - b.t).abs() <= 1e-9 * a.t);
                    same += 1;
                }
                (None, None) => {}
                _ => differ += 1,
            }
        }
    }
    assert!(same > 1500 && differ <= 3, "{same} same, {differ} differ");
    assert!(worst < 1e-9, "worst {worst:e}");
}
