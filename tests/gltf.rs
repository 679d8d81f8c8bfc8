//! glTF 2.0 scenes: files written here by hand (JSON and bytes laid out by this test, not by
//! refshade), read through every container, accessor kind and primitive mode; the
//! conversion's camera, lights and materials against the rules; the converted TOML and an
//! OBJ of the same mesh render the same bits; every error names the file and the pointer.
//! Where `GLTF_VALIDATOR` names Khronos' glTF-Validator (npm `gltf-validator`; `.ci/run`
//! installs it), every file written here is first shown valid by it.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;
use serde_json::{Value, json};

use crate::common::{self, refshade};

/// A glTF document under construction: the JSON's arrays and one binary buffer.
#[derive(Clone)]
pub(crate) struct Gltf {
    pub(crate) root: Value,
    pub(crate) bin: Vec<u8>,
}

impl Gltf {
    pub(crate) fn new() -> Gltf {
        Gltf {
            root: json!({"asset": {"version": "2.0", "generator": "refshade tests (by hand)"}}),
            bin: Vec::new(),
        }
    }

    /// Appends `v` to the top-level array `key`; its index.
    pub(crate) fn push(&mut self, key: &str, v: Value) -> usize {
        let arr = self.root[key].as_array_mut().map(|a| a.len());
        match arr {
            Some(n) => {
                self.root[key].as_array_mut().unwrap().push(v);
                n
            }
            None => {
                self.root[key] = json!([v]);
                0
            }
        }
    }

    /// A buffer view over `bytes` (4-byte aligned), with a stride for vertex data.
    pub(crate) fn view(
        &mut self,
        bytes: &[u8],
        stride: Option<usize>,
        target: Option<u32>,
    ) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let mut v = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.push("bufferViews", v)
    }

    pub(crate) fn positions(&mut self, p: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = p.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(12), Some(34962));
        let (lo, hi) = bounds(p);
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5126, "count": p.len(), "type": "VEC3",
                   "min": lo, "max": hi}),
        )
    }

    pub(crate) fn normals(&mut self, n: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = n.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(12), Some(34962));
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5126, "count": n.len(), "type": "VEC3"}),
        )
    }

    pub(crate) fn indices_u16(&mut self, ix: &[u16]) -> usize {
        let bytes: Vec<u8> = ix.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, None, Some(34963));
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5123, "count": ix.len(), "type": "SCALAR"}),
        )
    }

    pub(crate) fn indices_u8(&mut self, ix: &[u8]) -> usize {
        let view = self.view(ix, None, Some(34963));
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5121, "count": ix.len(), "type": "SCALAR"}),
        )
    }

    fn buffer_entry(&self, uri: Option<String>) -> Value {
        let mut b = json!({"byteLength": self.bin.len()});
        if let Some(u) = uri {
            b["uri"] = json!(u);
        }
        b
    }

    /// `.gltf` with the buffer as a `data:` URI.
    pub(crate) fn write_embedded(&self, path: &Path) -> PathBuf {
        let mut root = self.root.clone();
        let data = base64::engine::general_purpose::STANDARD.encode(&self.bin);
        root["buffers"] =
            json!(
                [self.buffer_entry(Some(format!("data:application/octet-stream;base64,{data}")))]
            );
        std::fs::write(path, serde_json::to_string_pretty(&root).unwrap()).unwrap();
        path.to_path_buf()
    }

    /// `.gltf` with the buffer in a `.bin` file beside it (a name needing a %-escape).
    pub(crate) fn write_external(&self, path: &Path) -> PathBuf {
        let mut root = self.root.clone();
        let bin = path.with_file_name("the data.bin");
        std::fs::write(&bin, &self.bin).unwrap();
        root["buffers"] = json!([self.buffer_entry(Some("the%20data.bin".into()))]);
        std::fs::write(path, serde_json::to_string_pretty(&root).unwrap()).unwrap();
        path.to_path_buf()
    }

    /// `.glb`: the JSON chunk (space-padded) and the BIN chunk (zero-padded), glTF §4.4.
    pub(crate) fn write_glb(&self, path: &Path) -> PathBuf {
        let mut root = self.root.clone();
        let mut bin = self.bin.clone();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        root["buffers"] = json!([{"byteLength": self.bin.len()}]);
        let mut j = serde_json::to_vec(&root).unwrap();
        while j.len() % 4 != 0 {
            j.push(b' ');
        }
        let total = 12 + 8 + j.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(j.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&j);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        std::fs::write(path, out).unwrap();
        path.to_path_buf()
    }
}

