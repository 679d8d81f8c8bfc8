//! Property: any glTF the reader accepts renders the same bits as the TOML `refshade convert`
//! writes for it (the scene text plus its meshes as OBJ files, read back from disk).
//!
//! proptest writes random documents within the reader's domain — arbitrary f32 vertex
//! positions and normals, every index type and primitive mode, a forest of TRS and matrix
//! nodes (mirrors included), instancing, a morph target with a weight, a camera or none,
//! any mix of point, spot and directional lights, material factors — as `.glb` or as
//! `.gltf` with an embedded buffer. Every one must load (each is written to the spec's rules),
//! and its image (reference and Gouraud raster, shrunk to 64×48) must equal the converted
//! scene's bit for bit: what `convert` writes is what `render` draws. Failing cases are kept
//! in `tests/gltf_property.proptest-regressions`.

use proptest::prelude::*;
use refshade::raster::{self, RasterOptions};
use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;
use serde_json::{Value, json};

use crate::common::refshade;
use crate::gltf::Gltf;

/// A node: its parent (an earlier node, or a root), its transform, whether it draws mesh 0.
#[derive(Debug, Clone)]
struct Node {
    parent: Option<prop::sample::Index>,
    trs: Trs,
    as_matrix: bool,
    mesh: bool,
}

#[derive(Debug, Clone)]
struct Trs {
    t: [f32; 3],
    r: [f32; 4],
    s: [f32; 3],
}

#[derive(Debug, Clone)]
struct Light {
    kind: u8,
    color: [f32; 3],
    intensity: f32,
    range: Option<f32>,
    cone: (f32, f32),
    at: Trs,
}

