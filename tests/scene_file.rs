//! Scene files: everything in scenes/ loads and renders cleanly; invalid values are refused
//! with the line and the field.

use std::path::{Path, PathBuf};

use refshade::raycast::{RayCastOptions, Space, render};
use refshade::scene::Scene;

fn scene_files() -> Vec<PathBuf> {
    crate::common::scene_files(true)
}

/// Every scene renders (at a small size) with no NaN or Inf in the image or any AOV. Scenes
/// under scenes/shared/ need ../shared/meshes and are skipped where it is absent.
#[test]
fn every_scene_renders_without_nan_or_inf() {
    let files = scene_files();
    assert!(files.len() >= 20, "only {} scenes", files.len());
    let shared = crate::common::shared_meshes();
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
        let out = render(
            &s,
            &RayCastOptions {
                aovs: true,
                space: Space::View,
                progress: false,
                precision: refshade::raycast::Precision::F64,
            },
        );
        let a = out.aovs.unwrap();
        for (name, im) in [
            ("image", &out.image),
            ("emissive", &a.emissive),
            ("ambient", &a.ambient),
            ("diffuse", &a.diffuse),
            ("specular", &a.specular),
            ("normal", &a.normal),
            ("background", &a.background),
        ] {
            assert_eq!(
                im.non_finite_count(),
                0,
                "{}: NaN/Inf in {name}",
                f.display()
            );
            assert!(
                im.pixels
                    .iter()
                    .flatten()
                    .all(|v| *v >= 0.0 || name == "normal"),
                "{}: negative {name}",
                f.display()
            );
        }
        assert!(
            a.depth.iter().all(|d| d.is_finite() || *d == f32::INFINITY),
            "{}: depth",
            f.display()
        );
        assert!(
            out.counts.hit_pixels > 0,
            "{}: nothing visible",
            f.display()
        );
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
    let light =
        "[[light]]\nkind = \"point\"\nposition = [1.0, 1.0, 1.0]\nintensity = [1.0, 1.0, 1.0]\n";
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
        ("[[object]]\nshape = \"cube\"\n[object.transform]\nmatrix = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.5, 1.0]]\n".into(), 4, "object[0].transform.matrix"),
        ("[[object]]\nshape = \"cube\"\n[object.transform]\nmatrix = [[1.0, 0.0, 0.0, nan], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]\n".into(), 4, "object[0].transform.matrix"),
        ("[[object]]\nshape = \"cube\"\n[object.transform]\nmatrix = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]\nscale = [2.0, 2.0, 2.0]\n".into(), 5, "object[0].transform.scale"),
        ("[[object]]\nmesh = \"missing.obj\"\n".into(), 2, "missing.obj"),
        ("[render\nwidth = 3\n".into(), 1, ""),
    ];
    for (text, line, field) in cases {
        let e = Scene::parse(&text, "bad.toml", Path::new("."))
            .err()
            .unwrap_or_else(|| panic!("accepted:\n{text}"));
        let msg = e.to_string();
        assert!(
            msg.contains(field),
            "message {msg:?} does not name {field:?}\n{text}"
        );
        if field != "missing.obj" {
            assert!(
                msg.starts_with(&format!("bad.toml:{line}:")),
                "message {msg:?} not at line {line}\n{text}"
            );
        }
    }
}

/// `transform.matrix` (an addition) is `M` row by row: the same matrix as the TRS fields
/// give, so the same image bit for bit.
#[test]
fn a_transform_matrix_equals_its_trs() {
    let (s, r, t) = ([1.5, 0.5, 2.0], [10.0, 20.0, 30.0], [0.25, -0.5, 1.0]);
    let m = refshade::geometry::model_matrix(s.into(), r.into(), t.into());
    let rows = m.transpose().to_cols_array_2d();
    let row = |x: [f64; 4]| format!("[{:?}, {:?}, {:?}, {:?}]", x[0], x[1], x[2], x[3]);
    let base = "[render]\nwidth = 64\nheight = 48\n[[light]]\nkind = \"point\"\nposition = [2.0, 3.0, 4.0]\nintensity = [1.0, 1.0, 1.0]\n[[object]]\nshape = \"torus\"\n[object.transform]\n";
    let trs = format!("{base}scale = {s:?}\nrotate_deg = {r:?}\ntranslate = {t:?}\n");
    let mat = format!(
        "{base}matrix = [{}, {}, {}, {}]\n",
        row(rows[0]),
        row(rows[1]),
        row(rows[2]),
        row(rows[3])
    );
    let (a, b) = (crate::common::scene(&trs), crate::common::scene(&mat));
    assert_eq!(
        a.objects[0].world_from_object,
        b.objects[0].world_from_object
    );
    assert_eq!(
        crate::common::render(&a).image.checksum(),
        crate::common::render(&b).image.checksum()
    );
}

