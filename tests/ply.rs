//! The PLY reader against an independent one (ply-rs-bw, which also writes the files): every
//! encoding, scalar type and layout on real and generated meshes; hostile headers and bodies;
//! and a PLY rendered as the same image as the OBJ of the same mesh.

use std::path::Path;

use glam::DVec3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;
use refshade::geometry::{SourceMesh, ply};

/// How a test file is written.
#[derive(Clone, Debug)]
struct Style {
    encoding: Encoding,
    position: ScalarType,
    normals: bool,
    count: ScalarType,
    index: ScalarType,
    /// Colours on the vertices, a `material` element before them and an `edge` element after
    /// the faces: what the reader must skip.
    extras: bool,
}

fn scalar(t: ScalarType, x: f64) -> Property {
    match t {
        ScalarType::Float => Property::Float(x as f32),
        ScalarType::Double => Property::Double(x),
        ScalarType::UChar => Property::UChar(x as u8),
        ScalarType::Int => Property::Int(x as i32),
        ScalarType::UInt => Property::UInt(x as u32),
        ScalarType::UShort => Property::UShort(x as u16),
        ScalarType::Short => Property::Short(x as i16),
        ScalarType::Char => Property::Char(x as i8),
    }
}

fn list(t: ScalarType, v: &[u32]) -> Property {
    match t {
        ScalarType::Int => Property::ListInt(v.iter().map(|&i| i as i32).collect()),
        ScalarType::UInt => Property::ListUInt(v.to_vec()),
        ScalarType::UShort => Property::ListUShort(v.iter().map(|&i| i as u16).collect()),
        _ => unreachable!("index types of the tests"),
    }
}

/// `positions`, optional `normals` and `faces` (polygons) written by ply-rs-bw.
fn write(positions: &[DVec3], normals: Option<&[DVec3]>, faces: &[Vec<u32>], s: Style) -> Vec<u8> {
    let mut p = Ply::<DefaultElement>::new();
    p.header.encoding = s.encoding.clone();
    p.header.comments.push("written by tests/ply.rs".into());
    let prop = |n: &str, t| PropertyDef::new(n.to_string(), PropertyType::Scalar(t));
    if s.extras {
        let mut m = ElementDef::new("material".into());
        m.properties.add(prop("ambient_red", ScalarType::UChar));
        m.properties.add(PropertyDef::new(
            "tags".into(),
            PropertyType::List(ScalarType::UChar, ScalarType::Float),
        ));
        p.header.elements.add(m);
        let mut e = DefaultElement::new();
        e.insert("ambient_red".into(), Property::UChar(7));
        e.insert("tags".into(), Property::ListFloat(vec![1.5, -2.0]));
        p.payload.insert("material".into(), vec![e]);
    }
    let mut v = ElementDef::new("vertex".into());
    for n in ["x", "y", "z"] {
        v.properties.add(prop(n, s.position.clone()));
    }
    if s.extras {
        for n in ["red", "green", "blue"] {
            v.properties.add(prop(n, ScalarType::UChar));
        }
    }
    if normals.is_some() {
        for n in ["nx", "ny", "nz"] {
            v.properties.add(prop(n, s.position.clone()));
        }
    }
    p.header.elements.add(v);
    let mut f = ElementDef::new("face".into());
    f.properties.add(PropertyDef::new(
        "vertex_indices".into(),
        PropertyType::List(s.count.clone(), s.index.clone()),
    ));
    p.header.elements.add(f);
    let verts = positions
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let mut e = DefaultElement::new();
            for (n, x) in ["x", "y", "z"].iter().zip(q.to_array()) {
                e.insert(n.to_string(), scalar(s.position.clone(), x));
            }
            if s.extras {
                for n in ["red", "green", "blue"] {
                    e.insert(n.into(), Property::UChar((i % 251) as u8));
                }
            }
            if let Some(ns) = normals {
                for (n, x) in ["nx", "ny", "nz"].iter().zip(ns[i].to_array()) {
                    e.insert(n.to_string(), scalar(s.position.clone(), x));
                }
            }
            e
        })
        .collect();
    p.payload.insert("vertex".into(), verts);
    let fs = faces
        .iter()
        .map(|f| {
            let mut e = DefaultElement::new();
            e.insert("vertex_indices".into(), list(s.index.clone(), f));
            e
        })
        .collect();
    p.payload.insert("face".into(), fs);
    if s.extras {
        let mut ed = ElementDef::new("edge".into());
        ed.properties.add(prop("vertex1", ScalarType::Int));
        ed.properties.add(prop("vertex2", ScalarType::Int));
        p.header.elements.add(ed);
        let mut e = DefaultElement::new();
        e.insert("vertex1".into(), Property::Int(0));
        e.insert("vertex2".into(), Property::Int(1));
        p.payload.insert("edge".into(), vec![e.clone(), e]);
    }
    let mut out = Vec::new();
    Writer::new().write_ply(&mut out, &mut p).unwrap();
    out
}

