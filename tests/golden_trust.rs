//! The golden-image workflow's trust: the inputs a manifest hashes are the files the loaders
//! read, paths that move with the suite, names from its layout, renders found by a pattern,
//! shards that are finished or refused, and a default gate that fails what it must.

use std::path::Path;

use crate::common::refshade;

fn ok(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn scene(w: u32, ks: f32) -> String {
    crate::common::icosphere_scene(w, w * 3 / 4, 2, ks, [0.05, 0.05, 0.1])
}

/// The paths of every input of every scene of a manifest.
fn input_paths(m: &serde_json::Value) -> Vec<String> {
    m["scenes"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|e| e["inputs"].as_array().unwrap().clone())
        .map(|i| i["path"].as_str().unwrap().to_string())
        .collect()
}

/// An OBJ quad whose `mtllib` names a file in another folder, and a glTF with an external
/// buffer, each under a scene.
fn suite_with_materials_and_buffers(d: &Path) {
    let s = d.join("suite");
    std::fs::create_dir_all(s.join("meshes/mats")).unwrap();
    std::fs::write(
        s.join("meshes/quad.obj"),
        "mtllib mats/custom.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nusemtl red\nf 1 2 3 4\n",
    )
    .unwrap();
    std::fs::write(
        s.join("meshes/mats/custom.mtl"),
        "newmtl red\nKd 0.8 0.1 0.1\n",
    )
    .unwrap();
    std::fs::write(
        s.join("quad.toml"),
        "[render]\nwidth = 40\nheight = 30\nmodel = \"lambert\"\n\
         [camera]\neye = [0.0, 0.0, 3.0]\nfov_y_deg = 60.0\n\
         [[light]]\nkind = \"point\"\nposition = [0.5, 0.5, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nmesh = \"meshes/quad.obj\"\nnormals = \"faceted\"\n",
    )
    .unwrap();
    // a triangle in an external buffer: 3 float3 positions
    let mut bin = Vec::new();
    for v in [[-1f32, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            bin.extend(c.to_le_bytes());
        }
    }
    std::fs::write(s.join("meshes/tri.bin"), &bin).unwrap();
    let gltf = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [-1, -1, 0], "max": [1, 1, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"uri": "tri.bin", "byteLength": 36}]
    });
    std::fs::write(s.join("meshes/tri.gltf"), gltf.to_string()).unwrap();
    std::fs::write(
        s.join("tri.toml"),
        "[render]\nwidth = 40\nheight = 30\nmodel = \"lambert\"\n\
         [camera]\neye = [0.0, 0.0, 3.0]\nfov_y_deg = 60.0\n\
         [[light]]\nkind = \"point\"\nposition = [0.5, 0.5, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nmesh = \"meshes/tri.gltf\"\nnormals = \"faceted\"\n",
    )
    .unwrap();
}

