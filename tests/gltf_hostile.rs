//! glTF files as real tools write them and as an attacker would: instancing and morph
//! targets drawn right (against the same geometry written plainly), the spec's forest of
//! nodes enforced, every size from the file checked before it is used, unread geometry
//! extensions refused by name, and buffers read as regular files up to their length.

use std::path::Path;

use refshade::scene::gltf::CameraChoice;
use serde_json::json;

use crate::common::refshade;
use crate::gltf::{Gltf, checksum, load, octahedron, validated};

/// The octahedron as mesh 0 (positions, normals, u16 indices), a camera looking at the
/// origin from +z and a point light: `nodes` and the scene are the caller's.
fn base() -> Gltf {
    let mut g = Gltf::new();
    let (ov, ot) = octahedron();
    let pos = g.positions(&ov);
    let nrm = g.normals(&ov);
    let idx = g.indices_u16(&ot);
    g.push(
        "meshes",
        json!({"name": "octa", "primitives": [
            {"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx}]}),
    );
    g.root["cameras"] = json!([{"type": "perspective",
        "perspective": {"yfov": 0.8, "aspectRatio": 1.0, "znear": 0.1, "zfar": 100.0}}]);
    g.root["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    g.root["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": 30.0}]}});
    g
}

/// The camera and light nodes `base` needs, appended; their indices.
fn eye_and_light(g: &mut Gltf) -> [usize; 2] {
    let cam = g.push(
        "nodes",
        json!({"camera": 0, "translation": [0.0, 0.0, 8.0]}),
    );
    let light = g.push(
        "nodes",
        json!({"translation": [2.0, 3.0, 5.0], "extensions": {"KHR_lights_punctual": {"light": 0}}}),
    );
    [cam, light]
}

/// `base` drawn once: the mesh's node, the eye and the light in the scene.
fn plain() -> Gltf {
    let mut g = base();
    g.push("nodes", json!({"mesh": 0}));
    let [c, l] = eye_and_light(&mut g);
    g.root["scenes"] = json!([{"nodes": [0, c, l]}]);
    g
}

/// A float accessor over `values` (VEC3 or VEC4 by `kind`).
fn floats(g: &mut Gltf, values: &[f32], kind: &str) -> usize {
    let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
    let view = g.view(&bytes, None, None);
    let n = if kind == "VEC4" { 4 } else { 3 };
    g.push(
        "accessors",
        json!({"bufferView": view, "componentType": 5126, "count": values.len() / n, "type": kind}),
    )
}

fn fails(dir: &Path, g: &Gltf, name: &str, needle: &str) {
    let file = format!("{name}.gltf");
    g.write_embedded(&dir.join(&file));
    let out = refshade(dir, &["render", &file, "-o", "x.png"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert!(
        err.contains(&file) && err.contains(needle),
        "{name}: {needle:?} not in {err}"
    );
    assert!(!dir.join("x.png").exists(), "{name}: nothing written");
}

const T: [[f32; 3]; 3] = [[-2.0, 0.0, 0.0], [0.0, 1.5, -1.0], [2.0, -0.5, 0.5]];
const R: [[f32; 4]; 3] = [
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.38268343, 0.0, 0.9238795],
    [0.25, 0.0, 0.0, 0.9682458],
];
const S: [[f32; 3]; 3] = [[1.0, 1.0, 1.0], [0.5, 0.5, 0.5], [0.75, -0.5, 0.75]];

/// EXT_mesh_gpu_instancing (gltf-transform's `instance`): every instance drawn at
/// `node · T·R·S`, bit-identical to the same transforms written as child nodes.
#[test]
fn instances_draw_as_the_same_transforms_written_as_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let parent = [0.0, 0.25, 0.0];
    // the instances on one node
    let mut a = base();
    let t = floats(&mut a, T.as_flattened(), "VEC3");
    let r = floats(&mut a, R.as_flattened(), "VEC4");
    let s = floats(&mut a, S.as_flattened(), "VEC3");
    a.push(
        "nodes",
        json!({"mesh": 0, "translation": parent, "extensions": {"EXT_mesh_gpu_instancing":
            {"attributes": {"TRANSLATION": t, "ROTATION": r, "SCALE": s}}}}),
    );
    let [c, l] = eye_and_light(&mut a);
    a.root["extensionsUsed"] = json!(["KHR_lights_punctual", "EXT_mesh_gpu_instancing"]);
    a.root["scenes"] = json!([{"nodes": [0, c, l]}]);
    // the same as three child nodes of a node at the parent's place
    let mut b = base();
    let kids: Vec<usize> = (0..3)
        .map(|i| {
            b.push(
                "nodes",
                json!({"mesh": 0, "translation": T[i], "rotation": R[i], "scale": S[i]}),
            )
        })
        .collect();
    let p = b.push("nodes", json!({"translation": parent, "children": kids}));
    let [c, l] = eye_and_light(&mut b);
    b.root["scenes"] = json!([{"nodes": [p, c, l]}]);
    let fa = a.write_glb(&d.join("instanced.glb"));
    let fb = b.write_glb(&d.join("nodes.glb"));
    validated(&fa);
    validated(&fb);
    let (sa, sb) = (
        load(&fa, &CameraChoice::First),
        load(&fb, &CameraChoice::First),
    );
    assert_eq!(sa.objects.len(), 3, "one object per instance");
    assert_eq!(checksum(&sa), checksum(&sb));
    // the converted TOML draws them too
    let out = refshade(d, &["convert", "instanced.glb", "-o", "i.toml"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let toml = refshade::scene::Scene::load(&d.join("i.toml")).unwrap();
    assert_eq!(checksum(&toml), checksum(&sb));
    // an instance attribute that is not a VEC3 is refused at its pointer
    let mut bad = a.clone();
    bad.root["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["SCALE"] = json!(r);
    fails(
        d,
        &bad,
        "scale",
        "/nodes/0/extensions/EXT_mesh_gpu_instancing/attributes/SCALE: accessor",
    );
}

/// Morph targets with non-zero weights are applied (`p + Σ wᵢ·dᵢ`): the same image as the
/// displaced positions written plainly.
#[test]
fn morph_weights_displace_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (ov, _) = octahedron();
    // displacements exactly representable: p + 0.5·d is exact in f32 and f64
    let disp: Vec<[f32; 3]> = ov.iter().map(|v| [v[0] * 0.5, v[1], 0.25]).collect();
    let mut a = base();
    let dt = a.positions(&disp);
    a.root["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": dt}]);
    a.root["meshes"][0]["weights"] = json!([0.0]);
    a.push("nodes", json!({"mesh": 0, "weights": [0.5]}));
    let [c, l] = eye_and_light(&mut a);
    a.root["scenes"] = json!([{"nodes": [0, c, l]}]);
    let moved: Vec<[f32; 3]> = ov
        .iter()
        .zip(&disp)
        .map(|(p, q)| [p[0] + 0.5 * q[0], p[1] + 0.5 * q[1], p[2] + 0.5 * q[2]])
        .collect();
    let mut b = Gltf::new();
    let (_, ot) = octahedron();
    let pos = b.positions(&moved);
    let nrm = b.normals(&ov);
    let idx = b.indices_u16(&ot);
    b.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx}]}),
    );
    b.root["cameras"] = a.root["cameras"].clone();
    b.root["extensionsUsed"] = a.root["extensionsUsed"].clone();
    b.root["extensions"] = a.root["extensions"].clone();
    b.push("nodes", json!({"mesh": 0}));
    let [c, l] = eye_and_light(&mut b);
    b.root["scenes"] = json!([{"nodes": [0, c, l]}]);
    let fa = a.write_glb(&d.join("morph.glb"));
    let fb = b.write_glb(&d.join("plain.glb"));
    validated(&fa);
    let (sa, sb) = (
        load(&fa, &CameraChoice::First),
        load(&fb, &CameraChoice::First),
    );
    assert_eq!(checksum(&sa), checksum(&sb));
    // zero weights: the mesh as stored (not the displaced one)
    let mut z = a.clone();
    z.root["nodes"][0]["weights"] = json!([0.0]);
    let fz = z.write_glb(&d.join("zero.glb"));
    assert_ne!(checksum(&load(&fz, &CameraChoice::First)), checksum(&sb));
}