/// Every triangle's corner positions in order: a mesh as its triangles draw it, whatever
/// the vertices' numbering.
fn corners(p: &[DVec3], t: &[[u32; 3]]) -> Vec<DVec3> {
    t.iter().flatten().map(|&i| p[i as usize]).collect()
}

/// What the independent reader gives: positions, normals (nx, ny, nz) and the faces
/// fan-split as (v0, vi, vi+1).
fn oracle(bytes: &[u8]) -> (Vec<DVec3>, Option<Vec<DVec3>>, Vec<[u32; 3]>) {
    let p = Parser::<DefaultElement>::new()
        .read_ply(&mut std::io::Cursor::new(bytes))
        .unwrap();
    let num = |p: &Property| match *p {
        Property::Float(x) => x as f64,
        Property::Double(x) => x,
        _ => panic!("not a float: {p:?}"),
    };
    let verts = &p.payload["vertex"];
    let get = |e: &DefaultElement, names: [&str; 3]| {
        DVec3::new(num(&e[names[0]]), num(&e[names[1]]), num(&e[names[2]]))
    };
    let positions = verts.iter().map(|e| get(e, ["x", "y", "z"])).collect();
    let normals = verts[0]
        .contains_key("nx")
        .then(|| verts.iter().map(|e| get(e, ["nx", "ny", "nz"])).collect());
    let mut tris = Vec::new();
    for f in &p.payload["face"] {
        let idx: Vec<u32> = match &f["vertex_indices"] {
            Property::ListInt(v) => v.iter().map(|&i| i as u32).collect(),
            Property::ListUInt(v) => v.clone(),
            Property::ListUShort(v) => v.iter().map(|&i| i as u32).collect(),
            other => panic!("{other:?}"),
        };
        for i in 1..idx.len() - 1 {
            tris.push([idx[0], idx[i], idx[i + 1]]);
        }
    }
    (positions, normals, tris)
}

fn styles() -> Vec<Style> {
    let mut out = Vec::new();
    for encoding in [
        Encoding::Ascii,
        Encoding::BinaryLittleEndian,
        Encoding::BinaryBigEndian,
    ] {
        for (position, count, index) in [
            (ScalarType::Float, ScalarType::UChar, ScalarType::Int),
            (ScalarType::Double, ScalarType::Int, ScalarType::UInt),
            (ScalarType::Float, ScalarType::UChar, ScalarType::UShort),
        ] {
            for (normals, extras) in [(false, false), (true, true)] {
                out.push(Style {
                    encoding: encoding.clone(),
                    position: position.clone(),
                    normals,
                    count: count.clone(),
                    index: index.clone(),
                    extras,
                });
            }
        }
    }
    out
}

