//! A bare mesh is a scene: `refshade render model.obj` frames and lights it by the stated
//! rules, records the scene it made, and that scene renders the same image.

use std::path::Path;

use crate::common::refshade;

/// A tetrahedron, with or without `vn` lines (then with them on every corner).
fn tetrahedron(dir: &Path, name: &str, with_vn: bool) -> std::path::PathBuf {
    let mut obj = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n");
    if with_vn {
        obj += "vn -0.577 -0.577 -0.577\nvn 1 0 0\nvn 0 1 0\nvn 0 0 1\n";
        obj += "f 1//1 3//3 2//2\nf 1//1 2//2 4//4\nf 1//1 4//4 3//3\nf 2//2 3//3 4//4\n";
    } else {
        obj += "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    }
    let p = dir.join(name);
    std::fs::write(&p, obj).unwrap();
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_bare_obj_renders_and_its_recorded_scene_renders_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    for (with_vn, normals) in [
        (false, "normals = \"smooth\""),
        (true, "normals = \"file\""),
    ] {
        let name = format!("tet{}.obj", with_vn as u8);
        tetrahedron(dir.path(), &name, with_vn);
        let out = refshade(
            dir.path(),
            &["render", &name, "-o", "a.png", "--json", "a.json"],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let a = json(&dir.path().join("a.json"));
        let toml = a["scene"]["generated_toml"]
            .as_str()
            .expect("the scene is recorded");
        assert!(toml.contains(normals), "{toml}");
        // the framing rule: the box's centre is looked at, from 30° right of +z, 20° up
        let target: Vec<f64> = serde_json::from_value(a["camera"]["target"].clone()).unwrap();
        assert_eq!(target, [0.5, 0.5, 0.5]);
        let eye: Vec<f64> = serde_json::from_value(a["camera"]["eye"].clone()).unwrap();
        let d: Vec<f64> = (0..3).map(|k| eye[k] - target[k]).collect();
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        assert!((d[1] / len - 20f64.to_radians().sin()).abs() < 1e-12);
        assert!((d[0].atan2(d[2]) - 30f64.to_radians()).abs() < 1e-12);
        // something is drawn, and the recorded scene draws exactly it
        assert!(
            a["counts"]["hit_pixels"].as_u64().unwrap() > 1000,
            "{}",
            a["counts"]
        );
        std::fs::write(dir.path().join("made.toml"), toml).unwrap();
        let out = refshade(
            dir.path(),
            &["render", "made.toml", "-o", "b.png", "--json", "b.json"],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let b = json(&dir.path().join("b.json"));
        assert_eq!(a["image_sha256"], b["image_sha256"]);
        assert_eq!(
            a["scene"]["sha256"], b["scene"]["sha256"],
            "the hash is the text's"
        );
    }
}

#[test]
fn check_prints_the_scene_made_for_a_bare_mesh() {
    let dir = tempfile::tempdir().unwrap();
    tetrahedron(dir.path(), "T.OBJ", false);
    let out = refshade(dir.path(), &["check", "T.OBJ"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("a bare mesh, framed and lit"), "{text}");
    assert!(text.contains("kind = \"directional\""), "{text}");
    // the raster path takes it too
    let out = refshade(dir.path(), &["raster", "T.OBJ", "-o", "r.png"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_broken_bare_mesh_is_an_error_naming_its_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    )
    .unwrap();
    let out = refshade(dir.path(), &["render", "bad.obj", "-o", "x.png"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.obj:4"), "{err}");
    assert!(
        !err.contains("mesh of object"),
        "no generated-scene context: {err}"
    );
    assert!(!dir.path().join("x.png").exists());
}