/// §3.5.3: a node has one parent at most, and the hierarchy is a forest. A node listed
/// under two parents, or a DAG whose paths double at each of 82 levels (2⁸¹ paths), is
/// refused at once instead of drawn twice or grown until memory runs out.
#[test]
fn the_node_hierarchy_is_a_forest() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut g = base();
    g.root["nodes"] = json!([
        {"children": [1]}, {"mesh": 0}, {"children": [1], "translation": [1.0, 0.0, 0.0]}
    ]);
    g.root["scenes"] = json!([{"nodes": [0, 2]}]);
    fails(
        d,
        &g,
        "two-parents",
        "/nodes/2/children/0: node 1 is already a child of node 0",
    );
    let mut g = base();
    let nodes: Vec<_> = (0..82)
        .map(|i| {
            if i < 81 {
                json!({"children": [i + 1, i + 1]})
            } else {
                json!({"mesh": 0})
            }
        })
        .collect();
    g.root["nodes"] = json!(nodes);
    g.root["scenes"] = json!([{"nodes": [0]}]);
    let t = std::time::Instant::now();
    fails(
        d,
        &g,
        "dag",
        "/nodes/0/children/1: node 1 is already a child of node 0",
    );
    // not a timing test: a guard that the refusal came before the walk (seconds, not hours)
    assert!(t.elapsed().as_secs() < 60);
    // a scene's node that is another node's child
    let mut g = base();
    g.root["nodes"] = json!([{"children": [1]}, {"mesh": 0}]);
    g.root["scenes"] = json!([{"nodes": [0, 1]}]);
    fails(
        d,
        &g,
        "not-root",
        "/scenes/0/nodes/1: node 1 is a child of node 0",
    );
    // a cycle
    let mut g = base();
    g.root["nodes"] = json!([{"children": [1]}, {"children": [0], "mesh": 0}]);
    g.root.as_object_mut().unwrap().remove("scenes");
    fails(d, &g, "cycle", "the node hierarchy has a cycle");
}