/// Ours against the oracle and against the source, for one mesh in every style.
fn check_all_styles(name: &str, positions: &[DVec3], faces: &[Vec<u32>]) {
    let normals: Vec<DVec3> = positions
        .iter()
        .map(|p| p.try_normalize().unwrap_or(DVec3::Z))
        .collect();
    for s in styles() {
        if matches!(s.index.clone(), ScalarType::UShort) && positions.len() > u16::MAX as usize {
            continue;
        }
        let bytes = write(
            positions,
            s.normals.then_some(&normals[..]),
            faces,
            s.clone(),
        );
        let ours = ply::parse(&bytes, Path::new("t.ply"))
            .unwrap_or_else(|e| panic!("{name} {s:?}: {e:?}"));
        let (pos, nrm, tris) = oracle(&bytes);
        let m: &SourceMesh = &ours.mesh;
        // the same triangles in the same order, corner by corner (ours numbers the vertices
        // by first use, the oracle keeps the file's numbers)
        assert_eq!(m.triangles.len(), tris.len(), "{name} {s:?}: triangles");
        assert!(
            corners(&m.positions, &m.triangles) == corners(&pos, &tris),
            "{name} {s:?}: positions"
        );
        assert_eq!(m.normals.is_some(), nrm.is_some(), "{name} {s:?}: normals");
        if let (Some(a), Some(b)) = (&m.normals, &nrm) {
            assert!(
                corners(a, &m.triangles) == corners(b, &tris),
                "{name} {s:?}: normals"
            );
        }
        // first-use numbering: corner k of the walk is a new vertex or an earlier one
        let mut next = 0;
        for &v in m.triangles.iter().flatten() {
            assert!(v <= next, "{name} {s:?}: vertex {v} before {next}");
            next = next.max(v + 1);
        }
        assert_eq!(
            next as usize,
            m.positions.len(),
            "{name} {s:?}: unused vertices kept"
        );
        assert!(m.normal_triangles.is_none() && m.material_ids.iter().all(|&i| i == 0));
        assert_eq!(ours.materials, vec![None]);
        // and the source, through the type written
        let round = |x: f64| match s.position.clone() {
            ScalarType::Float => x as f32 as f64,
            _ => x,
        };
        let want: Vec<DVec3> = positions
            .iter()
            .map(|p| DVec3::new(round(p.x), round(p.y), round(p.z)))
            .collect();
        let src: Vec<[u32; 3]> = faces
            .iter()
            .flat_map(|q| (1..q.len() - 1).map(move |i| [q[0], q[i], q[i + 1]]))
            .collect();
        assert!(
            corners(&m.positions, &m.triangles) == corners(&want, &src),
            "{name} {s:?}: against the source"
        );
    }
}

