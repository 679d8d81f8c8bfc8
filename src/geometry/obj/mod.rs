//! Wavefront OBJ + MTL in (a parallel reader; tobj for what it declines), and OBJ out.

mod fast;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::{Mesh, SourceMesh};

/// The reflection coefficients an MTL file gives (absent fields stay `None`, so the scene's
/// defaults apply to them).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MtlMaterial {
    /// MTL `Ka`.
    pub ka: Option<[f64; 3]>,
    /// MTL `Kd`.
    pub kd: Option<[f64; 3]>,
    /// MTL `Ks`.
    pub ks: Option<[f64; 3]>,
    /// MTL `Ns`.
    pub ns: Option<f64>,
    /// MTL `Ke`.
    pub ke: Option<[f64; 3]>,
}

/// An OBJ file's triangles and the materials its faces use.
#[derive(Clone, Debug, Default)]
pub struct ObjData {
    /// Positions, `vn` normals (if every vertex has one), fan-split triangles in face order.
    pub mesh: SourceMesh,
    /// One entry per material used; `SourceMesh::material_ids` index into it. Faces without
    /// a (known) material use an entry of `None`.
    pub materials: Vec<Option<MtlMaterial>>,
    /// Non-fatal problems (a missing MTL, an unknown material name).
    pub warnings: Vec<String>,
    /// The files read: the OBJ (by [`load`]) and each `mtllib` target that was there.
    pub inputs: crate::inputs::Inputs,
    /// The `mtllib` target named but missing (a warning, not an error).
    pub absent: Vec<PathBuf>,
}

/// Why an OBJ could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ObjError {
    /// The OBJ file.
    pub path: PathBuf,
    /// The offending line, where known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// Reads an OBJ (and its MTL) with polygons split as fans `(0, k, k+1)`.
pub fn load(path: &Path) -> Result<ObjData, ObjError> {
    let (data, read) =
        crate::inputs::read_then(path, |bytes| parse(bytes, path)).map_err(|e| ObjError {
            path: path.to_owned(),
            line: None,
            message: format!("cannot read the OBJ file: {e}"),
        })?;
    let mut data = data?;
    let mut inputs = crate::inputs::Inputs::default();
    inputs.push(read);
    inputs.extend(std::mem::take(&mut data.inputs));
    data.inputs = inputs;
    Ok(data)
}

/// [`load`] of an OBJ already in memory, as if read from `path` (which names it in errors
/// and locates its MTL).
pub fn parse(bytes: &[u8], path: &Path) -> Result<ObjData, ObjError> {
    parse_by(bytes, path, Reader::Parallel(fast::CHUNK_BYTES))
        .expect("the parallel reader falls back on tobj")
}

/// The OBJ read by tobj alone: the test oracle of [`parse`].
#[doc(hidden)]
pub fn parse_with_tobj(bytes: &[u8], path: &Path) -> Result<ObjData, ObjError> {
    parse_by(bytes, path, Reader::Tobj).expect("tobj reads every file")
}

/// The OBJ read by the parallel reader alone, cut into chunks of about `chunk_bytes`
/// (whole lines); `None` where it declines (and [`parse`] has tobj read the file). For
/// tests: a small chunk puts chunk boundaries everywhere.
#[doc(hidden)]
pub fn parse_parallel(
    bytes: &[u8],
    path: &Path,
    chunk_bytes: usize,
) -> Option<Result<ObjData, ObjError>> {
    parse_by(bytes, path, Reader::ParallelOnly(chunk_bytes.max(1)))
}

/// Which reader [`parse_by`] uses.
#[derive(Clone, Copy)]
enum Reader {
    /// The parallel reader (chunks of this many bytes), tobj where it declines.
    Parallel(usize),
    /// The parallel reader, `None` where it declines.
    ParallelOnly(usize),
    /// tobj alone.
    Tobj,
}

