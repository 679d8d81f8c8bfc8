//! The rasterizer: coverage, agreement with the reference, interpolation, clipping,
//! determinism.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng, rngs::StdRng};
use refshade::image::Image;
use refshade::raster::{self, RasterOptions, RasterOutput};
use refshade::scene::{Interpolation, Scene, ShadingMode};

use crate::common::{render, scene, scene_in};

fn raster_with(s: &Scene, shading: ShadingMode, interpolation: Interpolation) -> RasterOutput {
    raster::render(
        s,
        &RasterOptions {
            shading,
            interpolation,
            aovs: true,
            progress: false,
        },
    )
}

fn phong(s: &Scene) -> RasterOutput {
    raster_with(s, ShadingMode::Phong, Interpolation::Perspective)
}

const F32_EPS: f64 = f32::EPSILON as f64;

fn closed_mesh_scene(shape: &str, eye: [f64; 3]) -> Scene {
    scene(&format!(
        r#"
[render]
width = 96
height = 72
[camera]
eye = [{}, {}, {}]
fov_y_deg = 50.0
[[light]]
kind = "directional"
direction = [0.0, 0.0, -1.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
{shape}
"#,
        eye[0], eye[1], eye[2]
    ))
}

/// Closed meshes from random viewpoints: every pixel centre is covered an even number of
/// times (front and back layers), so no pixel is missed (a crack would make one count odd)
/// or hit twice by one layer; and the covered pixels are those the rasterizer shades.
#[test]
fn closed_meshes_cover_every_pixel_an_even_number_of_times() {
    let mut rng = StdRng::seed_from_u64(3);
    let shapes = [
        "shape = \"icosphere\"\nsubdivisions = 2",
        "shape = \"torus\"\nmajor_radius = 1.0\nminor_radius = 0.35\nsegments = 24\nrings = 12",
        "shape = \"cube\"",
    ];
    for shape in shapes {
        for _ in 0..20 {
            let dir = loop {
                let v = [0, 1, 2].map(|_| rng.random::<f64>() * 2.0 - 1.0);
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if l > 0.2 && l <= 1.0 {
                    break v.map(|x| x / l);
                }
            };
            let dist = 2.5 + rng.random::<f64>() * 2.0;
            let s = closed_mesh_scene(shape, dir.map(|x| x * dist));
            let count = raster::coverage(&s);
            let odd = count.iter().filter(|&&c| c % 2 == 1).count();
            assert_eq!(
                odd, 0,
                "{shape} from {dir:?}: {odd} pixels with an odd count"
            );
            let out = phong(&s);
            let ids = out.aovs.unwrap().triangle_id;
            for (i, &c) in count.iter().enumerate() {
                assert_eq!(c > 0, ids[i] != u32::MAX, "{shape}: pixel {i}");
            }
            assert!(count.iter().any(|&c| c > 0));
        }
    }
}

/// A fan of 400 thin triangles (1/400 of a turn each, a fraction of a pixel wide near the
/// centre) covering the whole view: every pixel exactly once; the same faces in shuffled
/// order give the identical image.
#[test]
fn a_fan_of_thin_triangles_covers_the_screen_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let n = 400;
    let mut faces: Vec<[usize; 3]> = (0..n).map(|k| [1, k + 2, (k + 1) % n + 2]).collect();
    let write = |name: &str, faces: &[[usize; 3]]| {
        let mut obj = String::from("v 0.013 -0.021 0\n");
        for k in 0..n {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            obj += &format!("v {} {} 0\n", 10.0 * a.cos(), 10.0 * a.sin());
        }
        for f in faces {
            obj += &format!("f {} {} {}\n", f[0], f[1], f[2]);
        }
        std::fs::write(dir.path().join(name), obj).unwrap();
    };
    write("fan.obj", &faces);
    let mut rng = StdRng::seed_from_u64(5);
    for i in (1..faces.len()).rev() {
        faces.swap(i, rng.random_range(0..=i));
    }
    write("shuffled.obj", &faces);
    let text = |mesh: &str| {
        format!(
            r#"
[render]
width = 160
height = 120
[camera]
eye = [0.0, 0.0, 3.0]
fov_y_deg = 40.0
[[light]]
kind = "point"
position = [0.5, 0.3, 2.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
mesh = "{mesh}"
normals = "smooth"
[object.material]
ks = [0.5, 0.5, 0.5]
n = 20.0
"#
        )
    };
    let a = scene_in(&text("fan.obj"), dir.path());
    let count = raster::coverage(&a);
    assert!(count.iter().all(|&c| c == 1), "counts {:?}", {
        let mut h = std::collections::BTreeMap::new();
        for &c in &count {
            *h.entry(c).or_insert(0) += 1;
        }
        h
    });
    let b = scene_in(&text("shuffled.obj"), dir.path());
    for mode in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
        let (ia, ib) = (
            raster_with(&a, mode, Interpolation::Perspective).image,
            raster_with(&b, mode, Interpolation::Perspective).image,
        );
        assert!(ia == ib, "{mode:?}: the image depends on the face order");
    }
}