fn bounds(p: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for v in p {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

/// An octahedron of radius 1: 6 vertices, 8 counter-clockwise (outward) triangles.
pub(crate) fn octahedron() -> (Vec<[f32; 3]>, Vec<u16>) {
    let v = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let t = vec![
        0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5,
    ];
    (v, t)
}

/// The glTF-Validator's verdict on a file, where `GLTF_VALIDATOR` names its npm folder;
/// under CI the validator must be there.
pub(crate) fn validated(path: &Path) {
    let Some(dir) = std::env::var_os("GLTF_VALIDATOR") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set GLTF_VALIDATOR (.ci/run installs the npm package)"
        );
        return;
    };
    let script = format!(
        "const v = require('gltf-validator'); const fs = require('fs'); const path = require('path');\n\
         const f = process.argv[1];\n\
         v.validateBytes(new Uint8Array(fs.readFileSync(f)), {{\n\
           uri: f, maxIssues: 50,\n\
           externalResourceFunction: (u) => new Promise((ok, no) => fs.readFile(path.join(path.dirname(f), decodeURIComponent(u)), (e, d) => e ? no(e) : ok(new Uint8Array(d)))),\n\
         }}).then(r => {{ console.log(JSON.stringify(r.issues)); process.exit(r.issues.numErrors > 0 ? 1 : 0); }})\n\
           .catch(e => {{ console.error(e); process.exit(2); }});"
    );
    let out = std::process::Command::new("node")
        .arg("-e")
        .arg(&script)
        .arg(path)
        .env("NODE_PATH", Path::new(&dir).join("node_modules"))
        .output()
        .expect("node runs");
    assert!(
        out.status.success(),
        "glTF-Validator rejects {}: {}{}",
        path.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The scene of most tests: a hierarchy (TRS and matrix nodes, a mirrored node), every
/// primitive kind (indexed u16 and u8, non-indexed, strip, fan, sparse, quantized), a
/// perspective camera, one light of each kind and each material path.
fn full_scene() -> Gltf {
    let mut g = Gltf::new();
    let (ov, ot) = octahedron();
    let pos = g.positions(&ov);
    let nrm = g.normals(&ov);
    let idx = g.indices_u16(&ot);
    // 0: indexed u16 with normals
    g.push(
        "meshes",
        json!({"name": "octa", "primitives": [
        {"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx, "material": 0}]}),
    );
    // 1: a strip of 4 quads, non-indexed, no normals (faceted); 2 primitives
    let strip: Vec<[f32; 3]> = (0..10)
        .map(|i| [(i / 2) as f32 * 0.5 - 1.0, (i % 2) as f32 * 0.5 - 0.25, 0.0])
        .collect();
    let sp = g.positions(&strip);
    let fan: Vec<[f32; 3]> = std::iter::once([0.0, 0.0, 0.0])
        .chain((0..7).map(|k| {
            let a = k as f64 * PI / 3.0;
            [0.5 * a.cos() as f32, 0.5 * a.sin() as f32, 0.0]
        }))
        .collect();
    let fp = g.positions(&fan);
    let fi = g.indices_u8(&[0, 1, 2, 3, 4, 5, 6, 7]);
    g.push(
        "meshes",
        json!({"name": "flat", "primitives": [
        {"attributes": {"POSITION": sp}, "mode": 5, "material": 1},
        {"attributes": {"POSITION": fp}, "indices": fi, "mode": 6, "material": 2}]}),
    );
    // 2: quantized (SHORT normalized) positions with a sparse substitution of vertex 4
    let q: Vec<u8> = ov
        .iter()
        .flat_map(|v| {
            let mut e: Vec<u8> = v
                .iter()
                .flat_map(|x| ((x * 32767.0) as i16).to_le_bytes())
                .collect();
            e.extend_from_slice(&[0, 0]); // each element padded to 4 bytes (§3.6.2.4)
            e
        })
        .collect();
    let qv = g.view(&q, Some(8), Some(34962));
    let si = g.view(&[4u8], None, None);
    let sv = g.view(&[0, 0, 0, 0, 0x00, 0x60], None, None); // (0, 0, 24576/32767)
    let qa = g.push(
        "accessors",
        json!({"bufferView": qv, "componentType": 5122, "normalized": true,
        "count": 6, "type": "VEC3", "min": [-32767, -32767, -32767], "max": [32767, 32767, 24576],
        "sparse": {"count": 1, "indices": {"bufferView": si, "componentType": 5121},
                   "values": {"bufferView": sv}}}),
    );
    let qi = g.indices_u16(&ot);
    g.push(
        "meshes",
        json!({"name": "quantized", "primitives": [
        {"attributes": {"POSITION": qa}, "indices": qi, "material": 3}]}),
    );
    g.root["extensionsUsed"] = json!([
        "KHR_lights_punctual",
        "KHR_materials_specular",
        "KHR_materials_ior",
        "KHR_materials_unlit",
        "KHR_materials_emissive_strength",
        "KHR_mesh_quantization"
    ]);
    g.root["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
    g.root["materials"] = json!([
        {"name": "clay", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.3, 0.2, 1.0],
            "metallicFactor": 0.25, "roughnessFactor": 0.5}},
        {"name": "shiny", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.8, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.25},
         "extensions": {"KHR_materials_specular": {"specularFactor": 0.5,
            "specularColorFactor": [1.0, 0.5, 0.25]}, "KHR_materials_ior": {"ior": 2.0}},
         "doubleSided": true},
        {"name": "lamp", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.1, 1.0]},
         "extensions": {"KHR_materials_unlit": {}}},
        {"name": "classic", "emissiveFactor": [0.5, 0.25, 0.0],
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}},
         "extras": {"refshade": {"kd": [0.5, 0.5, 0.5], "ks": [0.25, 0.25, 0.25], "n": 16.0}}}
    ]);
    g.root["cameras"] = json!([
        {"name": "side", "type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}},
        {"name": "main", "type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.5, "znear": 0.1, "zfar": 50.0}},
        {"name": "wide", "type": "perspective", "perspective": {"yfov": 1.2, "znear": 0.05}}
    ]);
    let s30 = (15f64.to_radians().sin()) as f32;
    let c30 = (15f64.to_radians().cos()) as f32;
    let down = std::f32::consts::FRAC_1_SQRT_2;
    g.root["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"name": "bulb", "type": "point", "color": [1.0, 0.9, 0.8], "intensity": 20.0},
        {"name": "cone", "type": "spot", "intensity": 40.0, "range": 30.0,
         "spot": {"innerConeAngle": 0.3, "outerConeAngle": 0.6}},
        {"name": "sun", "type": "directional", "intensity": 2.0}
    ]}});
    g.root["nodes"] = json!([
        {"name": "root", "translation": [0.0, -0.25, 0.0], "rotation": [0.0, s30, 0.0, c30], "children": [1, 2]},
        {"name": "octa-node", "mesh": 0, "matrix": [0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.5, 0, -1.0, 0.25, 0, 1]},
        {"name": "flat-node", "mesh": 1, "translation": [1.0, 0.0, 0.25]},
        {"name": "mirror", "mesh": 0, "scale": [-0.4, 0.4, 0.4], "translation": [0.0, 0.9, 0.0]},
        {"name": "quant", "mesh": 2, "scale": [0.3, 0.3, 0.3], "translation": [0.0, -0.9, 0.5]},
        {"name": "side-cam", "camera": 0, "translation": [5.0, 0.0, 0.0]},
        {"name": "main-cam", "camera": 1, "translation": [0.0, 0.5, 5.0], "rotation": [-0.05, 0.0, 0.0, 0.99875]},
        {"name": "wide-cam", "camera": 2, "translation": [0.0, 0.0, 3.0]},
        {"name": "bulb-node", "translation": [2.0, 2.0, 3.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "cone-node", "translation": [0.0, 4.0, 0.0], "rotation": [-down, 0.0, 0.0, down],
         "extensions": {"KHR_lights_punctual": {"light": 1}}},
        {"name": "sun-node", "rotation": [-0.3, 0.2, 0.0, 0.93], "extensions": {"KHR_lights_punctual": {"light": 2}}}
    ]);
    g.root["scenes"] = json!([{"nodes": [0, 3, 4, 5, 6, 7, 8, 9, 10]}]);
    g.root["scene"] = json!(0);
    g
}