/// OBJ + MTL: polygons split as fans (0, k, k+1) in face order, negative indices, materials
/// per `usemtl`, the scene's `[object.material]` overriding the MTL field by field; a
/// vertex shared across a texture seam stays one vertex for smoothing even with weld = false.
#[test]
fn obj_fans_materials_and_overrides() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("m.mtl"),
        "newmtl red\nKa 0.1 0.2 0.3\nKd 0.9 0.1 0.1\nNs 33\nnewmtl blue\nKd 0.1 0.1 0.9\nKs 0.5 0.5 0.5\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1.3 0.8 0\nv 0.5 1.4 0\nv -0.3 0.8 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
usemtl red\nf 1/1 2/2 3/3 4/4 5/1\nusemtl blue\nf -5/4 -1/2 -2/3\n",
    )
    .unwrap();
    let text = "[[object]]\nmesh = \"m.obj\"\nnormals = \"smooth\"\nweld = false\n[object.material]\nka = [0.5, 0.5, 0.5]\n";
    let s = Scene::parse(text, "t.toml", d.path()).unwrap();
    let o = &s.objects[0];
    let tris: Vec<[glam::DVec3; 3]> = (0..o.mesh.triangle_count())
        .map(|t| o.mesh.corners(t))
        .collect();
    let v = |i: usize| {
        [
            glam::DVec3::ZERO,
            glam::DVec3::X,
            glam::DVec3::new(1.3, 0.8, 0.0),
            glam::DVec3::new(0.5, 1.4, 0.0),
            glam::DVec3::new(-0.3, 0.8, 0.0),
        ][i]
    };
    assert_eq!(
        tris,
        vec![
            [v(0), v(1), v(2)],
            [v(0), v(2), v(3)],
            [v(0), v(3), v(4)],
            [v(0), v(4), v(3)]
        ]
    );
    let red = &o.materials[o.mesh.material_ids[0] as usize];
    let blue = &o.materials[o.mesh.material_ids[3] as usize];
    assert_eq!(red.ka.to_f64_array(), [0.5; 3], "the scene overrides Ka");
    assert_eq!(red.kd.to_f64_array(), [0.9, 0.1, 0.1], "Kd from the MTL");
    assert_eq!(red.shininess, 33.0);
    assert_eq!(blue.ks.to_f64_array(), [0.5; 3]);
    assert_eq!(blue.shininess, 1.0, "no Ns: the format's default");
    // v1 is used with vt 1 and vt 4 (a seam): still one vertex for the red fan
    let first = o.mesh.triangles[0][0];
    assert_eq!(o.mesh.triangles[1][0], first);
    assert_eq!(o.mesh.triangles[2][0], first);

    std::fs::remove_file(d.path().join("m.mtl")).unwrap();
    let s = Scene::parse(text, "t.toml", d.path()).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("MTL")),
        "{:?}",
        s.warnings
    );
    assert_eq!(
        s.objects[0].materials[0].kd.to_f64_array(),
        [0.8; 3],
        "defaults without the MTL"
    );

    std::fs::write(
        d.path().join("bad.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n",
    )
    .unwrap();
    let e = Scene::parse(
        "[[object]]\nmesh = \"bad.obj\"\nnormals = \"faceted\"\n",
        "t.toml",
        d.path(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("bad.obj:4") && e.contains("out of range"), "{e}");
    std::fs::write(
        d.path().join("nan.obj"),
        "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let e = Scene::parse(
        "[[object]]\nmesh = \"nan.obj\"\nnormals = \"faceted\"\n",
        "t.toml",
        d.path(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("nan.obj:2") && e.contains("finite"), "{e}");
}