/// Sizes from the file are checked, with checked arithmetic, before anything is allocated
/// or read: counts that overflow, counts of billions, strides below the element, sparse
/// counts past the accessor; non-finite positions refused as the OBJ reader refuses them.
#[test]
fn sizes_from_the_file_are_checked_before_they_are_used() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plain = plain();
    // positions are accessor 0 over bufferView 0 (stride 12)
    let cases: Vec<(&str, Box<dyn Fn(&mut Gltf)>, &str)> = vec![
        (
            "billions",
            Box::new(|g| g.root["accessors"][0]["count"] = json!(4_000_000_000u64)),
            "/accessors/0: 4000000000 elements of 12 bytes every 12",
        ),
        (
            "wraps",
            Box::new(|g| g.root["accessors"][0]["count"] = json!(1u64 << 62)),
            "need more than 2⁶⁴ bytes",
        ),
        (
            "stride",
            Box::new(|g| g.root["bufferViews"][0]["byteStride"] = json!(8)),
            "/bufferViews/0/byteStride: 8 bytes, less than the 12-byte elements of accessor 0",
        ),
        (
            "zero-filled",
            Box::new(|g| {
                let a = g.root["accessors"][0].as_object_mut().unwrap();
                a.remove("bufferView");
                a.insert("count".into(), json!(4_000_000_000u64));
            }),
            "/accessors/0/count: 4000000000 elements without a bufferView",
        ),
        (
            "sparse",
            Box::new(|g| {
                let si = g.view(&[0u8; 8], None, None);
                let sv = g.view(&[0u8; 24], None, None);
                g.root["accessors"][0]["sparse"] = json!({"count": 7,
                    "indices": {"bufferView": si, "componentType": 5121},
                    "values": {"bufferView": sv}});
            }),
            "/accessors/0/sparse/count: 7 substitutions in an accessor of 6 elements",
        ),
    ];
    for (name, edit, needle) in &cases {
        let mut g = plain.clone();
        edit(&mut g);
        fails(d, &g, name, needle);
    }
    // NaN and infinity in POSITION: refused, as the OBJ reader refuses them
    for (name, bad) in [("nan", f32::NAN), ("inf", f32::INFINITY)] {
        let mut g = plain.clone();
        g.bin[4..8].copy_from_slice(&bad.to_le_bytes());
        fails(
            d,
            &g,
            name,
            "/meshes/0/primitives/0/attributes/POSITION: element 0 is",
        );
    }
}

/// Valid by the spec, read by it: an accessor without a bufferView is zeros (here the base
/// of a sparse accessor that substitutes every vertex), and a scene may have no nodes.
#[test]
fn zero_filled_accessors_and_empty_scenes_are_valid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plain = plain();
    let want = checksum(&load(
        &plain.write_glb(&d.join("plain.glb")),
        &CameraChoice::First,
    ));
    let mut g = plain.clone();
    let (ov, _) = octahedron();
    let si = g.view(&[0u8, 1, 2, 3, 4, 5], None, None);
    let vals: Vec<u8> = ov.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
    let sv = g.view(&vals, None, None);
    let a = g.root["accessors"][0].as_object_mut().unwrap();
    a.remove("bufferView");
    a.insert(
        "sparse".into(),
        json!({"count": 6, "indices": {"bufferView": si, "componentType": 5121},
               "values": {"bufferView": sv}}),
    );
    let f = g.write_glb(&d.join("sparse.glb"));
    validated(&f);
    assert_eq!(checksum(&load(&f, &CameraChoice::First)), want);
    // a scene without nodes: an empty scene (the file's other scene is not drawn)
    let mut e = plain.clone();
    e.root["scenes"] = json!([{}]);
    let f = e.write_glb(&d.join("empty.glb"));
    validated(&f);
    let out = refshade(d, &["render", "empty.glb", "-o", "e.png"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("the scene has no objects"), "{err}");
    assert!(d.join("e.png").exists());
}

