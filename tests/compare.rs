//! The comparison measures on real renders: orderings the theory predicts, missed
//! highlights, and resolution independence.

use refshade::image::{Aovs, Image};
use refshade::metrics::{self, CompareInputs, Comparison, specular};
use refshade::scene::{Interpolation, ShadingMode};

use crate::common::{raster, render, scene};

/// A specular icosphere (320 triangles, smooth normals) under a point light.
fn icosphere(width: u32, height: u32) -> String {
    crate::common::icosphere_scene(width, height, 2, 0.5, [0.0; 3])
}

fn cmp(t: &Image, ta: &Aovs, r: &Image, ra: &Aovs, ppd: f64) -> Comparison {
    metrics::compare(t, r, &inputs(Some(ta), ra, ppd)).unwrap()
}

/// Reference, Gouraud and Phong of one scene, each compared with the reference.
fn three(text: &str, ppd: f64) -> [Comparison; 3] {
    let s = scene(text);
    let r = render(&s);
    let ra = r.aovs.as_ref().unwrap();
    let g = raster(&s, ShadingMode::Gouraud, Interpolation::Perspective);
    let p = raster(&s, ShadingMode::Phong, Interpolation::Perspective);
    [
        cmp(&g.image, g.aovs.as_ref().unwrap(), &r.image, ra, ppd),
        cmp(&p.image, p.aovs.as_ref().unwrap(), &r.image, ra, ppd),
        cmp(&r.image, ra, &r.image, ra, ppd),
    ]
}

#[test]
fn mach_measures_order_gouraud_above_phong_above_the_reference_itself() {
    let [g, p, r] = three(&icosphere(320, 240), 67.0);
    let (gm, pm, rm) = (g.mach.unwrap(), p.mach.unwrap(), r.mach.unwrap());
    eprintln!(
        "kink: gouraud {:?} phong {:?}; band: gouraud {:?} phong {:?}; crossings {}",
        gm.geometric.excess,
        pm.geometric.excess,
        gm.perceptual.band,
        pm.perceptual.band,
        gm.geometric.crossings
    );
    assert!(gm.geometric.crossings > 500, "{}", gm.geometric.crossings);
    // the reference against itself: exactly nothing
    assert_eq!(rm.geometric.excess.max, 0.0);
    assert_eq!(rm.perceptual.band.max, 0.0);
    // Phong's f32 evaluation differs from the f64 reference by ~1e-7: measurable, tiny
    assert!(pm.geometric.excess.mean > 0.0 && pm.perceptual.band.mean > 0.0);
    // Gouraud's kinks at every edge: far above
    assert!(gm.geometric.excess.mean > 20.0 * pm.geometric.excess.mean);
    assert!(gm.perceptual.band.mean > 20.0 * pm.perceptual.band.mean);
    // identical images: the known answers of every metric
    assert_eq!((r.pixel.rmse, r.pixel.psnr_db), (0.0, f64::INFINITY));
    assert!((r.ssim.mssim - 1.0).abs() < 1e-12);
    assert_eq!(r.flip.pooled.max, 0.0);
}

