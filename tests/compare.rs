//! The comparison measures on real renders: orderings the theory predicts, missed
//! highlights, and resolution independence.

use refshade::image::{Aovs, Image};
use refshade::metrics::{self, CompareInputs, Comparison};
use refshade::scene::{Interpolation, ShadingMode};

use crate::common::{raster, render, scene};

/// A specular icosphere (320 triangles, smooth normals) under a point light.
fn icosphere(width: u32, height: u32) -> String {
    format!(
        r#"
[render]
width = {width}
height = {height}
model = "phong"
[camera]
eye = [0.0, 0.0, 3.2]
fov_y_deg = 40.0
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [2.0, 2.5, 4.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = 2
[object.material]
ka = [0.2, 0.2, 0.2]
kd = [0.5, 0.5, 0.6]
ks = [0.5, 0.5, 0.5]
n = 30.0
"#
    )
}

fn cmp(t: &Image, ta: &Aovs, r: &Image, ra: &Aovs, ppd: f64) -> Comparison {
    metrics::compare(
        t,
        r,
        &CompareInputs {
            test_aovs: Some(ta),
            reference_aovs: Some(ra),
            display_scale: 1.0,
            ppd,
            kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
        },
    )
    .unwrap()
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

#[test]
fn a_highlight_inside_one_large_triangle_is_missed_by_gouraud_and_found_by_phong() {
    // a 2-triangle square facing the camera, the light's mirror point in the middle of the
    // lower-left triangle, far from every vertex
    let text = r#"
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
    let [g, p, _] = three(text, 67.0);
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