/// An extension that changes the geometry and that refshade does not decode is refused by
/// name — before the generic checks its compressed accessors would fail — even when only
/// used, since drawing the fallback or nothing would be a wrong image.
#[test]
fn unread_geometry_extensions_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut g = base();
    g.push("nodes", json!({"mesh": 0}));
    g.root["scenes"] = json!([{"nodes": [0]}]);
    // gltf-transform's draco output: the accessors have no bufferView, the primitive names
    // the compressed view
    let dv = g.view(&[0u8; 16], None, None);
    let p = &mut g.root["meshes"][0]["primitives"][0];
    p["extensions"] = json!({"KHR_draco_mesh_compression": {"bufferView": dv,
        "attributes": {"POSITION": 0, "NORMAL": 1}}});
    for a in 0..3 {
        g.root["accessors"][a]
            .as_object_mut()
            .unwrap()
            .remove("bufferView");
    }
    let mut required = g.clone();
    g.root["extensionsUsed"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"]);
    fails(
        d,
        &g,
        "draco-used",
        "/extensionsUsed: uses KHR_draco_mesh_compression (Draco-compressed geometry)",
    );
    required.root["extensionsUsed"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"]);
    required.root["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    fails(
        d,
        &required,
        "draco-required",
        "/extensionsRequired: requires KHR_draco_mesh_compression",
    );
}

/// A buffer is read from a regular file, up to its `byteLength`: a URI naming a device is
/// refused, and bytes past the length are neither read nor hashed.
#[test]
fn buffers_are_regular_files_read_to_their_length() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut g = base();
    g.push("nodes", json!({"mesh": 0}));
    let [c, l] = eye_and_light(&mut g);
    g.root["scenes"] = json!([{"nodes": [0, c, l]}]);
    let f = g.write_external(&d.join("ext.gltf"));
    let want = checksum(&load(&f, &CameraChoice::First));
    let hash = |s: &refshade::scene::Scene| s.inputs.files()[1].sha256.clone();
    let h0 = hash(&load(&f, &CameraChoice::First));
    // trailing bytes past byteLength: the same image and the same recorded hash
    let bin = d.join("the data.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes.extend(std::iter::repeat_n(0xAB, 1 << 20));
    std::fs::write(&bin, &bytes).unwrap();
    let s = load(&f, &CameraChoice::First);
    assert_eq!(checksum(&s), want);
    assert_eq!(hash(&s), h0, "only byteLength bytes are read and hashed");
    #[cfg(unix)]
    {
        let mut root: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
        root["buffers"][0]["uri"] = json!("/dev/zero");
        std::fs::write(d.join("dev.gltf"), root.to_string()).unwrap();
        let out = refshade(d, &["render", "dev.gltf", "-o", "x.png"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("/buffers/0/uri: cannot read /dev/zero: not a regular file"),
            "{err}"
        );
    }
}

/// A camera the glTF spec forbids is refused at the glTF's pointer, not at a line of the
/// scene text refshade makes from it, and `convert` writes nothing rather than a scene that
/// will not load.
#[test]
fn bad_cameras_are_located_in_the_gltf() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plain = plain();
    for (field, value, needle) in [
        (
            "znear",
            json!(0.0),
            "/cameras/0/perspective/znear: 0: must be a number > 0",
        ),
        (
            "zfar",
            json!(0.05),
            "/cameras/0/perspective/zfar: 0.05: must be a number > znear",
        ),
        (
            "yfov",
            json!(3.5),
            "/cameras/0/perspective/yfov: 3.5: must lie in (0, π)",
        ),
    ] {
        let mut g = plain.clone();
        g.root["cameras"][0]["perspective"][field] = value;
        fails(d, &g, field, needle);
        let out = refshade(d, &["convert", &format!("{field}.gltf"), "-o", "c.toml"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(needle) && !err.contains("camera.near"),
            "{err}"
        );
        assert!(!d.join("c.toml").exists() && !d.join("c-meshes").exists());
    }
}

/// The `gltf` fuzz target's find (2026-12-23): a primitive whose `POSITION` names an
/// accessor the file does not have made the glTF crate's own validation panic (exit 101);
/// it is refused at its pointer, exit 2, as any index out of range is.
#[test]
fn a_position_out_of_range_is_refused_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("fuzz.glb"),
        include_bytes!("data/fuzz/gltf-position-out-of-range.glb"),
    )
    .unwrap();
    let out = refshade(d, &["render", "fuzz.glb", "-o", "x.png"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("fuzz.glb: /meshes/0/primitives/0/attributes/POSITION: 0 is out of range"),
        "{err}"
    );
    assert!(!d.join("x.png").exists());
    // and the same in a file written by hand: POSITION 7 of a file with 3 accessors
    let mut g = plain();
    g.root["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(7);
    fails(
        d,
        &g,
        "position",
        "/meshes/0/primitives/0/attributes/POSITION: 7 is out of range (the file's `accessors`)",
    );
}