/// A 2-triangle square facing the camera, the light's mirror point in the middle of the
/// lower-left triangle, far from every vertex.
const PLANE_HIGHLIGHT: &str = r#"
[render]
width = 200
height = 200
model = "phong"
[camera]
eye = [0.0, 0.0, 3.0]
fov_y_deg = 45.0
[[light]]
kind = "point"
position = [-0.6, -0.6, 3.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "plane"
size = 2.0
transform = { rotate_deg = [90.0, 0.0, 0.0] }
[object.material]
kd = [0.2, 0.2, 0.2]
ks = [0.8, 0.8, 0.8]
n = 400.0
"#;

#[test]
fn a_highlight_inside_one_large_triangle_is_missed_by_gouraud_and_found_by_phong() {
    let [g, p, _] = three(PLANE_HIGHLIGHT, 67.0);
    let (gs, ps) = (g.specular.unwrap(), p.specular.unwrap());
    eprintln!("gouraud {gs:?}\nphong {ps:?}");
    assert_eq!(ps.highlights.len(), 1);
    assert_eq!((gs.missed, ps.missed), (1, 0));
    let (gh, ph) = (&gs.highlights[0], &ps.highlights[0]);
    assert!(gh.energy_ratio < 0.01, "{}", gh.energy_ratio);
    assert!((ph.energy_ratio - 1.0).abs() < 1e-4, "{}", ph.energy_ratio);
    assert!(ph.centroid_shift_px.unwrap() < 0.01);
}

#[test]
fn mach_measures_do_not_depend_on_the_resolution_at_one_angular_size() {
    // 640 px at 67 ppd and 1280 px at 134 ppd: the same image seen at the same size
    let [g1, p1, _] = three(&icosphere(640, 480), 67.0);
    let [g2, p2, _] = three(&icosphere(1280, 960), 134.0);
    let (a, b) = (g1.mach.unwrap(), g2.mach.unwrap());
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs());
    eprintln!(
        "kink {:?} vs {:?}; band {:?} vs {:?}; length {} vs {}",
        a.geometric.excess,
        b.geometric.excess,
        a.perceptual.band,
        b.perceptual.band,
        a.geometric.edge_length_deg,
        b.geometric.edge_length_deg
    );
    // Tolerance 3%: the crossings are the edges' pixel-grid samples, different at each
    // resolution, and the fits use 3 samples at 640 px against 6 at 1280 (measured on
    // 2026-12-13: length 1.6%, kink mean 0.6%, p95 0.2%, band mean 0.3%, p95 0.9%)
    assert!(rel(a.geometric.edge_length_deg, b.geometric.edge_length_deg) < 0.03);
    assert!(rel(a.geometric.excess.mean, b.geometric.excess.mean) < 0.03);
    assert!(rel(a.geometric.excess.p95, b.geometric.excess.p95) < 0.03);
    assert!(rel(a.perceptual.band.mean, b.perceptual.band.mean) < 0.03);
    assert!(rel(a.perceptual.band.p95, b.perceptual.band.p95) < 0.03);
    // Phong stays negligible at both
    for p in [&p1, &p2] {
        let m = p.mach.as_ref().unwrap();
        assert!(m.geometric.excess.mean < 1e-3 * a.geometric.excess.mean);
    }
}

#[test]
fn every_figure_and_map_is_the_same_for_any_thread_count() {
    let s = scene(&icosphere(200, 150));
    let r = render(&s);
    let g = raster(&s, ShadingMode::Gouraud, Interpolation::Perspective);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                cmp(
                    &g.image,
                    g.aovs.as_ref().unwrap(),
                    &r.image,
                    r.aovs.as_ref().unwrap(),
                    67.0,
                )
            })
    };
    let (a, b) = (run(1), run(3));
    // the figures (JSON) and the maps bit for bit (the maps hold NaN, so not by ==)
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (ma, mb) = (a.mach.unwrap(), b.mach.unwrap());
    assert_eq!(bits(&ma.geometric.map), bits(&mb.geometric.map));
    assert_eq!(bits(&ma.perceptual.map), bits(&mb.perceptual.map));
    assert_eq!(bits(&a.flip.map), bits(&b.flip.map));
}

/// The comparison inputs at the defaults.
fn inputs<'a>(ta: Option<&'a Aovs>, ra: &'a Aovs, ppd: f64) -> CompareInputs<'a> {
    CompareInputs {
        test_aovs: ta,
        test_lambert: None,
        reference_aovs: Some(ra),
        display_scale: 1.0,
        ppd,
        kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
    }
}

/// The comparison of `t` with `r` from the reference's AOVs alone (an outside image).
fn cmp_outside(t: &Image, r: &Image, ra: &Aovs, ppd: f64) -> Comparison {
    metrics::compare(t, r, &inputs(None, ra, ppd)).unwrap()
}