/// A lat-long sphere of quads (and triangle fans at the poles): polygons of 3 and 4 sides.
fn quad_sphere(segments: u32, rings: u32) -> (Vec<DVec3>, Vec<Vec<u32>>) {
    let mut p = vec![DVec3::Y];
    for r in 1..rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let ph = std::f64::consts::TAU * s as f64 / segments as f64;
            p.push(DVec3::new(
                th.sin() * ph.cos(),
                th.cos(),
                th.sin() * ph.sin(),
            ));
        }
    }
    p.push(DVec3::NEG_Y);
    let v = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut f = Vec::new();
    for s in 0..segments {
        f.push(vec![0, v(1, s + 1), v(1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            f.push(vec![v(r, s), v(r, s + 1), v(r + 1, s + 1), v(r + 1, s)]);
        }
    }
    let last = p.len() as u32 - 1;
    for s in 0..segments {
        f.push(vec![last, v(rings - 1, s), v(rings - 1, s + 1)]);
    }
    (p, f)
}

#[test]
fn every_encoding_and_type_reads_as_the_independent_reader_reads_it() {
    let (p, f) = quad_sphere(40, 21);
    check_all_styles("quad sphere", &p, &f);
}

/// The shared meshes (the Stanford bunny among them) written as PLY in every style.
#[test]
fn the_shared_meshes_read_as_the_independent_reader_reads_them() {
    if !crate::common::shared_meshes() {
        eprintln!("skipped: ../shared/meshes is not here");
        return;
    }
    for name in ["stanford-bunny", "teapot", "spot", "fandisk", "suzanne"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/meshes")
            .join(format!("{name}.obj"));
        let data = refshade::geometry::obj::load(&path).unwrap();
        let faces: Vec<Vec<u32>> = data.mesh.triangles.iter().map(|t| t.to_vec()).collect();
        check_all_styles(name, &data.mesh.positions, &faces);
    }
}

/// Binary faces of a fixed stride are decoded in parallel ranges: a mesh big enough for
/// many ranges, with one quad among the triangles (which takes the record-by-record path)
/// and without, gives the oracle's triangles on 1 and 3 threads.
#[test]
fn the_parallel_ranges_give_the_oracles_triangles_on_any_thread_count() {
    let (p, f) = quad_sphere(400, 200);
    let tris: Vec<Vec<u32>> = f
        .iter()
        .flat_map(|q| (1..q.len() - 1).map(move |i| vec![q[0], q[i], q[i + 1]]))
        .collect();
    for faces in [&tris, &f] {
        let s = Style {
            encoding: Encoding::BinaryLittleEndian,
            position: ScalarType::Float,
            normals: false,
            count: ScalarType::UChar,
            index: ScalarType::Int,
            extras: false,
        };
        let bytes = write(&p, None, faces, s.clone());
        let (_, _, want) = oracle(&bytes);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let got = pool.install(|| ply::parse(&bytes, Path::new("t.ply")).unwrap());
            let (pos, _, _) = oracle(&bytes);
            assert!(
                corners(&got.mesh.positions, &got.mesh.triangles) == corners(&pos, &want),
                "{threads} threads"
            );
        }
    }
}

/// ASCII bodies of several 2 MiB ranges (the vertex element ending inside one): the oracle's
/// mesh on 1 and 3 threads, and an error in the last face named by its line.
#[test]
fn ascii_ranges_join_in_order_and_number_their_lines() {
    let (p, f) = quad_sphere(400, 200);
    let s = Style {
        encoding: Encoding::Ascii,
        position: ScalarType::Double,
        normals: true,
        count: ScalarType::UChar,
        index: ScalarType::Int,
        extras: true,
    };
    let bytes = write(&p, Some(&p), &f, s);
    assert!(
        bytes.len() > 3 << 21,
        "{} bytes: too few ranges",
        bytes.len()
    );
    let (pos, _, tris) = oracle(&bytes);
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let got = pool.install(|| ply::parse(&bytes, Path::new("t.ply")).unwrap());
        assert!(corners(&got.mesh.positions, &got.mesh.triangles) == corners(&pos, &tris));
    }
    // the last face's line made bad: its line number is the file's
    let text = String::from_utf8(bytes).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let last_face = lines.len() - 3; // two `edge` records follow
    assert!(lines[last_face].starts_with("3 ") || lines[last_face].starts_with("4 "));
    let mut bad = lines.clone();
    let broken = lines[last_face].replacen(' ', " x", 1);
    bad[last_face] = &broken;
    let e = ply::parse((bad.join("\n") + "\n").as_bytes(), Path::new("t.ply")).unwrap_err();
    assert_eq!(e.line, Some(last_face + 1), "{e:?}");
    assert!(e.message.contains("`x"), "{e:?}");
}

