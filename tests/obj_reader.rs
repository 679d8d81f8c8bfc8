//! The parallel OBJ reader against tobj, its oracle: the same positions, normals, faces,
//! groups and materials, or the same error, on real meshes, generated ones, a file of every
//! feature and fuzzed input, with chunk boundaries everywhere.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use refshade::geometry::Shape;
use refshade::geometry::obj::{
    ObjData, ObjError, parse, parse_parallel, parse_with_tobj, write_source,
};

/// The chunk size `parse` uses (2 MiB) and small ones that cut almost every line.
const CHUNKS: [usize; 6] = [1 << 21, 4096, 97, 16, 3, 1];

fn same_error(a: &ObjError, b: &ObjError) {
    assert_eq!((&a.path, a.line, &a.message), (&b.path, b.line, &b.message));
}

/// Field by field, positions and normals bit for bit.
fn same_data(a: &ObjData, b: &ObjData, what: &str) {
    let bits = |v: &[glam::DVec3]| -> Vec<[u64; 3]> {
        v.iter()
            .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .collect()
    };
    let (m, n) = (&a.mesh, &b.mesh);
    assert_eq!(m.positions.len(), n.positions.len(), "{what}: positions");
    assert!(
        bits(&m.positions) == bits(&n.positions),
        "{what}: positions' bits"
    );
    assert_eq!(
        m.normals.as_deref().map(bits),
        n.normals.as_deref().map(bits),
        "{what}: normals"
    );
    assert!(m.triangles == n.triangles, "{what}: triangles");
    assert!(
        m.normal_triangles == n.normal_triangles,
        "{what}: normal triangles"
    );
    assert!(m.material_ids == n.material_ids, "{what}: material ids");
    assert_eq!(a.materials, b.materials, "{what}: materials");
    assert_eq!(a.warnings, b.warnings, "{what}: warnings");
    assert_eq!(a.inputs, b.inputs, "{what}: inputs");
}

fn same_outcome(a: &Result<ObjData, ObjError>, b: &Result<ObjData, ObjError>, what: &str) {
    match (a, b) {
        (Ok(a), Ok(b)) => same_data(a, b, what),
        (Err(a), Err(b)) => same_error(a, b),
        (a, b) => panic!(
            "{what}: the reader gave {:?}, tobj {:?}",
            a.as_ref().map(|d| d.mesh.triangles.len()),
            b.as_ref().map(|d| d.mesh.triangles.len())
        ),
    }
}

/// `bytes` read by the parallel reader at every chunk size of [`CHUNKS`] (it must not
/// decline) and by `parse`, each against tobj.
fn reads_as_tobj(bytes: &[u8], path: &Path) -> ObjData {
    let tobj = parse_with_tobj(bytes, path);
    for chunk in CHUNKS {
        let what = format!("{} in chunks of {chunk} bytes", path.display());
        let fast = parse_parallel(bytes, path, chunk)
            .unwrap_or_else(|| panic!("{what}: the parallel reader declined"));
        same_outcome(&fast, &tobj, &what);
    }
    same_outcome(&parse(bytes, path), &tobj, &path.display().to_string());
    tobj.expect("a valid OBJ")
}

#[test]
fn the_shared_meshes_read_as_tobj_reads_them() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    if !dir.is_dir() {
        eprintln!("skipped: no ../shared/meshes");
        return;
    }
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "obj") {
            let bytes = std::fs::read(&p).unwrap();
            // the small chunks are slow on the big meshes: the 2 MiB and 4 KiB ones there
            let tobj = parse_with_tobj(&bytes, &p);
            for chunk in [1 << 21, 4096, 257] {
                let fast = parse_parallel(&bytes, &p, chunk).expect("not declined");
                same_outcome(&fast, &tobj, &format!("{} / {chunk}", p.display()));
            }
            n += 1;
        }
    }
    assert_eq!(n, 5, "teapot, spot, bunny, fandisk, suzanne");
}