#[test]
fn the_manifest_hashes_what_the_loaders_read_by_paths_that_move_with_the_suite() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    suite_with_materials_and_buffers(d);
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    let m = json(&d.join("refs/manifest.json"));
    assert_eq!(m["complete"], true);
    let quad: Vec<&str> = m["scenes"]["quad"]["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["path"].as_str().unwrap())
        .collect();
    // the mtllib target (in its own folder), no guessed quad.mtl
    assert_eq!(
        quad,
        [
            "../suite/quad.toml",
            "../suite/meshes/quad.obj",
            "../suite/meshes/mats/custom.mtl"
        ]
    );
    let tri: Vec<&str> = m["scenes"]["tri"]["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["path"].as_str().unwrap())
        .collect();
    assert_eq!(
        tri,
        [
            "../suite/tri.toml",
            "../suite/meshes/tri.gltf",
            "../suite/meshes/tri.bin"
        ]
    );
    // nothing absolute of the machine
    let text = std::fs::read_to_string(d.join("refs/manifest.json")).unwrap();
    assert!(!text.contains(&d.display().to_string()), "{text}");
    assert!(input_paths(&m).iter().all(|p| !p.starts_with('/')));
    // from another working directory, by absolute paths: nothing to render
    let abs = |p: &str| d.join(p).display().to_string();
    let err = ok(&refshade(
        Path::new("/"),
        &["references", &abs("suite"), "-o", &abs("refs")],
    ));
    assert!(err.contains("(0 rendered, 2 unchanged)"), "{err}");
    // the suite and its references moved together: still nothing to render
    std::fs::create_dir(d.join("moved")).unwrap();
    for f in ["suite", "refs"] {
        std::fs::rename(d.join(f), d.join("moved").join(f)).unwrap();
    }
    let moved = d.join("moved");
    let err = ok(&refshade(&moved, &["references", "suite", "-o", "refs"]));
    assert!(err.contains("(0 rendered, 2 unchanged)"), "{err}");
    // an edited material and an edited buffer: those scenes again, with other images
    let before = json(&moved.join("refs/manifest.json"));
    std::fs::write(
        moved.join("suite/meshes/mats/custom.mtl"),
        "newmtl red\nKd 0.1 0.8 0.1\n",
    )
    .unwrap();
    let mut bin = std::fs::read(moved.join("suite/meshes/tri.bin")).unwrap();
    bin[24..28].copy_from_slice(&0.5f32.to_le_bytes()); // the apex's x
    std::fs::write(moved.join("suite/meshes/tri.bin"), &bin).unwrap();
    let err = ok(&refshade(&moved, &["references", "suite", "-o", "refs"]));
    assert!(err.contains("(2 rendered, 0 unchanged)"), "{err}");
    let after = json(&moved.join("refs/manifest.json"));
    for n in ["quad", "tri"] {
        assert_ne!(
            before["scenes"][n]["image_sha256"], after["scenes"][n]["image_sha256"],
            "{n}: the edit changes the image"
        );
    }
    // a bare OBJ named directly: its stem, relative paths
    let err = ok(&refshade(
        &moved,
        &["references", "suite/meshes/quad.obj", "-o", "bare"],
    ));
    assert!(err.contains("1 scenes (1 rendered"), "{err}");
    let b = json(&moved.join("bare/manifest.json"));
    assert_eq!(
        input_paths(&b),
        [
            "../suite/meshes/quad.obj",
            "../suite/meshes/mats/custom.mtl"
        ]
    );
}

#[test]
fn scenes_are_named_by_their_place_in_the_suite_and_removed_ones_pruned_on_request() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    // this repository's own scenes: two `overlapping-planes` in two folders
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let have_meshes = repo.join("../shared/meshes").is_dir();
    let scenes = if have_meshes {
        repo.join("scenes")
    } else {
        // scenes/shared/ reads ../shared/meshes, which a clone alone does not have
        let c = d.join("scenes");
        for f in crate::common::scene_files(false) {
            let rel = f.strip_prefix(repo.join("scenes")).unwrap();
            std::fs::create_dir_all(c.join(rel).parent().unwrap()).unwrap();
            std::fs::copy(&f, c.join(rel)).unwrap();
        }
        c
    };
    let out = d.join("refs");
    let err = ok(&refshade(
        d,
        &[
            "references",
            scenes.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--threads",
            "2",
        ],
    ));
    let m = json(&out.join("manifest.json"));
    let names: Vec<&String> = m["scenes"].as_object().unwrap().keys().collect();
    for n in [
        "lights/overlapping-planes",
        "experiments/overlapping-planes",
        "default",
    ] {
        assert!(names.iter().any(|x| *x == n), "{n} not in {names:?}: {err}");
        assert!(out.join(n).join("reference.exr").is_file(), "{n}");
    }
    assert_eq!(m["complete"], true);
    // a suite of our own: remove a scene, and it is listed and kept; --prune removes it
    let s = d.join("suite");
    std::fs::create_dir_all(s.join("group")).unwrap();
    std::fs::write(s.join("group/a.toml"), scene(24, 0.4)).unwrap();
    std::fs::write(s.join("b.toml"), scene(24, 0.2)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "r"]));
    assert!(d.join("r/group/a/reference.exr").is_file());
    std::fs::remove_file(s.join("group/a.toml")).unwrap();
    let err = ok(&refshade(d, &["references", "suite", "-o", "r"]));
    assert!(
        err.contains("no longer in the suite")
            && err.contains("group/a")
            && err.contains("--prune"),
        "{err}"
    );
    assert!(d.join("r/group/a/reference.exr").is_file(), "kept");
    let m = json(&d.join("r/manifest.json"));
    assert!(m["stale"]["group/a"].is_object() && m["scenes"]["group/a"].is_null());
    let err = ok(&refshade(d, &["references", "suite", "-o", "r", "--prune"]));
    assert!(err.contains("pruned 1 scenes"), "{err}");
    assert!(
        !d.join("r/group").exists(),
        "its files and emptied folders gone"
    );
    assert!(d.join("r/b/reference.exr").is_file());
    assert!(json(&d.join("r/manifest.json"))["stale"].is_null());
}

