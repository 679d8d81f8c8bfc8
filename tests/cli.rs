//! The binary: outputs, exit codes, messages, and that a failed run writes nothing.

use crate::common::refshade;
use std::path::Path;

const SMALL: &str = r#"
[render]
width = 40
height = 30
[camera]
eye = [0.0, 1.0, 4.0]
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [2.0, 3.0, 3.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = 2
[object.material]
ks = [0.4, 0.4, 0.4]
n = 16.0
"#;

#[test]
fn render_writes_every_output_and_a_consistent_json() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    let o = refshade(
        d.path(),
        &[
            "render",
            "s.toml",
            "-o",
            "a.png",
            "--exr",
            "a.exr",
            "--aov",
            "aov",
            "--json",
            "a.json",
            "--threads",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "a.png",
        "a.exr",
        "a.json",
        "aov/emissive.exr",
        "aov/ambient.exr",
        "aov/diffuse.exr",
        "aov/specular.exr",
        "aov/background.exr",
        "aov/triangle_id.exr",
        "aov/object_id.exr",
        "aov/depth.exr",
        "aov/normal.exr",
    ] {
        assert!(d.path().join(f).is_file(), "{f} missing");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("a.json")).unwrap()).unwrap();
    assert_eq!(j["image_size"], serde_json::json!([40, 30]));
    assert_eq!(j["counts"]["triangles"], 320);
    // counted before the render released the scene's meshes
    assert_eq!(j["objects"][0]["triangles"], 320);
    assert!(j["objects"][0]["vertices"].as_u64().unwrap() > 0);
    assert_eq!(j["counts"]["primary_rays"], 1200);
    assert_eq!(
        j["counts"]["illumination_evaluations"],
        j["counts"]["hit_pixels"]
    );
    for k in ["load_s", "build_s", "render_s", "write_s"] {
        assert!(j["timings"][k].as_f64().unwrap() >= 0.0, "{k}");
    }
    // the BVH's own build is a part of build_s
    let bvh = j["timings"]["bvh_build_s"].as_f64().unwrap();
    assert!(bvh > 0.0 && bvh <= j["timings"]["build_s"].as_f64().unwrap());
    assert_eq!(j["plan"]["specular"], "phong");
    // the EXR holds the same floats as the JSON checksum describes, and the AOV terms plus
    // the background add up to it
    let exr = refshade::image::io::read_exr(&d.path().join("a.exr"))
        .unwrap()
        .rgb()
        .unwrap();
    assert_eq!(exr.checksum(), j["image_sha256"].as_str().unwrap());
    let term = |n: &str| {
        refshade::image::io::read_exr(&d.path().join("aov").join(n))
            .unwrap()
            .rgb()
            .unwrap()
    };
    let parts: Vec<_> = [
        "emissive.exr",
        "ambient.exr",
        "diffuse.exr",
        "specular.exr",
        "background.exr",
    ]
    .iter()
    .map(|n| term(n))
    .collect();
    for (i, p) in exr.pixels.iter().enumerate() {
        for k in 0..3 {
            let sum: f32 = parts.iter().map(|im| im.pixels[i][k]).sum();
            // each part was rounded to f32 separately: 5 roundings of values ≤ 2
            assert!(
                (sum - p[k]).abs() <= 5.0 * 2.0 * f32::EPSILON,
                "pixel {i}: {sum} vs {}",
                p[k]
            );
        }
    }
    let ids = refshade::image::io::read_exr(&d.path().join("aov/triangle_id.exr")).unwrap();
    let ids = ids.uint("id").unwrap();
    assert_eq!(
        ids.iter().filter(|i| **i != u32::MAX).count() as u64,
        j["counts"]["hit_pixels"].as_u64().unwrap()
    );
}

