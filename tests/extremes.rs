//! Numerical stability at the extremes (issue 6, first part): each case runs through every
//! path there is — the reference in f64 and in f32 (`--precision f32`) and the f32
//! rasterizer with flat, Gouraud and Phong shading — and checks that no output buffer holds a NaN or an Inf, that values stay within
//! the bound the case states, and (where both paths compute the same quantity) how far f32
//! is from f64.

use refshade::image::{Aovs, Image};
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, Precision, RayCastOptions, Space};
use refshade::scene::{Interpolation, Scene, ShadingMode};
use refshade::shading::terms;

use crate::common::{render, scene};

/// Every buffer of one path's output.
struct Frame {
    path: &'static str,
    image: Image,
    aovs: Aovs,
}

fn all_paths(s: &Scene) -> Vec<Frame> {
    all_paths_with(s, 0.0)
}

/// [`all_paths`], allowing the f32 reference an extra absolute `jump` from f64 (for cases
/// that sit on a discontinuity of the model itself, where the two precisions may fall on
/// opposite sides).
fn all_paths_with(s: &Scene, jump: f64) -> Vec<Frame> {
    let r = render(s);
    let r32 = reference_f32(s);
    f32_close_to_f64(s, &r.image, &r32.image, jump);
    let mut v = vec![
        Frame {
            path: "reference f64",
            image: r.image,
            aovs: r.aovs.unwrap(),
        },
        Frame {
            path: "reference f32",
            image: r32.image,
            aovs: r32.aovs.unwrap(),
        },
    ];
    for (path, shading) in [
        ("flat", ShadingMode::Flat),
        ("gouraud", ShadingMode::Gouraud),
        ("phong", ShadingMode::Phong),
    ] {
        let o = raster::render(
            s,
            &RasterOptions {
                shading,
                interpolation: Interpolation::Perspective,
                aovs: true,
                progress: false,
            },
        );
        v.push(Frame {
            path,
            image: o.image,
            aovs: o.aovs.unwrap(),
        });
    }
    never_negative(&s.display_name, &v);
    v
}