/// `$REFSHADE_BIG_OBJ` (e.g. the peers' 5.2M-triangle icosphere), when set.
#[test]
fn a_big_local_mesh_reads_as_tobj_reads_it() {
    let Some(p) = std::env::var_os("REFSHADE_BIG_OBJ") else {
        return;
    };
    let p = PathBuf::from(p);
    let bytes = std::fs::read(&p).unwrap();
    let fast = parse_parallel(&bytes, &p, 1 << 21).expect("not declined");
    same_outcome(&fast, &parse_with_tobj(&bytes, &p), "REFSHADE_BIG_OBJ");
}

#[test]
fn generated_meshes_read_as_tobj_reads_them() {
    for level in [0, 3] {
        let ico = Shape::Icosphere {
            radius: 1.0,
            subdivisions: level,
        }
        .mesh();
        let mut plain = ico.clone();
        plain.normals = None;
        let p = Path::new("ico.obj");
        let a = reads_as_tobj(write_source(&plain, "plain").as_bytes(), p);
        assert_eq!(a.mesh.triangles.len(), plain.triangles.len());
        let b = reads_as_tobj(write_source(&ico, "with vn").as_bytes(), p);
        assert!(b.mesh.normals.is_some());
    }
}

const MTL: &str =
    "newmtl red\nKd 1 0 0\nKs 0.5 0.5 0.5\nNs 20\nKe 0.1 0 0\n\nnewmtl blue\nKd 0 0 1\n";

/// Every construct the reader takes: groups and objects (empty ones too), `usemtl` of known,
/// repeated and unknown materials, two libraries, relative indices, quads and a pentagon,
/// points and lines (ignored), `l` with three vertices (a triangle, as tobj has it), `vt`,
/// corners without `vn` after ones with, forward references, `+` signs, CRLF, tabs, vertical
/// tabs and form feeds, and Unicode white space in a line that is not ASCII.
const EVERYTHING: &str = "# every feature\r\nmtllib a.mtl\nmtllib missing.mtl\n\
o first\n\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1e-3\n\
vn 0 0 1\nvn 0 1 0\n\
vt 0 0\nvt 1 0 0.5\n\
f 1 2 3\nf 1/1 3/2 4/1\n\
usemtl red\nf -5//1 -4//2 -3//1 -2//2\nusemtl red\nf 1//1 2 3\n\
g empty\ng second\t\n\
usemtl blue\nf\t2/2/1 3/1/2 5/2/1 4/1/2 1/1/1\nf +1 +2 +5\n\
usemtl nothing\np 1\nl 1 2\nl 3 4 5\n\
g ünïcödé\u{a0}name\nv\u{a0}2 2 2\u{2003}\nf 6 1 2\n\
g late\nf 1 2 7\nv 3 3 3\n\
s 1\nunknown tag here\n\x0bf\x0c3 4 5\r\n";

#[test]
fn a_file_of_every_feature_reads_as_tobj_reads_it() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("a.mtl"), MTL).unwrap();
    let p = d.path().join("every.obj");
    let data = reads_as_tobj(EVERYTHING.as_bytes(), &p);
    // what tobj makes of it, so the file exercises what it claims to
    assert!(data.materials.len() >= 3, "{:?}", data.materials);
    assert_eq!(
        data.materials[1].as_ref().and_then(|m| m.ke),
        Some([0.1, 0.0, 0.0]),
        "MTL `Ke` read (tobj 4 calls it `emissive`)"
    );
    assert!(data.mesh.triangles.len() >= 12);
    assert!(data.warnings.iter().any(|w| w.contains("missing.mtl")) || data.warnings.is_empty());
}