/// Hand-written files that are wrong, each refused with the header line or the record.
#[test]
fn hostile_files_are_refused_with_the_place_named() {
    let tri = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let cases: Vec<(String, Option<usize>, &str)> = vec![
        ("plyx\n".into(), Some(1), "not a PLY file"),
        (
            "ply\nformat binary_middle_endian 1.0\nend_header\n".into(),
            Some(2),
            "not a PLY 1.0 format",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n".into(),
            Some(4),
            "no `end_header`",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n".into(),
            None,
            "declares records of at least",
        ),
        (
            "ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_indices\nend_header\n".into(),
            Some(4),
            "count type `float` is not an integer",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\nend_header\n".into(),
            Some(5),
            "two properties `x`",
        ),
        (
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n".into(),
            Some(3),
            "no `z` property",
        ),
        (
            "ply\nformat ascii 1.0\nproperty float x\nend_header\n".into(),
            Some(3),
            "a property before any element",
        ),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n3 0 1 99\n"), None, "uses vertex 99 of 3"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n2 0 1\n"), Some(13), "a face of 2 vertices"),
        (format!("{tri}0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"), Some(11), "`zero` is not a number"),
        (format!("{tri}0 0 0\n1 0\n0 1 0\n3 0 1 2\n"), Some(11), "2 values where the header gives 3"),
        (format!("{tri}0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"), None, "not a finite number"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n\n\n\n"), None, "the file ends before it"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n3 0 1 -2\n"), Some(13), "not a valid index"),
        // a line of Unicode white space (no-break space, em space) is not blank in PLY's
        // ASCII: it is a record, and not a number
        (format!("{tri}0 0 0\n\u{a0}\n1 0 0\n0 1 0\n3 0 1 2\n"), Some(11), "is not a number"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n\u{2003}\n3 0 1 2\n"), Some(13), "is not a number"),
        // an index past i64 and one with a sign: the integer reader's edges
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n3 0 1 99999999999999999999\n"), Some(13), "is not a number (int)"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n3 0 1 +-2\n"), Some(13), "is not a number (int)"),
        (format!("{tri}0 0 0\n1 0 0\n0 1 0\n3 0 1 4294967296\n"), Some(13), "outside a int's range"),
    ];
    for (text, line, needle) in cases {
        let e = match ply::parse(text.as_bytes(), Path::new("bad.ply")) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e,
        };
        assert!(e.message.contains(needle), "{text}\n{e:?} lacks {needle:?}");
        assert_eq!(e.line, line, "{text}\n{e:?}");
        assert_eq!(e.path, Path::new("bad.ply"));
    }
    // binary: cut short anywhere in the body, refused (never a partial mesh)
    let (p, f) = quad_sphere(8, 5);
    for encoding in [Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian] {
        let s = Style {
            encoding,
            position: ScalarType::Float,
            normals: true,
            count: ScalarType::UChar,
            index: ScalarType::Int,
            extras: true,
        };
        let bytes = write(&p, Some(&p), &f, s);
        let body = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        for cut in body..bytes.len() {
            // the trailing `edge` element is still required: every cut is short
            assert!(
                ply::parse(&bytes[..cut], Path::new("cut.ply")).is_err(),
                "{encoding:?} cut at {cut} of {} accepted",
                bytes.len()
            );
        }
    }
}

/// A PLY and an OBJ of the same mesh (positions in full precision) render the same bits, as
/// a bare mesh and from a scene file.
#[test]
fn a_ply_renders_as_the_obj_of_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (p, f) = quad_sphere(32, 17);
    let mut obj = String::new();
    for q in &p {
        obj += &format!("v {:?} {:?} {:?}\n", q.x, q.y, q.z);
    }
    for face in &f {
        let idx: Vec<String> = face.iter().map(|i| (i + 1).to_string()).collect();
        obj += &format!("f {}\n", idx.join(" "));
    }
    std::fs::write(d.join("ball.obj"), obj).unwrap();
    let s = Style {
        encoding: Encoding::BinaryLittleEndian,
        position: ScalarType::Double,
        normals: false,
        count: ScalarType::UChar,
        index: ScalarType::Int,
        extras: true,
    };
    std::fs::write(d.join("ball.ply"), write(&p, None, &f, s)).unwrap();
    let sha = |args: &[&str]| -> String {
        let out = crate::common::refshade(d, args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("r.json")).unwrap()).unwrap();
        j["image_sha256"].as_str().unwrap().to_string()
    };
    let bare = |m: &str| {
        sha(&[
            "render", m, "--width", "96", "--height", "72", "-o", "r.png", "--json", "r.json",
        ])
    };
    assert_eq!(bare("ball.ply"), bare("ball.obj"));
    for m in ["ball.obj", "ball.ply"] {
        std::fs::write(
            d.join(format!("{m}.toml")),
            format!(
                "[render]\nwidth = 64\nheight = 48\nmodel = \"phong\"\n[camera]\neye = [0.0, 0.5, 3.0]\ntarget = [0.0, 0.0, 0.0]\nfov_y_deg = 45.0\n[[light]]\nkind = \"point\"\nposition = [2.0, 3.0, 4.0]\nintensity = [1.0, 1.0, 1.0]\n[[object]]\nmesh = \"{m}\"\nnormals = \"smooth\"\n"
            ),
        )
        .unwrap();
    }
    let scene = |m: &str| {
        sha(&[
            "render",
            &format!("{m}.toml"),
            "-o",
            "r.png",
            "--json",
            "r.json",
        ])
    };
    assert_eq!(scene("ball.ply"), scene("ball.obj"));
    // a PLY that is not one: the error names the file
    std::fs::write(d.join("bad.ply"), "ply\nformat ascii 2.0\n").unwrap();
    let out = crate::common::refshade(d, &["render", "bad.ply", "-o", "bad.png"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.ply") && err.contains("not a PLY 1.0 format"),
        "{err}"
    );
    assert!(!d.join("bad.png").exists());
}