fn parse_by(bytes: &[u8], path: &Path, how: Reader) -> Option<Result<ObjData, ObjError>> {
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            return Some(Err(ObjError {
                path: path.to_owned(),
                line: None,
                message: format!(
                    "not UTF-8 text (byte {}): is this an OBJ file?",
                    e.valid_up_to()
                ),
            }));
        }
    };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // the MTL read through the record, so that the files hashed are the ones `mtllib` names
    let mtl_read = std::cell::RefCell::new(crate::inputs::Inputs::default());
    let load_mtl = |p: &Path| match crate::inputs::read(&dir.join(p)) {
        Ok((bytes, file)) => {
            mtl_read.borrow_mut().push(file);
            tobj::load_mtl_buf(&mut std::io::Cursor::new(bytes))
        }
        Err(_) => Err(tobj::LoadError::OpenFileFailed),
    };
    // the parallel reader, or tobj where it declines, so that a result or an error is tobj's
    let read = match how {
        Reader::Parallel(chunk) => match fast::read(text, chunk, &load_mtl) {
            Some(r) => Ok(r),
            None => read_with_tobj(text, path, &load_mtl),
        },
        Reader::ParallelOnly(chunk) => Ok(fast::read(text, chunk, &load_mtl)?),
        Reader::Tobj => read_with_tobj(text, path, &load_mtl),
    };
    Some(read.and_then(|(asm, mtl)| finish(asm, mtl, text, path, &dir, mtl_read.into_inner())))
}

/// tobj's read of the OBJ: positions and normals keep their own indices (not tobj's single
/// index, which would split a vertex wherever its faces use different `vt`/`vn`): a vertex
/// is an OBJ `v`, so smooth normals with weld = false still average across texture seams.
fn read_with_tobj(
    text: &str,
    path: &Path,
    load_mtl: impl Fn(&Path) -> tobj::MTLLoadResult,
) -> Result<(Assembly, fast::MtlResult), ObjError> {
    let opts = tobj::LoadOptions {
        single_index: false,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::Cursor::new(text.as_bytes());
    let (models, mtl) = tobj::load_obj_buf(&mut reader, &opts, load_mtl).map_err(|e| {
        let line = find_bad_line(text);
        ObjError {
            path: path.to_owned(),
            line: line.as_ref().map(|(l, _)| *l),
            message: match line {
                Some((_, why)) => format!("{e}: {why}"),
                None => e.to_string(),
            },
        }
    })?;
    let mut asm = Assembly::new();
    asm.convert(&models, mtl.as_deref().unwrap_or_default());
    Ok((asm, mtl))
}

/// After either reader: the MTL's outcome (a missing file warned of, a broken one an
/// error), the numbers checked finite, the normals kept if every face had them.
fn finish(
    asm: Assembly,
    mtl: fast::MtlResult,
    text: &str,
    path: &Path,
    dir: &Path,
    inputs: crate::inputs::Inputs,
) -> Result<ObjData, ObjError> {
    let err = |line: Option<usize>, message: String| ObjError {
        path: path.to_owned(),
        line,
        message,
    };
    let mut warnings = Vec::new();
    let mut absent = Vec::new();
    if let Err(e) = mtl {
        let lib = text.lines().find_map(|l| {
            let mut w = l.split_whitespace();
            (w.next() == Some("mtllib"))
                .then(|| w.collect::<Vec<_>>().join(" "))
                .filter(|n| !n.is_empty())
        });
        match lib.map(|n| dir.join(n)) {
            // a missing MTL is not fatal: the materials default (the scene may set them)
            Some(p) if !p.exists() => {
                warnings.push(format!(
                    "{}: its MTL {} does not exist; material defaults apply",
                    path.display(),
                    p.display()
                ));
                absent.push(p);
            }
            // one that is there but cannot be read is a broken input
            Some(p) => return Err(mtl_error(&p, &e)),
            None => {}
        }
    }
    let Assembly {
        mut data,
        normals,
        normal_triangles,
        all_normals,
        ..
    } = asm;
    if data.mesh.positions.iter().any(|p| !p.is_finite()) {
        let line = first_non_finite(text, "v");
        return Err(err(line, "a vertex position is not a finite number".into()));
    }
    if all_normals && !normals.is_empty() {
        if normals.iter().any(|n| !n.is_finite()) {
            let line = first_non_finite(text, "vn");
            return Err(err(line, "a vertex normal is not a finite number".into()));
        }
        data.mesh.normals = Some(normals);
        data.mesh.normal_triangles = Some(normal_triangles);
    }
    if data.mesh.triangles.is_empty() {
        return Err(err(None, "the OBJ has no faces (an empty mesh)".into()));
    }
    data.warnings = warnings;
    data.inputs = inputs;
    data.absent = absent;
    Ok(data)
}

/// The mesh being gathered from a reader's models: positions and triangles offset per
/// model, one material slot per MTL material used (in order of first use, faces without a
/// known material sharing one), the `vn` normals and their triangles, and whether every face
/// had them.
struct Assembly {
    data: ObjData,
    normals: Vec<DVec3>,
    normal_triangles: Vec<[u32; 3]>,
    all_normals: bool,
    material_slot: Vec<Option<u32>>,
    no_material: Option<u32>,
}

impl Assembly {
    fn new() -> Self {
        Assembly {
            data: ObjData::default(),
            normals: Vec::new(),
            normal_triangles: Vec::new(),
            all_normals: true,
            material_slot: Vec::new(),
            no_material: None,
        }
    }

    /// The slot of a model's material (`material_id` into `mtl`, as tobj gives it).
    fn slot(&mut self, material_id: Option<usize>, mtl: &[tobj::Material]) -> u32 {
        let materials = &mut self.data.materials;
        match material_id {
            Some(id) if id < mtl.len() => {
                if self.material_slot.len() < mtl.len() {
                    self.material_slot.resize(mtl.len(), None);
                }
                *self.material_slot[id].get_or_insert_with(|| {
                    materials.push(Some(mtl_material(&mtl[id])));
                    materials.len() as u32 - 1
                })
            }
            _ => *self.no_material.get_or_insert_with(|| {
                materials.push(None);
                materials.len() as u32 - 1
            }),
        }
    }

    /// tobj's models, appended.
    fn convert(&mut self, models: &[tobj::Model], mtl: &[tobj::Material]) {
        // sized once: on a 5M-triangle mesh, growing by doubling faulted in fresh pages for
        // every copy
        let total = |f: fn(&tobj::Mesh) -> usize| models.iter().map(|m| f(&m.mesh) / 3).sum();
        let mesh = &mut self.data.mesh;
        mesh.positions.reserve_exact(total(|m| m.positions.len()));
        mesh.triangles.reserve_exact(total(|m| m.indices.len()));
        mesh.material_ids.reserve_exact(total(|m| m.indices.len()));
        self.normals.reserve_exact(total(|m| m.normals.len()));
        self.normal_triangles
            .reserve_exact(total(|m| m.normal_indices.len()));
        for model in models {
            let m = &model.mesh;
            let slot = self.slot(m.material_id, mtl);
            let mesh = &mut self.data.mesh;
            let base = mesh.positions.len() as u32;
            for p in m.positions.chunks_exact(3) {
                mesh.positions
                    .push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            }
            if !m.normals.is_empty() && m.normal_indices.len() == m.indices.len() {
                let nbase = self.normals.len() as u32;
                for n in m.normals.chunks_exact(3) {
                    self.normals
                        .push(DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64));
                }
                for t in m.normal_indices.chunks_exact(3) {
                    self.normal_triangles
                        .push([nbase + t[0], nbase + t[1], nbase + t[2]]);
                }
            } else if !m.indices.is_empty() {
                self.all_normals = false;
            }
            for t in m.indices.chunks_exact(3) {
                mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
                mesh.material_ids.push(slot);
            }
        }
    }
}