/// A grid whose vertices all project exactly onto pixel centres (a 16×16 grid of 4-pixel
/// cells seen head-on, 65×65 pixels), so that every edge — horizontal, vertical and
/// diagonal — runs through pixel centres: the fill rule alone decides them. Inside, every
/// pixel is covered exactly once; of the grid's border, the top and left edges are drawn
/// and the bottom and right ones are not (the top-left rule).
#[test]
fn edges_through_pixel_centres_follow_the_top_left_rule() {
    let s = scene(&format!(
        r#"
[render]
width = 65
height = 65
[camera]
eye = [0.0, 1.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y_deg = 90.0
[[light]]
kind = "directional"
direction = [0.0, -1.0, 0.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = {}
subdivisions = 4
"#,
        128.0 / 65.0
    ));
    let count = raster::coverage(&s);
    for y in 0..65 {
        for x in 0..65 {
            let want = if x < 64 && y < 64 { 1 } else { 0 };
            assert_eq!(count[y * 65 + x], want, "pixel ({x}, {y})");
        }
    }
}

fn scene_files() -> Vec<PathBuf> {
    crate::common::scene_files(false)
}

fn small(path: &Path) -> Scene {
    let mut s = Scene::load(path).unwrap();
    s.render.width = 200;
    s.render.height = 150;
    s.render.spp = 1;
    s
}

/// On every scene in scenes/ (at 200×150, 1 spp) the rasterizer's triangle ids equal the
/// ray caster's on at least 99.5% of hit pixels, and at every mismatch the pixel centre is
/// within 1/64 pixel of both triangles in screen space: on the edge between them, where
/// either answer is right (the rasterizer's vertices are snapped to 1/256 pixel, which moves
/// an edge by at most 1/256 pixel).
#[test]
fn triangle_ids_match_the_reference_on_the_scenes() {
    let (mut hit, mut agree) = (0usize, 0usize);
    for path in scene_files() {
        let s = small(&path);
        let ref_ids = render(&s).aovs.unwrap().triangle_id;
        let ras_ids = phong(&s).aovs.unwrap().triangle_id;
        let w = s.render.width as usize;
        let (mut h, mut a) = (0, 0);
        for i in 0..ref_ids.len() {
            if ref_ids[i] == u32::MAX && ras_ids[i] == u32::MAX {
                continue;
            }
            h += 1;
            if ref_ids[i] == ras_ids[i] {
                a += 1;
                continue;
            }
            let c = [(i % w) as f64 + 0.5, (i / w) as f64 + 0.5];
            let d = [ref_ids[i], ras_ids[i]].map(|id| {
                if id == u32::MAX {
                    0.0
                } else {
                    crate::common::screen_distance(&s, id, c)
                }
            });
            // (a miss on one side counts 0: the other triangle's edge is then a silhouette)
            assert!(
                d.iter().all(|&x| x <= 1.0 / 64.0),
                "{}: pixel ({}, {}) ref {} raster {}: distances {d:?} px",
                path.display(),
                i % w,
                i / w,
                ref_ids[i],
                ras_ids[i]
            );
        }
        let frac = a as f64 / h.max(1) as f64;
        assert!(frac >= 0.995, "{}: ids agree on {frac:.5}", path.display());
        hit += h;
        agree += a;
    }
    eprintln!(
        "raster vs reference ids: {agree} of {hit} hit pixels agree ({:.4}%)",
        100.0 * agree as f64 / hit as f64
    );
}

/// Phong with perspective interpolation computes the reference's quantity in f32. Where the
/// ids agree, |raster − reference| ≤ 16·ε₃₂·(1 + n)·max(1, |I|) per channel: the normal,
/// position and vectors carry some 16 f32 roundings (ε₃₂ = 2⁻²³ relative each, the f64
/// reference's own error being negligible), and the specular power multiplies a relative
/// error of its cosine by n (its condition number).
#[test]
fn phong_matches_the_f64_reference_within_f32_bounds() {
    let mut worst = 0.0f64;
    for path in scene_files() {
        let s = small(&path);
        if s.render.shadows {
            continue; // the rasterizer has no shadows
        }
        let n_max = crate::common::max_shininess(&s);
        let r = render(&s);
        let p = phong(&s);
        let (rid, pid) = (
            &r.aovs.as_ref().unwrap().triangle_id,
            &p.aovs.unwrap().triangle_id,
        );
        for i in 0..rid.len() {
            if rid[i] == u32::MAX || rid[i] != pid[i] {
                continue;
            }
            for k in 0..3 {
                let (a, b) = (r.image.pixels[i][k] as f64, p.image.pixels[i][k] as f64);
                let tol = 16.0 * F32_EPS * (1.0 + n_max) * a.abs().max(1.0);
                assert!(
                    (a - b).abs() <= tol,
                    "{}: pixel {i} channel {k}: ref {a} raster {b} (tol {tol:e})",
                    path.display()
                );
                worst = worst.max((a - b).abs() / tol);
            }
        }
    }
    eprintln!("phong vs reference: worst difference {worst:.3} of the bound");
}

/// Flat shading under the seed's validity conditions (faceted normals, a directional light,
/// viewer at infinity) is the faceted reference, to f32 precision.
#[test]
fn flat_shading_is_exact_under_the_seeds_conditions() {
    let s = scene(
        r#"
[render]
width = 160
height = 120
model = "phong"
viewer = "infinite"
[camera]
eye = [0.4, 0.9, 3.0]
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "directional"
direction = [-0.3, -0.5, -1.0]
intensity = [1.0, 0.9, 0.8]
[[object]]
shape = "icosphere"
subdivisions = 2
normals = "faceted"
[object.material]
kd = [0.6, 0.5, 0.4]
ks = [0.4, 0.4, 0.4]
n = 10.0
"#,
    );
    let r = render(&s);
    let f = raster_with(&s, ShadingMode::Flat, Interpolation::Perspective);
    let (rid, fid) = (
        &r.aovs.as_ref().unwrap().triangle_id,
        &f.aovs.unwrap().triangle_id,
    );
    let mut checked = 0;
    for i in 0..rid.len() {
        if rid[i] == u32::MAX || rid[i] != fid[i] {
            continue;
        }
        checked += 1;
        for k in 0..3 {
            let (a, b) = (r.image.pixels[i][k] as f64, f.image.pixels[i][k] as f64);
            // one f32 evaluation: 16 roundings, times (1 + n) for the power
            assert!(
                (a - b).abs() <= 16.0 * F32_EPS * 11.0,
                "pixel {i}: {a} vs {b}"
            );
        }
    }
    assert!(checked > 5000);
}

/// One triangle with per-vertex intensities 0.2, 0.6, 1.0 (file normals under a frontal
/// directional light, Lambert, kd = 1), tilted in depth by `tilt` (the far vertex at
/// z = −tilt): its scene and the vertices' screen positions and clip w.
fn tilted_triangle(dir: &Path, tilt: f64) -> (Scene, [[f64; 2]; 3], [f64; 3]) {
    let verts = [[-1.2, -0.9, 0.0], [1.3, -0.7, 0.0], [0.1, 1.1, -tilt]];
    let cos = [0.2f64, 0.6, 1.0];
    let mut obj = String::new();
    for v in &verts {
        obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for c in cos {
        let s = (1.0 - c * c).sqrt();
        obj += &format!("vn {s} 0 {c}\n");
    }
    obj += "f 1//1 2//2 3//3\n";
    std::fs::write(dir.join("tri.obj"), obj).unwrap();
    let s = scene_in(
        r#"
[render]
width = 120
height = 90
model = "lambert"
viewer = "infinite"
[camera]
eye = [0.0, 0.0, 4.0]
fov_y_deg = 45.0
[[light]]
kind = "directional"
direction = [0.0, 0.0, -1.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
mesh = "tri.obj"
normals = "file"
[object.material]
ka = [0.0, 0.0, 0.0]
kd = [1.0, 1.0, 1.0]
"#,
        dir,
    );
    let view = s.camera.view_from_world();
    let proj = s.camera.clip_from_view(120.0 / 90.0);
    let mut screen = [[0.0; 2]; 3];
    let mut w = [0.0; 3];
    for k in 0..3 {
        let c = proj * (view * glam::DVec4::new(verts[k][0], verts[k][1], verts[k][2], 1.0));
        screen[k] = [
            (c.x / c.w + 1.0) * 0.5 * 120.0,
            (1.0 - c.y / c.w) * 0.5 * 90.0,
        ];
        w[k] = c.w;
    }
    (s, screen, w)
}

fn diffuse_r(out: &RasterOutput, i: usize) -> f64 {
    out.aovs.as_ref().unwrap().diffuse.pixels[i][0] as f64
}

/// `screen` interpolation is the seed's scanline formula: along the scanline through the
/// pixel centre, `I_a` and `I_b` on the two edges it crosses (linear in y), then
/// `I_p = I_b − (I_b − I_a)(x_b − x_p)/(x_b − x_a)`.
#[test]
fn screen_interpolation_is_the_scanline_formula() {
    let dir = tempfile::tempdir().unwrap();
    let (s, v, _) = tilted_triangle(dir.path(), 1.5);
    let out = raster_with(&s, ShadingMode::Gouraud, Interpolation::Screen);
    let inten = [0.2f64, 0.6, 1.0];
    let ids = &out.aovs.as_ref().unwrap().triangle_id;
    let mut checked = 0;
    for (i, &id) in ids.iter().enumerate() {
        if id == u32::MAX {
            continue;
        }
        let (xp, ys) = ((i % 120) as f64 + 0.5, (i / 120) as f64 + 0.5);
        // the edges the scanline crosses, with the intensity where it crosses them
        let mut cross = Vec::new();
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            let (ya, yb) = (v[a][1], v[b][1]);
            if (ya - ys) * (yb - ys) <= 0.0 && ya != yb {
                let t = (ys - ya) / (yb - ya);
                cross.push((
                    v[a][0] + t * (v[b][0] - v[a][0]),
                    inten[a] + t * (inten[b] - inten[a]),
                ));
            }
        }
        cross.sort_by(|p, q| p.0.total_cmp(&q.0));
        let ((xa, ia), (xb, ib)) = (cross[0], cross[cross.len() - 1]);
        if xb - xa < 1e-9 {
            continue;
        }
        let want = ib - (ib - ia) * (xb - xp) / (xb - xa);
        let got = diffuse_r(&out, i);
        assert!(
            (got - want).abs() < 1e-5,
            "pixel {i}: {got} vs scanline {want}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
}

/// Perspective-correct and screen interpolation differ by exactly the predicted amount:
/// with screen barycentrics λ, `I_persp = Σ λ_k I_k / w_k / Σ λ_k / w_k` and
/// `I_screen = Σ λ_k I_k`. The difference vanishes when all `w_k` are equal and grows with
/// the depth ratio `w_max / w_min` across the triangle.
#[test]
fn perspective_and_screen_differ_by_the_predicted_amount() {
    let dir = tempfile::tempdir().unwrap();
    let inten = [0.2f64, 0.6, 1.0];
    let mut last = -1.0;
    for tilt in [0.0, 1.0, 2.0, 3.0] {
        let (s, v, w) = tilted_triangle(dir.path(), tilt);
        let p = raster_with(&s, ShadingMode::Gouraud, Interpolation::Perspective);
        let q = raster_with(&s, ShadingMode::Gouraud, Interpolation::Screen);
        let edge = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        };
        let area = edge(v[0], v[1], v[2]);
        let ids = &p.aovs.as_ref().unwrap().triangle_id;
        let mut max_diff = 0.0f64;
        for (i, &id) in ids.iter().enumerate() {
            if id == u32::MAX {
                continue;
            }
            let c = [(i % 120) as f64 + 0.5, (i / 120) as f64 + 0.5];
            let l = [
                edge(v[1], v[2], c) / area,
                edge(v[2], v[0], c) / area,
                edge(v[0], v[1], c) / area,
            ];
            let den: f64 = (0..3).map(|k| l[k] / w[k]).sum();
            let persp: f64 = (0..3).map(|k| l[k] * inten[k] / w[k]).sum::<f64>() / den;
            let screen: f64 = (0..3).map(|k| l[k] * inten[k]).sum();
            assert!(
                (diffuse_r(&p, i) - persp).abs() < 1e-5,
                "tilt {tilt} pixel {i}"
            );
            assert!(
                (diffuse_r(&q, i) - screen).abs() < 1e-5,
                "tilt {tilt} pixel {i}"
            );
            max_diff = max_diff.max((persp - screen).abs());
        }
        let ratio = w.iter().cloned().fold(0.0, f64::max) / w.iter().cloned().fold(1e9, f64::min);
        eprintln!("tilt {tilt}: depth ratio {ratio:.3}, max |persp − screen| {max_diff:.4}");
        if tilt == 0.0 {
            assert!(max_diff < 1e-9, "equal depths: no difference");
        } else {
            assert!(max_diff > last, "the difference grows with the depth ratio");
        }
        last = max_diff;
    }
}

/// A large floor through the eye's surroundings (it passes under and behind the camera, and
/// crosses the near plane): no NaN, and the same covered pixels as the reference.
#[test]
fn clipping_a_plane_that_passes_behind_the_eye() {
    let s = scene(
        r#"
[render]
width = 160
height = 120
[camera]
eye = [0.0, 0.2, 0.0]
target = [0.0, 0.0, -1.0]
fov_y_deg = 70.0
near = 0.1
far = 1000.0
[[light]]
kind = "point"
position = [0.0, 2.0, -3.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 400.0
subdivisions = 2
"#,
    );
    let r = render(&s);
    for mode in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
        let p = raster_with(&s, mode, Interpolation::Perspective);
        assert!(
            p.counts.clipped_triangles > 0,
            "the plane crosses the near plane"
        );
        assert!(p.image.pixels.iter().flatten().all(|v| v.is_finite()));
        let (rid, pid) = (
            &r.aovs.as_ref().unwrap().triangle_id,
            &p.aovs.unwrap().triangle_id,
        );
        let missing = (0..rid.len())
            .filter(|&i| (rid[i] == u32::MAX) != (pid[i] == u32::MAX))
            .count();
        assert_eq!(missing, 0, "{mode:?}: coverage differs from the reference");
    }
}

fn images(out: &RasterOutput) -> Vec<&Image> {
    let a = out.aovs.as_ref().unwrap();
    vec![
        &out.image,
        &a.emissive,
        &a.ambient,
        &a.diffuse,
        &a.specular,
        &a.normal,
    ]
}

/// The same scene gives bit-identical images and AOVs with 1, 2 and 8 threads.
#[test]
fn bit_identical_for_any_thread_count() {
    let s =
        small(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/geometry/cube-creases.toml"));
    for mode in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
        let run = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| raster_with(&s, mode, Interpolation::Perspective))
        };
        let one = run(1);
        for t in [2, 8] {
            let other = run(t);
            assert!(
                images(&one) == images(&other),
                "{mode:?}: {t} threads differ"
            );
            let (a, b) = (one.aovs.as_ref().unwrap(), other.aovs.as_ref().unwrap());
            assert!(a.triangle_id == b.triangle_id && a.depth == b.depth);
        }
        // and the image does not depend on whether AOVs are written
        let plain = raster::render(
            &s,
            &RasterOptions {
                shading: mode,
                interpolation: Interpolation::Perspective,
                aovs: false,
                progress: false,
            },
        );
        assert!(
            plain.image == one.image,
            "{mode:?}: --aov changes the image"
        );
    }
}

/// On every scene in `scenes/` the beauty image without AOVs (Phong: positions and normals
/// interpolated eight pixels side by side, the model in lanes; Gouraud: colours interpolated
/// in runs) has the bits of the one with AOVs (one pixel at a time, the terms kept apart), in
/// both interpolations.
#[test]
fn the_lane_paths_give_the_one_pixel_paths_bits_on_the_scenes() {
    for path in scene_files() {
        let s = small(&path);
        for mode in [ShadingMode::Gouraud, ShadingMode::Phong] {
            for interpolation in [Interpolation::Perspective, Interpolation::Screen] {
                let one = raster_with(&s, mode, interpolation);
                let lanes = raster::render(
                    &s,
                    &RasterOptions {
                        shading: mode,
                        interpolation,
                        aovs: false,
                        progress: false,
                    },
                );
                assert!(
                    lanes.image == one.image,
                    "{}: {mode:?} {interpolation:?}: the lanes differ",
                    path.display()
                );
            }
        }
    }
}

/// Gouraud's interpolated terms stay in the range of the vertex values they interpolate:
/// never below zero, on every scene in `scenes/` (before the weights were clamped, a covered
/// centre just outside the unsnapped triangle extrapolated them: −6.8e-19 of specular on the
/// specular icosphere, −1.4e-7 of diffuse on the bunny), in both interpolations.
#[test]
fn gouraud_terms_are_never_negative_on_the_scenes() {
    for path in crate::common::loadable_scene_files() {
        let s = Scene::load(&path).unwrap();
        for interpolation in [Interpolation::Perspective, Interpolation::Screen] {
            let o = raster::render(
                &s,
                &RasterOptions {
                    shading: ShadingMode::Gouraud,
                    interpolation,
                    aovs: true,
                    progress: false,
                },
            );
            let a = o.aovs.unwrap();
            for (name, im) in [
                ("beauty", &o.image),
                ("emissive", &a.emissive),
                ("ambient", &a.ambient),
                ("diffuse", &a.diffuse),
                ("specular", &a.specular),
            ] {
                let neg = im.pixels.iter().position(|p| p.iter().any(|&c| c < 0.0));
                assert!(
                    neg.is_none(),
                    "{}: {interpolation:?}: {name} pixel {neg:?} = {:?}",
                    path.display(),
                    neg.map(|i| im.pixels[i])
                );
            }
        }
    }
}