/// Writes a render of the reference image changed by `f` (pixels, width) as an EXR.
fn changed(refs: &Path, name: &str, out: &Path, f: impl Fn(&[[f32; 3]], usize) -> Vec<[f32; 3]>) {
    let im = refshade::image::io::read_exr(&refs.join(name).join("reference.exr"))
        .unwrap()
        .rgb()
        .unwrap();
    let w = im.width as usize;
    let pixels = f(&im.pixels, w);
    let im = refshade::image::Image { pixels, ..im };
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(
        out.join(format!("{name}.exr")),
        refshade::image::io::encode_rgb_exr(&im),
    )
    .unwrap();
}

fn verify(d: &Path, renders: &str, extra: &[&str]) -> (Option<i32>, String) {
    let mut a = vec!["verify", renders, "refs"];
    a.extend(extra);
    let o = refshade(d, &a);
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn the_default_gate_fails_the_four_mistakes_with_hints_and_passes_refshades_own_renders() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    std::fs::create_dir(d.join("suite")).unwrap();
    std::fs::write(d.join("suite/a.toml"), scene(96, 0.5)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    // refshade's own renders of the scene: the EXR, the (linear 8-bit) PNG, the f32
    // equation, world space
    for (dir, args) in [
        ("exr", vec!["--exr", "exr/a.exr"]),
        ("png", vec!["-o", "png/a.png"]),
        ("f32", vec!["--precision", "f32", "--exr", "f32/a.exr"]),
        ("world", vec!["--space", "world", "--exr", "world/a.exr"]),
    ] {
        std::fs::create_dir(d.join(dir)).unwrap();
        let mut a = vec!["render", "suite/a.toml"];
        a.extend(args);
        ok(&refshade(d, &a));
        let (code, out) = verify(d, dir, &[]);
        assert_eq!(code, Some(0), "{dir}: {out}");
        assert!(out.contains("1 of 1 scenes pass"), "{dir}: {out}");
    }
    // the four mistakes, each failed by default, each with its hint
    let refs = d.join("refs");
    changed(&refs, "a", &d.join("flipped"), |p, w| {
        p.chunks(w).rev().flatten().copied().collect()
    });
    changed(&refs, "a", &d.join("shifted"), |p, w| {
        (0..p.len())
            .map(|i| p[if i % w == 0 { i } else { i - 1 }])
            .collect()
    });
    changed(&refs, "a", &d.join("darker"), |p, _| {
        p.iter().map(|q| q.map(|v| v * 0.95)).collect()
    });
    // an sRGB PNG (what most renderers write), read as linear (verify's default)
    let im = refshade::image::io::read_exr(&refs.join("a/reference.exr"))
        .unwrap()
        .rgb()
        .unwrap();
    let bytes: Vec<u8> = im
        .pixels
        .iter()
        .flat_map(|p| {
            p.map(|v| {
                (refshade::metrics::flip::srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8
            })
        })
        .collect();
    std::fs::create_dir(d.join("srgb")).unwrap();
    image::RgbImage::from_raw(im.width, im.height, bytes)
        .unwrap()
        .save(d.join("srgb/a.png"))
        .unwrap();
    for (dir, hint) in [
        (
            "flipped",
            "looks vertically flipped (bottom row first): try --flip-y",
        ),
        ("shifted", "best match at (+1, +0) px"),
        ("darker", "looks 5.0% darker"),
        ("srgb", "looks sRGB-encoded: try --test-encoding srgb"),
    ] {
        let (code, out) = verify(d, dir, &["-o", &format!("v-{dir}")]);
        assert_eq!(code, Some(1), "{dir}: {out}");
        assert!(
            out.contains("default gate (no thresholds set)"),
            "{dir}: {out}"
        );
        assert!(out.contains(&format!("hint: {hint}")), "{dir}: {out}");
        let v = json(&d.join(format!("v-{dir}/verify.json")));
        let s = &v["scenes"][0];
        assert!(s["default_gate"]["above"].as_u64().unwrap() > 0, "{dir}");
        assert!(
            s["hints"]
                .as_array()
                .unwrap()
                .iter()
                .any(|h| h["message"].as_str().unwrap().contains(hint)),
            "{dir}: {s}"
        );
        let x = std::fs::read_to_string(d.join(format!("v-{dir}/junit.xml"))).unwrap();
        assert!(x.contains(&format!("hint: {hint}")), "{dir}: {x}");
    }
    // the fix the hint names passes
    let (code, out) = verify(d, "srgb", &["--test-encoding", "srgb"]);
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = verify(d, "flipped", &["--flip-y"]);
    assert_eq!(code, Some(0), "{out}");
    // thresholds replace the gate; a warning level passes with a warning; a PSNR floor fails
    let (code, out) = verify(d, "darker", &["--fail-above", "flip=0.5"]);
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = verify(
        d,
        "darker",
        &[
            "--fail-above",
            "flip=0.5",
            "--warn-above",
            "rmse=1e-4",
            "-o",
            "v-warn",
        ],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("WARN     a") && out.contains("(warning level)"),
        "{out}"
    );
    let v = json(&d.join("v-warn/verify.json"));
    assert_eq!(
        (v["summary"]["pass"].as_u64(), v["summary"]["warn"].as_u64()),
        (Some(1), Some(1))
    );
    let x = std::fs::read_to_string(d.join("v-warn/junit.xml")).unwrap();
    assert!(
        x.contains("failures=\"0\"") && x.contains("WARNING rmse"),
        "{x}"
    );
    let (code, out) = verify(d, "darker", &["--min-psnr", "80"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("psnr = ") && out.contains("< 80"), "{out}");
    // an exposure change makes the beauty-only highlight estimate negative: flagged, and it
    // fails no `missed` gate by itself
    changed(&refs, "a", &d.join("halved"), |p, _| {
        p.iter().map(|q| q.map(|v| v * 0.5)).collect()
    });
    let (code, out) = verify(d, "halved", &["--fail-above", "missed=0", "-o", "v-halved"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("not judged") && out.contains("unreliable"),
        "{out}"
    );
    let v = json(&d.join("v-halved/verify.json"));
    let spec = &v["scenes"][0]["comparison"]["specular"];
    assert_eq!(spec["estimated"], true);
    assert!(
        spec["unreliable"].as_str().unwrap().contains("negative"),
        "{spec}"
    );
}

#[test]
fn renders_are_found_by_a_pattern_in_any_extension_case_and_strays_reported() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    std::fs::create_dir_all(d.join("suite/group")).unwrap();
    std::fs::write(d.join("suite/group/bunny.toml"), scene(32, 0.5)).unwrap();
    std::fs::write(d.join("suite/cube.toml"), scene(40, 0.3)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    let copy = |from: &str, to: &str| {
        let p = d.join(to);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::copy(d.join("refs").join(from), p).unwrap();
    };
    // a renderer that writes NAME/beauty.EXR, and other files beside
    copy("group/bunny/reference.exr", "out/group/bunny/beauty.EXR");
    copy("cube/reference.exr", "out/cube/beauty.exr");
    copy("cube/aov/depth.exr", "out/cube/depth.exr");
    std::fs::write(d.join("out/cube/log.txt"), "done").unwrap();
    let (code, out) = verify(d, "out", &["--render-pattern", "{name}/beauty.exr"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("UNMATCHED cube/depth.exr"), "{out}");
    assert!(
        out.contains("UNMATCHED cube/log.txt: not a format verify reads"),
        "{out}"
    );
    // the default pattern: NAME.* with the extension in any case; a name in the wrong case
    // is missing, and the stray says which scene it nearly is
    copy("cube/reference.exr", "flat/CUBE.EXR");
    copy("group/bunny/reference.png", "flat/group/bunny.PNG");
    let (code, out) = verify(d, "flat", &[]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("PASS     group/bunny"), "{out}");
    assert!(out.contains("MISSING  cube"), "{out}");
    assert!(
        out.contains("UNMATCHED CUBE.EXR") && out.contains("scene cube differs only in case"),
        "{out}"
    );
    // a pattern that cannot work: exit 2 before anything
    let (code, out) = verify(d, "flat", &["--render-pattern", "{scene}.exr"]);
    assert_eq!(code, Some(2), "{out}");
}

#[test]
fn a_failed_shard_is_refused_by_the_merge_and_its_rerun_repairs_it() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let s = d.join("suite");
    std::fs::create_dir(&s).unwrap();
    for i in 0..6 {
        std::fs::write(s.join(format!("s{i}.toml")), scene(24 + 4 * i, 0.5)).unwrap();
    }
    // a scene that does not load, on whichever shard it hashes to
    std::fs::write(s.join("bad.toml"), "[render]\nwidth = -3\n").unwrap();
    let k_bad = refshade::golden::Shard::of("bad", 2);
    for k in 1..=2 {
        let o = refshade(
            d,
            &[
                "references",
                "suite",
                "-o",
                "refs",
                "--shard",
                &format!("{k}/2"),
            ],
        );
        assert_eq!(
            o.status.code(),
            Some(if k == k_bad { 2 } else { 0 }),
            "shard {k}"
        );
    }
    let o = refshade(d, &["references", "--merge", "-o", "refs"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("shard {k_bad}/2 is not finished")),
        "{err}"
    );
    assert!(err.contains("bad (failed:"), "{err}");
    assert!(
        err.contains(&format!(
            "refshade references suite -o refs --shard {k_bad}/2"
        )),
        "{err}"
    );
    assert!(!d.join("refs/manifest.json").exists());
    // repaired, that shard alone run again: the merge takes it, equal to an unsharded run
    std::fs::write(s.join("bad.toml"), scene(20, 0.1)).unwrap();
    let err = ok(&refshade(
        d,
        &[
            "references",
            "suite",
            "-o",
            "refs",
            "--shard",
            &format!("{k_bad}/2"),
        ],
    ));
    assert!(err.contains("of a suite of 7 scenes"), "{err}");
    ok(&refshade(d, &["references", "--merge", "-o", "refs"]));
    ok(&refshade(d, &["references", "suite", "-o", "whole"]));
    let (a, b) = (
        json(&d.join("refs/manifest.json")),
        json(&d.join("whole/manifest.json")),
    );
    let images = |m: &serde_json::Value| -> Vec<(String, String)> {
        m["scenes"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, e)| (k.clone(), e["image_sha256"].as_str().unwrap().to_string()))
            .collect()
    };
    assert_eq!(images(&a), images(&b));
    assert_eq!(a["complete"], true);
    // a shard run again after the merge: verify asks for the merge again
    std::fs::write(s.join("s0.toml"), scene(26, 0.5)).unwrap();
    let k0 = refshade::golden::Shard::of("s0", 2);
    ok(&refshade(
        d,
        &[
            "references",
            "suite",
            "-o",
            "refs",
            "--shard",
            &format!("{k0}/2"),
        ],
    ));
    std::fs::create_dir(d.join("renders")).unwrap();
    let (code, out) = verify(d, "renders", &[]);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("merge again"), "{out}");
}

#[test]
fn accepting_ratchets_tolerances_and_baselines_with_the_printed_command() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    std::fs::create_dir_all(d.join("suite/g")).unwrap();
    std::fs::write(d.join("suite/g/a.toml"), scene(64, 0.5)).unwrap();
    std::fs::write(d.join("suite/b.toml"), scene(48, 0.2)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    let refs = d.join("refs");
    // a renderer's images: Gouraud rasters (not the reference: the default gate fails them;
    // a Phong raster of the mesh is the reference to f32 precision, and passes it)
    for n in ["g/a", "b"] {
        std::fs::create_dir_all(d.join("new/g")).unwrap();
        ok(&refshade(
            d,
            &[
                "raster",
                &format!("suite/{n}.toml"),
                "--shading",
                "gouraud",
                "--exr",
                &format!("new/{n}.exr"),
            ],
        ));
    }
    let (code, out) = verify(
        d,
        "new",
        &["--write-tolerances", "tol.toml", "--margin", "0.1"],
    );
    assert_eq!(code, Some(1), "{out}");
    let tol = std::fs::read_to_string(d.join("tol.toml")).unwrap();
    assert!(
        tol.contains("[scenes.\"g/a\"]") && tol.contains("[scenes.b]"),
        "{tol}"
    );
    assert!(
        tol.contains("flip = ") && tol.contains("min_psnr = "),
        "{tol}"
    );
    // held to it, the same renders pass; a worse one fails
    let (code, out) = verify(d, "new", &["--tolerances", "tol.toml"]);
    assert_eq!(code, Some(0), "{out}");
    changed(&refs, "b", &d.join("new2"), |p, w| {
        p.chunks(w).rev().flatten().copied().collect()
    });
    std::fs::create_dir_all(d.join("new2/g")).unwrap();
    std::fs::copy(d.join("new/g/a.exr"), d.join("new2/g/a.exr")).unwrap();
    let (code, out) = verify(d, "new2", &["--tolerances", "tol.toml"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("FAIL     b") && out.contains("PASS     g/a"),
        "{out}"
    );
    // a baseline of the renderer's own earlier images: strict, and the command to accept
    let (code, out) = verify(
        d,
        "new2",
        &["--tolerances", "tol.toml", "--baseline", "new"],
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("changed against the baseline b.exr"), "{out}");
    let accept = out
        .lines()
        .find_map(|l| l.split("accept it: ").nth(1))
        .expect("an accept command")
        .to_string();
    assert_eq!(accept, "cp new2/b.exr new/b.exr");
    // g/a unchanged against its baseline: no baseline failure for it
    assert!(!out.contains("baseline g/a.exr"), "{out}");
    let sh = std::process::Command::new("sh")
        .current_dir(d)
        .args(["-c", &accept])
        .status()
        .unwrap();
    assert!(sh.success());
    let (code, out) = verify(d, "new2", &["--fail-above", "flip=1", "--baseline", "new"]);
    assert_eq!(code, Some(0), "{out}");
    // a scene with no earlier render: a warning, with the command that accepts it
    std::fs::remove_file(d.join("new/g/a.exr")).unwrap();
    let (code, out) = verify(d, "new2", &["--fail-above", "flip=1", "--baseline", "new"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("WARN     g/a")
            && out.contains("mkdir -p new/g && cp new2/g/a.exr new/g/a.exr"),
        "{out}"
    );
}

#[test]
fn the_library_verifies_as_the_command_does() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    std::fs::create_dir_all(d.join("suite/g")).unwrap();
    std::fs::write(d.join("suite/g/a.toml"), scene(48, 0.5)).unwrap();
    std::fs::write(d.join("suite/b.toml"), scene(40, 0.2)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    let refs = d.join("refs");
    // g/a is the reference itself; b is flipped
    std::fs::create_dir_all(d.join("renders/g")).unwrap();
    std::fs::copy(refs.join("g/a/reference.exr"), d.join("renders/g/a.exr")).unwrap();
    changed(&refs, "b", &d.join("renders"), |p, w| {
        p.chunks(w).rev().flatten().copied().collect()
    });
    let (code, _) = verify(d, "renders", &["-o", "out"]);
    assert_eq!(code, Some(1));
    let cli = json(&d.join("out/verify.json"));
    // the same judgement through refshade::golden::verify, no process
    let mut o = refshade::golden::verify::Options::new(d.join("renders"), refs.clone());
    o.thumbnails = true;
    let job = refshade::golden::verify::Job::new(o).unwrap();
    let results = job.run(|| {});
    let status: Vec<(String, String)> = results
        .iter()
        .map(|r| {
            let s = serde_json::to_value(r.verdict.status).unwrap();
            (r.verdict.name.clone(), s.as_str().unwrap().to_string())
        })
        .collect();
    assert_eq!(
        status,
        [("b".into(), "fail".into()), ("g/a".into(), "pass".into())]
    );
    for (i, r) in results.iter().enumerate() {
        assert_eq!(
            cli["scenes"][i]["failures"],
            serde_json::to_value(&r.verdict.failures).unwrap()
        );
        assert_eq!(r.thumbnails.len(), 3);
    }
    let files = job.outputs(&results);
    let names: Vec<&str> = files.iter().map(|f| f.0.as_str()).collect();
    assert!(names.starts_with(&["junit.xml", "verify.json", "index.html"]));
    // the files the command writes, made by the same function (times and the folders'
    // spelling aside): the failure and its hint in the JUnit case
    let junit = String::from_utf8(files[0].1.clone()).unwrap();
    assert!(
        junit.contains("default gate (no thresholds set)")
            && junit.contains("looks vertically flipped"),
        "{junit}"
    );
    // bad input is an error value, not an exit
    let e = refshade::golden::verify::Job::new(refshade::golden::verify::Options::new(
        d.join("renders"),
        d.join("suite"),
    ))
    .unwrap_err();
    assert!(e.to_string().contains("manifest"), "{e}");
}

/// `refshade ARGS` in `d`, killed (and the test failed) if it has not ended in 120 s: a
/// read without end is a hang, not a slow test.
fn refshade_within(d: &Path, args: &[&str]) -> std::process::Output {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(d)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("refshade {args:?} did not end in 120 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// A manifest or tolerance file is read only from a regular file: a crafted manifest whose
/// input names `/dev/zero` makes that scene stale (it is rendered again), not a read without
/// end, and `--tolerances /dev/zero` is refused.
#[test]
fn manifests_and_tolerances_name_only_regular_files() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    std::fs::create_dir(d.join("suite")).unwrap();
    std::fs::write(d.join("suite/a.toml"), scene(32, 0.5)).unwrap();
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    let mut m = json(&d.join("refs/manifest.json"));
    m["scenes"]["a"]["inputs"][0]["path"] = serde_json::json!("/dev/zero");
    std::fs::write(
        d.join("refs/manifest.json"),
        serde_json::to_string_pretty(&m).unwrap(),
    )
    .unwrap();
    let o = refshade_within(d, &["references", "suite", "-o", "refs"]);
    let err = ok(&o);
    let m = json(&d.join("refs/manifest.json"));
    assert_ne!(
        m["scenes"]["a"]["inputs"][0]["path"], "/dev/zero",
        "the stale entry is rendered again: {err}"
    );
    std::fs::create_dir(d.join("renders")).unwrap();
    std::fs::copy(d.join("refs/a/reference.exr"), d.join("renders/a.exr")).unwrap();
    for bad in ["/dev/zero", "."] {
        let o = refshade_within(d, &["verify", "renders", "refs", "--tolerances", bad]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains(&format!("{bad}: cannot read")), "{bad}: {err}");
    }
}