pub(crate) fn load(path: &Path, camera: &CameraChoice) -> Scene {
    match Scene::from_gltf(path, camera) {
        Ok(s) => s,
        Err(e) => panic!("{} does not load: {e}", path.display()),
    }
}

pub(crate) fn checksum(scene: &Scene) -> String {
    common::render(scene).image.checksum()
}

/// The three containers hold the same scene: the same image, and the converted TOML
/// (written by `refshade convert`) renders it bit for bit.
#[test]
fn every_container_gives_the_same_image_as_the_converted_toml() {
    let dir = tempfile::tempdir().unwrap();
    let g = full_scene();
    let files = [
        g.write_embedded(&dir.path().join("embedded.gltf")),
        g.write_external(&dir.path().join("external.gltf")),
        g.write_glb(&dir.path().join("binary.glb")),
    ];
    for f in &files {
        validated(f);
    }
    let want = checksum(&load(&files[0], &CameraChoice::First));
    // The scene's content hash is the file's (the JSON of a .gltf, the whole .glb).
    for f in &files {
        use sha2::Digest;
        let bytes = std::fs::read(f).unwrap();
        let hex: String = sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(
            load(f, &CameraChoice::First).content_hash,
            hex,
            "{}",
            f.display()
        );
    }
    for f in &files[1..] {
        assert_eq!(
            checksum(&load(f, &CameraChoice::First)),
            want,
            "{}",
            f.display()
        );
    }
    let out = refshade(
        dir.path(),
        &["convert", "binary.glb", "-o", "converted.toml"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let toml = Scene::load(&dir.path().join("converted.toml")).unwrap();
    assert_eq!(checksum(&toml), want);
    // and through the binary: the same bits as the library
    let out = refshade(
        dir.path(),
        &["render", "binary.glb", "--json", "r.json", "-o", "r.png"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(r["image_sha256"], json!(want));
    assert!(r["counts"]["hit_pixels"].as_u64().unwrap() > 10_000, "{r}");
}

/// The objects: one per placed primitive, nodes depth-first, with their world matrices.
#[test]
fn objects_follow_the_hierarchy_in_depth_first_order() {
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        &full_scene().write_glb(&dir.path().join("s.glb")),
        &CameraChoice::First,
    );
    let names: Vec<&str> = s.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "octa-node/octa",
            "flat-node/flat#0",
            "flat-node/flat#1",
            "mirror/octa",
            "quant/quantized"
        ]
    );
    // octa-node: root (T·R) · its matrix; the octahedron's +x vertex lands at
    // root · (−1 + 0.5, 0.25, 0)
    let (s15, c15) = (
        15f64.to_radians().sin() as f32 as f64,
        15f64.to_radians().cos() as f32 as f64,
    );
    let q = glam::DQuat::from_xyzw(0.0, s15, 0.0, c15).normalize();
    let root = glam::DMat4::from_rotation_translation(q, glam::DVec3::new(0.0, -0.25, 0.0));
    let want = root.transform_point3(glam::DVec3::new(-0.5, 0.25, 0.0));
    let got = s.objects[0]
        .world_from_object
        .transform_point3(glam::DVec3::X);
    assert!((got - want).length() < 1e-15, "{got} vs {want}");
    // triangles: 8 (octahedron), 8 (strip of 10), 6 (fan of 8), 8, 8
    let counts: Vec<usize> = s.objects.iter().map(|o| o.mesh.triangle_count()).collect();
    assert_eq!(counts, [8, 8, 6, 8, 8]);
    // the quantized mesh: SHORT normalized, vertex 4 replaced by the sparse (0, 0, 0x6000)
    let p = &s.objects[4].mesh.positions;
    assert!(
        p.contains(&glam::DVec3::new(0.0, 0.0, 24576.0 / 32767.0)),
        "{p:?}"
    );
    assert!(p.contains(&glam::DVec3::new(1.0, 0.0, 0.0)), "{p:?}");
    assert!(!p.contains(&glam::DVec3::new(0.0, 0.0, 1.0)));
}

/// A mirrored node (det < 0) keeps its faces outward: every geometric normal of the
/// mirrored octahedron in world space points away from its centre, and so do its normals.
#[test]
fn a_mirrored_node_keeps_its_faces_outward() {
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        &full_scene().write_glb(&dir.path().join("s.glb")),
        &CameraChoice::First,
    );
    let o = &s.objects[3];
    assert!(glam::DMat3::from_mat4(o.world_from_object).determinant() < 0.0);
    let w = o.mesh_in(&glam::DMat4::IDENTITY);
    let centre = o.world_from_object.transform_point3(glam::DVec3::ZERO);
    for t in 0..w.triangle_count() {
        let [a, b, c] = w.corners(t);
        let g = (b - a).cross(c - a);
        let out = (a + b + c) / 3.0 - centre;
        assert!(g.dot(out) > 0.0, "triangle {t} faces inward");
        for k in w.triangles[t] {
            assert!(w.normals[k as usize].dot(w.positions[k as usize] - centre) > 0.0);
        }
    }
}

