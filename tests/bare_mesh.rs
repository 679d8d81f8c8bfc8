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

/// `refshade ARGS` in `dir`, which must succeed (its stderr shown when not).
fn run_ok(dir: &Path, args: &[&str]) -> std::process::Output {
    let out = refshade(dir, args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn v3(j: &serde_json::Value) -> [f64; 3] {
    serde_json::from_value(j.clone()).unwrap()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// The framing rule, checked by projecting the points through the recorded camera (a
/// pinhole, independent of refshade's code): every point inside 90% of the half-width and
/// half-height, and one exactly on that bound (the nearest such distance), seen 20° from
/// above. Tolerance 1e-9: the camera is printed in shortest round-trip form, the rest is a
/// few f64 operations on numbers of order 1.
fn assert_fills_the_frame(run: &serde_json::Value, points: &[[f64; 3]], aspect: f64) {
    let (eye, target) = (v3(&run["camera"]["eye"]), v3(&run["camera"]["target"]));
    let fov = run["camera"]["fov_y"].as_f64().unwrap();
    assert!((fov - 40f64.to_radians()).abs() < 1e-12);
    let f = unit(sub(target, eye));
    assert!(
        (-f[1] - 20f64.to_radians().sin()).abs() < 1e-12,
        "20° up: {f:?}"
    );
    let r = unit(cross(f, [0.0, 1.0, 0.0]));
    let u = cross(r, f);
    let (ty, tx) = ((fov / 2.0).tan(), (fov / 2.0).tan() * aspect);
    let reach = points
        .iter()
        .map(|p| {
            let q = sub(*p, eye);
            let z = dot(q, f);
            assert!(z > 0.0, "every point in front of the eye");
            (dot(q, r) / z / tx).abs().max((dot(q, u) / z / ty).abs())
        })
        .fold(0.0, f64::max);
    assert!(
        (reach - 0.9).abs() < 1e-9,
        "the mesh reaches 90% of the frame: {reach}"
    );
}

/// The camera's azimuth, degrees from +z towards +x.
fn azimuth(run: &serde_json::Value) -> f64 {
    let d = sub(v3(&run["camera"]["eye"]), v3(&run["camera"]["target"]));
    d[0].atan2(d[2]).to_degrees().rem_euclid(360.0)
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
        run_ok(
            dir.path(),
            &["render", &name, "-o", "a.png", "--json", "a.json"],
        );
        let a = json(&dir.path().join("a.json"));
        let toml = a["scene"]["generated_toml"]
            .as_str()
            .expect("the scene is recorded");
        assert!(toml.contains(normals), "{toml}");
        // no MTL: the default material, with its specular term
        assert!(
            toml.contains("ks = [0.3, 0.3, 0.3]") && toml.contains("n = 32.0"),
            "{toml}"
        );
        assert_eq!(with_vn, !toml.contains("crease_deg = 60.0"), "{toml}");
        let tet = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert_fills_the_frame(&a, &tet, 640.0 / 480.0);
        // something is drawn, and the recorded scene draws exactly it
        assert!(
            a["counts"]["hit_pixels"].as_u64().unwrap() > 1000,
            "{}",
            a["counts"]
        );
        std::fs::write(dir.path().join("made.toml"), toml).unwrap();
        run_ok(
            dir.path(),
            &["render", "made.toml", "-o", "b.png", "--json", "b.json"],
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
    let out = run_ok(dir.path(), &["check", "T.OBJ"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("a bare mesh, framed and lit"), "{text}");
    assert!(text.contains("kind = \"directional\""), "{text}");
    // the raster path takes it too
    run_ok(dir.path(), &["raster", "T.OBJ", "-o", "r.png"]);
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

/// The broadest side, in closed form: a one-sided vertical square facing azimuth θ has
/// front-facing area `A(φ) = cos(20°)·cos(φ − θ)` for |φ − θ| < 90° (0 behind), so the
/// rule's camera stands at the 15° step nearest θ; a square too far off its nearest step
/// by 7.5° minus a hair goes to that step, past it to the next.
#[test]
fn the_camera_stands_on_the_broadest_side() {
    let dir = tempfile::tempdir().unwrap();
    for (facing, expected) in [
        (37.0, 30.0),
        (100.0, 105.0),
        (-80.0, 285.0),
        (7.4, 0.0),
        (7.6, 15.0),
    ] {
        let t = f64::to_radians(facing);
        let (n, side) = ([t.sin(), 0.0, t.cos()], [t.cos(), 0.0, -t.sin()]);
        let c = |a: f64, b: f64| [side[0] * a + 0.001 * n[0], b, side[2] * a + 0.001 * n[2]];
        let pts = [c(-1.0, -1.0), c(1.0, -1.0), c(1.0, 1.0), c(-1.0, 1.0)];
        // counter-clockwise seen from the side the normal points to
        let mut obj: String = pts
            .iter()
            .map(|p| format!("v {} {} {}\n", p[0], p[1], p[2]))
            .collect();
        obj += "f 1 2 3\nf 1 3 4\n";
        std::fs::write(dir.path().join("sq.obj"), obj).unwrap();
        run_ok(
            dir.path(),
            &["render", "sq.obj", "-o", "sq.png", "--json", "sq.json"],
        );
        let run = json(&dir.path().join("sq.json"));
        assert!(
            (azimuth(&run) - expected).abs() < 1e-9,
            "facing {facing}°: {}",
            azimuth(&run)
        );
        assert_fills_the_frame(&run, &pts, 640.0 / 480.0);
    }
}

/// An 8-vertex cube without `vn`: the default crease angle (60°) keeps its 90° edges, so
/// every corner's normal is its face's (the faces' normals would average to a diagonal).
#[test]
fn a_bare_meshs_creases_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let mut obj = String::new();
    for i in 0..8 {
        obj += &format!("v {} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    // the six faces, counter-clockwise seen from outside (1-based indices)
    for f in [
        "1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6",
    ] {
        obj += &format!("f {f}\n");
    }
    std::fs::write(dir.path().join("cube.obj"), obj).unwrap();
    run_ok(
        dir.path(),
        &["mesh", "cube.obj", "--object", "0", "-o", "final.obj"],
    );
    let text = std::fs::read_to_string(dir.path().join("final.obj")).unwrap();
    let normals: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| l.strip_prefix("vn "))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert!(!normals.is_empty());
    for n in normals {
        let axis = n.iter().filter(|c| (c.abs() - 1.0).abs() < 1e-12).count();
        assert_eq!(axis, 1, "a face normal, not an average: {n:?}");
    }
}

/// `--set` changes the made scene by format paths: the framing follows a set size, a set
/// camera field and material win over the rule's, `check` prints the changed scene, and the
/// printed scene renders the same bits.
#[test]
fn set_changes_a_bare_meshs_scene_and_check_shows_it() {
    let dir = tempfile::tempdir().unwrap();
    tetrahedron(dir.path(), "t.obj", false);
    let sets = [
        "--set",
        "render.width=200",
        "--set",
        "render.height=300",
        "--set",
        "object.material.ks=[0.5,0.25,0]",
        "--set",
        "light.intensity=[2,2,2]",
        "--set",
        "render.model=blinn-phong",
    ];
    let mut args = vec!["render", "t.obj", "-o", "a.png", "--json", "a.json"];
    args.extend(sets);
    run_ok(dir.path(), &args);
    let a = json(&dir.path().join("a.json"));
    assert_eq!(a["image_size"], serde_json::json!([200, 300]));
    assert_eq!(a["render"]["model"], "blinn-phong");
    let tet = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    assert_fills_the_frame(&a, &tet, 200.0 / 300.0);
    let toml = a["scene"]["generated_toml"].as_str().unwrap();
    assert!(
        toml.contains("ks = [0.5,0.25,0]") && toml.contains("intensity = [2,2,2]"),
        "{toml}"
    );
    let mut args = vec!["check", "t.obj"];
    args.extend(sets);
    let out = refshade(dir.path(), &args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("changed by --set") && text.contains("ks = [0.5,0.25,0]"),
        "{text}"
    );
    std::fs::write(dir.path().join("made.toml"), toml).unwrap();
    run_ok(
        dir.path(),
        &["render", "made.toml", "-o", "b.png", "--json", "b.json"],
    );
    assert_eq!(
        a["image_sha256"],
        json(&dir.path().join("b.json"))["image_sha256"]
    );
    // a camera field set wins over the rule
    run_ok(
        dir.path(),
        &[
            "render",
            "t.obj",
            "-o",
            "c.png",
            "--json",
            "c.json",
            "--set",
            "camera.eye=[0,0,9]",
        ],
    );
    assert_eq!(
        v3(&json(&dir.path().join("c.json"))["camera"]["eye"]),
        [0.0, 0.0, 9.0]
    );
}

/// `--set` on a scene file and on the built-in scene: the same bits as the file edited by
/// hand; a bad path or value is exit 2 naming the `--set` and the field, with nothing written.
#[test]
fn set_on_a_scene_file_equals_editing_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene = "[render]\nwidth = 64\nheight = 48\n\n[[light]]\nkind = \"point\"\nposition = [2.0, 2.0, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\n[[object]]\nshape = \"icosphere\"\n";
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    let edited = scene
        .replace("width = 64", "width = 64\nmodel = \"lambert\"")
        .replace("[1.0, 1.0, 1.0]", "[0.5, 0.5, 0.5]");
    std::fs::write(dir.path().join("e.toml"), edited).unwrap();
    run_ok(
        dir.path(),
        &[
            "render",
            "s.toml",
            "-o",
            "a.png",
            "--json",
            "a.json",
            "--set",
            "render.model=lambert",
            "--set",
            "light[0].intensity=[0.5, 0.5, 0.5]",
        ],
    );
    let out = refshade(
        dir.path(),
        &["render", "e.toml", "-o", "b.png", "--json", "b.json"],
    );
    assert!(out.status.success());
    let (a, b) = (
        json(&dir.path().join("a.json")),
        json(&dir.path().join("b.json")),
    );
    assert_eq!(a["image_sha256"], b["image_sha256"]);
    // the built-in scene takes it too
    run_ok(
        dir.path(),
        &[
            "render",
            "-o",
            "d.png",
            "--json",
            "d.json",
            "--set",
            "render.width=32",
            "--set",
            "render.height=24",
        ],
    );
    assert_eq!(
        json(&dir.path().join("d.json"))["image_size"],
        serde_json::json!([32, 24])
    );
    for (set, words) in [
        ("render.widht=3", vec!["--set render.widht=3", "widht"]),
        (
            "render.width=0",
            vec!["--set render.width=0", "render.width"],
        ),
        ("render=3", vec!["render is a table"]),
        ("light[4].kind=point", vec!["light[4]", "has 1"]),
        ("render.width", vec!["PATH=VALUE"]),
    ] {
        let out = refshade(
            dir.path(),
            &["render", "s.toml", "-o", "x.png", "--set", set],
        );
        assert_eq!(out.status.code(), Some(2), "{set}");
        let err = String::from_utf8_lossy(&out.stderr);
        for w in words {
            assert!(err.contains(w), "{set}: {w:?} in {err}");
        }
        assert!(!dir.path().join("x.png").exists());
    }
}

/// A mesh whose MTL gives its material keeps it: no default material is written.
#[test]
fn a_bare_meshs_own_material_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("m.mtl"),
        "newmtl red\nKd 0.9 0.1 0.1\nKs 0.2 0.2 0.2\nNs 10\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nusemtl red\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let out = run_ok(dir.path(), &["check", "m.obj"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!text.contains("[object.material]"), "{text}");
    assert!(text.contains("crease_deg = 60.0"), "{text}");
}