/// An MTL material's coefficients. tobj 4 reads `Ke` as `emissive`; older files' `Ke` in
/// `unknown_param` is read too.
fn mtl_material(t: &tobj::Material) -> MtlMaterial {
    MtlMaterial {
        ka: t.ambient.map(|c| c.map(|x| x as f64)),
        kd: t.diffuse.map(|c| c.map(|x| x as f64)),
        ks: t.specular.map(|c| c.map(|x| x as f64)),
        ns: t.shininess.map(|x| x as f64),
        ke: t
            .emissive
            .map(|c| c.map(|x| x as f64))
            .or_else(|| t.unknown_param.get("Ke").and_then(|s| parse3(s))),
    }
}

fn parse3(s: &str) -> Option<[f64; 3]> {
    let v: Vec<f64> = s
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

/// The first line `tag x y z …` holding a NaN or infinite number.
fn first_non_finite(text: &str, tag: &str) -> Option<usize> {
    text.lines().enumerate().find_map(|(i, l)| {
        let mut w = l.split_whitespace();
        (w.next() == Some(tag) && w.any(|x| x.parse::<f64>().is_ok_and(|v| !v.is_finite())))
            .then_some(i + 1)
    })
}

/// tobj reports no line numbers: on a failed load, find the first line that is malformed
/// (numbers that do not parse, face indices out of range) with a simple pass of our own.
/// The error for an MTL file that exists but does not parse: its path, and the line where a
/// coefficient is not a number where that can be found.
fn mtl_error(p: &Path, e: &tobj::LoadError) -> ObjError {
    let at = |line, message| ObjError {
        path: p.to_owned(),
        line,
        message,
    };
    let bytes = match std::fs::read(p) {
        Ok(b) => b,
        Err(io) => return at(None, format!("cannot read the MTL file: {io}")),
    };
    let Ok(text) = std::str::from_utf8(&bytes) else {
        return at(None, "not UTF-8 text: is this an MTL file?".into());
    };
    for (i, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        let need = match w.next() {
            Some("Ka" | "Kd" | "Ks" | "Ke") => 3,
            Some("Ns" | "Ni" | "d" | "Tr") => 1,
            _ => continue,
        };
        let v: Vec<&str> = w.collect();
        if v.len() < need || v.iter().take(need).any(|x| x.parse::<f64>().is_err()) {
            let tag = line.split_whitespace().next().unwrap_or_default();
            return at(
                Some(i + 1),
                format!("{tag}: expected {need} number(s): {e}"),
            );
        }
    }
    at(None, format!("material parse error: {e}"))
}

fn find_bad_line(text: &str) -> Option<(usize, String)> {
    let (mut nv, mut nvt, mut nvn) = (0i64, 0i64, 0i64);
    for (i, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        let Some(tag) = w.next() else { continue };
        let nums = |w: std::str::SplitWhitespace, k: usize| -> bool {
            let v: Vec<&str> = w.collect();
            v.len() >= k && v.iter().take(k).all(|x| x.parse::<f64>().is_ok())
        };
        let bad = match tag {
            "v" => {
                nv += 1;
                (!nums(w, 3)).then(|| "expected three numbers after `v`".to_string())
            }
            "vt" => {
                nvt += 1;
                (!nums(w, 1)).then(|| "expected numbers after `vt`".to_string())
            }
            "vn" => {
                nvn += 1;
                (!nums(w, 3)).then(|| "expected three numbers after `vn`".to_string())
            }
            "f" => {
                let refs: Vec<&str> = w.collect();
                if refs.len() < 3 {
                    Some("a face needs at least three vertices".into())
                } else {
                    refs.iter().find_map(|r| {
                        for (k, part) in r.split('/').enumerate() {
                            if part.is_empty() && k > 0 {
                                continue;
                            }
                            let count = [nv, nvt, nvn][k.min(2)];
                            match part.parse::<i64>() {
                                Ok(x) if x > 0 && x <= count => {}
                                Ok(x) if x < 0 && -x <= count => {}
                                Ok(x) => return Some(format!("face index {x} is out of range (1..={count} defined so far)")),
                                Err(_) => return Some(format!("`{r}` is not a vertex reference")),
                            }
                        }
                        None
                    })
                }
            }
            _ => None,
        };
        if let Some(why) = bad {
            return Some((i + 1, why));
        }
    }
    None
}

/// Writes a source mesh as OBJ text (`v`, `vn` where it has normals indexed like the
/// positions, `f`), with shortest round-trip numbers, so that [`parse`] gives back the same
/// positions, normals and triangles bit for bit (one material: no `usemtl`).
pub fn write_source(mesh: &SourceMesh, comment: &str) -> String {
    let normals = mesh
        .normals
        .as_deref()
        .filter(|_| mesh.normal_triangles.is_none());
    write_obj(&mesh.positions, normals, &mesh.triangles, comment)
}

/// Writes a mesh as OBJ text: `v` and `vn` per vertex, `f v//vn` per triangle, so another
/// tool renders exactly these triangles with exactly these normals. Coordinates are printed
/// with the shortest digits that read back to the same `f64`.
pub fn write(mesh: &Mesh, comment: &str) -> String {
    write_obj(
        &mesh.positions,
        Some(&mesh.normals),
        &mesh.triangles,
        comment,
    )
}

/// `v` lines, `vn` lines indexed like them (if any), `f` lines; `{:e}` prints the shortest
/// digits that read back to the same `f64`.
fn write_obj(
    positions: &[DVec3],
    normals: Option<&[DVec3]>,
    triangles: &[[u32; 3]],
    comment: &str,
) -> String {
    let mut s = String::with_capacity(positions.len() * 80 + triangles.len() * 30);
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    for p in positions {
        let _ = writeln!(s, "v {:e} {:e} {:e}", p.x, p.y, p.z);
    }
    for n in normals.into_iter().flatten() {
        let _ = writeln!(s, "vn {:e} {:e} {:e}", n.x, n.y, n.z);
    }
    for t in triangles {
        let [a, b, c] = t.map(|i| i + 1);
        if normals.is_some() {
            let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
        } else {
            let _ = writeln!(s, "f {a} {b} {c}");
        }
    }
    s
}