/// `--exr-compression none` writes the same samples as the default ZIP, uncompressed
/// (the header says so, and the file holds 4 bytes a sample); an unknown compression is a
/// usage error that writes nothing.
#[test]
fn exr_compression_none_writes_the_same_samples_uncompressed() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    for (exr, aov, extra) in [
        ("z.exr", "z", &[][..]),
        ("n.exr", "n", &["--exr-compression", "none"][..]),
    ] {
        let mut args = vec!["render", "s.toml", "--exr", exr, "--aov", aov];
        args.extend_from_slice(extra);
        let o = refshade(d.path(), &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let mut files = vec![("z.exr".to_string(), "n.exr".to_string(), 3)];
    for f in refshade::image::io::AOV_FILES {
        let channels = if f.ends_with("id.exr") || f == "depth.exr" {
            1
        } else {
            3
        };
        files.push((format!("z/{f}"), format!("n/{f}"), channels));
    }
    for (zip, none, channels) in files {
        let (zip, none) = (d.path().join(zip), d.path().join(none));
        let (a, b) = (
            refshade::image::io::read_exr(&zip).unwrap(),
            refshade::image::io::read_exr(&none).unwrap(),
        );
        let bits = |x: &refshade::image::io::ExrData| -> Vec<(String, Vec<u32>)> {
            let mut v: Vec<_> = x
                .floats
                .iter()
                .map(|(n, s)| (n.clone(), s.iter().map(|f| f.to_bits()).collect()))
                .chain(x.u32s.iter().cloned())
                .collect();
            v.sort();
            v
        };
        assert_eq!(bits(&a), bits(&b), "{}", none.display());
        let meta = exr::meta::MetaData::read_from_file(&none, false).unwrap();
        assert_eq!(
            meta.headers[0].compression,
            exr::compression::Compression::Uncompressed
        );
        let samples = 40 * 30 * channels;
        assert!(std::fs::metadata(&none).unwrap().len() >= 4 * samples as u64);
    }
    let o = refshade(
        d.path(),
        &[
            "render",
            "s.toml",
            "--exr",
            "r.exr",
            "--exr-compression",
            "rle",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.path().join("r.exr").exists());
}

#[test]
fn render_with_no_arguments_writes_the_default_scene() {
    let d = tempfile::tempdir().unwrap();
    let o = refshade(d.path(), &["render", "--width", "32", "--height", "24"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let im = image::open(d.path().join("refshade.png")).unwrap();
    assert_eq!((im.width(), im.height()), (32, 24));
}

#[test]
fn check_prints_the_plan_without_rendering() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("s.toml"),
        SMALL.replace("ks = [0.4, 0.4, 0.4]", "ks = [0.0, 0.0, 0.0]"),
    )
    .unwrap();
    let o = refshade(d.path(), &["check", "s.toml"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("specular: off (every material has ks = 0)"),
        "{out}"
    );
    assert!(out.contains("no R or H"), "{out}");
    assert!(out.contains("320 triangles"), "{out}");
    // the scene format's words, not Rust's debug names
    assert!(out.contains("viewer local,"), "{out}");
    assert!(
        out.contains(r#"shape = "icosphere", radius = 1.0, subdivisions = 2"#),
        "{out}"
    );
    assert!(out.contains(r#"normals = "file""#), "{out}");
    for debug in ["Local", "Icosphere", "File", "Smooth"] {
        assert!(!out.contains(debug), "{debug:?} in {out}");
    }
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        1,
        "check wrote a file"
    );
}

#[test]
fn mesh_writes_the_final_world_space_triangles() {
    let d = tempfile::tempdir().unwrap();
    let text = SMALL.replace("subdivisions = 2", "subdivisions = 2\ntransform = { translate = [5.0, 0.0, 0.0], scale = [2.0, 1.0, 1.0] }\nnormals = \"faceted\"");
    std::fs::write(d.path().join("s.toml"), &text).unwrap();
    let o = refshade(
        d.path(),
        &["mesh", "s.toml", "--object", "0", "-o", "m.obj"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the written OBJ, loaded as a scene object with its own normals, is the same mesh
    std::fs::write(
        d.path().join("t.toml"),
        "[[object]]\nmesh = \"m.obj\"\nnormals = \"file\"\n",
    )
    .unwrap();
    let a = refshade::scene::Scene::load(&d.path().join("s.toml")).unwrap();
    let b = refshade::scene::Scene::load(&d.path().join("t.toml")).unwrap();
    let wa = a.objects[0].mesh_in(&glam::DMat4::IDENTITY);
    let wb = &b.objects[0].mesh;
    assert_eq!(wa.triangles.len(), wb.triangles.len());
    for t in 0..wa.triangles.len() {
        let (ca, cb) = (wa.corners(t), wb.corners(t));
        for k in 0..3 {
            assert_eq!(
                ca[k], cb[k],
                "triangle {t} corner {k}: positions round-trip exactly"
            );
        }
        // normals are renormalized on reading: equal to a few ulp
        let na = wa.normals[wa.triangles[t][0] as usize];
        assert!((na - wb.normals[wb.triangles[t][0] as usize]).length() < 1e-15);
    }
    assert!(
        wa.positions.iter().all(|p| p.x > 2.9),
        "world space: translated"
    );
    let bad = refshade(
        d.path(),
        &["mesh", "s.toml", "--object", "3", "-o", "n.obj"],
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(!d.path().join("n.obj").exists());
}

/// Each bad input of the scene format: exit code 2, a message naming the file, line and
/// field, and no output file — even one that already existed is left untouched.
#[test]
fn bad_scenes_exit_2_name_the_field_and_write_nothing() {
    let cases: &[(&str, &str)] = &[
        ("[render\nwidth = 3\n", "s.toml:1"),
        ("[render]\nwidht = 3\n", "widht"),
        ("[render]\nwidth = \"x\"\n", "render.width"),
        ("[render]\nexposure = nan\n", "render.exposure"),
        (
            "[ambient]\nintensity = [-1.0, 0.0, 0.0]\n",
            "ambient.intensity",
        ),
        ("[camera]\nup = [0.0, 0.0, 0.0]\n", "camera.up"),
        ("[camera]\neye = [0.0, 0.0, 0.0]\n", "camera.target"),
        ("[camera]\neye = [0.0, 3.0, 0.0]\n", "camera.up"),
        ("[camera]\nfov_y_deg = 200.0\n", "camera.fov_y_deg"),
        (
            "[[light]]\nkind = \"directional\"\ndirection = [0.0, 0.0, 0.0]\nintensity = [1.0, 1.0, 1.0]\n",
            "light[0].direction",
        ),
        (
            "[[light]]\nkind = \"point\"\nposition = [0.0, 0.0, 0.0]\nintensity = [1.0, 1.0, 1.0]\nattenuation = [0.0, 0.0, 0.0]\n",
            "light[0].attenuation",
        ),
        (
            "[[light]]\nkind = \"spot\"\nposition = [0.0, 0.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\ncutoff_deg = 120.0\nintensity = [1.0, 1.0, 1.0]\n",
            "light[0].cutoff_deg",
        ),
        (
            "[[light]]\nkind = \"area\"\nposition = [0.0, 0.0, 0.0]\nu = [1.0, 0.0, 0.0]\nv = [1.0, 0.0, 0.0]\nsamples = [1, 1]\nintensity = [1.0, 1.0, 1.0]\n",
            "light[0].v",
        ),
        (
            "[[light]]\nkind = \"area\"\nposition = [0.0, 0.0, 0.0]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 0.0, 1.0]\nsamples = [3, 0]\nintensity = [1.0, 1.0, 1.0]\n",
            "light[0].samples",
        ),
        ("[render]\nwidth = 16385\n", "render.width"),
        ("[render]\nheight = 0\n", "render.height"),
        ("[render]\nspp = 0\n", "render.spp"),
    ];
    let d = tempfile::tempdir().unwrap();
    for (text, needle) in cases {
        std::fs::write(d.path().join("s.toml"), text).unwrap();
        std::fs::write(d.path().join("old.png"), b"precious").unwrap();
        let o = refshade(
            d.path(),
            &[
                "render", "s.toml", "-o", "old.png", "--exr", "new.exr", "--json", "new.json",
                "--aov", "aovs",
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(needle) && err.contains("s.toml"),
            "{text}: message {err:?} lacks {needle:?}"
        );
        assert_eq!(
            std::fs::read(d.path().join("old.png")).unwrap(),
            b"precious"
        );
        for f in ["new.exr", "new.json", "aovs"] {
            assert!(!d.path().join(f).exists(), "{text}: {f} was written");
        }
    }
}

#[test]
fn bad_output_paths_and_overrides_exit_2_before_rendering() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    for args in [
        vec!["render", "s.toml", "-o", "no/such/dir/a.png"],
        vec!["render", "s.toml", "-o", "s.toml"],
        vec!["render", "s.toml", "--width", "0"],
        vec!["render", "s.toml", "--spp", "0"],
        vec!["render", "s.toml", "--threads", "0"],
        vec!["render", "missing.toml"],
    ] {
        let o = refshade(d.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!String::from_utf8_lossy(&o.stderr).is_empty());
    }
    assert_eq!(
        std::fs::read_to_string(d.path().join("s.toml")).unwrap(),
        SMALL
    );
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
}

#[test]
fn raster_writes_the_same_outputs_and_counts_its_work() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    for (mode, evals_key) in [
        ("flat", "pieces"),
        ("gouraud", ""),
        ("phong", "covered_pixels"),
    ] {
        let json = format!("{mode}.json");
        let aov = format!("aov-{mode}");
        let o = refshade(
            d.path(),
            &[
                "raster",
                "s.toml",
                "--shading",
                mode,
                "--interpolation",
                "screen",
                "--exr",
                "a.exr",
                "--aov",
                &aov,
                "--json",
                &json,
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in ["triangle_id.exr", "depth.exr", "normal.exr", "specular.exr"] {
            assert!(d.path().join(&aov).join(f).is_file(), "{mode}: {f} missing");
        }
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.path().join(&json)).unwrap()).unwrap();
        assert_eq!(j["renderer"], "raster");
        assert_eq!(j["shading"], mode);
        assert_eq!(j["interpolation"], "screen");
        assert_eq!(j["precision"], "f32");
        assert_eq!(j["counts"]["triangles"], 320);
        let evals = j["counts"]["illumination_evaluations"].as_u64().unwrap();
        if evals_key.is_empty() {
            // Gouraud: one evaluation per lit vertex, fewer than the triangles' corners
            assert!(evals > 0 && evals < 3 * 320, "{evals}");
        } else {
            assert_eq!(evals, j["counts"][evals_key].as_u64().unwrap(), "{mode}");
        }
        let ids =
            refshade::image::io::read_exr(&d.path().join(&aov).join("triangle_id.exr")).unwrap();
        let covered = ids
            .uint("id")
            .unwrap()
            .iter()
            .filter(|i| **i != u32::MAX)
            .count();
        assert_eq!(
            covered as u64,
            j["counts"]["covered_pixels"].as_u64().unwrap()
        );
    }
    // a bad shading name is a usage error: exit 2, nothing written
    let o = refshade(
        d.path(),
        &["raster", "s.toml", "--shading", "wireframe", "-o", "x.png"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.path().join("x.png").exists());
}

#[test]
fn render_precision_f32_is_recorded() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    for p in ["f32", "f64"] {
        let json = format!("{p}.json");
        let o = refshade(
            d.path(),
            &["render", "s.toml", "--precision", p, "--json", &json],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.path().join(&json)).unwrap()).unwrap();
        assert_eq!(j["precision"], p);
        assert_eq!(j["renderer"], "ray-cast");
    }
    let o = refshade(
        d.path(),
        &["render", "s.toml", "--precision", "f16", "-o", "x.png"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.path().join("x.png").exists());
}

/// Malformed, truncated or binary scene, OBJ and MTL files; out-of-range faces; empty
/// meshes: each exits 2 with one message naming the file (and the line where there is
/// one), and leaves every existing file as it was. A missing MTL, a scene with no objects
/// and one with no lights are warnings, not errors.
/// A scene of one OBJ mesh, 8×6, one point light.
fn scene_for(mesh: &str) -> String {
    format!(
        "[render]\nwidth = 8\nheight = 6\n[[light]]\nkind = \"point\"\n\
         position = [0.0, 0.0, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nmesh = \"{mesh}\"\nnormals = \"smooth\"\n"
    )
}

/// One triangle with material `a` of `m.mtl`.
const TRIANGLE_OBJ: &str = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n";

#[test]
fn broken_files_exit_2_and_lose_nothing() {
    let tri = TRIANGLE_OBJ;
    let binary: Vec<u8> = (0..300u32).map(|i| (i * 151 % 256) as u8).collect();
    // (files to write, scene file, what the message must name)
    let cases: Vec<(Vec<(&str, Vec<u8>)>, &str, Vec<&str>)> = vec![
        (
            vec![("s.toml", SMALL[..SMALL.len() / 2].into())],
            "s.toml",
            vec!["s.toml:"],
        ),
        (
            vec![("s.toml", binary.clone())],
            "s.toml",
            vec!["s.toml", "UTF-8"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", binary.clone()),
            ],
            "s.toml",
            vec!["m.obj", "UTF-8"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", b"v 0 0 0\nv 1 0\n".to_vec()),
            ],
            "s.toml",
            vec!["m.obj:2"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n".to_vec()),
            ],
            "s.toml",
            vec!["m.obj:4", "out of range"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", b"v 0 0 0\n".to_vec()),
            ],
            "s.toml",
            vec!["m.obj", "no faces"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", tri.into()),
                ("m.mtl", b"newmtl a\nKd 0.5 0.5 0.5\nNs abc\n".to_vec()),
            ],
            "s.toml",
            vec!["m.mtl:3", "Ns"],
        ),
        (
            vec![
                ("s.toml", scene_for("m.obj").into()),
                ("m.obj", tri.into()),
                ("m.mtl", binary.clone()),
            ],
            "s.toml",
            vec!["m.mtl", "UTF-8"],
        ),
    ];
    for (files, scene, needles) in cases {
        let d = tempfile::tempdir().unwrap();
        for (name, bytes) in &files {
            std::fs::write(d.path().join(name), bytes).unwrap();
        }
        std::fs::write(d.path().join("old.png"), b"precious").unwrap();
        let before = std::fs::read_dir(d.path()).unwrap().count();
        for cmd in ["render", "raster"] {
            let o = refshade(
                d.path(),
                &[cmd, scene, "-o", "old.png", "--json", "new.json"],
            );
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{needles:?}: {err}");
            for n in &needles {
                assert!(err.contains(n), "message {err:?} lacks {n:?}");
            }
            assert_eq!(
                err.lines().filter(|l| l.starts_with("error")).count(),
                1,
                "{err}"
            );
            assert_eq!(
                std::fs::read(d.path().join("old.png")).unwrap(),
                b"precious"
            );
            assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), before);
        }
    }
}

/// A missing MTL, no objects and no lights are warnings; absurd sizes and outputs errors.
#[test]
fn odd_but_valid_scenes_warn_and_absurd_arguments_fail() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("m.obj"), TRIANGLE_OBJ).unwrap();
    std::fs::write(d.path().join("a.toml"), scene_for("m.obj")).unwrap();
    std::fs::write(d.path().join("b.toml"), "[render]\nwidth = 8\nheight = 6\n").unwrap();
    for (scene, warning) in [
        ("a.toml", "m.mtl does not exist"),
        ("b.toml", "no objects"),
        ("b.toml", "no lights"),
    ] {
        let o = refshade(d.path(), &["render", scene, "-o", "x.png"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{scene}: {err}");
        assert!(err.contains(warning), "{scene}: {err:?} lacks {warning:?}");
    }
    // an output path whose folder is a file; a width of 10⁸
    for args in [
        vec!["render", "a.toml", "-o", "a.toml/x.png"],
        vec!["render", "a.toml", "--width", "100000000"],
        vec!["raster", "a.toml", "--height", "100000000"],
    ] {
        let o = refshade(d.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
    }
}

/// An output in a folder that cannot be written (/sys refuses even root) fails with exit 2,
/// and the other outputs of the same run are not written either. Huge intensities give an
/// EXR of finite values and a clamped PNG.
#[test]
fn unwritable_outputs_and_huge_values() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    if Path::new("/sys").is_dir() && std::fs::write("/sys/refshade-probe", b"x").is_err() {
        for cmd in ["render", "raster"] {
            let o = refshade(
                d.path(),
                &[
                    cmd,
                    "s.toml",
                    "-o",
                    "good.png",
                    "--exr",
                    "/sys/refshade-test.exr",
                ],
            );
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{err}");
            assert!(err.contains("/sys/refshade-test.exr"), "{err}");
            assert!(
                !d.path().join("good.png").exists(),
                "{cmd}: a partial output set"
            );
        }
    }
    let huge = SMALL.replace(
        "intensity = [1.0, 1.0, 1.0]",
        "intensity = [1e30, 1e30, 1e30]",
    );
    std::fs::write(d.path().join("h.toml"), &huge).unwrap();
    for cmd in ["render", "raster"] {
        let o = refshade(d.path(), &[cmd, "h.toml", "-o", "h.png", "--exr", "h.exr"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let exr = refshade::image::io::read_exr(&d.path().join("h.exr"))
            .unwrap()
            .rgb()
            .unwrap();
        assert!(exr.pixels.iter().flatten().all(|v| v.is_finite()));
        assert!(
            exr.pixels.iter().flatten().any(|&v| v > 1e29),
            "{cmd}: the light is there"
        );
        let png = image::open(d.path().join("h.png")).unwrap().to_rgb8();
        // tone = clamp (the default): every lit pixel saturates, nothing wraps
        let lit = exr
            .pixels
            .iter()
            .zip(png.pixels())
            .filter(|(e, _)| e[0] > 1.0);
        for (_, p) in lit {
            assert_eq!(p.0[0], 255);
        }
    }
}

/// `compare`: the reference against itself (rmse 0, PSNR infinite → null in JSON), the
/// rasterizer against the reference (exit 1 above a threshold, 0 below), PNG and EXR inputs,
/// and errors (size mismatch, missing file, bad threshold) exiting 2 with no JSON written.
#[test]
fn compare_exit_codes_and_figures() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    let run = |args: &[&str]| refshade(d.path(), args);
    assert!(
        run(&["render", "s.toml", "--exr", "ref.exr", "-o", "ref.png"])
            .status
            .success()
    );
    assert!(
        run(&["raster", "s.toml", "--shading", "gouraud", "--exr", "g.exr"])
            .status
            .success()
    );
    let o = run(&["compare", "ref.exr", "ref.exr", "--json", "same.json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("same.json")).unwrap()).unwrap();
    assert_eq!(j["comparison"]["pixel"]["rmse"], 0.0);
    assert!(
        j["comparison"]["pixel"]["psnr_db"].is_null(),
        "infinite PSNR"
    );
    let o = run(&[
        "compare",
        "g.exr",
        "ref.exr",
        "--fail-above",
        "rmse=1e-9",
        "--json",
        "g.json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("g.json")).unwrap()).unwrap();
    let rmse = j["comparison"]["pixel"]["rmse"].as_f64().unwrap();
    assert!(rmse > 0.0 && rmse < 0.2, "{rmse}");
    let o = run(&[
        "compare",
        "g.exr",
        "ref.exr",
        "--fail-above",
        "rmse=0.5",
        "--fail-above",
        "max_abs=2",
    ]);
    assert!(o.status.success());
    // the PNG of the reference reads back as its 8-bit values: once both are clamped to
    // [0, 1] (the tone-mapped PSNR), every value is within half a step, 1/510, of the EXR, so
    // PSNR ≥ 10·log10(510²) = 54.15 dB
    let o = run(&["compare", "ref.png", "ref.exr", "--json", "png.json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("png.json")).unwrap()).unwrap();
    let psnr = j["comparison"]["pixel"]["psnr_db"].as_f64().unwrap();
    assert!(psnr >= 54.15, "{psnr}");
    // errors: exit 2, nothing written
    assert!(
        run(&["render", "s.toml", "--width", "20", "--exr", "small.exr"])
            .status
            .success()
    );
    for args in [
        vec!["compare", "small.exr", "ref.exr", "--json", "e.json"],
        vec!["compare", "missing.exr", "ref.exr", "--json", "e.json"],
        vec![
            "compare",
            "g.exr",
            "ref.exr",
            "--fail-above",
            "ssim",
            "--json",
            "e.json",
        ],
        vec![
            "compare",
            "g.exr",
            "ref.exr",
            "--fail-above",
            "nope=1",
            "--json",
            "e.json",
        ],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!d.path().join("e.json").exists(), "{args:?}");
    }
}

/// `compare` with AOVs: the Mach and specular figures appear, the heatmap PNG holds one panel
/// per map, the AOV metrics gate the exit code, and bad AOV inputs exit 2 leaving nothing.
#[test]
fn compare_with_aovs_heatmaps_and_aov_thresholds() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    let run = |args: &[&str]| refshade(d.path(), args);
    assert!(
        run(&["render", "s.toml", "--exr", "ref.exr", "--aov", "ref"])
            .status
            .success()
    );
    assert!(
        run(&[
            "raster",
            "s.toml",
            "--shading",
            "gouraud",
            "--exr",
            "g.exr",
            "--aov",
            "g"
        ])
        .status
        .success()
    );
    let o = run(&[
        "compare",
        "g.exr",
        "ref.exr",
        "--test-aov",
        "g",
        "--ref-aov",
        "ref",
        "--json",
        "g.json",
        "--heatmap",
        "g.png",
        "--fail-above",
        "mach_kink=1e6",
        "--fail-above",
        "missed=5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    for key in ["ssim", "flip", "mach kink", "mach band", "specular"] {
        assert!(out.contains(key), "{key} missing:\n{out}");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("g.json")).unwrap()).unwrap();
    let c = &j["comparison"];
    assert!(c["mach"]["geometric"]["excess"]["mean"].as_f64().unwrap() > 0.0);
    assert!(c["specular"]["energy_ratio"].as_f64().is_some());
    assert!(c["ssim"]["mssim"].as_f64().unwrap() < 1.0);
    assert!(j["formulas"]["rel_mse"].as_str().unwrap().contains("0.01"));
    // five panels of at least the image's width side by side
    let (w, _) = image::image_dimensions(d.path().join("g.png")).unwrap();
    let iw = image::image_dimensions(d.path().join("ref.exr"))
        .map(|x| x.0)
        .unwrap_or(0);
    assert!(w >= 5 * iw.max(200), "{w}");
    // a threshold on an AOV metric that is exceeded: exit 1
    let o = run(&[
        "compare",
        "g.exr",
        "ref.exr",
        "--test-aov",
        "g",
        "--fail-above",
        "mach_kink=0",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // errors: exit 2, neither the JSON nor the heatmap written
    std::fs::create_dir(d.path().join("empty")).unwrap();
    for args in [
        vec!["compare", "g.exr", "ref.exr", "--fail-above", "mach_kink=1"],
        vec![
            "compare",
            "g.exr",
            "ref.exr",
            "--test-aov",
            "g",
            "--fail-above",
            "missed=1",
        ],
        vec!["compare", "g.exr", "ref.exr", "--test-aov", "empty"],
        vec!["compare", "g.exr", "ref.exr", "--test-aov", "nowhere"],
        vec!["compare", "g.exr", "ref.exr", "--ppd", "0"],
    ] {
        let mut a = args.clone();
        a.extend(["--json", "e.json", "--heatmap", "e.png"]);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.starts_with("error: "), "{err}");
        assert!(
            !d.path().join("e.json").exists() && !d.path().join("e.png").exists(),
            "{a:?}"
        );
    }
    let o = run(&["compare", "g.exr", "ref.exr", "--test-aov", "empty"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("specular.exr"));
}

/// `render --truth analytic`: procedural shapes render (and say so in the JSON); a mesh file
/// is an error naming the object, exit 2, nothing written.
#[test]
fn render_truth_analytic_needs_procedural_shapes() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("s.toml"), SMALL).unwrap();
    let o = refshade(
        d.path(),
        &[
            "render", "s.toml", "--truth", "analytic", "--json", "a.json", "-o", "a.png",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("a.json")).unwrap()).unwrap();
    assert_eq!(j["truth"], "analytic");
    std::fs::write(
        d.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    std::fs::write(
        d.path().join("m.toml"),
        "[[light]]\nkind = \"directional\"\ndirection = [0.0, 0.0, -1.0]\nintensity = [1.0, 1.0, 1.0]\n[[object]]\nname = \"tri\"\nmesh = \"tri.obj\"\nnormals = \"faceted\"\n",
    )
    .unwrap();
    let o = refshade(
        d.path(),
        &["render", "m.toml", "--truth", "analytic", "-o", "m.png"],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("object 0 (tri)") && err.contains("no analytic surface"),
        "{err}"
    );
    assert!(!d.path().join("m.png").exists());
}

/// The `--long` options (and `-o` as `--output`) in some text.
fn long_options(text: &str) -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    for (i, _) in text.match_indices("--") {
        let name: String = text[i + 2..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if name.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
            out.insert(format!("--{name}"));
        }
    }
    for (i, _) in text.match_indices("-o ") {
        if i == 0 || text[..i].ends_with([' ', '[']) {
            out.insert("--output".into());
        }
    }
    out
}

/// README.md's synopsis names every option each command's `--help` lists, and no other.
#[test]
fn the_readme_synopsis_is_the_help() {
    let readme = include_str!("../README.md");
    let block = readme
        .split("## Command line\n\n```text\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("README.md's synopsis block");
    let mut by_command: std::collections::BTreeMap<String, String> = Default::default();
    let mut current = String::new();
    for line in block.lines() {
        if let Some(rest) = line.strip_prefix("refshade ") {
            current = rest.split_whitespace().next().unwrap().to_string();
        }
        // the comments after `#` explain; the options are before
        let code = line.split(" #").next().unwrap();
        let e = by_command.entry(current.clone()).or_default();
        e.push_str(code);
        e.push('\n');
    }
    assert!(by_command.len() >= 12, "{:?}", by_command.keys());
    let dir = tempfile::tempdir().unwrap();
    for (command, synopsis) in &by_command {
        let help = refshade(dir.path(), &[command, "--help"]);
        assert!(help.status.success(), "{command} --help");
        let help = String::from_utf8_lossy(&help.stdout);
        // the option lines of clap's help: "  -o, --output <FILE>" or "      --width <W>"
        let listed: String = help
            .lines()
            .filter(|l| l.trim_start().starts_with('-'))
            .map(|l| {
                let l = l.trim_start();
                let end = l.find("  ").unwrap_or(l.len());
                format!("{}\n", &l[..end])
            })
            .collect();
        let mut want = long_options(&listed);
        want.remove("--help");
        want.remove("--version");
        if want.contains("--output") && !listed.contains("-o") {
            panic!("{command}: --output without -o");
        }
        assert_eq!(
            long_options(synopsis),
            want,
            "README.md's synopsis of `refshade {command}` against its --help"
        );
    }
}