/// The camera: the first perspective one in node order (the orthographic one before it is
/// passed over), at its node, looking down its −z; the image as tall as its aspect asks;
/// `--camera` by name, node name and index; `frame`; an orthographic choice refused.
#[test]
fn cameras_come_from_their_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let path = full_scene().write_glb(&dir.path().join("s.glb"));
    let s = load(&path, &CameraChoice::First);
    assert_eq!(s.camera.eye, glam::DVec3::new(0.0, 0.5, 5.0));
    assert!((s.camera.fov_y - 0.7f32 as f64).abs() < 1e-15);
    assert_eq!((s.camera.near, s.camera.far), (0.1f32 as f64, 50.0));
    assert_eq!((s.render.width, s.render.height), (640, 427));
    let q = glam::DQuat::from_xyzw(-0.05f32 as f64, 0.0, 0.0, 0.99875f32 as f64).normalize();
    let f = (s.camera.target - s.camera.eye).normalize();
    assert!((f - q * glam::DVec3::NEG_Z).length() < 1e-12, "{f}");
    for choice in ["wide", "wide-cam", "2"] {
        let s = load(&path, &CameraChoice::parse(choice));
        assert_eq!(s.camera.eye, glam::DVec3::new(0.0, 0.0, 3.0), "{choice}");
        // no zfar: FAR_FACTOR × the farthest point of the scene's sphere
        assert!(
            s.camera.far > 3.0 && s.camera.far < 20.0,
            "{}",
            s.camera.far
        );
        assert_eq!((s.render.width, s.render.height), (640, 480));
    }
    let framed = load(&path, &CameraChoice::Frame);
    assert!((framed.camera.fov_y - 40f64.to_radians()).abs() < 1e-15);
    for (choice, needle) in [
        ("side", "orthographic cameras are not supported"),
        ("7", "the file has 3 camera(s)"),
        ("nobody", "no camera or camera node of that name"),
    ] {
        let e = Scene::from_gltf(&path, &CameraChoice::parse(choice))
            .err()
            .unwrap();
        assert!(e.to_string().contains(needle), "{choice}: {e}");
    }
}