/// An image passed without its AOVs (as another renderer's would be) gets the Mach measures
/// at the reference's edges and the highlight measures of the estimated specular term; on
/// our own Gouraud and Phong renders, whose true terms are known, they reproduce the
/// with-AOV figures.
#[test]
fn an_image_without_its_aovs_reproduces_the_with_aov_figures() {
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-300);
    for (name, text) in [
        ("icosphere", icosphere(320, 240)),
        ("plane", PLANE_HIGHLIGHT.to_string()),
    ] {
        let s = scene(&text);
        let r = render(&s);
        let ra = r.aovs.as_ref().unwrap();
        for mode in [ShadingMode::Gouraud, ShadingMode::Phong] {
            let t = raster(&s, mode, Interpolation::Perspective);
            let with = cmp(&t.image, t.aovs.as_ref().unwrap(), &r.image, ra, 67.0);
            let without = cmp_outside(&t.image, &r.image, ra, 67.0);
            let (mw, mo) = (with.mach.unwrap(), without.mach.unwrap());
            let (sw, so) = (with.specular.unwrap(), without.specular.unwrap());
            eprintln!(
                "{name} {mode:?}: kink {:.5} / {:.5}, band {:.5} / {:.5}, crossings {} / {}, {:?}",
                mw.geometric.excess.mean,
                mo.geometric.excess.mean,
                mw.perceptual.band.mean,
                mo.perceptual.band.mean,
                mw.geometric.crossings,
                mo.geometric.crossings,
                mo.edges,
            );
            assert_eq!(mw.edges, metrics::EdgeSource::TestAovs);
            assert!(matches!(
                mo.edges,
                metrics::EdgeSource::ReferenceAovs {
                    silhouette_mismatch_pixels: 0,
                    background: Some(_)
                }
            ));
            // the Mach figures within 5% (the issue's bound; measured 2026-12-17: equal to
            // the last digit, as the rasterizer and the ray caster see the same triangle
            // at every pixel centre of these scenes)
            if mode == ShadingMode::Gouraud {
                assert!(rel(mw.geometric.excess.mean, mo.geometric.excess.mean) < 0.05);
                assert!(rel(mw.perceptual.band.mean, mo.perceptual.band.mean) < 0.05);
            } else {
                // Phong's figures are f32 rounding (~1e-5): the same order, far below Gouraud
                assert!(mo.geometric.excess.mean < 1e-3 && mo.perceptual.band.mean < 1e-3);
            }
            // the same highlights, the same ones missed, none made up
            assert_eq!(
                (sw.source, sw.estimated),
                (specular::Source::TestAov, false)
            );
            assert_eq!(
                (so.source, so.estimated),
                (specular::Source::Estimate, true)
            );
            assert_eq!(sw.highlights.len(), so.highlights.len());
            assert_eq!((sw.missed, sw.spurious), (so.missed, so.spurious));
            for (a, b) in sw.highlights.iter().zip(&so.highlights) {
                eprintln!(
                    "   highlight {} px: energy {:.4} / {:.4}, peak {:.4} / {:.4}, missed {} / {}",
                    a.pixels,
                    a.energy_ratio,
                    b.energy_ratio,
                    a.peak_ratio,
                    b.peak_ratio,
                    a.missed,
                    b.missed
                );
                assert_eq!(a.missed, b.missed);
                // Phong: the test's diffuse is the reference's to f32 rounding, so the
                // estimate is its specular term (1e-5: f32 sums of the terms, ~1e-7 each,
                // over a region's ratio). Gouraud: biased by its interpolated diffuse,
                // measured 2026-12-17 at −0.054 (icosphere) and −0.089 (plane) of the
                // reference energy; bound 0.1
                let bound = if mode == ShadingMode::Phong {
                    1e-5
                } else {
                    0.1
                };
                assert!(
                    (a.energy_ratio - b.energy_ratio).abs() < bound,
                    "{name} {mode:?}"
                );
                assert!(
                    (a.peak_ratio - b.peak_ratio).abs() < bound,
                    "{name} {mode:?}"
                );
            }
            // with the same renderer's lambert image: exact for Gouraud too (its weights do
            // not depend on the terms); 1e-5 as for Phong above (f32 rounding)
            let lambert = scene(&text.replace(r#"model = "phong""#, r#"model = "lambert""#));
            let tl = raster(&lambert, mode, Interpolation::Perspective);
            let exact = metrics::compare(
                &t.image,
                &r.image,
                &CompareInputs {
                    test_lambert: Some(&tl.image),
                    ..inputs(None, ra, 67.0)
                },
            )
            .unwrap()
            .specular
            .unwrap();
            assert_eq!(
                (exact.source, exact.estimated),
                (specular::Source::TestMinusLambert, false)
            );
            assert_eq!((sw.missed, sw.spurious), (exact.missed, exact.spurious));
            for (a, b) in sw.highlights.iter().zip(&exact.highlights) {
                assert!(
                    (a.energy_ratio - b.energy_ratio).abs() < 1e-5,
                    "{name} {mode:?}"
                );
                assert!(
                    (a.peak_ratio - b.peak_ratio).abs() < 1e-5,
                    "{name} {mode:?}"
                );
            }
        }
    }
}

/// The test's own silhouette, when it differs from the reference's, is excluded: pixels
/// drawn over the reference's background and background shown over its surface.
#[test]
fn silhouette_mismatches_are_excluded_and_counted() {
    let s = scene(&icosphere(320, 240));
    let r = render(&s);
    let ra = r.aovs.as_ref().unwrap();
    let g = raster(&s, ShadingMode::Gouraud, Interpolation::Perspective);
    let base = cmp_outside(&g.image, &r.image, ra, 67.0).mach.unwrap();
    // erase the sphere's outermost ring (covered pixels with a background 4-neighbour) and
    // paint one background pixel
    let (w, h) = (g.image.width as usize, g.image.height as usize);
    let id = &ra.triangle_id;
    let ring: Vec<usize> = (0..w * h)
        .filter(|&i| {
            let (x, y) = (i % w, i / w);
            id[i] != u32::MAX
                && [
                    (x > 0).then(|| i - 1),
                    (x + 1 < w).then(|| i + 1),
                    (y > 0).then(|| i - w),
                    (y + 1 < h).then(|| i + w),
                ]
                .into_iter()
                .flatten()
                .any(|j| id[j] == u32::MAX)
        })
        .collect();
    let mut t = g.image.clone();
    for &i in &ring {
        t.pixels[i] = [0.0; 3];
    }
    t.pixels[0] = [0.5, 0.5, 0.5];
    let m = cmp_outside(&t, &r.image, ra, 67.0).mach.unwrap();
    let metrics::EdgeSource::ReferenceAovs {
        silhouette_mismatch_pixels,
        ..
    } = m.edges
    else {
        panic!("{:?}", m.edges)
    };
    // every ring pixel is lit (the ambient term alone is 0.02): all of them, and the painted one
    assert!(
        ring.iter()
            .all(|&i| r.image.pixels[i].iter().any(|&v| v > 0.01))
    );
    assert_eq!(silhouette_mismatch_pixels, ring.len() + 1);
    // interior edges near the silhouette lose a fit window: fewer crossings, and the
    // figures of a test that said where its silhouette is (its AOVs, background at the
    // erased ring and on the painted pixel), exactly
    assert!(m.geometric.crossings < base.geometric.crossings);
    let mut told = g.aovs.clone().unwrap();
    assert_eq!(
        told.triangle_id, ra.triangle_id,
        "the two paths see the same triangles here"
    );
    for &i in ring.iter().chain([&0]) {
        told.triangle_id[i] = u32::MAX;
        told.object_id[i] = u32::MAX;
        told.depth[i] = f32::INFINITY;
    }
    let want = cmp(&t, &told, &r.image, ra, 67.0).mach.unwrap();
    eprintln!(
        "ring {} px: kink {} -> {}, crossings {} -> {}",
        ring.len(),
        base.geometric.excess.mean,
        m.geometric.excess.mean,
        base.geometric.crossings,
        m.geometric.crossings
    );
    // (as JSON and bits: the maps hold NaN, which == refuses)
    let json = |v: &metrics::Mach| {
        let j = serde_json::to_value(v).unwrap();
        (j["geometric"].to_string(), j["perceptual"].to_string())
    };
    assert_eq!(json(&m), json(&want));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&m.geometric.map), bits(&want.geometric.map));
    assert_eq!(bits(&m.perceptual.map), bits(&want.perceptual.map));
}

