//! Scene files: everything in scenes/ loads and renders cleanly; invalid values are refused
//! with the line and the field.

use std::path::{Path, PathBuf};

use refshade::raycast::{RayCastOptions, Space, render};
use refshade::scene::Scene;

fn scene_files() -> Vec<PathBuf> {
    let mut v = Vec::new();
    let mut stack = vec![PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

/// Every scene renders (at a small size) with no NaN or Inf in the image or any AOV. Scenes
/// under scenes/shared/ need ../shared/meshes and are skipped where it is absent.
#[test]
fn every_scene_renders_without_nan_or_inf() {
    let files = scene_files();
    assert!(files.len() >= 20, "only {} scenes", files.len());
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes").is_dir();
    for f in files {
        if f.components().any(|c| c.as_os_str() == "shared") && !shared {
            eprintln!("skipping {} (no ../shared/meshes)", f.display());
            continue;
        }
        let mut s = Scene::load(&f).unwrap_or_else(|e| panic!("{e}"));
        let aspect = s.render.width as f64 / s.render.height as f64;
        s.render.width = 64;
        s.render.height = ((64.0 / aspect).round() as u32).max(1);
        s.render.spp = s.render.spp.min(2);
        let out = render(&s, &RayCastOptions { aovs: true, space: Space::View, progress: false });
        let a = out.aovs.unwrap();
        for (name, im) in [("image", &out.image), ("emissive", &a.emissive), ("ambient", &a.ambient), ("diffuse", &a.diffuse), ("specular", &a.specular), ("normal", &a.normal), ("background", &a.background)] {
            assert_eq!(im.non_finite_count(), 0, "{}: NaN/Inf in {name}", f.display());
            assert!(im.pixels.iter().flatten().all(|v| *v >= 0.0 || name == "normal"), "{}: negative {name}", f.display());
        }
        assert!(a.depth.iter().all(|d| d.is_finite() || *d == f32::INFINITY), "{}: depth", f.display());
        assert!(out.counts.hit_pixels > 0, "{}: nothing visible", f.display());
    }
}

#[test]
fn the_default_scene_loads() {
    let s = Scene::default_scene();
    assert!(s.objects.len() >= 2 && !s.lights.is_empty());
}

/// Each invalid value is refused, naming the line and the field.
#[test]
fn invalid_values_name_their_line_and_field() {
    let light = "[[light]]\nkind = \"point\"\nposition = [1.0, 1.0, 1.0]\nintensity = [1.0, 1.0, 1.0]\n";
    let cases: Vec<(String, usize, &str)> = vec![
        ("[render]\nwidth = 0\n".into(), 2, "render.width"),
        ("[render]\nheight = 20000\n".into(), 2, "render.height"),
        ("[render]\nspp = 0\n".into(), 2, "render.spp"),
        ("[render]\nwidht = 4\n".into(), 2, "widht"),
        ("[render]\nwidth = \"big\"\n".into(), 2, "render.width"),
        ("[render]\nmodel = \"cook-torrance\"\n".into(), 2, "render.model"),
        ("[render]\nbackground = [0.0, nan, 0.0]\n".into(), 2, "render.background"),
        ("[camera]\neye = [0.0, 0.0, 0.0]\ntarget = [0.0, 0.0, 0.0]\n".into(), 3, "camera.target"),
        ("[camera]\nup = [0.0, 0.0, 0.0]\n".into(), 2, "camera.up"),
        ("[camera]\neye = [0.0, 5.0, 0.0]\nup = [0.0, 1.0, 0.0]\n".into(), 3, "camera.up"),
        ("[camera]\nfov_y_deg = 180.0\n".into(), 2, "camera.fov_y_deg"),
        ("[camera]\nfov_y_deg = 0.0\n".into(), 2, "camera.fov_y_deg"),
        ("[camera]\neye = [0.0, inf, 4.0]\n".into(), 2, "camera.eye"),
        ("[ambient]\nintensity = [0.1, -0.1, 0.1]\n".into(), 2, "ambient.intensity"),
        (light.replace("[1.0, 1.0, 1.0]\n", "[1.0, -1.0, 1.0]\n").replacen("[1.0, -1.0, 1.0]", "[1.0, 1.0, 1.0]", 1), 4, "light[0].intensity"),
        (format!("{light}attenuation = [0.0, 0.0, 0.0]\n"), 5, "light[0].attenuation"),
        (format!("{light}cutoff_deg = 20.0\n"), 5, "light[0].cutoff_deg"),
        ("[[light]]\nkind = \"directional\"\ndirection = [0.0, 0.0, 0.0]\nintensity = [1.0, 1.0, 1.0]\n".into(), 3, "light[0].direction"),
        ("[[light]]\nkind = \"spot\"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\ncutoff_deg = 95.0\nintensity = [1.0, 1.0, 1.0]\n".into(), 5, "light[0].cutoff_deg"),
        ("[[light]]\nkind = \"spot\"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\ncutoff_deg = 0.0\nintensity = [1.0, 1.0, 1.0]\n".into(), 5, "light[0].cutoff_deg"),
        ("[[light]]\nkind = \"area\"\nposition = [0.0, 1.0, 0.0]\nu = [1.0, 0.0, 0.0]\nv = [2.0, 0.0, 0.0]\nsamples = [2, 2]\nintensity = [1.0, 1.0, 1.0]\n".into(), 5, "light[0].v"),
        ("[[light]]\nkind = \"area\"\nposition = [0.0, 1.0, 0.0]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 0.0, 1.0]\nsamples = [0, 2]\nintensity = [1.0, 1.0, 1.0]\n".into(), 6, "light[0].samples"),
        ("[[light]]\nkind = \"laser\"\n".into(), 2, "kind"),
        ("[[object]]\nshape = \"icosphere\"\n[object.material]\nkd = [0.5, -0.5, 0.5]\n".into(), 4, "object[0].material.kd"),
        ("[[object]]\nshape = \"icosphere\"\n[object.material]\nn = -1.0\n".into(), 4, "object[0].material.n"),
        ("[[object]]\nshape = \"icosphere\"\nrings = 4\n".into(), 3, "object[0].rings"),
        ("[[object]]\nshape = \"torus\"\nminor_radius = 0.0\n".into(), 3, "object[0].minor_radius"),
        ("[[object]]\nshape = \"cube\"\n[object.transform]\nscale = [1.0, nan, 1.0]\n".into(), 4, "object[0].transform.scale"),
        ("[[object]]\nshape = \"cube\"\ncrease_deg = 200.0\n".into(), 3, "object[0].crease_deg"),
        ("[[object]]\nmesh = \"missing.obj\"\n".into(), 2, "missing.obj"),
        ("[render\nwidth = 3\n".into(), 1, ""),
    ];
    for (text, line, field) in cases {
        let e = Scene::parse(&text, "bad.toml", Path::new(".")).err().unwrap_or_else(|| panic!("accepted:\n{text}"));
        let msg = e.to_string();
        assert!(msg.contains(field), "message {msg:?} does not name {field:?}\n{text}");
        if field != "missing.obj" {
            assert!(msg.starts_with(&format!("bad.toml:{line}:")), "message {msg:?} not at line {line}\n{text}");
        }
    }
}