/// The lights, by the stated rules: I_p = colour · intensity / π at the node, inverse-square
/// attenuation, the spot's cone the outer angle with cos^e = 1/4 halfway, range a comment.
#[test]
fn lights_follow_the_stated_rules() {
    use refshade::shading::Emitter;
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        &full_scene().write_glb(&dir.path().join("s.glb")),
        &CameraChoice::First,
    );
    assert_eq!(s.lights.len(), 3);
    let bulb = &s.lights[0];
    let want = [
        20.0 / PI,
        0.9f32 as f64 * 20.0 / PI,
        0.8f32 as f64 * 20.0 / PI,
    ];
    assert_eq!(bulb.intensity.to_f64_array(), want);
    assert_eq!(bulb.attenuation, Some([0.0, 0.0, 1.0]));
    let Emitter::Spot {
        position,
        axis,
        cos_cutoff,
        exponent,
    } = s.lights[1].emitter
    else {
        panic!("not a spot: {:?}", s.lights[1]);
    };
    assert_eq!(position.to_dvec3(), glam::DVec3::new(0.0, 4.0, 0.0));
    // the node turns −z to −y (straight down)
    assert!((axis.y + 1.0).abs() < 1e-7, "{axis:?}");
    let (inner, outer) = (0.3f32 as f64, 0.6f32 as f64);
    assert!((cos_cutoff - outer.cos()).abs() < 1e-15);
    let mid = 0.5 * (inner.cos() + outer.cos());
    assert!((mid.powf(exponent) - 0.25).abs() < 1e-12);
    assert!(
        s.generated
            .as_ref()
            .unwrap()
            .contains("# range: not modelled")
    );
    let Emitter::Directional { direction } = s.lights[2].emitter else {
        panic!("not directional");
    };
    let q = glam::DQuat::from_xyzw(-0.3f32 as f64, 0.2f32 as f64, 0.0, 0.93f32 as f64).normalize();
    let d = direction.to_dvec3();
    assert!((d - q * glam::DVec3::NEG_Z).length() < 1e-12);
}

/// The cone's edge in the image: a plane straight below the spot is lit just inside the
/// outer angle and black just outside it.
#[test]
fn the_spot_cone_ends_at_the_outer_angle() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = Gltf::new();
    let h = 8.0f32;
    let p = g.positions(&[[-h, 0.0, -h], [h, 0.0, -h], [h, 0.0, h], [-h, 0.0, h]]);
    let n = g.normals(&[[0.0, 1.0, 0.0]; 4]);
    let i = g.indices_u16(&[0, 2, 1, 0, 3, 2]);
    g.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "indices": i}]}),
    );
    let down = std::f32::consts::FRAC_1_SQRT_2;
    g.root["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    g.root["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 1.0, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}}]}});
    g.root["cameras"] = json!([{"type": "perspective", "perspective": {"yfov": 1.2, "aspectRatio": 1.0, "znear": 0.1, "zfar": 20.0}}]);
    g.root["nodes"] = json!([
        {"mesh": 0},
        {"translation": [0.0, 1.0, 0.0], "rotation": [-down, 0.0, 0.0, down], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"camera": 0, "translation": [0.0, 3.0, 0.0], "rotation": [-down, 0.0, 0.0, down]}
    ]);
    g.root["scenes"] = json!([{"nodes": [0, 1, 2]}]);
    let path = g.write_glb(&dir.path().join("spot.glb"));
    validated(&path);
    let mut s = load(&path, &CameraChoice::First);
    s.render.width = 201;
    s.render.height = 201;
    let out = common::render(&s);
    let aov = out.aovs.as_ref().expect("aovs");
    let outer = 0.5f32 as f64;
    let (mut inside, mut outside) = (0, 0);
    for y in 0..201u32 {
        for x in 0..201u32 {
            // the pixel's point on the plane y = 0, seen from (0, 3, 0) looking down (−y),
            // up = −z: image x → world +x, image y → world +z
            let half = (0.6f32 as f64).tan() * 3.0;
            let wx = ((x as f64 + 0.5) / 201.0 * 2.0 - 1.0) * half;
            let wz = ((y as f64 + 0.5) / 201.0 * 2.0 - 1.0) * half;
            let angle = (wx.hypot(wz)).atan2(1.0);
            let lit = aov.diffuse.get(x, y).iter().any(|c| *c > 0.0);
            if angle < outer - 0.01 {
                assert!(lit, "({x}, {y}) at {angle} rad is inside the cone and dark");
                inside += 1;
            } else if angle > outer + 0.01 {
                assert!(
                    !lit,
                    "({x}, {y}) at {angle} rad is outside the cone and lit"
                );
                outside += 1;
            }
        }
    }
    assert!(inside > 1000 && outside > 1000, "{inside} {outside}");
}