/// A frame's float buffers: the beauty image, the four terms, the background's share and
/// the normal.
fn buffers(f: &Frame) -> [(&'static str, &Image); 7] {
    let a = &f.aovs;
    [
        ("beauty", &f.image),
        ("emissive", &a.emissive),
        ("ambient", &a.ambient),
        ("diffuse", &a.diffuse),
        ("specular", &a.specular),
        ("background", &a.background),
        ("normal", &a.normal),
    ]
}

/// Every term of every path is ≥ 0, as the model's terms are: an interpolated one stays in
/// the range of the values it interpolates (Gouraud's weights are convex), whatever the
/// light's angle or intensity.
fn never_negative(case: &str, frames: &[Frame]) {
    for f in frames {
        // the beauty image and the four terms
        for (name, im) in &buffers(f)[..5] {
            if let Some((i, p)) = im
                .pixels
                .iter()
                .enumerate()
                .find(|(_, p)| p.iter().any(|&c| c < 0.0))
            {
                panic!("{case}, {}: {name} pixel {i} = {p:?} is negative", f.path);
            }
        }
    }
}

/// The f32 reference within (15 + k)·ε₃₂·(1 + n)·max(1, |I|) of the f64 one per channel,
/// k the number of light samples summed, n the largest exponent: ~15 roundings on the
/// vectors, one per term of the sum, times the specular power's condition number. (At
/// n = 10³⁰ the bound says nothing; the other checks still apply.)
fn f32_close_to_f64(s: &Scene, a: &Image, b: &Image, jump: f64) {
    let n = crate::common::max_shininess(s);
    let k = s.lights.iter().map(|l| l.sample_count()).sum::<usize>() as f64;
    for (i, (p, q)) in a.pixels.iter().zip(&b.pixels).enumerate() {
        for c in 0..3 {
            let (x, y) = (p[c] as f64, q[c] as f64);
            let tol = (15.0 + k) * f32::EPSILON as f64 * (1.0 + n) * x.abs().max(1.0) + jump;
            assert!(
                (x - y).abs() <= tol,
                "{}: pixel {i}: f64 {x} vs f32 {y}",
                s.display_name
            );
        }
    }
}

fn reference_f32(s: &Scene) -> raycast::RenderOutput {
    raycast::render(
        s,
        &RayCastOptions {
            aovs: true,
            space: Space::View,
            progress: false,
            precision: Precision::F32,
        },
    )
}

/// No NaN or Inf in any colour buffer, and every colour in `[0, max]`; depth is finite on
/// covered pixels and +∞ elsewhere.
fn check_finite(case: &str, frames: &[Frame], max: f32) {
    for f in frames {
        let a = &f.aovs;
        for (name, im) in buffers(f) {
            for (i, p) in im.pixels.iter().enumerate() {
                for &c in p {
                    assert!(c.is_finite(), "{case}, {}: {name} pixel {i} = {c}", f.path);
                    if name != "normal" {
                        assert!(
                            (0.0..=max).contains(&c),
                            "{case}, {}: {name} {i} = {c}",
                            f.path
                        );
                    }
                }
            }
        }
        for (i, (&d, &id)) in a.depth.iter().zip(&a.triangle_id).enumerate() {
            assert!(
                (id == u32::MAX) == (d == f32::INFINITY) && !d.is_nan(),
                "{case}, {}: depth {i} = {d} with id {id}",
                f.path
            );
        }
    }
}

fn sphere_scene(material: &str, lights: &str, render_extra: &str) -> Scene {
    scene(&format!(
        r#"
[render]
width = 48
height = 36
model = "phong"
{render_extra}
[camera]
eye = [0.0, 0.0, 3.0]
[ambient]
intensity = [0.1, 0.1, 0.1]
{lights}
[[object]]
shape = "icosphere"
subdivisions = 3
[object.material]
{material}
"#
    ))
}

const FRONT_LIGHT: &str = r#"
[[light]]
kind = "point"
position = [0.5, 0.5, 3.0]
intensity = [1.0, 1.0, 1.0]
"#;

/// Specular exponents from 0 to 10³⁰ through every path: finite, within the physical bound
/// (ka·I_a + kd·I_p + ks·I_p = 0.1·0.1 + 0.5 + 0.5 ≤ 1.01), and the specular term is
/// non-increasing in n pixel by pixel (cos < 1 there: a power of a number below 1).
#[test]
fn specular_exponents_from_zero_to_1e30() {
    let mut previous: Option<Vec<Frame>> = None;
    for n in [0.0, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e30] {
        let s = sphere_scene(
            &format!("ka = [0.1, 0.1, 0.1]\nkd = [0.5, 0.5, 0.5]\nks = [0.5, 0.5, 0.5]\nn = {n:e}"),
            FRONT_LIGHT,
            "",
        );
        let frames = all_paths(&s);
        check_finite(&format!("n = {n:e}"), &frames, 1.01 + 1e-6);
        if let Some(prev) = &previous {
            for (a, b) in prev.iter().zip(&frames) {
                for (i, (p, q)) in a
                    .aovs
                    .specular
                    .pixels
                    .iter()
                    .zip(&b.aovs.specular.pixels)
                    .enumerate()
                {
                    for k in 0..3 {
                        assert!(
                            q[k] <= p[k] * (1.0 + 1e-6),
                            "{}: pixel {i}: specular rose from {} to {} at n = {n:e}",
                            a.path,
                            p[k],
                            q[k]
                        );
                    }
                }
            }
        }
        previous = Some(frames);
    }
}

/// The specular power at the extremes of its inputs, f64 and f32: exactly 1 at cos = 1
/// (δ = 0) for every n; n = 0 is 1 wherever the light is in front (0⁰ = 1, the documented
/// choice); cosines a few ulps above 1 (rounding) are clamped; large n does not collapse in
/// f32: the f32 result stays within 1e-5 relative (plus 1e-30 absolute) of f64 for δ ≥ 2⁻²⁴.
#[test]
fn specular_power_at_its_extremes() {
    for n in [0.0, 1e-3, 1.0, 32.0, 1e3, 1e6, 1e9, 1e30] {
        assert_eq!(terms::specular_power(1.0f64, 0.0, n), 1.0, "n = {n}");
        assert_eq!(terms::specular_power(1.0f32, 0.0, n as f32), 1.0, "n = {n}");
        // cos rounded a few ulps above 1, δ rounded to 0 or to a tiny negative
        let above = 1.0f64 + 4.0 * f64::EPSILON;
        let s = terms::specular_power(above, 0.0, n);
        assert!((0.0..=1.0).contains(&s), "n = {n}: {s}");
        let s = terms::specular_power(above, -1e-17, n);
        assert!(s.is_finite() && (0.0..=1.0).contains(&s), "n = {n}: {s}");
    }
    assert_eq!(
        terms::specular_power(0.3f64, 0.7, 0.0),
        1.0,
        "0⁰ = 1 convention"
    );
    let mut worst = 0.0f64;
    for &delta in &[6e-8f64, 1e-7, 1e-6, 1e-4, 1e-2, 0.3, 0.9] {
        for &n in &[1.0f64, 32.0, 1e3, 1e5, 1e6] {
            let cos = 1.0 - delta;
            let want = terms::specular_power(cos, delta, n);
            let got = terms::specular_power(cos as f32, delta as f32, n as f32) as f64;
            let err = (got - want).abs();
            // δ itself rounds to f32 (relative 2⁻²⁴), and the exponent n·ln(1 − δ) carries
            // that error times n·δ: allow 4 units of it, and 1e-6 relative for exp/ln1p
            let tol = want * (1e-6 + 4.0 * n * delta * 6e-8) + 1e-30;
            assert!(
                err <= tol,
                "δ = {delta:e}, n = {n:e}: f32 {got:e} vs f64 {want:e}"
            );
            worst = worst.max(err / tol);
        }
    }
    eprintln!("specular power f32 vs f64: worst {worst:.3} of the bound");
}

/// Grazing light and view: N·L and N·V of ±10⁻⁸ and a light exactly in the tangent plane
/// (a plane lit and seen edge-on): finite everywhere, diffuse ≤ kd·I_p·10⁻⁷ where the light
/// grazes.
#[test]
fn grazing_light_and_view() {
    for (lz, ez) in [
        (1e-8f64, 1.0f64),
        (-1e-8, 1.0),
        (0.0, 1.0),
        (1.0, 1e-8),
        (1.0, 0.0),
    ] {
        let s = scene(&format!(
            r#"
[render]
width = 40
height = 30
[camera]
eye = [0.0, {ez}, 3.0]
target = [0.0, 0.0, 0.0]
[[light]]
kind = "directional"
direction = [-1.0, {mlz}, 0.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 4.0
[object.material]
ks = [0.5, 0.5, 0.5]
n = 10.0
"#,
            mlz = -lz
        ));
        let frames = all_paths(&s);
        check_finite(&format!("light y {lz:e}, eye y {ez:e}"), &frames, 2.0);
        if lz.abs() <= 1e-8 {
            for f in &frames {
                for p in &f.aovs.diffuse.pixels {
                    assert!(
                        p[0] <= 0.8 * 1e-7,
                        "{}: diffuse {} at grazing light",
                        f.path,
                        p[0]
                    );
                }
            }
        }
    }
}

/// L = −V, so L + V = 0 and there is no halfway vector: a plane facing away from the eye,
/// lit from behind along the view axis (N·L = 1, V = −L with the viewer at infinity, one-sided
/// shading): no NaN, and Blinn-Phong's specular is 0 (the documented choice).
#[test]
fn no_halfway_vector() {
    let s = scene(
        r#"
[render]
width = 33
height = 33
model = "blinn-phong"
viewer = "infinite"
two_sided = false
[camera]
eye = [0.0, 0.0, 3.0]
[[light]]
kind = "directional"
direction = [0.0, 0.0, 1.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 4.0
transform = { rotate_deg = [-90.0, 0.0, 0.0] }
[object.material]
ks = [0.5, 0.5, 0.5]
n = 10.0
"#,
    );
    let frames = all_paths(&s);
    check_finite("L = -V", &frames, 2.0);
    for f in &frames {
        assert!(
            f.aovs.diffuse.pixels.iter().any(|p| p[0] > 0.5),
            "{}: lit from behind",
            f.path
        );
        assert!(
            f.aovs.specular.pixels.iter().all(|p| p == &[0.0; 3]),
            "{}",
            f.path
        );
    }
}

/// A point light on the surface (d = 0) and at d = 10⁻³⁰ above it, with attenuation
/// (0, 0, 10⁻³⁰): f_att ≤ 1 always (min(1, ·)), no Inf; the sample at the point itself is
/// skipped. At 10⁻³⁰ (lost against coordinates of order 1) the light lies in the tangent
/// plane, where the model is discontinuous: Phong's specular does not vanish as N·L → 0⁺
/// (R → −L, and (R·V)ⁿ can be large), so whether a pixel gets it depends on the sign of a
/// rounded N·L ≈ 0, and f32 and f64 may disagree by up to ks·I_p = 0.5 there — measured,
/// not hidden: the f32-vs-f64 check allows exactly that jump for those two cases.
#[test]
fn a_light_on_the_surface_and_vanishing_attenuation() {
    for (y, att) in [
        (0.0, "[0.0, 0.0, 1e-30]"),
        (1e-30, "[0.0, 0.0, 1e-30]"),
        (1e-30, "[1.0, 0.0, 0.0]"),
        (0.5, "[0.0, 0.0, 1e-30]"),
    ] {
        let s = scene(&format!(
            r#"
[render]
width = 40
height = 30
[camera]
eye = [0.0, 2.0, 3.0]
target = [0.0, 0.0, 0.0]
[[light]]
kind = "point"
position = [0.0, {y:e}, 0.0]
intensity = [1.0, 1.0, 1.0]
attenuation = {att}
[[object]]
shape = "plane"
size = 4.0
subdivisions = 2
[object.material]
ks = [0.5, 0.5, 0.5]
n = 10.0
"#
        ));
        // f_att ≤ 1, I_p = 1: at most kd + ks = 1.3 per channel
        let jump = if y < 1e-3 { 0.5 } else { 0.0 };
        check_finite(
            &format!("light at y = {y:e}, attenuation {att}"),
            &all_paths_with(&s, jump),
            1.3 + 1e-6,
        );
    }
    for d in [0.0f64, 1e-300, 1e-30, 1.0, 1e30, f64::MAX] {
        let f = terms::attenuation([0.0, 0.0, 1e-30], d);
        assert!(f.is_finite() && f <= 1.0 && f >= 0.0, "d = {d}: {f}");
    }
}

/// Intensities of 10³⁰ and a thousand lights: the float buffers hold finite values (the
/// largest term is about 10³⁰, far below f32's 3.4·10³⁸); `tone = "normalize"` of an
/// all-black image is black, not NaN.
#[test]
fn huge_intensities_many_lights_and_black_images() {
    let s = sphere_scene(
        "kd = [0.5, 0.5, 0.5]\nks = [0.5, 0.5, 0.5]\nn = 8.0",
        r#"
[[light]]
kind = "point"
position = [0.5, 0.5, 3.0]
intensity = [1e30, 1e30, 1e30]
"#,
        "tone = \"normalize\"",
    );
    let frames = all_paths(&s);
    check_finite("I_p = 1e30", &frames, 1.1e30);
    for f in &frames {
        let png = f.image.to_8bit(s.render.tone);
        assert!(
            png.iter().flatten().any(|&b| b == 255),
            "{}: normalize reaches white",
            f.path
        );
    }
    let mut lights = String::new();
    for k in 0..1000 {
        let a = k as f64 * 0.0063;
        lights += &format!(
            "[[light]]\nkind = \"point\"\nposition = [{}, {}, 3.0]\nintensity = [0.01, 0.01, 0.01]\n",
            a.cos(),
            a.sin()
        );
    }
    let s = sphere_scene(
        "kd = [0.5, 0.5, 0.5]\nks = [0.5, 0.5, 0.5]\nn = 8.0",
        &lights,
        "",
    );
    // a thousand lights of 0.01: at most 1000·0.01·(kd + ks) + ambient
    check_finite("1000 lights", &all_paths(&s), 10.0 + 0.1);
    let black = sphere_scene(
        "ka = [0.0, 0.0, 0.0]\nkd = [0.0, 0.0, 0.0]",
        FRONT_LIGHT,
        "tone = \"normalize\"\nbackground = [0.0, 0.0, 0.0]",
    );
    for f in all_paths(&black) {
        let png = f.image.to_8bit(black.render.tone);
        assert!(
            png.iter().flatten().all(|&b| b == 0),
            "{}: black stays black",
            f.path
        );
    }
}

/// The reference in f32 against the reference in f64 on every scene in scenes/ (200×150):
/// the same hits (the geometry is f64 in both), and per channel
/// |f32 − f64| ≤ 16·ε₃₂·(1 + n)·max(1, |I|) — the bound of the rasterizer's Phong test: some
/// 16 f32 roundings on the vectors and the terms, times the specular power's condition
/// number n. Prints the worst ratio to the bound per scene.
#[test]
fn f32_reference_within_its_bound_on_every_scene() {
    for path in crate::common::scene_files(false) {
        let mut s = Scene::load(&path).unwrap();
        (s.render.width, s.render.height, s.render.spp) = (200, 150, 1);
        let n_max = crate::common::max_shininess(&s);
        let (a, b) = (render(&s), reference_f32(&s));
        assert_eq!(
            a.aovs.as_ref().unwrap().triangle_id,
            b.aovs.as_ref().unwrap().triangle_id
        );
        let mut worst = 0.0f64;
        let mut max_abs = 0.0f64;
        for (p, q) in a.image.pixels.iter().zip(&b.image.pixels) {
            for k in 0..3 {
                let (x, y) = (p[k] as f64, q[k] as f64);
                let tol = 16.0 * f32::EPSILON as f64 * (1.0 + n_max) * x.abs().max(1.0);
                assert!((x - y).abs() <= tol, "{}: {x} vs {y}", path.display());
                worst = worst.max((x - y).abs() / tol);
                max_abs = max_abs.max((x - y).abs());
            }
        }
        eprintln!(
            "f32 vs f64 reference, {}: max |diff| {max_abs:.2e} ({worst:.3} of the bound)",
            path.strip_prefix(env!("CARGO_MANIFEST_DIR"))
                .unwrap()
                .display()
        );
    }
}

fn obj_scene(obj: &str, camera: &str, extra_object: &str) -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.obj"), obj).unwrap();
    let s = crate::common::scene_in(
        &format!(
            r#"
[render]
width = 64
height = 48
[camera]
{camera}
[[light]]
kind = "point"
position = [1.0, 2.0, 3.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
mesh = "m.obj"
{extra_object}
"#
        ),
        dir.path(),
    );
    (dir, s)
}

/// Zero-area, collinear and repeated-vertex triangles beside a normal one: skipped by every
/// path (never the visible triangle, counted as degenerate), no NaN; a sliver 10⁻⁷ wide and
/// vertex normals that cancel (two opposed faces sharing vertices) shade finitely.
#[test]
fn degenerate_and_sliver_triangles() {
    // triangle 0 ordinary; 1 repeated vertex; 2 collinear; 3 one point; 4 a sliver 1e-7 high
    // in front of it (near the origin, where f32 resolves 1e-7: a sliver below the f32
    // resolution of its coordinates would be dropped as degenerate by the f32 BVH)
    let obj = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nv 0.5 0.5 0\nv 2 2 0\n\
               v -1 0 0.5\nv 1 0 0.5\nv 0 1e-7 0.5\n\
               f 1 2 3\nf 1 1 2\nf 1 4 5\nf 3 3 3\nf 6 7 8\n";
    let (_d, s) = obj_scene(obj, "eye = [0.0, 0.0, 3.0]", "normals = \"smooth\"");
    let frames = all_paths(&s);
    check_finite("degenerates", &frames, 2.0);
    for f in &frames {
        for &id in &f.aovs.triangle_id {
            assert!(
                id == u32::MAX || id == 0 || id == 4,
                "{}: degenerate {id} visible",
                f.path
            );
        }
    }
    let r = render(&s);
    assert_eq!(
        r.counts.degenerate_triangles, 3,
        "the zero-area, collinear and repeated ones"
    );
    let o = raster::render(&s, &RasterOptions::of(&s));
    assert!(o.counts.degenerate_triangles >= 3, "{:?}", o.counts);
    // opposed faces on the same three vertices: smooth normals cancel, fall back to the face
    let (_d, s) = obj_scene(
        "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n",
        "eye = [0.2, 0.1, 3.0]",
        "normals = \"smooth\"",
    );
    check_finite("cancelling normals", &all_paths(&s), 2.0);
}

/// An object far from the origin (10⁵ and 10⁷) and scaled by 10⁻⁶ and 10⁶, with the camera
/// moved along: finite everywhere; at 10⁵ the image matches the one at the origin within
/// the f32 geometry's resolution (hit pixels agree on ≥ 99%).
#[test]
fn far_from_the_origin_and_extreme_scales() {
    let at = |offset: f64, scale: f64| {
        scene(&format!(
            r#"
[render]
width = 64
height = 48
[camera]
eye = [{offset}, 0.0, {cz}]
target = [{offset}, 0.0, 0.0]
near = {near}
far = {far}
[[light]]
kind = "directional"
direction = [-1.0, -1.0, -1.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = 3
transform = {{ translate = [{offset}, 0.0, 0.0], scale = [{scale}, {scale}, {scale}] }}
"#,
            cz = 3.0 * scale,
            near = 0.1 * scale,
            far = 100.0 * scale
        ))
    };
    let base = all_paths(&at(0.0, 1.0));
    for (offset, scale) in [(1e5, 1.0), (1e7, 1.0), (0.0, 1e-6), (0.0, 1e6)] {
        let frames = all_paths(&at(offset, scale));
        check_finite(&format!("offset {offset:e}, scale {scale:e}"), &frames, 2.0);
        if offset <= 1e5 {
            for (a, b) in base.iter().zip(&frames) {
                let same = a
                    .aovs
                    .triangle_id
                    .iter()
                    .zip(&b.aovs.triangle_id)
                    .filter(|(x, y)| (**x == u32::MAX) == (**y == u32::MAX))
                    .count();
                let frac = same as f64 / a.aovs.triangle_id.len() as f64;
                assert!(
                    frac >= 0.99,
                    "{} at {offset:e}×{scale:e}: coverage {frac}",
                    a.path
                );
            }
        }
    }
}

/// The camera inside a closed mesh, near = 10⁻⁶ with far = 10⁹, and a plane crossing the
/// eye plane: finite everywhere; inside the sphere every pixel sees it (from behind).
#[test]
fn camera_inside_a_mesh_and_extreme_clip_planes() {
    let s = scene(
        r#"
[render]
width = 48
height = 36
two_sided = true
[camera]
eye = [0.0, 0.0, 0.0]
target = [0.0, 0.0, -1.0]
near = 1e-6
far = 1e9
[[light]]
kind = "point"
position = [0.1, 0.2, 0.3]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = 3
[[object]]
shape = "plane"
size = 100.0
transform = { translate = [0.0, -0.5, 0.0] }
"#,
    );
    let frames = all_paths(&s);
    check_finite("inside a sphere", &frames, 2.0);
    for f in &frames {
        assert!(
            f.aovs.triangle_id.iter().all(|&id| id != u32::MAX),
            "{}: a hole",
            f.path
        );
    }
}

/// A triangle spanning about 10⁶ pixels across (clipped by the guard band), and images of
/// 1×1 and 16384×1 pixels: finite, and the 1×1 pixel of Phong and of the f32 reference
/// equals the f64 reference's (flat and Gouraud legitimately differ: that is their error).
#[test]
fn huge_triangles_and_extreme_image_shapes() {
    let big = scene(
        r#"
[render]
width = 64
height = 48
[camera]
eye = [0.0, 0.0, 1.0]
target = [0.0, 0.0, 0.0]
fov_y_deg = 0.01
[[light]]
kind = "directional"
direction = [0.0, 0.0, -1.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 100.0
transform = { rotate_deg = [90.0, 0.0, 0.0] }
"#,
    );
    let frames = all_paths(&big);
    check_finite("a 1e6-pixel triangle", &frames, 2.0);
    for f in &frames {
        assert!(
            f.aovs.triangle_id.iter().all(|&id| id != u32::MAX),
            "{}: a hole",
            f.path
        );
    }
    for (w, h) in [(1u32, 1u32), (16384, 1)] {
        let mut s = sphere_scene("ks = [0.5, 0.5, 0.5]\nn = 20.0", FRONT_LIGHT, "");
        (s.render.width, s.render.height) = (w, h);
        let frames = all_paths(&s);
        check_finite(&format!("{w}×{h}"), &frames, 2.0);
        if w == 1 {
            let r = frames[0].image.pixels[0];
            for f in frames
                .iter()
                .filter(|f| f.path == "phong" || f.path == "reference f32")
            {
                for k in 0..3 {
                    assert!(
                        (f.image.pixels[0][k] - r[k]).abs() < 1e-3,
                        "{}: {:?} vs {r:?}",
                        f.path,
                        f.image.pixels[0]
                    );
                }
            }
        }
    }
}

/// Depth resolution: two parallel planes 10⁻³ apart at a distance of about 5, with near =
/// 0.1 and near = 10⁻⁶ (far = 10⁹). The rasterizer's depth test compares 1/w, which is
/// affine in screen space and keeps f32's relative precision (6·10⁻⁸) at every distance,
/// whatever near is; NDC z = (f + n)/(f − n) + 2fn/((f − n)·z) would collapse to
/// 1 − 2n/|z| ≈ 1 − 4·10⁻⁷ at near = 10⁻⁶, where the planes' difference (8·10⁻¹¹) is far
/// below its ulp. The front plane must win on every pixel that the reference gives it.
#[test]
fn depth_test_resolves_close_planes_at_any_near_plane() {
    for near in [0.1, 1e-6] {
        let s = scene(&format!(
            r#"
[render]
width = 64
height = 48
[camera]
eye = [0.0, 5.0, 0.5]
target = [0.0, 0.0, 0.0]
near = {near:e}
far = 1e9
[[light]]
kind = "directional"
direction = [0.0, -1.0, 0.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 6.0
[[object]]
shape = "plane"
size = 6.0
transform = {{ translate = [0.0, 1e-3, 0.0] }}
"#
        ));
        let r = render(&s).aovs.unwrap().triangle_id;
        for (path, shading) in [("flat", ShadingMode::Flat), ("phong", ShadingMode::Phong)] {
            let o = raster::render(
                &s,
                &RasterOptions {
                    shading,
                    interpolation: Interpolation::Perspective,
                    aovs: true,
                    progress: false,
                },
            );
            let ids = o.aovs.unwrap().triangle_id;
            let wrong = ids.iter().zip(&r).filter(|(a, b)| a != b).count();
            eprintln!(
                "near {near:e}, {path}: {wrong} of {} pixels differ",
                ids.len()
            );
            assert_eq!(
                wrong, 0,
                "near {near:e}, {path}: the back plane shows through"
            );
        }
    }
}