/// `compare --diff` writes test − reference exactly (every channel, signed, as float32
/// subtraction of the images read), with --flip-y applied to the test first; a name that is
/// not .exr is refused before anything is written.
#[test]
fn compare_diff_writes_the_signed_float_difference() {
    use crate::common::refshade;
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let small = ["--width", "40", "--height", "30"];
    let mut a = vec!["render", "--exr", "ref.exr", "-o", "ref.png"];
    a.extend(small);
    assert!(refshade(p, &a).status.success());
    let mut a = vec![
        "raster",
        "--shading",
        "gouraud",
        "--exr",
        "g.exr",
        "-o",
        "g.png",
    ];
    a.extend(small);
    assert!(refshade(p, &a).status.success());
    let read = |n: &str| {
        refshade::image::io::read_exr(&p.join(n))
            .unwrap()
            .rgb()
            .unwrap()
    };
    let o = refshade(p, &["compare", "g.exr", "ref.exr", "--diff", "d.exr"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (t, r, diff) = (read("g.exr"), read("ref.exr"), read("d.exr"));
    assert_eq!((diff.width, diff.height), (40, 30));
    let mut negative = 0;
    for ((x, a), b) in diff.pixels.iter().zip(&t.pixels).zip(&r.pixels) {
        for k in 0..3 {
            assert_eq!(x[k].to_bits(), (a[k] - b[k]).to_bits());
            negative += (x[k] < 0.0) as usize;
        }
    }
    assert!(
        negative > 0,
        "Gouraud is darker somewhere: the sign is kept"
    );
    // --flip-y: the test's rows reversed before subtracting
    let o = refshade(
        p,
        &["compare", "g.exr", "ref.exr", "--flip-y", "--diff", "f.exr"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = read("f.exr");
    let w = 40usize;
    for y in 0..30usize {
        for x in 0..w {
            let (a, b) = (t.pixels[(29 - y) * w + x], r.pixels[y * w + x]);
            assert_eq!(f.pixels[y * w + x], [a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
        }
    }
    let o = refshade(p, &["compare", "g.exr", "ref.exr", "--diff", "d.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--diff"));
    assert!(!p.join("d.png").exists());
}