/// Materials by the stated rules, `extras.refshade` exact, unlit emissive only.
#[test]
fn materials_follow_the_stated_rules() {
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        &full_scene().write_glb(&dir.path().join("s.glb")),
        &CameraChoice::First,
    );
    let f = |x: f32| x as f64;
    let clay = s.objects[0].materials[0];
    let base = [f(0.8), f(0.3), f(0.2)];
    let m = f(0.25);
    for k in 0..3 {
        assert_eq!(clay.kd.to_f64_array()[k], base[k] * (1.0 - m));
        assert_eq!(clay.ka.to_f64_array()[k], base[k] * (1.0 - m));
        let f0: f64 = ((1.5f64 - 1.0) / (1.5 + 1.0)).powi(2);
        assert!((clay.ks.to_f64_array()[k] - (f0 * (1.0 - m) + base[k] * m)).abs() < 1e-15);
    }
    // roughness 0.5: α = 0.25, n = 2/α² − 2 = 30
    assert_eq!(clay.shininess, 30.0);
    let shiny = s.objects[1].materials[0];
    let f0 = ((2.0f64 - 1.0) / 3.0).powi(2);
    let want = [f0 * 1.0 * 0.5, f0 * 0.5 * 0.5, f0 * 0.25 * 0.5];
    for k in 0..3 {
        assert!((shiny.ks.to_f64_array()[k] - want[k]).abs() < 1e-15);
    }
    assert_eq!(shiny.shininess, 2.0 / (0.0625f64 * 0.0625) - 2.0);
    let lamp = s.objects[2].materials[0];
    assert_eq!(lamp.ke.to_f64_array(), [f(0.9), f(0.8), f(0.1)]);
    assert!(lamp.kd.is_zero() && lamp.ks.is_zero() && lamp.ka.is_zero());
    let classic = s.objects[4].materials[0];
    assert_eq!(classic.kd.to_f64_array(), [0.5; 3]);
    assert_eq!(classic.ks.to_f64_array(), [0.25; 3]);
    assert_eq!(classic.shininess, 16.0);
    assert_eq!(classic.ke.to_f64_array(), [1.0, 0.5, 0.0]);
    // a double-sided material makes the scene two-sided, with a warning for the others
    assert!(s.render.two_sided);
    assert!(
        s.warnings.iter().any(|w| w.contains("double-sided")),
        "{:?}",
        s.warnings
    );
}

/// The same triangles through an OBJ written by hand and through a glTF render the same
/// bits (the converted scene with its mesh swapped for the OBJ).
#[test]
fn the_same_mesh_through_obj_and_gltf_renders_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let (v, t) = octahedron();
    let mut g = Gltf::new();
    let p = g.positions(&v);
    let n = g.normals(&v);
    let i = g.indices_u16(&t);
    g.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "indices": i}]}),
    );
    g.root["nodes"] = json!([{"mesh": 0, "rotation": [0.1, 0.2, 0.0, 0.97]}]);
    g.root["scenes"] = json!([{"nodes": [0]}]);
    let path = g.write_glb(&dir.path().join("octa.glb"));
    validated(&path);
    let mut obj = String::new();
    for p in &v {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for p in &v {
        obj += &format!("vn {} {} {}\n", p[0], p[1], p[2]);
    }
    for c in t.chunks(3) {
        let [a, b, c] = [c[0] + 1, c[1] + 1, c[2] + 1];
        obj += &format!("f {a}//{a} {b}//{b} {c}//{c}\n");
    }
    std::fs::write(dir.path().join("octa.obj"), obj).unwrap();
    let s = load(&path, &CameraChoice::First);
    let text = s.generated.clone().unwrap();
    let swapped = text.replace("octa-meshes/mesh0-0.obj", "octa.obj");
    assert_ne!(swapped, text);
    let from_obj = common::scene_in(&swapped, dir.path());
    assert_eq!(checksum(&from_obj), checksum(&s));
    // and as one object's mesh in a scene file: `mesh = "octa.glb"` against the OBJ
    let scene = |mesh: &str| {
        format!(
            "[render]\nwidth = 96\nheight = 72\n[[light]]\nkind = \"point\"\n\
             position = [2.0, 3.0, 4.0]\nintensity = [1.0, 1.0, 1.0]\n[[object]]\n{mesh}\n\
             [object.transform]\nrotate_deg = [10.0, 20.0, 0.0]\n"
        )
    };
    let a = common::scene_in(&scene("mesh = \"octa.obj\""), dir.path());
    let b = common::scene_in(&scene("mesh = \"octa.glb\"\nmesh_index = 0"), dir.path());
    assert_eq!(checksum(&a), checksum(&b));
    // the whole scene's meshes are placed by their nodes (this one is rotated)
    let c = common::scene_in(&scene("mesh = \"octa.glb\""), dir.path());
    assert_ne!(checksum(&a), checksum(&c));
}