/// Lines the reader leaves to tobj, and lines tobj rejects: the outcome of `parse` is
/// tobj's, error messages and line numbers included.
#[test]
fn declined_and_bad_lines_give_tobjs_outcome() {
    let head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n";
    for tail in [
        "v 1 2 3 0.5\nf 1 2 3\n",   // a w
        "v 1 2 3 1 0 0\nf 1 2 3\n", // a colour
        "v 1 2 3 1 0\nf 1 2 3\n",   // half a colour
        "v 1 2 3 0\nf 1 2 3\n",     // w = 0
        "v 1 2\nf 1 2 3\n",         // too few numbers
        "v 1 2 x\nf 1 2 3\n",       // not a number
        "vn 1 2\nf 1 2 3\n",        // a short normal
        "vt 1\nf 1 2 3\n",          // a short texture coordinate
        "f 1 2 4\n",                // out of range
        "f 0 1 2\n",                // index 0
        "f -4 1 2\n",               // relative, before the first
        "f 1/2 2/1 3/1\n",          // vt out of range
        "f 1/-1 2/1 3/1\n",         // relative vt
        "f 1//2 2//1 3//1\n",       // vn out of range
        "f 1/1/1/1 2 3\n",          // a fourth slot
        "f 1/1/1/ 2 3\n",           // an empty fourth slot (fine)
        "f /1 2 3\n",               // no position
        "f 1 2 x\n",                // not an index
        "f\n",                      // no vertices
        "usemtl\nf 1 2 3\n",        // usemtl without a name
        "usemtl\tred\nf 1 2 3\n",   // a tab: tobj's cut at ' ' finds no name
        "f 1 2 3\nv nan 0 0\n",     // not finite
        "f 1//1 2//1 3//1\nvn inf 0 0\n",
        "f 99999999999999999999 1 2\n", // an index too large for any count
        "",                             // no faces
    ] {
        let text = format!("{head}{tail}");
        let p = Path::new("bad.obj");
        let tobj = parse_with_tobj(text.as_bytes(), p);
        same_outcome(&parse(text.as_bytes(), p), &tobj, &format!("{tail:?}"));
        for chunk in [1 << 21, 7, 1] {
            if let Some(fast) = parse_parallel(text.as_bytes(), p, chunk) {
                same_outcome(&fast, &tobj, &format!("{tail:?} / {chunk}"));
            }
        }
    }
}

/// One line of a fuzzed OBJ: mostly well formed, with the reader's edge cases mixed in.
fn line() -> impl Strategy<Value = String> {
    let num = prop_oneof![
        (-4.0f64..4.0).prop_map(|x| format!("{x}")),
        (-4.0f64..4.0).prop_map(|x| format!("{x:e}")),
        Just("1e-320".to_string()),
        Just("-0".to_string()),
        Just("nan".to_string()),
        Just("x".to_string()),
    ];
    let idx = prop_oneof![
        8 => (1i64..12).prop_map(|i| i.to_string()),
        2 => (-12i64..0).prop_map(|i| i.to_string()),
        1 => Just("0".to_string()),
        1 => Just("+2".to_string()),
        1 => Just("q".to_string()),
    ];
    let corner = (
        idx.clone(),
        prop::option::of(idx.clone()),
        prop::option::of(idx),
    )
        .prop_map(|(v, t, n)| match (t, n) {
            (None, None) => v,
            (Some(t), None) => format!("{v}/{t}"),
            (None, Some(n)) => format!("{v}//{n}"),
            (Some(t), Some(n)) => format!("{v}/{t}/{n}"),
        });
    let sep = prop_oneof![
        8 => Just(" "),
        1 => Just("\t"),
        1 => Just("  "),
        1 => Just("\u{a0}"),
    ];
    prop_oneof![
        6 => (prop::collection::vec(num.clone(), 2..5), sep.clone())
            .prop_map(|(v, s)| format!("v{s}{}", v.join(s))),
        2 => prop::collection::vec(num.clone(), 2..4).prop_map(|v| format!("vn {}", v.join(" "))),
        1 => prop::collection::vec(num, 1..3).prop_map(|v| format!("vt {}", v.join(" "))),
        6 => (prop_oneof![Just("f"), Just("l")], prop::collection::vec(corner, 0..6), sep)
            .prop_map(|(t, c, s)| format!("{t}{s}{}", c.join(s))),
        1 => prop_oneof![Just("g"), Just("o")].prop_map(|t| format!("{t} part")),
        1 => prop_oneof![Just("red"), Just("blue"), Just("none"), Just("")]
            .prop_map(|m| format!("usemtl {m}")),
        1 => Just("mtllib a.mtl".to_string()),
        1 => Just("# a comment".to_string()),
        1 => Just(String::new()),
    ]
}