/// PLY files made by a real tool: Blender's own exporter (binary and ASCII, with normals and
/// texture coordinates, vertices split by normal) beside its OBJ exporter's file of the same
/// mesh. The three give the same triangles in the same order within the files' precision
/// (the PLY's f32, the OBJ's six decimals), and the PLY renders as a bare mesh.
#[test]
fn a_blender_ply_reads_as_its_obj_and_renders() {
    let blender = std::env::var_os("BLENDER").unwrap_or_else(|| "blender".into());
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/blender_ply.py");
    let made = std::process::Command::new(&blender)
        .args(["-b", "--factory-startup", "--python"])
        .arg(&script)
        .arg("--")
        .arg(d)
        .output();
    let ok = made.as_ref().is_ok_and(|o| o.status.success()) && d.join("monkey.obj").exists();
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have Blender (.ci/run installs it): {:?}",
            made.map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        );
        eprintln!("skipped: no Blender");
        return;
    }
    let bin = ply::load(&d.join("monkey-binary.ply")).unwrap();
    let ascii = ply::load(&d.join("monkey-ascii.ply")).unwrap();
    let obj = refshade::geometry::obj::load(&d.join("monkey.obj")).unwrap();
    let drawn = |m: &SourceMesh| corners(&m.positions, &m.triangles);
    let close = |a: &[DVec3], b: &[DVec3], tol: f64, what: &str| {
        assert_eq!(a.len(), b.len(), "{what}: corner counts");
        let worst = a
            .iter()
            .zip(b)
            .map(|(p, q)| (*p - *q).abs().max_element())
            .fold(0.0, f64::max);
        assert!(worst <= tol, "{what}: corners differ by {worst:e}");
    };
    // a float printed with six decimals: within 5e-7, and the f32 itself within 1.2e-7
    // of the true value on these |x| < 2 coordinates
    close(
        &drawn(&bin.mesh),
        &drawn(&ascii.mesh),
        1e-6,
        "binary vs ASCII PLY",
    );
    close(
        &drawn(&bin.mesh),
        &drawn(&obj.mesh),
        1e-6,
        "binary PLY vs OBJ",
    );
    assert!(bin.mesh.normals.is_some(), "Blender wrote nx ny nz");
    assert!(
        bin.mesh.triangles.len() > 3000,
        "{}",
        bin.mesh.triangles.len()
    );
    let out = crate::common::refshade(
        d,
        &[
            "render",
            "monkey-binary.ply",
            "--width",
            "120",
            "--height",
            "90",
            "-o",
            "m.png",
            "--json",
            "m.json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("m.json")).unwrap()).unwrap();
    assert!(
        j["counts"]["hit_pixels"].as_u64().unwrap() > 1000,
        "{}",
        j["counts"]
    );
}