/// `mesh = "x.glb"` in a scene file: the whole scene's meshes, a node's subtree (in its own
/// frame) or one mesh, as one object with a material per primitive; misuse is an error.
#[test]
fn a_scene_object_takes_its_mesh_from_a_gltf_file() {
    let dir = tempfile::tempdir().unwrap();
    full_scene().write_glb(&dir.path().join("s.glb"));
    let object = |pick: &str| {
        format!(
            "[[object]]\nmesh = \"s.glb\"\nnormals = \"faceted\"\n{pick}\n\
             [object.material]\nks = [0.0, 0.0, 0.0]\n"
        )
    };
    let count = |pick: &str| {
        let s = common::scene_in(&object(pick), dir.path());
        (
            s.objects[0].mesh.triangle_count(),
            s.objects[0].materials.len(),
            s,
        )
    };
    let (all, mats, _) = count("");
    assert_eq!((all, mats), (8 + 8 + 6 + 8 + 8, 5));
    let (root, _, s) = count("node = \"root\"");
    assert_eq!(root, 8 + 8 + 6);
    // the override applies over every primitive's classic material
    assert!(s.objects[0].materials.iter().all(|m| m.ks.is_zero()));
    assert_eq!(
        s.objects[0].materials[0].kd.to_f64_array()[0],
        0.8f32 as f64 * 0.75
    );
    let (one, mats, _) = count("mesh_index = 1");
    assert_eq!((one, mats), (8 + 6, 2));
    for (pick, needle) in [
        ("node = \"nobody\"", "no node named \"nobody\""),
        ("mesh_index = 9", "mesh_index 9: the file has 3 mesh(es)"),
        (
            "node = \"root\"\nmesh_index = 1",
            "give either `node` or `mesh_index`",
        ),
    ] {
        let e = Scene::parse(&object(pick), "t.toml", dir.path())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(needle), "{pick}: {e}");
    }
    let e = Scene::parse(
        "[[object]]\nshape = \"cube\"\nmesh_index = 0\n",
        "t.toml",
        dir.path(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("t.toml:3:") && e.contains("pick from a glTF mesh"),
        "{e}"
    );
    // a glTF mesh without NORMAL on every primitive and normals = "file" (the default)
    let e = Scene::parse("[[object]]\nmesh = \"s.glb\"\n", "t.toml", dir.path())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no vertex normals"), "{e}");
}

/// Bad files: exit 2, the file and the JSON pointer (or line) named, nothing written.
#[test]
fn bad_gltf_files_fail_with_the_file_and_the_pointer() {
    let dir = tempfile::tempdir().unwrap();
    let good = full_scene();
    let mut cases: Vec<(&str, Gltf, &str)> = Vec::new();
    let mut g = good.clone();
    g.root["meshes"][0]["primitives"][0]["indices"] = json!(70);
    cases.push((
        "index",
        g,
        "/meshes/0/primitives/0/indices: 70 is out of range",
    ));
    let mut g = good.clone();
    g.root["extensionsRequired"] = json!(["KHR_mesh_quantization", "KHR_draco_mesh_compression"]);
    cases.push((
        "required",
        g,
        "/extensionsRequired: requires KHR_draco_mesh_compression",
    ));
    let mut g = good.clone();
    g.root["accessors"][0]["count"] = json!(600);
    cases.push(("overrun", g, "/accessors/0: 600 elements"));
    let mut g = good.clone();
    let ix = g.indices_u16(&[0, 1, 9]);
    g.root["meshes"][0]["primitives"][0]["indices"] = json!(ix);
    cases.push((
        "vertex",
        g,
        "/meshes/0/primitives/0/indices: element 2 is vertex 9",
    ));
    let mut g = good.clone();
    g.root["materials"][3]["extras"]["refshade"]["kd"] = json!([0.5, -1.0, 0.5]);
    cases.push(("extras", g, "/materials/3/extras/refshade/kd"));
    let mut g = good.clone();
    g.root["extensions"]["KHR_lights_punctual"]["lights"][1]["spot"]["innerConeAngle"] = json!(0.9);
    cases.push(("cone", g, "spot/innerConeAngle: 0.9"));
    for (name, g, needle) in &cases {
        let file = g.write_embedded(&dir.path().join(format!("{name}.gltf")));
        let out = refshade(
            dir.path(),
            &["render", &format!("{name}.gltf"), "-o", "x.png"],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(&format!("{name}.gltf")) && err.contains(needle),
            "{name}: {err}"
        );
        assert!(!dir.path().join("x.png").exists());
        let _ = file;
    }
    // a missing external buffer, JSON that does not parse, a GLB cut short
    good.write_external(&dir.path().join("gone.gltf"));
    std::fs::remove_file(dir.path().join("the data.bin")).unwrap();
    std::fs::write(
        dir.path().join("syntax.gltf"),
        "{\n  \"asset\": {\"version\": \"2.0\"},\n  oops\n}",
    )
    .unwrap();
    let glb = good.write_glb(&dir.path().join("whole.glb"));
    let bytes = std::fs::read(&glb).unwrap();
    std::fs::write(dir.path().join("cut.glb"), &bytes[..bytes.len() / 2]).unwrap();
    for (file, needle) in [
        ("gone.gltf", "/buffers/0/uri: cannot read"),
        ("syntax.gltf", "syntax.gltf:3: not glTF JSON"),
        ("cut.glb", "cut.glb: not a glTF file"),
    ] {
        let out = refshade(dir.path(), &["convert", file, "-o", "c.toml"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(needle), "{file}: {err}");
        assert!(!dir.path().join("c.toml").exists());
    }
}

/// A scene without lights or cameras: framed and lit by the bare-mesh rules, with a warning.
#[test]
fn a_gltf_without_camera_or_lights_is_framed_and_lit_by_the_rules() {
    let dir = tempfile::tempdir().unwrap();
    let (v, t) = octahedron();
    let mut g = Gltf::new();
    let p = g.positions(&v);
    let i = g.indices_u16(&t);
    g.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": p}, "indices": i}]}),
    );
    g.root["nodes"] = json!([{"mesh": 0}]);
    let path = g.write_embedded(&dir.path().join("bare.gltf"));
    validated(&path);
    let s = load(&path, &CameraChoice::First);
    assert_eq!(s.camera.target, glam::DVec3::ZERO);
    assert_eq!(s.lights.len(), 1);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("no KHR_lights_punctual lights"))
    );
    assert!(common::render(&s).counts.hit_pixels > 1000);
}