#[derive(Debug, Clone)]
struct Doc {
    positions: Vec<[f32; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    indices: Vec<u32>,
    /// 0 none (non-indexed), 1 u8, 2 u16, 3 u32
    index_kind: u8,
    /// 4 triangles, 5 strip, 6 fan
    mode: u32,
    nodes: Vec<Node>,
    instances: Option<Vec<Trs>>,
    morph: Option<(Vec<[f32; 3]>, f32)>,
    camera: Option<(f32, f32, Option<f32>, f32)>,
    lights: Vec<Light>,
    material: Option<([f32; 4], f32, f32, [f32; 3], bool)>,
    glb: bool,
}

fn unit_quat() -> impl Strategy<Value = [f32; 4]> {
    prop::array::uniform4(-1.0f32..1.0).prop_map(|q| {
        let n = q.iter().map(|x| x * x).sum::<f32>().sqrt();
        if n < 0.1 {
            [0.0, 0.0, 0.0, 1.0]
        } else {
            q.map(|x| x / n)
        }
    })
}

fn trs() -> impl Strategy<Value = Trs> {
    (
        prop::array::uniform3(-1.5f32..1.5),
        unit_quat(),
        prop::array::uniform3((0.4f32..1.4, any::<bool>()).prop_map(|(s, neg)| {
            // a negative scale on a few nodes: mirrors (faces must stay outward)
            if neg && s > 1.2 { -s } else { s }
        })),
    )
        .prop_map(|(t, r, s)| Trs { t, r, s })
}

fn light() -> impl Strategy<Value = Light> {
    (
        0u8..3,
        prop::array::uniform3(0.2f32..1.0),
        1.0f32..60.0,
        prop::option::of(2.0f32..40.0),
        (0.0f32..0.6, 0.05f32..0.9),
        trs(),
    )
        .prop_map(|(kind, color, intensity, range, (a, b), mut at)| {
            at.t = at.t.map(|x| x * 4.0);
            at.t[2] = at.t[2].abs() + 2.0;
            Light {
                kind,
                color,
                intensity,
                range,
                // inner < outer ≤ π/2
                cone: (a.min(b * 0.9), b + 0.5),
                at,
            }
        })
}

fn doc() -> impl Strategy<Value = Doc> {
    (4usize..40).prop_flat_map(|n| {
        let v3 = || prop::array::uniform3(-1.0f32..1.0);
        (
            prop::collection::vec(v3(), n),
            prop::option::of(prop::collection::vec(v3(), n)),
            prop::collection::vec(0u32..n as u32, 3..90),
            0u8..4,
            prop::sample::select(vec![4u32, 4, 5, 6]),
            prop::collection::vec(
                (
                    prop::option::of(any::<prop::sample::Index>()),
                    trs(),
                    any::<bool>(),
                    any::<bool>(),
                )
                    .prop_map(|(parent, trs, as_matrix, mesh)| Node {
                        parent,
                        trs,
                        as_matrix,
                        mesh,
                    }),
                1..6,
            ),
            prop::option::of(prop::collection::vec(trs(), 1..4)),
            prop::option::of((prop::collection::vec(v3(), n), -1.0f32..1.0)),
            prop::option::of((
                0.3f32..1.4,
                0.01f32..0.5,
                prop::option::of(20.0f32..200.0),
                3.0f32..8.0,
            )),
            prop::collection::vec(light(), 0..4),
            prop::option::of((
                prop::array::uniform4(0.0f32..1.0),
                0.0f32..1.0,
                0.0f32..1.0,
                prop::array::uniform3(0.0f32..0.3),
                any::<bool>(),
            )),
            any::<bool>(),
        )
            .prop_map(
                |(
                    positions,
                    normals,
                    indices,
                    index_kind,
                    mode,
                    nodes,
                    instances,
                    morph,
                    camera,
                    lights,
                    material,
                    glb,
                )| Doc {
                    positions,
                    normals,
                    indices,
                    index_kind,
                    mode,
                    nodes,
                    instances,
                    morph,
                    camera,
                    lights,
                    material,
                    glb,
                },
            )
    })
}

/// The column-major matrix `T·R·S` in f32, as a glTF `matrix` (glTF §5.25).
fn matrix(t: &Trs) -> [f32; 16] {
    let [x, y, z, w] = t.r;
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + z * w),
            2.0 * (x * z - y * w),
        ],
        [
            2.0 * (x * y - z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + x * w),
        ],
        [
            2.0 * (x * z + y * w),
            2.0 * (y * z - x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    let mut m = [0.0f32; 16];
    for c in 0..3 {
        for k in 0..3 {
            m[c * 4 + k] = r[c][k] * t.s[c];
        }
    }
    m[12..15].copy_from_slice(&t.t);
    m[15] = 1.0;
    m
}

fn floats(g: &mut Gltf, values: &[f32], kind: &str, bounds: bool) -> usize {
    let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
    let view = g.view(&bytes, None, None);
    let n = match kind {
        "VEC4" => 4,
        _ => 3,
    };
    let mut a = json!({"bufferView": view, "componentType": 5126,
                       "count": values.len() / n, "type": kind});
    if bounds {
        let mut lo = vec![f32::INFINITY; n];
        let mut hi = vec![f32::NEG_INFINITY; n];
        for v in values.chunks(n) {
            for k in 0..n {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        a["min"] = json!(lo);
        a["max"] = json!(hi);
    }
    g.push("accessors", a)
}

fn primitive(g: &mut Gltf, d: &Doc) -> Value {
    let pos = floats(g, d.positions.as_flattened(), "VEC3", true);
    let mut attributes = json!({"POSITION": pos});
    if let Some(n) = &d.normals {
        let unit: Vec<[f32; 3]> = n
            .iter()
            .map(|v| {
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if l < 0.05 {
                    [0.0, 0.0, 1.0]
                } else {
                    v.map(|x| x / l)
                }
            })
            .collect();
        attributes["NORMAL"] = json!(floats(g, unit.as_flattened(), "VEC3", false));
    }
    let mut p = json!({"attributes": attributes, "mode": d.mode});
    if d.index_kind > 0 {
        let kind = if d.positions.len() > 255 {
            d.index_kind.max(2)
        } else {
            d.index_kind
        };
        let (bytes, component): (Vec<u8>, u32) = match kind {
            1 => (d.indices.iter().map(|&i| i as u8).collect(), 5121),
            2 => (
                d.indices
                    .iter()
                    .flat_map(|&i| (i as u16).to_le_bytes())
                    .collect(),
                5123,
            ),
            _ => (
                d.indices.iter().flat_map(|&i| i.to_le_bytes()).collect(),
                5125,
            ),
        };
        let view = g.view(&bytes, None, Some(34963));
        p["indices"] = json!(g.push(
            "accessors",
            json!({"bufferView": view, "componentType": component,
                   "count": d.indices.len(), "type": "SCALAR"})
        ));
    }
    if let Some((delta, _)) = &d.morph {
        p["targets"] = json!([{"POSITION": floats(g, delta.as_flattened(), "VEC3", true)}]);
    }
    if d.material.is_some() {
        p["material"] = json!(0);
    }
    p
}

fn place(node: &mut Value, t: &Trs, as_matrix: bool) {
    if as_matrix {
        node["matrix"] = json!(matrix(t));
    } else {
        node["translation"] = json!(t.t);
        node["rotation"] = json!(t.r);
        node["scale"] = json!(t.s);
    }
}

/// The document: mesh 0 (one primitive), the node forest, then a camera node and one node
/// per light as roots.
fn build(d: &Doc) -> Gltf {
    let mut g = Gltf::new();
    let prim = primitive(&mut g, d);
    let mut mesh = json!({"primitives": [prim]});
    if d.morph.is_some() {
        mesh["weights"] = json!([0.0]);
    }
    g.push("meshes", mesh);
    let mut used: Vec<&str> = Vec::new();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); d.nodes.len()];
    let mut roots = Vec::new();
    for (i, n) in d.nodes.iter().enumerate() {
        match n.parent {
            Some(p) if i > 0 => children[p.index(i)].push(i),
            _ => roots.push(i),
        }
    }
    for (i, n) in d.nodes.iter().enumerate() {
        let mut node = json!({});
        place(&mut node, &n.trs, n.as_matrix);
        if n.mesh || i == 0 {
            node["mesh"] = json!(0);
            if let Some((_, w)) = &d.morph {
                node["weights"] = json!([w]);
            }
            if let (Some(inst), true) = (&d.instances, i == 0) {
                let t: Vec<[f32; 3]> = inst.iter().map(|x| x.t).collect();
                let r: Vec<[f32; 4]> = inst.iter().map(|x| x.r).collect();
                let s: Vec<[f32; 3]> = inst.iter().map(|x| x.s).collect();
                let (t, r, s) = (
                    floats(&mut g, t.as_flattened(), "VEC3", false),
                    floats(&mut g, r.as_flattened(), "VEC4", false),
                    floats(&mut g, s.as_flattened(), "VEC3", false),
                );
                node["extensions"] = json!({"EXT_mesh_gpu_instancing":
                    {"attributes": {"TRANSLATION": t, "ROTATION": r, "SCALE": s}}});
                used.push("EXT_mesh_gpu_instancing");
            }
        }
        if !children[i].is_empty() {
            node["children"] = json!(children[i]);
        }
        g.push("nodes", node);
    }
    if let Some((yfov, znear, zfar, z)) = d.camera {
        let mut p = json!({"yfov": yfov, "znear": znear, "aspectRatio": 4.0 / 3.0});
        if let Some(f) = zfar {
            p["zfar"] = json!(f);
        }
        g.root["cameras"] = json!([{"type": "perspective", "perspective": p}]);
        roots.push(g.push("nodes", json!({"camera": 0, "translation": [0.0, 0.0, z]})));
    }
    if !d.lights.is_empty() {
        let lights: Vec<Value> = d
            .lights
            .iter()
            .map(|l| {
                let kind = ["point", "spot", "directional"][l.kind as usize];
                let mut v = json!({"type": kind, "color": l.color, "intensity": l.intensity});
                if let (Some(r), false) = (l.range, l.kind == 2) {
                    v["range"] = json!(r);
                }
                if l.kind == 1 {
                    v["spot"] = json!({"innerConeAngle": l.cone.0, "outerConeAngle": l.cone.1});
                }
                v
            })
            .collect();
        g.root["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
        used.push("KHR_lights_punctual");
        for (i, l) in d.lights.iter().enumerate() {
            let mut node = json!({"extensions": {"KHR_lights_punctual": {"light": i}}});
            place(&mut node, &l.at, false);
            node["scale"] = json!([1.0, 1.0, 1.0]);
            roots.push(g.push("nodes", node));
        }
    }
    if let Some((base, metal, rough, emissive, two)) = d.material {
        g.root["materials"] = json!([{"pbrMetallicRoughness": {"baseColorFactor": base,
            "metallicFactor": metal, "roughnessFactor": rough},
            "emissiveFactor": emissive, "doubleSided": two}]);
    }
    if !used.is_empty() {
        g.root["extensionsUsed"] = json!(used);
    }
    g.root["scenes"] = json!([{"nodes": roots}]);
    g.root["scene"] = json!(0);
    g
}

/// The two images of a scene at 64×48: the reference's and the Gouraud raster's checksums.
fn images(mut s: Scene) -> (String, String) {
    s.render.width = 64;
    s.render.height = 48;
    let reference = crate::common::render(&s).image.checksum();
    let mut o = RasterOptions::of(&s);
    o.shading = refshade::scene::ShadingMode::Gouraud;
    (reference, raster::render(&s, &o).image.checksum())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn an_accepted_gltf_renders_as_its_converted_toml(d in doc()) {
        let dir = tempfile::tempdir().unwrap();
        let g = build(&d);
        let file = if d.glb {
            g.write_glb(&dir.path().join("p.glb"))
        } else {
            g.write_embedded(&dir.path().join("p.gltf"))
        };
        let name = file.file_name().unwrap().to_str().unwrap().to_string();
        let loaded = Scene::from_gltf(&file, &CameraChoice::First);
        prop_assert!(loaded.is_ok(), "a valid document is refused: {}", loaded.err().unwrap());
        let direct = loaded.unwrap();
        let out = refshade(dir.path(), &["convert", &name, "-o", "c.toml"]);
        prop_assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let converted = Scene::load(&dir.path().join("c.toml"));
        prop_assert!(converted.is_ok(), "the converted scene does not load: {}",
            converted.err().unwrap());
        let converted = converted.unwrap();
        prop_assert_eq!(direct.objects.len(), converted.objects.len());
        prop_assert_eq!(direct.triangle_count(), converted.triangle_count());
        prop_assert_eq!(images(direct), images(converted));
    }
}