/// A well-formed file: `nv` positions and `nn` normals, then faces whose indices are in
/// range (absolute or relative, `vn` on some corners and not others, `vt` on some), with
/// groups, materials and comments between: what exporters write, none of the constructs
/// the reader leaves to tobj.
fn clean_file() -> impl Strategy<Value = String> {
    (3usize..10, 0usize..4).prop_flat_map(|(nv, nn)| {
        let num = (-4.0f64..4.0).prop_map(|x| format!("{x}"));
        let v = prop::collection::vec(prop::collection::vec(num.clone(), 3), nv);
        let n = prop::collection::vec(prop::collection::vec(num, 3), nn);
        let at = |count: usize| {
            prop_oneof![
                3 => (1..=count).prop_map(|i| i.to_string()),
                1 => (1..=count).prop_map(|i| format!("-{i}")),
            ]
        };
        let vn = if nn == 0 {
            Just(None).boxed()
        } else {
            prop::option::of(at(nn)).boxed()
        };
        let corner = (at(nv), prop::option::of(Just("1")), vn).prop_map(|(v, t, n)| match (t, n) {
            (None, None) => v,
            (Some(t), None) => format!("{v}/{t}"),
            (None, Some(n)) => format!("{v}//{n}"),
            (Some(t), Some(n)) => format!("{v}/{t}/{n}"),
        });
        let body = prop_oneof![
            8 => prop::collection::vec(corner, 3..7).prop_map(|c| format!("f {}", c.join(" "))),
            1 => prop_oneof![Just("g"), Just("o")].prop_map(|t| format!("{t} part")),
            1 => prop_oneof![Just("red"), Just("blue"), Just("none")]
                .prop_map(|m| format!("usemtl {m}")),
            1 => Just("# a comment".to_string()),
        ];
        (v, n, prop::collection::vec(body, 1..30)).prop_map(|(v, n, body)| {
            let mut out = vec!["mtllib a.mtl".to_string(), "vt 0 0".to_string()];
            out.extend(v.iter().map(|p| format!("v {}", p.join(" "))));
            out.extend(n.iter().map(|p| format!("vn {}", p.join(" "))));
            out.extend(body);
            // at least one face: a file without any is an error of ours
            out.push("f 1 2 3".to_string());
            out.join("\n")
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Well-formed files that tobj reads are read by the parallel reader itself (it does not
    /// decline them), to tobj's result, at any chunk size.
    #[test]
    fn well_formed_files_are_read_in_parallel(text in clean_file(), chunk in 1usize..64) {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("a.mtl"), MTL).unwrap();
        let p = d.path().join("clean.obj");
        let tobj = parse_with_tobj(text.as_bytes(), &p);
        prop_assert!(tobj.is_ok(), "tobj reads a well-formed file:\n{text}");
        let fast = parse_parallel(text.as_bytes(), &p, chunk);
        prop_assert!(fast.is_some(), "declined a well-formed file:\n{text}");
        same_outcome(&fast.unwrap(), &tobj, &text);
    }


    /// Whatever the lines, `parse` gives tobj's outcome, and where the parallel reader does
    /// not decline, it gives it too, at any chunk size.
    #[test]
    fn fuzzed_files_read_as_tobj_reads_them(
        lines in prop::collection::vec(line(), 0..40),
        crlf in any::<bool>(),
        chunk in 1usize..64,
    ) {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("a.mtl"), MTL).unwrap();
        let p = d.path().join("fuzz.obj");
        let text = lines.join(if crlf { "\r\n" } else { "\n" });
        let tobj = parse_with_tobj(text.as_bytes(), &p);
        same_outcome(&parse(text.as_bytes(), &p), &tobj, &text);
        if let Some(fast) = parse_parallel(text.as_bytes(), &p, chunk) {
            same_outcome(&fast, &tobj, &format!("{text}\n(chunks of {chunk})"));
        }
    }
}