/// A `.glb` exported by a modelling tool: Blender's own glTF exporter (`blender` on PATH;
/// `.ci/run` installs it, and under CI it must be there) writes a scene with a camera and a
/// light of each kind; `render` and `report` take it as it is.
#[test]
fn a_blender_export_renders_and_reports() {
    let blender = std::env::var_os("BLENDER").unwrap_or_else(|| "blender".into());
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/blender_scene.py");
    let glb = dir.path().join("blender.glb");
    let made = std::process::Command::new(&blender)
        .args(["-b", "--factory-startup", "--python"])
        .arg(&script)
        .arg("--")
        .arg(&glb)
        .output();
    let ok = made.as_ref().is_ok_and(|o| o.status.success()) && glb.exists();
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have Blender (.ci/run installs it): {:?}",
            made.map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        );
        eprintln!("skipped: no Blender with its glTF exporter");
        return;
    }
    validated(&glb);
    let s = load(&glb, &CameraChoice::First);
    // Blender's z-up (6, −8, 4) is glTF's y-up (6, 4, 8); 960×540 is aspect 16:9
    assert!(
        (s.camera.eye - glam::DVec3::new(6.0, 4.0, 8.0)).length() < 1e-5,
        "{:?}",
        s.camera
    );
    assert_eq!((s.render.width, s.render.height), (640, 360));
    let kinds: Vec<&str> = s.lights.iter().map(|l| l.kind_name()).collect();
    assert_eq!(kinds, ["point", "spot", "directional"]);
    assert_eq!(s.objects.len(), 3);
    // the camera tracks the sphere at the origin: the image's centre pixel sees it
    let out = common::render(&s);
    let aov = out.aovs.as_ref().unwrap();
    let centre = (s.render.height / 2 * s.render.width + s.render.width / 2) as usize;
    assert_eq!(aov.object_id[centre], 0, "the sphere is object 0");
    assert!(
        out.counts.hit_pixels > 640 * 360 / 2,
        "{}",
        out.counts.hit_pixels
    );
    let run = refshade(
        dir.path(),
        &[
            "report",
            "blender.glb",
            "-o",
            "report",
            "--width",
            "160",
            "--height",
            "90",
        ],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(dir.path().join("report/index.html").exists());
}

/// What is not modelled is said once: textures (naming each material's), an extension used
/// but not read, a blended material; and an image size whose aspect is not the camera's.
#[test]
fn what_is_not_modelled_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = full_scene();
    let mut png = Vec::new();
    image::RgbImage::new(1, 1)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let view = g.view(&png, None, None);
    // the textured primitive has the texture coordinates a texture needs
    let uv: Vec<u8> = (0..12).flat_map(|_| 0.5f32.to_le_bytes()).collect();
    let uvv = g.view(&uv, Some(8), Some(34962));
    let uva = g.push(
        "accessors",
        json!({"bufferView": uvv, "componentType": 5126, "count": 6, "type": "VEC2"}),
    );
    g.root["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(uva);
    g.root["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    g.root["textures"] = json!([{"source": 0}]);
    g.root["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    g.root["materials"][0]["normalTexture"] = json!({"index": 0});
    g.root["materials"][1]["alphaMode"] = json!("BLEND");
    g.root["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push(json!("KHR_materials_clearcoat"));
    g.root["materials"][3]["extensions"]["KHR_materials_clearcoat"] =
        json!({"clearcoatFactor": 1.0});
    let path = g.write_glb(&dir.path().join("w.glb"));
    validated(&path);
    let out = refshade(
        dir.path(),
        &[
            "render", "w.glb", "-o", "w.png", "--width", "100", "--height", "100",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for needle in [
        "textures ignored (refshade shades constant coefficients): material \"clay\": baseColorTexture, normalTexture",
        "extensions ignored (not read by refshade): KHR_materials_clearcoat",
        "alphaMode ignored (drawn opaque): material \"shiny\"",
        "the camera was made for aspect 1.5000",
    ] {
        assert!(err.contains(needle), "{needle:?} not in {err}");
    }
    // --camera belongs to glTF scenes
    std::fs::write(dir.path().join("s.toml"), "[[object]]\nshape = \"cube\"\n").unwrap();
    let out = refshade(dir.path(), &["render", "s.toml", "--camera", "main"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("only a glTF scene"));
}

/// `references` takes glTF scenes as it takes scene files.
#[test]
fn a_reference_set_takes_a_gltf_scene() {
    let dir = tempfile::tempdir().unwrap();
    full_scene().write_glb(&dir.path().join("s.glb"));
    let out = refshade(dir.path(), &["references", "s.glb", "-o", "refs"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("refs/s/reference.exr").exists());
}
